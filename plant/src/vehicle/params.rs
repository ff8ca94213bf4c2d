//! Parameters of the car, its powertrain and battery (paper Table 1 as read
//! in model-notes.md, and proposed values).

use crate::params::{params, Range};

params! {
    /// Body and road loads.
    pub struct BodyParams {
        /// Vehicle mass, kg. Table 1 (1800, inferred label).
        mass_kg: "kg", "Table 1 (1800)", Range::POSITIVE, 1800.0;
        /// Wheelbase L.
        wheelbase_m: "m", "proposed (2.70, model-notes.md)", Range::POSITIVE, 2.70;
        /// Height of the centre of gravity h.
        cog_height_m: "m", "proposed (0.55, model-notes.md)", Range::POSITIVE, 0.55;
        /// Distance from the centre of gravity to the rear axle b.
        cog_to_rear_axle_m: "m", "proposed (1.365, model-notes.md)", Range::POSITIVE, 1.365;
        /// Rolling resistance coefficient f.
        rolling_resistance: "1", "proposed (0.010–0.013, model-notes.md)", Range::between(0.0, 0.1), 0.012;
        /// Aerodynamic drag coefficient C_d.
        drag_coefficient: "1", "proposed (0.33, model-notes.md)", Range::between(0.0, 2.0), 0.33;
        /// Frontal area A.
        frontal_area_m2: "m²", "proposed (2.5, model-notes.md)", Range::POSITIVE, 2.5;
        /// Air density.
        air_density_kgm3: "kg/m³", "proposed (1.206, model-notes.md)", Range::between(0.5, 2.0), 1.206;
        /// Gravitational acceleration.
        gravity_mps2: "m/s²", "standard", Range::between(9.0, 10.5), 9.81;
        /// Time constant of the load transfer (pitch), 0 = instantaneous.
        pitch_lag_s: "s", "proposed (0.1–0.15 s optional, model-notes.md)", Range::NON_NEGATIVE, 0.0;
        /// Front track width (between the front tyres' centres).
        track_front_m: "m", "proposed (1.55, a mid-size car; the paper gives none)", Range::POSITIVE, 1.55;
        /// Rear track width.
        track_rear_m: "m", "proposed (1.55)", Range::POSITIVE, 1.55;
        /// Yaw moment of inertia about the centre of gravity.
        yaw_inertia_kgm2: "kg·m²", "proposed (≈ m·a·b = 3280, dynamic index 1)", Range::POSITIVE, 3280.0;
        /// Share of the lateral load transfer carried by the front axle (roll stiffness distribution).
        roll_front_share: "1", "proposed (0.55, front anti-roll bar)", Range::FRACTION, 0.55;
        /// Time constant of the lateral load transfer (roll), 0 = instantaneous.
        roll_lag_s: "s", "proposed (0 as the pitch)", Range::NON_NEGATIVE, 0.0;
        /// Largest road-wheel steering angle either way.
        steer_max_deg: "°", "proposed (35)", Range::between(1.0, 60.0), 35.0;
    }
}

params! {
    /// Wheels and tyres.
    pub struct WheelParams {
        /// Rolling radius R, all wheels. Table 1 (0.36, inferred label).
        radius_m: "m", "Table 1 (0.36)", Range::POSITIVE, 0.36;
        /// Rotational inertia of one wheel with hub and brake disc.
        inertia_kgm2: "kg·m²", "proposed (≈ 1.0, model-notes.md)", Range::POSITIVE, 1.0;
        /// Burckhardt c1 of the dry-asphalt curve.
        burckhardt_c1: "1", "proposed (1.2801, model-notes.md)", Range::POSITIVE, 1.2801;
        /// Burckhardt c2.
        burckhardt_c2: "1", "proposed (23.99, model-notes.md)", Range::POSITIVE, 23.99;
        /// Burckhardt c3.
        burckhardt_c3: "1", "proposed (0.52, model-notes.md)", Range::NON_NEGATIVE, 0.52;
        /// Peak of the dry-asphalt curve the road's μ scales (μ_road / peak).
        burckhardt_peak: "1", "proposed (1.17 at s = 0.17, model-notes.md)", Range::POSITIVE, 1.17;
        /// Speed below which slip is taken relative to this speed instead of v.
        slip_speed_floor_mps: "m/s", "proposed (0.5, model-notes.md)", Range::POSITIVE, 0.5;
        /// Front tyres' cornering stiffness per unit load on the dry reference road, C_α / F_z
        /// (scaled with the road's μ like the longitudinal curve).
        front_cornering_stiffness_per_load: "1/rad", "proposed (12: C_α ≈ 54 kN/rad at 4.5 kN)", Range::POSITIVE, 12.0;
        /// Rear tyres' cornering stiffness per unit load (above the front's: the car understeers).
        rear_cornering_stiffness_per_load: "1/rad", "proposed (15: understeer gradient ≈ 1°/g on the dry road)", Range::POSITIVE, 15.0;
    }
}

params! {
    /// One traction motor with its inverter.
    pub struct MotorParams {
        /// Peak power (the regenerative and driving limit above base speed). Table 1.
        peak_power_w: "W", "Table 1 (front 28 kW, rear 27 kW)", Range::POSITIVE, 28_000.0;
        /// Rated (continuous) power. Table 1.
        rated_power_w: "W", "Table 1 (front 14 kW, rear 13.5 kW)", Range::POSITIVE, 14_000.0;
        /// Peak torque below base speed.
        peak_torque_nm: "N·m", "proposed (130–135 N·m, model-notes.md)", Range::POSITIVE, 130.0;
        /// Rotor inertia.
        inertia_kgm2: "kg·m²", "proposed", Range::NON_NEGATIVE, 0.04;
        /// Torque response time constant.
        torque_lag_s: "s", "proposed (10–20 ms, model-notes.md)", Range::POSITIVE, 0.015;
        /// Copper loss coefficient: P = k T².
        copper_loss_w_per_nm2: "W/(N·m)²", "proposed (gives η ≈ 0.87 at 60 N·m, 4000 r/min)", Range::NON_NEGATIVE, 0.5;
        /// Iron and friction loss coefficient: P = k |ω|.
        iron_loss_w_per_radps: "W/(rad/s)", "proposed", Range::NON_NEGATIVE, 3.0;
        /// Inverter and standby loss while torque is applied.
        standby_loss_w: "W", "proposed", Range::NON_NEGATIVE, 200.0;
        /// Highest speed.
        max_speed_rpm: "r/min", "proposed", Range::POSITIVE, 12_000.0;
    }
}

impl MotorParams {
    /// The front motor (behind the CVT).
    pub fn front() -> MotorParams {
        MotorParams::default()
    }
    /// The rear motor (behind its reducer).
    pub fn rear() -> MotorParams {
        MotorParams {
            peak_power_w: 27_000.0,
            rated_power_w: 13_500.0,
            peak_torque_nm: 135.0,
            ..MotorParams::default()
        }
    }
}

params! {
    /// Transmissions.
    pub struct DrivelineParams {
        /// Rear reducer ratio.
        rear_reducer_ratio: "1", "proposed (9.0, model-notes.md)", Range::POSITIVE, 9.0;
        /// Rear reducer efficiency.
        rear_reducer_efficiency: "1", "proposed (0.97, model-notes.md)", Range::FRACTION, 0.97;
        /// Front final drive ratio i_f (eq. 33).
        front_final_drive_ratio: "1", "proposed (5.5, model-notes.md)", Range::POSITIVE, 5.5;
        /// Front final drive efficiency.
        front_final_drive_efficiency: "1", "proposed (0.97, model-notes.md)", Range::FRACTION, 0.97;
        /// Lowest CVT ratio.
        cvt_ratio_min: "1", "proposed (0.45, model-notes.md)", Range::POSITIVE, 0.45;
        /// Highest CVT ratio.
        cvt_ratio_max: "1", "proposed (2.5, model-notes.md)", Range::POSITIVE, 2.5;
        /// Fastest CVT ratio change.
        cvt_rate_per_s: "1/s", "proposed (≈ 1/s, model-notes.md)", Range::POSITIVE, 1.0;
        /// CVT efficiency at ratio 1: η(i) = peak − curvature (i − 1)², clipped.
        cvt_efficiency_peak: "1", "proposed (0.93, model-notes.md)", Range::FRACTION, 0.93;
        /// CVT efficiency curvature.
        cvt_efficiency_curvature: "1", "proposed (0.05, model-notes.md)", Range::NON_NEGATIVE, 0.05;
        /// CVT efficiency floor.
        cvt_efficiency_min: "1", "proposed (0.82, model-notes.md)", Range::FRACTION, 0.82;
    }
}

params! {
    /// High-voltage battery, Rint model.
    pub struct BatteryParams {
        /// Capacity. Table 1 (38.43 Ah, inferred label).
        capacity_ah: "A·h", "Table 1 (38.43)", Range::POSITIVE, 38.43;
        /// Open-circuit voltage at SOC 0.
        ocv_at_empty_v: "V", "proposed (OCV(0.7) ≈ 440 V, model-notes.md)", Range::POSITIVE, 380.0;
        /// Open-circuit voltage at SOC 1.
        ocv_at_full_v: "V", "proposed (OCV(0.7) ≈ 440 V, model-notes.md)", Range::POSITIVE, 465.7;
        /// Internal resistance.
        resistance_ohm: "Ω", "proposed (0.15, model-notes.md)", Range::POSITIVE, 0.15;
        /// SOC above which the battery takes no charge.
        charge_soc_limit: "1", "proposed (0.9, model-notes.md)", Range::FRACTION, 0.9;
        /// Largest charging power.
        max_charge_power_w: "W", "proposed", Range::POSITIVE, 60_000.0;
    }
}
