//! Print the sine bench's target and wheel pressures every 10 ms (development aid):
//! `HZ=150 FROM=2.1 cargo run --release -p rig --example bench_trace` (PWM frequency, first time).
use rig::bench::{run_traced, BenchConfig, Signal};

fn main() {
    let mut cfg = BenchConfig::new(
        Signal::Sine {
            peak_mpa: 5.0,
            freq_hz: 1.0,
        },
        2.0,
    );
    if let Some(hz) = std::env::var("HZ").ok().and_then(|v| v.parse().ok()) {
        cfg.hcu.pressure.pwm_hz = hz;
    }
    let from: f64 = std::env::var("FROM")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.0);
    let (r, trace) = run_traced(&cfg).expect("runs");
    for s in trace.iter().step_by(20) {
        let t = s.t_us as f64 * 1e-6;
        if t < from {
            continue;
        }
        let tg = cfg.target_at(t);
        println!(
            "t {:.3} target {:.3} FL {:.3} ({:+.3}) RL {:.3} ({:+.3})",
            t,
            tg,
            s.wheel_pa[0] * 1e-6,
            s.wheel_pa[0] * 1e-6 - tg,
            s.wheel_pa[2] * 1e-6,
            s.wheel_pa[2] * 1e-6 - tg
        );
    }
    println!("{:?}", r.wheels);
}
