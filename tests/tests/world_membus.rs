//! The whole car on the memory bus: the ECUs in their present state and the
//! plant's physics.

use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::membus::MemoryBus;
use runtime::Instant;

/// Paper §5.3's profile: z rises by 0.23/s from 0.5 s.
fn conventional_driver() -> Driver {
    Driver {
        points: vec![(0.0, 0.0), (0.5, 0.0), (0.5 + 1.0 / 0.23, 1.0)],
        ..Driver::default()
    }
}

#[test]
fn with_a_full_battery_the_master_cylinder_brakes_the_car() {
    // SOC above the VCU's limit: conventional mode; the HCU keeps the valves de-energised and
    // the pedal pressure reaches the wheels through the master cylinder (the fail-safe path).
    let init = Initial {
        speed_mps: 40.0 / 3.6,
        soc: 0.95,
        cvt_ratio: 1.55,
    };
    let mut world = World::new(
        Instant::ZERO,
        PlantParams::paper(),
        init,
        Road::uniform(0.8),
        conventional_driver(),
        10_000,
        30.0,
    );
    let mut vcu = vcu::Vcu::new(Instant::ZERO);
    let mut hcu = hcu::Hcu::with_params(Instant::ZERO, hcu::HcuParams::default());
    let mut mcu = mcu::Mcu::new(Instant::ZERO);
    let mut bus = MemoryBus::new();
    let mut t = 0;
    while !world.car().stopped() && t < 30_000 {
        t += 100;
        bus.run_until(
            &mut [&mut vcu, &mut hcu, &mut mcu, &mut world],
            Instant::from_millis(t),
        )
        .expect("runs");
    }
    assert!(world.error().is_none());
    let car = world.car();
    assert!(car.stopped(), "stopped after {} s", world.time_s());
    assert_eq!(bus.stats().foreign, 0);
    // Paper §5.3 says 54 m, which its own profile cannot give (model-notes.md): about 29–32 m.
    assert!(
        (25.0..=36.0).contains(&car.distance_m),
        "distance {} m",
        car.distance_m
    );
    // No regeneration: the motors are in their safe state.
    assert!(car.ledger.regen_wheel_j < 1.0);
    // Energy ledger closes (required: below 0.5 % of the initial kinetic energy).
    assert!(
        car.ledger.closure_error().abs() < 0.005,
        "{}",
        car.ledger.closure_error()
    );
    // The HCU saw valid sensors and stayed conventional; the VCU saw every input.
    assert_eq!(hcu.mode(), hcu::Mode::Conventional);
    for (name, v, c) in vcu.input_health() {
        assert_eq!(v, runtime::Validity::Valid, "{name}");
        assert_eq!(c.rejected(), 0, "{name}");
    }
}
