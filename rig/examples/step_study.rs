//! How the hydraulic step and the valve sub-step change the results, and what they cost.
//!
//!     cargo run --release -p rig --example step_study
//!
//! For each (hydraulic_step_s, valve_substep_s): the bench figures (mean tracking error of
//! the 1 Hz sine, fill delay, ripple) and the §5 scenarios' distance, recovery and ABS slip,
//! with the wall time of all of it. The defaults (`hydraulic_numerics` in
//! plant/src/hydraulics/params.rs) cite this study.
use rig::scenario::{Kind, Scenario, PAPER_SCENARIOS};

fn load(name: &str) -> Scenario {
    let path = format!("{}/../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("read scenario");
    Scenario::parse(&text, &path).expect("parse scenario")
}

fn with_steps(mut s: Scenario, step: f64, sub: f64) -> Scenario {
    let n = match &mut s.kind {
        Kind::Vehicle { params, .. } => &mut params.hydraulics.numerics,
        Kind::Bench(cfg) => &mut cfg.hydraulics.numerics,
    };
    n.hydraulic_step_s = step;
    n.valve_substep_s = sub;
    s
}

fn main() {
    let grid = [
        (1e-4, 2.5e-5),
        (2.5e-4, 2.5e-5),
        (5e-4, 2.5e-5),
        (5e-4, 5e-5),
        (5e-4, 1e-4),
        (1e-3, 2.5e-5),
        (1e-3, 5e-5),
    ];
    for (step, sub) in grid {
        let t0 = std::time::Instant::now();
        let mut line = format!("step {:.2} ms, sub-step {:>3.0} µs:", step * 1e3, sub * 1e6);
        for b in ["pressure-sine", "pressure-sawtooth"] {
            let (r, _) = rig::scenario::run(&with_steps(load(b), step, sub)).expect("bench runs");
            let w = r.bench.expect("bench summary");
            line += &format!(
                " {b}: error FL {:.3} RL {:.3} MPa, fill FL {:.3} s;",
                w.tracking_error_mean_mpa[0],
                w.tracking_error_mean_mpa[2],
                w.fill_delay_s[0].unwrap_or(f64::NAN)
            );
        }
        for name in PAPER_SCENARIOS {
            let (r, _) = rig::scenario::run(&with_steps(load(name), step, sub)).expect("runs");
            line += &format!(
                " {name}: {:.2} m, {:.3}, slip {:.3}/{:.3};",
                r.braking_distance_m,
                r.recovery_rate,
                r.abs_slip_mean.front.unwrap_or(f64::NAN),
                r.abs_slip_mean.rear.unwrap_or(f64::NAN)
            );
        }
        println!("{line} wall {:.2} s", t0.elapsed().as_secs_f64());
    }
}
