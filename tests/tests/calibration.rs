//! The ECUs' calibrations agree with the default plant they are meant for.

use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::Instant;

#[test]
fn vcu_pedal_map_matches_the_plants_pedal_characteristic() {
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
        },
        0,
        0.0,
    );
    let p = vcu::strategy::VcuParams::default();
    for &(travel_mm, z) in &p.pedal_map {
        // The VCU's table is the plant's characteristic printed to 0.01 mm (plant/examples/pedal_map.rs).
        assert!(
            (w.static_pedal_travel_m(z) * 1e3 - travel_mm).abs() < 0.006,
            "z {z}"
        );
    }
}

#[test]
fn vcu_and_hcu_geometry_match_the_plant() {
    let plant = PlantParams::paper();
    let v = vcu::strategy::VcuParams::default();
    assert_eq!(v.mass_kg, plant.car.body.mass_kg);
    assert_eq!(v.wheel_radius_m, plant.car.wheel.radius_m);
    assert_eq!(v.wheelbase_m, plant.car.body.wheelbase_m);
    assert_eq!(v.cog_height_m, plant.car.body.cog_height_m);
    assert_eq!(v.rear_reducer_ratio, plant.car.driveline.rear_reducer_ratio);
    assert_eq!(
        v.front_final_drive_ratio,
        plant.car.driveline.front_final_drive_ratio
    );
    let h = hcu::BrakeGeometry::default();
    let b = plant.hydraulics.brakes;
    assert_eq!(
        (h.front_cylinder_diameter_m, h.rear_cylinder_diameter_m),
        (b.front_cylinder_diameter_m, b.rear_cylinder_diameter_m)
    );
    assert_eq!(
        (h.front_disc_radius_m, h.rear_disc_radius_m, h.pad_friction),
        (b.front_disc_radius_m, b.rear_disc_radius_m, b.pad_friction)
    );
    let m = mcu::limits::McuParams::default();
    assert_eq!(
        (m.front_peak_power_w, m.rear_peak_power_w),
        (
            plant.car.front_motor.peak_power_w,
            plant.car.rear_motor.peak_power_w
        )
    );
    assert_eq!(
        (m.front_peak_torque_nm, m.rear_peak_torque_nm),
        (
            plant.car.front_motor.peak_torque_nm,
            plant.car.rear_motor.peak_torque_nm
        )
    );
}

#[test]
fn hcu_braking_thresholds_are_the_vcus() {
    // The HCU lets ABS act while the driver brakes by the same thresholds the VCU uses for
    // "no demand" and "caliper at rest" (hcu::abs::AbsParams).
    let v = vcu::strategy::VcuParams::default();
    let a = hcu::abs::AbsParams::default();
    assert_eq!(a.braking_strength_min, v.z_release);
    assert_eq!(a.braking_master_min_mpa, v.caliper_rest_mpa);
}
