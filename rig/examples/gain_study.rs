//! The pressure controller's tuning against the §3.6 bench: a study.
//!
//!     cargo run --release -p rig --example gain_study
//!
//! Each row changes one of the controller's proposed values (hcu::pressure) from its
//! default and runs the bench's sine at 0–4, 0–5 and 0–6 MPa, each started at five phases
//! of the PWM against the 5 ms control step (`rig::bench::sine_variants`), at 60, 90 and
//! 150 Hz. Printed per
//! frequency: mean and largest tracking error over the fifteen runs, front (FL) and rear
//! (RL), and the largest |hold − 3 MPa| or hold ripple. The parameters' docs quote it.
use hcu::pressure::PressureControlParams;
use rig::bench::run;

fn row(name: &str, q: PressureControlParams) {
    let mut line = format!("{name:<28}");
    for hz in [60.0, 90.0, 150.0] {
        let (mut sf, mut sr, mut mf, mut mr, mut hold, mut n) =
            (0.0, 0.0, 0.0f64, 0.0f64, 0.0f64, 0.0);
        for mut cfg in rig::bench::sine_variants() {
            cfg.hcu.pressure = PressureControlParams { pwm_hz: hz, ..q };
            let r = run(&cfg).expect("bench runs");
            let (f, b) = (&r.wheels[0], &r.wheels[2]);
            sf += f.tracking_error_mean_mpa;
            sr += b.tracking_error_mean_mpa;
            mf = mf.max(f.tracking_error_mean_mpa);
            mr = mr.max(b.tracking_error_mean_mpa);
            for w in [f, b] {
                hold = hold
                    .max(w.ripple_pp_mpa)
                    .max((w.hold_mean_mpa - cfg.hold_mpa).abs());
            }
            n += 1.0;
        }
        line += &format!(
            " | {hz:>3} Hz: mean {:.3}/{:.3} max {:.3}/{:.3} hold {:.2}",
            sf / n,
            sr / n,
            mf,
            mr,
            hold
        );
    }
    println!("{line}");
}

fn main() {
    let d = PressureControlParams::default();
    row("default", d);
    for tau in [0.018, 0.022, 0.035] {
        row(
            &format!("error_time_constant {tau} s"),
            PressureControlParams {
                error_time_constant_s: tau,
                ..d
            },
        );
    }
    for w in [1.0, 2.0] {
        row(
            &format!("small_pulse_wait {w} periods"),
            PressureControlParams {
                small_pulse_wait_periods: w,
                ..d
            },
        );
    }
    for f in [0.3, 0.5] {
        row(
            &format!("min_build_fraction {f}"),
            PressureControlParams {
                min_build_fraction: f,
                ..d
            },
        );
    }
    row(
        "no target lead",
        PressureControlParams {
            target_lead_s: 0.0,
            ..d
        },
    );
    row(
        "no integrator",
        PressureControlParams { ki_per_s: 0.0, ..d },
    );
}
