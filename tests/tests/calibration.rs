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
            ..Driver::default()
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
    assert_eq!(v.wheel_inertia_kgm2, plant.car.wheel.inertia_kgm2);
    assert_eq!(
        (v.front_motor_inertia_kgm2, v.rear_motor_inertia_kgm2),
        (
            plant.car.front_motor.inertia_kgm2,
            plant.car.rear_motor.inertia_kgm2
        )
    );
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

#[test]
fn hcu_valve_model_is_the_plants_hydraulic_unit() {
    // The HCU's model-based valve-delay compensation (hcu::pressure::ValveModel) is a
    // calibration of the unit it drives: here, of the plant's model of it.
    use plant::hydraulics::valve::{pulse_open_time, Kind};
    let m = hcu::pressure::ValveModel::default();
    let h = plant::hydraulics::HydraulicParams::paper();
    assert_eq!(
        m.front_pv_mpa_cm3,
        plant::hydraulics::caliper::FRONT_PV_MPA_CM3
    );
    assert_eq!(
        h.brakes.front_caliper_volume_scale, 1.0,
        "the table is the front caliper's"
    );
    assert_eq!(m.rear_pv_scale, h.brakes.rear_caliper_volume_scale);
    // Eq. 28: V_hose / β_eff, fluid and hose in series; printed to 1e-5 cm³/MPa.
    let beta = 1.0 / (1.0 / h.fluid.bulk_modulus_pa + 1.0 / h.fluid.hose_bulk_modulus_pa);
    let hose = h.brakes.hose_volume_m3 / beta * 1e12;
    assert!((m.hose_cm3_per_mpa - hose).abs() < 1e-5, "{hose}");
    assert_eq!(m.supply_mpa * 1e6, h.pump.relief_pressure_pa);
    // The accumulator's spring at a third of its stroke.
    assert!((m.return_mpa * 1e6 - h.pump.accumulator_full_pressure_pa / 3.0).abs() < 1.0);
    // Eq. 9 turbulent, fully open, 1 MPa across; printed to 0.01 cm³/s.
    let flow = |seat: &plant::hydraulics::params::SeatParams| {
        let area = core::f64::consts::PI * seat.seat_diameter_m.powi(2) / 4.0;
        seat.max_flow_coefficient * area * (2.0e6 / h.fluid.density_kgm3).sqrt() * 1e6
    };
    assert!((m.inlet_flow_cm3_s_at_1mpa - flow(&h.inlet_valve)).abs() < 0.01);
    assert!((m.outlet_flow_cm3_s_at_1mpa - flow(&h.outlet_valve)).abs() < 0.01);
    // The pulse maps, against the plant's valve at the map's pressure difference (the
    // tables are printed to 0.01 ms; the outlet's first point, 0.011 ms, is written 0).
    let sub = h.numerics.valve_substep_s;
    for &(pulse_ms, open_ms) in &m.inlet_pulse_ms {
        let plant = pulse_open_time(Kind::NormallyOpen, h.inlet_valve, 6e6, pulse_ms * 1e-3, sub);
        assert!(
            (plant * 1e3 - open_ms).abs() < 0.012,
            "inlet {pulse_ms} ms: {plant}"
        );
    }
    for &(pulse_ms, open_ms) in &m.outlet_pulse_ms {
        let plant = pulse_open_time(
            Kind::NormallyClosed,
            h.outlet_valve,
            1e6,
            pulse_ms * 1e-3,
            sub,
        );
        assert!(
            (plant * 1e3 - open_ms).abs() < 0.012,
            "outlet {pulse_ms} ms: {plant}"
        );
    }
}
