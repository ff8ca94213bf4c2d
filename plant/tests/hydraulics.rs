//! The hydraulic unit against limiting cases and its own fluid balance.

use plant::hydraulics::{Commands, HydraulicParams, HydraulicUnit};

const MPA: f64 = 1e6;

fn run(u: &mut HydraulicUnit, seconds: f64) {
    let end = u.now_us() + (seconds * 1e6) as u64;
    u.advance_to(end).expect("finite");
}

/// |fluid delivered − fluid stored|, m³. Backward Euler conserves volume to the
/// square of Newton's last correction (the flows are carried to the accepted pressures,
/// plant/src/hydraulics/circuit.rs), so this stays far below the 0.1 mm³ bound.
fn fluid_balance_error(u: &HydraulicUnit) -> f64 {
    let t = [u.front.totals, u.rear.totals];
    let delivered: f64 = t
        .iter()
        .map(|t| t.from_master + t.from_reservoir - t.relief)
        .sum();
    let stored = u.front.stored_m3() + u.rear.stored_m3();
    (delivered - stored).abs()
}

const BALANCE_TOL_M3: f64 = 1e-10; // 0.1 mm³, against 1–3 cm³ moved

#[test]
fn deenergised_the_master_cylinder_brakes_every_wheel() {
    // The hardware fail-safe: no valve driven, pedal pressed.
    let mut u = HydraulicUnit::new(HydraulicParams::paper());
    u.apply(&Commands::DEENERGISED);
    u.set_pedal_force(100.0);
    run(&mut u, 1.5);
    let m = &u.params().master;
    let area = std::f64::consts::PI * m.diameter_m * m.diameter_m / 4.0;
    let expected = 100.0 * m.pedal_ratio * m.servo_ratio / area;
    // After 10 booster time constants the master cylinder is at its quasi-static pressure (e^-10).
    assert!((u.master_pa() - expected).abs() < 1e-4 * expected);
    for p in u.wheel_pressures_pa() {
        assert!(
            (p - expected).abs() < 0.01 * MPA,
            "wheel {p} vs master {expected}"
        );
    }
    // The fluid the master cylinder delivered is what the calipers took.
    assert!(
        fluid_balance_error(&u) < BALANCE_TOL_M3,
        "{}",
        fluid_balance_error(&u)
    );
    assert!(u.master_volume_m3() > 2e-6);
}

#[test]
fn pump_builds_to_the_regulating_valve_pressure() {
    let mut u = HydraulicUnit::new(HydraulicParams::paper());
    let cmd = Commands {
        front_enabled: true,
        rear_enabled: true,
        valve1: true,
        valve2: true,
        valve3: true,
        pump: true,
        ..Commands::DEENERGISED
    };
    u.apply(&cmd);
    run(&mut u, 2.0);
    let relief = u.params().pump.relief_pressure_pa;
    for p in u.wheel_pressures_pa() {
        // Above the opening pressure by what passes the pump flow (37.5 cm³/s / 7.5e-11 = 0.5 MPa at most).
        assert!(p > relief && p < relief + 0.6 * MPA, "{p}");
    }
    assert!(u.front.totals.relief > 0.0, "the regulating valve opened");
    assert!(
        fluid_balance_error(&u) < BALANCE_TOL_M3,
        "{}",
        fluid_balance_error(&u)
    );
}

#[test]
fn hold_and_dump() {
    let mut u = HydraulicUnit::new(HydraulicParams::paper());
    let build = Commands {
        front_enabled: true,
        rear_enabled: true,
        valve1: true,
        valve2: true,
        valve3: true,
        pump: true,
        ..Commands::DEENERGISED
    };
    u.apply(&build);
    run(&mut u, 0.3);
    // Hold: inlets energised (closed), outlets closed.
    let hold = Commands {
        inlet_duty: [1.0; 4],
        ..build
    };
    u.apply(&hold);
    run(&mut u, 0.05);
    let held = u.wheel_pressures_pa();
    run(&mut u, 0.5);
    for (a, b) in held.iter().zip(u.wheel_pressures_pa()) {
        assert!((a - b).abs() < 0.01 * MPA, "held {a} -> {b}");
    }
    // Dump: outlets open; the accumulators take the fluid (capacity 3 cm³ each, more than a caliper holds).
    let dump = Commands {
        outlet_duty: [1.0; 4],
        ..hold
    };
    u.apply(&dump);
    let acc0 = u.accumulator_m3();
    run(&mut u, 0.5);
    for p in u.wheel_pressures_pa() {
        assert!(
            p < 0.35 * MPA,
            "dumped to the accumulator pressure, got {p}"
        );
    }
    assert!(u.accumulator_m3() > acc0);
    assert!(
        fluid_balance_error(&u) < BALANCE_TOL_M3,
        "{}",
        fluid_balance_error(&u)
    );
    assert_eq!(u.unconverged_steps(), 0);
}
