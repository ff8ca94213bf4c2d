//! The HCU's pre-fill (`hcu::prefill`, `[params.hcu] prefill_mpa`, off by default): a
//! pedal pressed fast has the calipers' clearance taken up before the VCU's demand
//! arrives, so a panic stop brakes sooner; a pedal pressed as the paper's drivers press it
//! sees no pre-fill at all.

use rig::scenario::{run_full, Output, Scenario};

/// A run from `v0` km/h on μ `mu` with the driver's strength points `strength`, and
/// `hcu` appended to `[params.hcu]`.
fn run(v0: f64, mu: f64, strength: &str, hcu: &str) -> Output {
    let text = format!(
        "name = \"prefill\"\ndescription = \"x\"\n[initial]\nspeed_kmh = {v0}\nsoc = 0.7\ncvt_ratio = 1.55\n\
         [road]\nmu = {mu}\n[driver]\nstrength = {strength}\n[run]\nmax_time_s = 60.0\n\
         [params.hcu]\n{hcu}\n"
    );
    run_full(&Scenario::parse(&text, "prefill.toml").expect("parses")).expect("runs")
}

/// The front wheels' pressure when the HCU's target first passes 1 MPa (the VCU's
/// demand has arrived), MPa, and the speed the car has lost 0.25 s after the driver's
/// step at 0.5 s (the demand's build, ABS's first cycles not yet), m/s.
fn at_demand(o: &Output) -> (f64, f64) {
    let t = o
        .ecu
        .iter()
        .find(|e| e.target_mpa[0] > 1.0)
        .expect("the demand arrives")
        .t_s;
    let x = o.trace.iter().find(|x| x.t_s >= t - 1e-9).expect("sampled");
    let speed_at = |t: f64| {
        o.trace
            .iter()
            .find(|x| x.t_s >= t - 1e-9)
            .expect("sampled")
            .speed_mps
    };
    (x.wheel_pa[0] * 1e-6, speed_at(0.5) - speed_at(0.75))
}

#[test]
fn a_panic_stop_finds_the_calipers_filled_and_brakes_sooner() {
    let step = "[[0.0, 0.0], [0.5, 0.0], [0.55, 1.0]]";
    for (v0, mu) in [(30.0, 1.0), (50.0, 0.85), (100.0, 1.0), (80.0, 0.3)] {
        let (p_off, lost_off) = at_demand(&run(v0, mu, step, ""));
        let (p_on, lost_on) = at_demand(&run(v0, mu, step, "prefill_mpa = 0.3"));
        eprintln!("{v0} km/h, μ {mu}: front {p_off:.3} -> {p_on:.3} MPa when the demand arrives, {lost_off:.3} -> {lost_on:.3} m/s lost 0.25 s after the step");
        // Without it the calipers are empty when the demand comes (the master cylinder's
        // first millimetres went to the simulator); with it they are at or near the end
        // of their clearance (0.3 cm³ by 0.2 MPa, the steep first part of the p–V curve):
        // the pre-fill starts one pedal reading after the pedal leaves its rest.
        assert!(p_off < 0.1, "{v0} km/h: {p_off:.3} MPa without pre-fill");
        assert!(p_on > 0.15, "{v0} km/h: {p_on:.3} MPa with pre-fill");
        // The car brakes sooner: 0.25 s after the step it has lost 8 % more speed at least
        // (measured 10-14 %; the clearance takes empty calipers 20-40 ms of the 0.25 s).
        // What the whole stop measures is ABS's too: over the emergency grid
        // (rig/tests/emergency.rs) the worst stop from the step goes from 1.438 to 1.390 x
        // the adhesion limit, single stops either way.
        assert!(
            lost_on > 1.08 * lost_off,
            "{v0} km/h: {lost_off:.3} -> {lost_on:.3} m/s"
        );
    }
}

#[test]
fn the_papers_slow_application_sees_no_prefill() {
    // Paper §5.1: z rises 0.1 per second, the pedal at a few mm/s: the run is the same to
    // the sample with the pre-fill on.
    let ramp = "[[0.0, 0.0], [0.5, 0.0], [10.5, 1.0]]";
    let off = run(60.0, 0.8, ramp, "");
    let on = run(60.0, 0.8, ramp, "prefill_mpa = 0.3");
    assert_eq!(
        off.summary.braking_distance_m,
        on.summary.braking_distance_m
    );
    assert_eq!(off.trace.len(), on.trace.len());
    assert!(off
        .trace
        .iter()
        .zip(&on.trace)
        .all(|(a, b)| a.wheel_pa == b.wheel_pa));
}
