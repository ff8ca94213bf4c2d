//! ABS slip thresholds and the stepped-build rule against the §5.4 and §5.5 scenarios: a study.
//!
//!     cargo run --release -p rig --example abs_tune
//!
//! For λ1/λmax and for both readings of "−a during the stepped build" (dump at once, as
//! model-notes.md has it, or hold until the slip passes λ1): braking distance, mean slip
//! in ABS per axle, ABS interval, recovery. The README's results section quotes it.
use rig::scenario::Scenario;

fn main() {
    for decel_dumps in [true, false] {
        for (l1, lmax) in [(0.12, 0.22), (0.15, 0.25), (0.18, 0.28), (0.2, 0.3)] {
            for name in ["abs", "integrated"] {
                let path = format!("{}/../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
                let text = std::fs::read_to_string(&path).expect("read");
                let s = Scenario::parse(&text, &path).expect("parse");
                let (r, _) = rig::scenario::run_with(&s, |h| {
                    h.abs.slip_dump = l1;
                    h.abs.slip_max = lmax;
                    h.abs.step_build_decel_dumps = decel_dumps;
                })
                .expect("run");
                println!(
                    "−a dumps {decel_dumps:5}, λ1 {l1} λmax {lmax} {name}: {:.1} m, mean slip front {:.3} rear {:.3}, ABS {:.2}–{:.2} s, recovery {:.3}",
                    r.braking_distance_m,
                    r.abs_slip_mean.front.unwrap_or(f64::NAN),
                    r.abs_slip_mean.rear.unwrap_or(f64::NAN),
                    r.events.abs_on.unwrap_or(f64::NAN),
                    r.events.abs_off.unwrap_or(f64::NAN),
                    r.recovery_rate
                );
            }
        }
    }
}
