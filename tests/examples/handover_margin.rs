//! The handover's margin (`tests/tests/handover.rs`): 80 km/h stops whose demand ramps
//! over z_E (0.7) to z over 0.5 s, on μ near z, each with the handover (`handover_s` as
//! calibrated) and with the motors' share stepped over (`handover_s = 0`): whether ABS
//! acted, and the largest wheel deceleration around the change, m/s².
//!
//!     cargo run --release -p system-tests --example handover_margin
use rig::scenario::{run_full, Output, Scenario};

fn stop(mu: f64, z: f64, extra: &str) -> Output {
    let text = format!(
        "name = \"handover\"\ndescription = \"ramp\"\n[initial]\nspeed_kmh = 80\nsoc = 0.7\ncvt_ratio = 1.55\n\
         [road]\nmu = {mu}\n[driver]\nstrength = [[0.0, 0.0], [0.5, 0.0], [1.0, {z}]]\n[run]\nmax_time_s = 60.0\n{extra}"
    );
    run_full(&Scenario::parse(&text, "handover.toml").expect("parses")).expect("runs")
}

fn main() {
    println!("mu    z     ABS cycles (blended, stepped)  jolt m/s² (blended, stepped)");
    let (mut abs_n, mut n, mut worst) = (0, 0, 0.0f64);
    for mu in [0.83, 0.85, 0.87, 0.88, 0.9, 1.0] {
        for z in [0.71, 0.72, 0.73, 0.74, 0.75] {
            let (b, s) = (
                stop(mu, z, ""),
                stop(mu, z, "[params.vcu]\nhandover_s = 0\n"),
            );
            let abs = |o: &Output| o.ecu.iter().filter(|e| !e.abs.is_empty()).count();
            let jolt = system_tests::wheel_decel_at_the_change;
            let (ab, jb, js) = (abs(&b), jolt(&b), jolt(&s));
            println!(
                "{mu:.2}  {z:.2}  {ab:4} {:4}                     {jb:5.1} {js:5.1}",
                abs(&s)
            );
            n += 1;
            abs_n += usize::from(ab > 0);
            if ab == 0 {
                worst = worst.max(jb);
            }
        }
    }
    println!("blended: ABS in {abs_n} of {n}; largest jolt where ABS did not act {worst:.1} m/s²");
}
