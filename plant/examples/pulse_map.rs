//! Valve pulse map: how long one drive pulse keeps a valve open, by pulse length, and how
//! much that depends on the spool sub-step (`valve_substep_s`).
//!
//!     cargo run --release -p plant --example pulse_map
//!
//! A valve at rest in the state that holds a wheel's pressure (inlet energised = closed,
//! outlet de-energised = closed) gets one pulse of the opposite drive. Printed: the
//! pulse's equivalent fully-open time, ∫ area dt / hole area, advanced in the plant's
//! 0.5 ms hydraulic steps (split exactly at the drive edges) with each sub-step.
//!
//! Then, in the whole hydraulic unit (pump on, valves 2/3 closed, the §3.6 bench's state):
//! the pressure step one inlet pulse of one 90 Hz PWM period makes in a held front and
//! rear caliper, by the time the inlet is not driven (the HCU's smallest build).
use plant::hydraulics::params::SeatParams;
use plant::hydraulics::valve::{pulse_open_time, Kind};
use plant::hydraulics::{Commands, HydraulicParams, HydraulicUnit};

fn run(u: &mut HydraulicUnit, seconds: f64) {
    let end = u.now_us() + (seconds * 1e6) as u64;
    u.advance_to(end).expect("finite");
}

/// Pressure steps (FL, RL), MPa, of one inlet pulse with the inlet undriven for `t_off`,
/// from a hold near `level` MPa; also the held pressures before it.
fn unit_pulse(t_off: f64, level: f64) -> ([f64; 2], [f64; 2]) {
    let hz = 90.0;
    let mut u = HydraulicUnit::new(HydraulicParams::paper());
    let build = Commands {
        front_enabled: true,
        rear_enabled: true,
        valve1: true,
        valve2: true,
        valve3: true,
        pump: true,
        pwm_hz: hz,
        ..Commands::DEENERGISED
    };
    u.apply(&build);
    run(&mut u, 0.3);
    // Down to about `level` through the outlets, then hold.
    let mut hold = Commands {
        inlet_duty: [1.0; 4],
        ..build
    };
    u.apply(&hold);
    run(&mut u, 0.05);
    for k in 0..4 {
        hold.outlet_duty[k] = 1.0;
    }
    u.apply(&hold);
    let mut open = [true; 4];
    while open.iter().any(|&o| o) {
        run(&mut u, 5e-4);
        let p = u.wheel_pressures_pa();
        for k in 0..4 {
            if open[k] && p[k] < level * 1e6 {
                open[k] = false;
                hold.outlet_duty[k] = 0.0;
                u.apply(&hold);
            }
        }
    }
    hold.outlet_duty = [0.0; 4];
    u.apply(&hold);
    run(&mut u, 0.1);
    let before = u.wheel_pressures_pa();
    let pulse = Commands {
        inlet_duty: [1.0 - t_off * hz; 4],
        ..hold
    };
    // Latched at the next period start; the hold after it at the one after.
    u.apply(&pulse);
    run(&mut u, 1.0 / hz);
    u.apply(&hold);
    run(&mut u, 3.0 / hz);
    let after = u.wheel_pressures_pa();
    (
        [(after[0] - before[0]) * 1e-6, (after[2] - before[2]) * 1e-6],
        [before[0] * 1e-6, before[2] * 1e-6],
    )
}

fn main() {
    for level in [1.0, 3.0] {
        for t_off in [0.7, 0.75, 0.8, 0.85, 0.875, 0.9, 1.0, 1.25, 1.5, 2.0] {
            let (d, p0) = unit_pulse(t_off * 1e-3, level);
            println!(
                "unit, inlet undriven {t_off:.3} ms: FL {:.2} -> {:+.3} MPa, RL {:.2} -> {:+.3} MPa",
                p0[0], d[0], p0[1], d[1]
            );
        }
    }
    for (name, kind, seat) in [
        ("inlet", Kind::NormallyOpen, SeatParams::inlet()),
        ("outlet", Kind::NormallyClosed, SeatParams::outlet()),
    ] {
        for dp in [2e6, 8e6] {
            for tp in [0.75, 0.875, 1.0, 1.25, 1.5, 2.0, 3.0] {
                let mut line = format!("{name:6} Δp {:.0} MPa, pulse {tp:.3} ms: open", dp / 1e6);
                for sub in [1e-6, 1e-5, 2.5e-5, 5e-5, 1e-4] {
                    let eff = pulse_open_time(kind, seat, dp, tp * 1e-3, sub);
                    line += &format!(" {:.3} ms ({:.0} µs)", eff * 1e3, sub * 1e6);
                }
                println!("{line}");
            }
        }
    }
}
