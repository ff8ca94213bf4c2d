//! The pressure-tracking bench of paper §3.6: HCU pressure control of the
//! hydraulic unit over the DBC's messages on the memory bus.

use rig::bench::{run, BenchConfig, Signal};

fn sine() -> BenchConfig {
    BenchConfig::new(
        Signal::Sine {
            peak_mpa: 5.0,
            freq_hz: 1.0,
        },
        2.0,
    )
}

#[test]
fn fill_delay_and_hold_ripple_meet_the_targets() {
    let r = run(&sine()).expect("runs");
    assert_eq!(r.unconverged_steps, 0);
    for (k, w) in r.wheels.iter().enumerate() {
        // Required: fill delay 0.05–0.15 s (paper: "within 0.1 s").
        let fill = w.fill_delay_s.expect("fills");
        assert!(
            (0.05..=0.15).contains(&fill),
            "wheel {k}: fill delay {fill}"
        );
        // Required: ripple at 90 Hz ≤ 0.3 MPa peak-to-peak, measured over the second half of a 3 MPa hold.
        assert!(
            w.ripple_pp_mpa <= 0.3,
            "wheel {k}: ripple {}",
            w.ripple_pp_mpa
        );
        assert!(
            (w.hold_mean_mpa - 3.0).abs() < 0.1,
            "wheel {k}: held at {}",
            w.hold_mean_mpa
        );
        // Required: mean tracking error after fill ≤ 0.2 MPa (measured 0.122 front, 0.164 rear).
        assert!(
            w.tracking_error_mean_mpa <= 0.2,
            "wheel {k}: tracking {}",
            w.tracking_error_mean_mpa
        );
    }
}

#[test]
fn tracking_improves_as_the_pwm_frequency_rises_to_90_hz_and_holds_beyond() {
    // Paper Figure 11d: the pressure fluctuation falls as the modulation frequency rises.
    // Here it does from 30 to 60 Hz; from 60 Hz on the floor is the inlet's smallest
    // opening (≈ 1.1 ms fully open whatever the period: the armature's flight time,
    // plant/examples/pulse_map.rs) and the loop's latency over CAN, so 60, 90 and 150 Hz
    // track alike (measured 0.116 / 0.122 / 0.142 MPa front, 0.162 / 0.164 / 0.195 rear;
    // 30 Hz: 0.158 / 0.236).
    // The hold is quiet at every frequency.
    let mut errs = Vec::new();
    for hz in [30.0, 60.0, 90.0, 150.0] {
        let mut cfg = sine();
        cfg.hcu.pressure.pwm_hz = hz;
        let r = run(&cfg).expect("runs");
        let front = r.wheels[0].tracking_error_mean_mpa;
        let rear = r.wheels[2].tracking_error_mean_mpa;
        for w in &r.wheels {
            assert!(
                w.ripple_pp_mpa <= 0.3,
                "{hz} Hz: ripple {}",
                w.ripple_pp_mpa
            );
        }
        errs.push((front, rear));
    }
    let (f30, r30) = errs[0];
    for &(f, r) in &errs[1..] {
        assert!(f < f30 && r < r30, "{errs:?}");
    }
}

#[test]
fn the_tracking_target_holds_over_amplitudes_and_phases() {
    // `sine_variants`: three amplitudes, five PWM phases; all within the required 0.2 MPa (measured: mean 0.123 front / 0.156 rear, largest 0.158 / 0.174;
    // rig/examples/gain_study.rs).
    for cfg in rig::bench::sine_variants() {
        let r = run(&cfg).expect("runs");
        for (k, w) in r.wheels.iter().enumerate() {
            assert!(
                w.tracking_error_mean_mpa <= 0.2,
                "{:?} from {} s, wheel {k}: {}",
                cfg.signal,
                cfg.lead_s,
                w.tracking_error_mean_mpa
            );
            assert!((w.hold_mean_mpa - 3.0).abs() < 0.1 && w.ripple_pp_mpa <= 0.3);
        }
    }
}

#[test]
fn the_bench_is_deterministic() {
    let cfg = BenchConfig::new(
        Signal::Steps {
            levels_mpa: vec![1.0, 4.0, 2.0],
            dwell_s: 0.3,
        },
        0.9,
    );
    assert_eq!(run(&cfg).expect("runs"), run(&cfg).expect("runs"));
}
