//! The HCU's calibration: the brake geometry, the ABS, the pressure controller and the
//! split-μ limits as one `[params.hcu]` table.

use crate::*;

/// Brake and wheel geometry the HCU needs to turn pressures into forces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrakeGeometry {
    /// Wheel rolling radius, m. Paper Table 1 (0.36, as read in model-notes.md).
    pub wheel_radius_m: f64,
    /// Front wheel-cylinder diameter, m. Paper Table 2, front and rear swapped as model-notes.md explains (60.12 mm).
    pub front_cylinder_diameter_m: f64,
    /// Rear wheel-cylinder diameter, m. Paper Table 2, corrected (38.34 mm).
    pub rear_cylinder_diameter_m: f64,
    /// Front effective disc radius, m. Paper Table 2 (120 mm).
    pub front_disc_radius_m: f64,
    /// Rear effective disc radius, m. Paper Table 2 (128 mm).
    pub rear_disc_radius_m: f64,
    /// Pad friction coefficient, dimensionless. Proposed (model-notes.md: 0.35–0.40).
    pub pad_friction: f64,
}

impl Default for BrakeGeometry {
    fn default() -> Self {
        BrakeGeometry {
            wheel_radius_m: 0.36,
            front_cylinder_diameter_m: 60.12e-3,
            rear_cylinder_diameter_m: 38.34e-3,
            front_disc_radius_m: 0.120,
            rear_disc_radius_m: 0.128,
            pad_friction: 0.38,
        }
    }
}

impl BrakeGeometry {
    /// Braking force at the tyre of one wheel per pascal, N/Pa:
    /// T = p · A · μ_pad · r_disc · 2 (two pad faces), F = T / R.
    pub fn wheel_gain_n_per_pa(&self, front: bool) -> f64 {
        let (d, r) = if front {
            (self.front_cylinder_diameter_m, self.front_disc_radius_m)
        } else {
            (self.rear_cylinder_diameter_m, self.rear_disc_radius_m)
        };
        let area = core::f64::consts::PI * d * d / 4.0;
        area * self.pad_friction * r * 2.0 / self.wheel_radius_m
    }

    /// Axle braking forces, N, from the four wheel-cylinder pressures, MPa.
    pub fn axle_forces_n(&self, p: &HuWheelPressure) -> (f64, f64) {
        let [fl, fr, rl, rr] = p.pressure_per_wheel_mpa();
        let f = self.wheel_gain_n_per_pa(true) * (fl + fr) * 1e6;
        let r = self.wheel_gain_n_per_pa(false) * (rl + rr) * 1e6;
        (f, r)
    }
}

/// Everything the HCU is calibrated with.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HcuParams {
    /// Brake geometry (force <-> pressure).
    pub geometry: BrakeGeometry,
    /// Wheel-pressure controller.
    pub pressure: pressure::PressureControlParams,
    /// ABS thresholds.
    pub abs: abs::AbsParams,
    /// How far an axle's wheels may part under ABS (split μ).
    pub split: split::SplitParams,
    /// The calipers pre-filled on a fast pedal.
    pub prefill: prefill::PrefillParams,
}

use runtime::params::Range;

// `[params.hcu]` in a scenario file: the ABS thresholds, the pressure
// controller's gains and the brake geometry, as one flat table (the ABS uses
// the geometry's wheel radius; the valve calibration is a table, set in code).
runtime::section! {
    HcuParams {
        wheel_radius_m => geometry.wheel_radius_m: "m", "Table 1 (0.36); follows the car's [params.wheel] radius_m unless set", Range::POSITIVE;
        front_cylinder_diameter_m => geometry.front_cylinder_diameter_m: "m", "Table 2, corrected (60.12 mm)", Range::POSITIVE;
        rear_cylinder_diameter_m => geometry.rear_cylinder_diameter_m: "m", "Table 2, corrected (38.34 mm)", Range::POSITIVE;
        front_disc_radius_m => geometry.front_disc_radius_m: "m", "Table 2 (120 mm)", Range::POSITIVE;
        rear_disc_radius_m => geometry.rear_disc_radius_m: "m", "Table 2 (128 mm)", Range::POSITIVE;
        pad_friction => geometry.pad_friction: "1", "proposed (0.38)", Range::FRACTION;
        decel_threshold_mps2 => abs.decel_threshold_mps2: "m/s²", "proposed (12), §5.4 -a", Range::POSITIVE;
        accel_threshold_mps2 => abs.accel_threshold_mps2: "m/s²", "proposed (3), §5.4 +a", Range::POSITIVE;
        boost_threshold_mps2 => abs.boost_threshold_mps2: "m/s²", "proposed (15), §5.4 +A", Range::POSITIVE;
        slip_dump => abs.slip_dump: "1", "proposed (0.18), §5.4 λ1", Range::FRACTION;
        slip_predict => abs.slip_predict: "1", "proposed (0.09 = λ1/2)", Range::FRACTION;
        reapply_fraction => abs.reapply_fraction: "1", "proposed (0.8)", Range::between(0.0, 1.0);
        slip_max => abs.slip_max: "1", "proposed (0.28), §5.4 λmax", Range::FRACTION;
        step_mpa => abs.step_mpa: "MPa", "proposed (0.08)", Range::POSITIVE;
        boost_step_mpa => abs.boost_step_mpa: "MPa", "proposed (0.3)", Range::POSITIVE;
        step_period_s => abs.step_period_s: "s", "proposed (0.02)", Range::above(0.0, 1.0);
        hold_max_s => abs.hold_max_s: "s", "proposed (0.08)", Range::above(0.0, 1.0);
        slip_recheck_s => abs.slip_recheck_s: "s", "proposed (0.02)", Range::above(0.0, 1.0);
        exit_speed_kmh => abs.exit_speed_kmh: "km/h", "proposed (5, walking pace); §5.4: 10", Range::NON_NEGATIVE;
        accel_filter_s => abs.accel_filter_s: "s", "proposed (0.01)", Range::between(0.0, 1.0);
        braking_strength_min => abs.braking_strength_min: "1", "proposed (0.005)", Range::between(0.0, 1.0);
        braking_master_min_mpa => abs.braking_master_min_mpa: "MPa", "proposed (0.05)", Range::NON_NEGATIVE;
        reference_margin_mps2 => abs.reference_margin_mps2: "m/s²", "proposed (0.5)", Range::NON_NEGATIVE;
        reference_max_decel_mps2 => abs.reference_max_decel_mps2: "m/s²", "proposed (11)", Range::POSITIVE;
        rear_split_max_mpa => split.rear_split_max_mpa: "MPa", "proposed (1: select-low on the rear axle)", Range::NON_NEGATIVE;
        front_split_rate_mpa_per_s => split.front_split_rate_mpa_per_s: "MPa/s", "proposed (1: the front's yaw-moment build-up delay)", Range::POSITIVE;
        yaw_rate_hold_radps => split.yaw_rate_hold_radps: "rad/s", "proposed (0.05 ≈ 3 °/s)", Range::POSITIVE;
        vehicle_mass_kg => abs.vehicle_mass_kg: "kg", "Table 1 (1800); follows the car's [params.body] mass_kg unless set", Range::POSITIVE;
        error_time_constant_s => pressure.error_time_constant_s: "s", "proposed (0.028)", Range::above(0.0, 1.0);
        max_error_fraction => pressure.max_error_fraction: "1", "proposed (0.8)", Range::FRACTION;
        ki_per_s => pressure.ki_per_s: "1/s", "proposed (2)", Range::NON_NEGATIVE;
        target_lead_s => pressure.target_lead_s: "s", "proposed (0.01)", Range::between(0.0, 1.0);
        target_rate_hold_s => pressure.target_rate_hold_s: "s", "proposed (0.015)", Range::between(0.0, 1.0);
        error_band_mpa => pressure.error_band_mpa: "MPa", "proposed (0.05)", Range::NON_NEGATIVE;
        min_build_fraction => pressure.min_build_fraction: "1", "proposed (0.4)", Range::FRACTION;
        small_pulse_hold_periods => pressure.small_pulse_hold_periods: "1", "proposed (0.9)", Range::above(0.0, 10.0);
        small_pulse_wait_periods => pressure.small_pulse_wait_periods: "1", "proposed (1.5)", Range::NON_NEGATIVE;
        small_pulse_wait_min_s => pressure.small_pulse_wait_min_s: "s", "proposed (0.015)", Range::NON_NEGATIVE;
        pwm_hz => pressure.pwm_hz: "Hz", "Table 2 (90); the DBC carries 10-250", Range::between(10.0, 250.0);
        release_below_mpa => pressure.release_below_mpa: "MPa", "proposed (0.05)", Range::NON_NEGATIVE;
        // Appended: a calibration's data identifier is its place in this table.
        reference_accel_margin_mps2 => abs.reference_accel_margin_mps2: "m/s²", "proposed (0.2)", Range::NON_NEGATIVE;
        stop_hold_end_kmh => abs.stop_hold_end_kmh: "km/h", "proposed (1); at exit_speed_kmh or above, no hold (§5.4)", Range::NON_NEGATIVE;
        dump_floor_fraction => abs.dump_floor_fraction: "1", "proposed (0.75; 0: no floor)", Range::between(0.0, 1.0);
        prefill_mpa => prefill.prefill_mpa: "MPa", "proposed (0: off, the split-μ trade; 0.3 fills the calipers' clearance)", Range::between(0.0, 2.0);
        prefill_rate_mm_per_s => prefill.prefill_rate_mm_per_s: "mm/s", "proposed (100)", Range::POSITIVE;
        prefill_s => prefill.prefill_s: "s", "proposed (0.3)", Range::between(0.0, 2.0);
    }
}

impl HcuParams {
    /// The HCU's calibration for a scenario file's car: the defaults, the car's
    /// wheel radius (`[params.wheel] radius_m`) and mass (`[params.body] mass_kg`),
    /// then `[params.hcu]`; the ABS
    /// takes the geometry's wheel radius. Errors name the file, the line and the
    /// field.
    pub fn from_scenario(
        doc: &runtime::toml_read::Doc<'_>,
    ) -> Result<HcuParams, runtime::params::ParamError> {
        runtime::params::scenario_calibration(
            doc,
            "hcu",
            HcuParams::default(),
            &[
                ("wheel", "radius_m", "wheel_radius_m"),
                ("body", "mass_kg", "vehicle_mass_kg"),
            ],
            HcuParams::settle,
        )
    }

    /// What holds the calibration together beyond each field's range: the ABS takes the
    /// geometry's wheel radius; λ1 is not above λmax.
    pub fn settle(&mut self) -> Result<(), String> {
        self.abs.wheel_radius_m = self.geometry.wheel_radius_m;
        if self.abs.slip_dump > self.abs.slip_max {
            return Err("slip_dump (λ1) must not be above slip_max (λmax)".into());
        }
        Ok(())
    }
}
