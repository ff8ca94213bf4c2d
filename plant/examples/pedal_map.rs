//! Print the static pedal characteristic (travel against braking strength)
//! of the default car: the calibration table the VCU reads z from.
use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::Instant;
fn main() {
    let w = World::new(
        Instant::ZERO,
        PlantParams::paper(),
        Initial {
            speed_mps: 0.0,
            soc: 0.7,
            cvt_ratio: 1.0,
        },
        Road::uniform(0.8),
        Driver {
            points: vec![(0.0, 0.0)],
            ..Driver::default()
        },
        0,
        0.0,
    );
    for z in [
        0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0,
    ] {
        println!("({:.2}, {z:.2}),", w.static_pedal_travel_m(z) * 1e3);
    }
}
