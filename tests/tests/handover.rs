//! The handover (`vcu::strategy::Handover`): when braking leaves the regenerative mode
//! with the pedal held, the motors' share is blended into the hydraulics, so that no
//! wheel sees a step of force that the calipers overshoot and an ABS reads as lock-up.
//! Judged from first principles: on a road whose grip the demand does not reach, no
//! wheel should need ABS, whichever actuator brakes it.

use plant::scenario::{run_full, Scenario};

/// A stop from `v0` km/h on μ `mu`, the demand rising to `z` over 0.5 s from 0.5 s, with
/// `extra` appended to the scenario file.
fn stop(v0: f64, mu: f64, z: f64, extra: &str) -> plant::scenario::Output {
    let text = format!(
        "name = \"handover\"\ndescription = \"ramp\"\n[initial]\nspeed_kmh = {v0}\nsoc = 0.7\ncvt_ratio = 1.55\n\
         [road]\nmu = {mu}\n[driver]\nstrength = [[0.0, 0.0], [0.5, 0.0], [1.0, {z}]]\n[run]\nmax_time_s = 60.0\n{extra}"
    );
    let s = Scenario::parse(&text, "handover.toml").expect("parses");
    run_full(&s).expect("runs")
}

fn abs_seen(o: &plant::scenario::Output) -> bool {
    o.ecu.iter().any(|e| e.abs.iter().any(|&a| a))
}

#[test]
fn emergency_braking_takes_over_from_the_motors_without_starting_abs() {
    // z 0.75 passes z_E (0.7): the VCU leaves regeneration for the β-line (§2.2). On
    // μ 1.0 the front axle then uses ~0.8 of its grip: no lock-up is near.
    let o = stop(80.0, 1.0, 0.75, "");
    assert!(o.summary.stopped);
    assert!(!abs_seen(&o), "ABS acted: {:?}", o.summary.events);
    let front_motor_at_change = o
        .trace
        .iter()
        .filter(|x| x.t_s > 0.9)
        .map(|x| x.motor_nm[0].abs())
        .fold(0.0, f64::max);
    assert!(
        front_motor_at_change > 50.0,
        "the motors braked before the change"
    );
    // The same stop with the motors' share stepped over (handover_s = 0): the front
    // calipers overshoot the step and ABS starts on a wheel far from its limit. This is
    // what the handover is for; if it stops being so, the test above proves nothing.
    let stepped = stop(80.0, 1.0, 0.75, "[params.vcu]\nhandover_s = 0\n");
    assert!(
        abs_seen(&stepped),
        "a step no longer starts ABS: this test needs a harder case"
    );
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
