//! Print the pressure-bench figures: `cargo run --release -p rig --example bench`.

use rig::bench::{run, BenchConfig, Signal};

fn main() {
    let cases = [
        (
            "sine 0-5 MPa 1 Hz",
            Signal::Sine {
                peak_mpa: 5.0,
                freq_hz: 1.0,
            },
            2.0,
        ),
        (
            "sawtooth 0-5 MPa 1 s",
            Signal::Sawtooth {
                peak_mpa: 5.0,
                period_s: 1.0,
            },
            2.0,
        ),
        (
            "steps 1/3/5/2 MPa",
            Signal::Steps {
                levels_mpa: vec![1.0, 3.0, 5.0, 2.0],
                dwell_s: 0.5,
            },
            2.0,
        ),
    ];
    for (name, sig, secs) in cases {
        let cfg = BenchConfig::new(sig, secs);
        let t0 = std::time::Instant::now();
        let r = run(&cfg).expect("runs");
        let wall = t0.elapsed().as_secs_f64();
        println!(
            "{name}: {:.1} s simulated in {:.3} s wall ({:.0}x real time), Newton failures {}",
            cfg.duration_s(),
            wall,
            cfg.duration_s() / wall,
            r.unconverged_steps
        );
        for (w, n) in r.wheels.iter().zip(["FL", "FR", "RL", "RR"]) {
            println!(
                "  {n}: fill delay {:.3} s, tracking error {:.3} MPa, hold ripple {:.3} MPa pp (mean {:.3} MPa)",
                w.fill_delay_s.unwrap_or(f64::NAN), w.tracking_error_mean_mpa, w.ripple_pp_mpa, w.hold_mean_mpa
            );
        }
    }
    println!("PWM frequency: sine tracking error and hold ripple, FL / RL");
    for hz in [30.0, 60.0, 90.0, 150.0] {
        let mut cfg = BenchConfig::new(
            Signal::Sine {
                peak_mpa: 5.0,
                freq_hz: 1.0,
            },
            2.0,
        );
        cfg.hcu.pressure.pwm_hz = hz;
        let r = run(&cfg).expect("runs");
        let w = r.wheels;
        println!(
            "  {hz:>5} Hz: tracking {:.3} / {:.3} MPa, ripple {:.3} / {:.3} MPa pp",
            w[0].tracking_error_mean_mpa,
            w[2].tracking_error_mean_mpa,
            w[0].ripple_pp_mpa,
            w[2].ripple_pp_mpa
        );
    }
}
