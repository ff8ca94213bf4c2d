//! Real-time factor of the full plant (goal ≥ 1000×; docs/performance.md).
//!
//! One iteration simulates 1 s of the whole plant: four wheel circuits with
//! every inlet and outlet valve switching at 90 Hz (duty 0.3/0.2), the pump
//! running, the car braking from 100 km/h with both motors regenerating, the
//! CVT moving, the battery charging. Real-time factor = 1 s / time per iteration.

use criterion::{criterion_group, criterion_main, Criterion};
use plant::hydraulics::Commands;
use plant::vehicle::{Initial, MotorCommand, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::Instant;

fn world(pwm: bool) -> World {
    let init = Initial {
        speed_mps: 100.0 / 3.6,
        soc: 0.7,
        cvt_ratio: 1.55,
    };
    let mut w = World::new(
        Instant::ZERO,
        PlantParams::paper(),
        init,
        Road::uniform(0.8),
        Driver {
            points: vec![(0.0, 0.3)],
            ..Driver::default()
        },
        0,
        0.0,
    );
    let cmd = if pwm {
        Commands {
            front_enabled: true,
            rear_enabled: true,
            inlet_duty: [0.3; 4],
            outlet_duty: [0.2; 4],
            valve1: true,
            valve2: true,
            valve3: true,
            pump: true,
            pwm_hz: 90.0,
        }
    } else {
        Commands::DEENERGISED
    };
    w.hydraulics_mut().apply(&cmd);
    w.car_mut().set_motor_command(MotorCommand {
        enabled: true,
        front_nm: -40.0,
        rear_nm: -60.0,
    });
    w.car_mut().set_cvt_target(2.0);
    w
}

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant");
    g.sample_size(20);
    g.bench_function("1 s, valves switching at 90 Hz", |b| {
        b.iter_batched(
            || world(true),
            |mut w| {
                w.advance(Instant::from_millis(1000));
                assert!(w.error().is_none());
                w
            },
            criterion::BatchSize::LargeInput,
        )
    });
    g.bench_function("1 s, valves at rest (conventional braking)", |b| {
        b.iter_batched(
            || world(false),
            |mut w| {
                w.advance(Instant::from_millis(1000));
                w
            },
            criterion::BatchSize::LargeInput,
        )
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
