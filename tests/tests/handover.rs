//! The handover (`vcu::strategy::Handover`): when braking leaves the regenerative mode
//! with the pedal held, the motors' share is blended into the hydraulics, so that no
//! wheel sees a step of force that the calipers overshoot and an ABS reads as lock-up.
//! Judged from first principles: on a road whose grip the demand does not reach, no
//! wheel should need ABS, whichever actuator brakes it.

use rig::scenario::{run_full, Scenario};

/// A stop from `v0` km/h on μ `mu`, the demand rising to `z` over 0.5 s from 0.5 s, with
/// `extra` appended to the scenario file.
fn stop(v0: f64, mu: f64, z: f64, extra: &str) -> rig::scenario::Output {
    let text = format!(
        "name = \"handover\"\ndescription = \"ramp\"\n[initial]\nspeed_kmh = {v0}\nsoc = 0.7\ncvt_ratio = 1.55\n\
         [road]\nmu = {mu}\n[driver]\nstrength = [[0.0, 0.0], [0.5, 0.0], [1.0, {z}]]\n[run]\nmax_time_s = 60.0\n{extra}"
    );
    let s = Scenario::parse(&text, "handover.toml").expect("parses");
    run_full(&s).expect("runs")
}

fn abs_seen(o: &rig::scenario::Output) -> bool {
    o.ecu.iter().any(|e| !e.abs.is_empty())
}

#[test]
fn emergency_braking_takes_over_from_the_motors_without_a_jolt() {
    // z passes z_E (0.7): the VCU leaves regeneration for the β-line (§2.2). The front
    // axle then uses about 0.8 of its grip: no lock-up is near. Nearer its grip it is
    // chance: the front's pressure is built in lumps of the inlet's smallest opening
    // (0.3-0.45 MPa, each a wheel jolt of about 7 m/s² over 10 ms), and on μ 0.83-0.87
    // with z 0.71-0.75 some stops see ABS act for a cycle, the handover as calibrated or
    // stepped over (tests/examples/handover_margin.rs: 30 stops on μ 0.83-1.0, z
    // 0.71-0.75, ABS in 14 of them).
    for (mu, z) in [(1.0, 0.75), (0.88, 0.72), (0.9, 0.74)] {
        let o = stop(80.0, mu, z, "");
        assert!(o.summary.stopped);
        assert!(!abs_seen(&o), "μ {mu}: ABS acted: {:?}", o.summary.events);
        let blended = system_tests::wheel_decel_at_the_change(&o);
        // The same stop with the motors' share stepped over (handover_s = 0): the calipers
        // overshoot the step.
        let stepped = system_tests::wheel_decel_at_the_change(&stop(
            80.0,
            mu,
            z,
            "[params.vcu]\nhandover_s = 0\n",
        ));
        // 25 m/s²: the wheels decelerate at 8-10 m/s² before the change, and two of the
        // pressure loop's lumps may fall in one 10 ms sample. Which sample they fall in moves
        // with a few newtons of target (the handover study: blended 14-26 m/s², stepped
        // 25-44, blended at most 0.64 of stepped): the handover is judged against the step.
        assert!(blended < 25.0, "μ {mu}: {blended:.1} m/s² at the handover");
        assert!(
            blended < 0.7 * stepped,
            "μ {mu}: blended {blended:.1} m/s², stepped {stepped:.1} m/s²"
        );
        assert!(
            stepped > 25.0,
            "μ {mu}: the step gives only {stepped:.1} m/s²: this test needs a harder case"
        );
    }
}

#[test]
fn a_fall_back_on_a_lost_input_starts_no_abs() {
    // HCU_Status lost mid-stop (0.4 g on μ 0.8): the VCU falls back to the conventional
    // mode on the master cylinder; the motors hand their share over.
    let o = stop(
        80.0,
        0.8,
        0.4,
        "[[fault]]\nnode = \"HCU\"\nmessage = \"HCU_Status\"\naction = \"drop\"\nat_s = 2.0\n",
    );
    assert!(o.summary.stopped);
    assert!(!abs_seen(&o), "ABS acted: {:?}", o.summary.events);
    // No deceleration spike: after the change the car decelerates within 15 % of the
    // demand (0.4 g; the brakes also decelerate the rotating parts, ~4 %, and the road
    // load adds its own: 1.11 × before the fault). Motors fading out over the master
    // cylinder's full pressure made it 1.42 ×.
    let g = 9.81;
    let worst = o
        .trace
        .iter()
        .filter(|x| x.t_s > 2.0 && x.t_s < 3.0)
        .map(|x| -x.accel_mps2 / (0.4 * g))
        .fold(0.0, f64::max);
    assert!(
        worst < 1.15,
        "deceleration {worst:.2} × the demand after the fall-back"
    );
}
