//! The pressure controller's gains against the §3.6 bench: a study.
//!
//!     cargo run --release -p plant --example gain_study
//!
//! Every gain scaled by k (`PressureControlParams::scaled`), with and without the target
//! lead: mean tracking error on the 0–5 MPa 1 Hz sine and the 1 s sawtooth, fill delay,
//! hold ripple, front (FL) and rear (RL). The README's bench section quotes it.
use plant::bench::{run, BenchConfig, Signal};

fn main() {
    for k in [0.5, 0.7, 1.0, 1.5, 2.0] {
        for lead in [0.0, 0.01] {
            let mut cfg = BenchConfig::new(
                Signal::Sine {
                    peak_mpa: 5.0,
                    freq_hz: 1.0,
                },
                2.0,
            );
            cfg.hcu.pressure = cfg.hcu.pressure.scaled(k);
            cfg.hcu.pressure.target_lead_s = lead;
            let r = run(&cfg).expect("bench runs");
            let mut saw = BenchConfig::new(
                Signal::Sawtooth {
                    peak_mpa: 5.0,
                    period_s: 1.0,
                },
                2.0,
            );
            saw.hcu.pressure = cfg.hcu.pressure;
            let s = run(&saw).expect("bench runs");
            let (w, sw) = (&r.wheels, &s.wheels);
            println!(
                "k {k} lead {lead}: sine FL {:.3} RL {:.3} MPa, fill {:.3}/{:.3} s, ripple {:.3}/{:.3} MPa; sawtooth FL {:.3} RL {:.3} MPa",
                w[0].tracking_error_mean_mpa,
                w[2].tracking_error_mean_mpa,
                w[0].fill_delay_s.unwrap_or(f64::NAN),
                w[2].fill_delay_s.unwrap_or(f64::NAN),
                w[0].ripple_pp_mpa,
                w[2].ripple_pp_mpa,
                sw[0].tracking_error_mean_mpa,
                sw[2].tracking_error_mean_mpa
            );
        }
    }
}
