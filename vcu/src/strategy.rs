//! The braking strategy of paper §2.2 and §4.1, as plain functions.
//!
//! - [`Mode::next`]: braking-mode discrimination, one transition function.
//! - [`distribute`]: Figure 3 — rear motor first, then front motor, then
//!   hydraulics (front first), along O–A–B–C–D–E; the β-line (eq. 1) in the
//!   conventional mode.
//! - [`cvt_target`]: eq. 33, the CVT ratio that runs the front motor at the
//!   speed where its regenerative force is largest.
//! - [`pedal_to_z`]: the driver's braking strength from pedal travel.
//!
//! No bit-packing and no time source here: inputs in, decisions out.

/// Calibration of the VCU. Values cite the paper or are marked proposed.
#[derive(Clone, Debug, PartialEq)]
pub struct VcuParams {
    /// Vehicle mass, kg. Table 1.
    pub mass_kg: f64,
    /// Gravitational acceleration, m/s².
    pub gravity_mps2: f64,
    /// Wheel rolling radius, m. Table 1 (R_f in eq. 33).
    pub wheel_radius_m: f64,
    /// Wheelbase L, m. Proposed (model-notes.md).
    pub wheelbase_m: f64,
    /// Centre-of-gravity height h, m. Proposed.
    pub cog_height_m: f64,
    /// Centre of gravity to rear axle b, m. Proposed.
    pub cog_to_rear_axle_m: f64,
    /// β of the conventional β-line, 1. Eq. 1 (0.7).
    pub beta: f64,
    /// Braking strength of point D (on the I curve), 1. §2.2 (0.4).
    pub z_d: f64,
    /// Braking strength of point E; above it, emergency braking, 1. §2.2 (0.7).
    pub z_e: f64,
    /// Speed below which braking is conventional, km/h. Proposed: where the motors' regeneration has faded out (5 km/h).
    pub low_speed_kmh: f64,
    /// Hysteresis on the low-speed threshold, km/h. Proposed.
    pub low_speed_hysteresis_kmh: f64,
    /// SOC above which the battery must not be charged, 1. Proposed (0.9, model-notes.md).
    pub soc_max: f64,
    /// Braking strength below which the brakes are released, 1. Proposed.
    pub z_release: f64,
    /// Wheel-cylinder pressure (HCU_WheelPressure, every wheel) below which the
    /// calipers count as empty, so that an application on the master cylinder has
    /// ended, MPa. Proposed (0.05 MPa, the HCU's brake-detection threshold).
    pub caliper_rest_mpa: f64,
    /// Rear reducer ratio, 1. Proposed (9.0).
    pub rear_reducer_ratio: f64,
    /// Rear reducer efficiency, 1. Proposed (0.97).
    pub rear_reducer_efficiency: f64,
    /// Front final drive ratio i_f, 1. Proposed (5.5), eq. 33.
    pub front_final_drive_ratio: f64,
    /// Front final drive efficiency, 1. Proposed (0.97).
    pub front_final_drive_efficiency: f64,
    /// CVT efficiency model η(i) = peak − curvature (i − 1)², clipped to [min, peak]. Proposed (model-notes.md).
    pub cvt_efficiency: (f64, f64, f64),
    /// CVT ratio limits, 1. Proposed (0.45–2.5).
    pub cvt_ratio_range: (f64, f64),
    /// Front motor speed the CVT aims for in regeneration (n in eq. 33), r/min. Proposed (3770, model-notes.md: gives the paper's initial 1.55).
    pub cvt_motor_speed_rpm: f64,
    /// Time over which an axle's regeneration is withdrawn once ABS acts on one of its
    /// wheels (`HCU_Status.AbsActiveFL`..`RR`), s, from the force in use
    /// (never more than it). Proposed (0.01 s, one VCU period: the motors' torque on a
    /// slipping axle is a brake the HCU cannot release; model-notes.md, "Calibration
    /// studies").
    pub regen_withdraw_s: f64,
    /// Once ABS has not acted for this long, regeneration comes back (over `handover_s`),
    /// s. Proposed (0.5 s: ABS cycles every 0.1-0.3 s while it holds a wheel, so a pause
    /// this long means the wheels grip again; model-notes.md, "Calibration studies").
    pub regen_resume_s: f64,
    /// Handover: when braking leaves the regenerative mode with the pedal held (emergency,
    /// full battery, low speed, an input lost), the motors' share is handed to the
    /// hydraulics over this time, s ([`Handover`]). Proposed (0.15 s: the pressure loop
    /// follows a ramp of the motors' share, ~4 kN, over 0.15 s within its band; a step
    /// made the front calipers overshoot by 11 % and ABS start on the front wheels at
    /// z 0.72 on μ 0.85, `tests/tests/handover.rs`).
    pub handover_s: f64,
    /// Brake assist: a pedal pressed faster than this is a panic stop, mm/s
    /// ([`BrakeAssist`]). Proposed (150 mm/s: a step to full braking within 50 ms moves
    /// the pedal at ~200 mm/s once past its free travel; the paper's ramps, 0.1-0.4 per
    /// second, at 5-25 mm/s).
    pub brake_assist_rate_mm_per_s: f64,
    /// Brake assist acts only past this travel, mm. Proposed (8 mm: past the free
    /// travel and the brake-light switch, where the pedal map gives z 0.02).
    pub brake_assist_min_travel_mm: f64,
    /// Brake assist starts only this soon after the pedal left its rest, s. Proposed
    /// (0.3 s: a panic stop is fast from its first millimetres, within 0.1 s here; a
    /// pedal that sinks later, as when the mode valves return the calipers to the
    /// master cylinder, is not the driver).
    pub brake_assist_window_s: f64,
    /// Brake assist ends when the pedal comes back this far from its deepest travel
    /// since it began, mm. Proposed (5 mm: the driver easing off, not the pedal's own
    /// ripple under ABS).
    pub brake_assist_release_mm: f64,
    /// Rolling resistance coefficient the VCU assumes, 1. Proposed (model-notes.md: 0.010–0.013).
    pub rolling_resistance: f64,
    /// C_d · A the VCU assumes, m². Proposed (0.33 × 2.5, model-notes.md).
    pub drag_area_m2: f64,
    /// Air density, kg/m³. Proposed (1.206).
    pub air_density_kgm3: f64,
    /// Rotational inertia of one wheel with hub and disc, kg·m². Proposed (≈ 1.0,
    /// model-notes.md): with the motors' rotors, what the brakes decelerate besides the body.
    pub wheel_inertia_kgm2: f64,
    /// Front motor rotor inertia, kg·m². Proposed (0.04).
    pub front_motor_inertia_kgm2: f64,
    /// Rear motor rotor inertia, kg·m². Proposed (0.04).
    pub rear_motor_inertia_kgm2: f64,
    /// Pedal characteristic (travel mm, braking strength z), increasing. Proposed:
    /// the static characteristic of the default plant (plant/examples/pedal_map.rs);
    /// a test checks the two agree.
    pub pedal_map: Vec<(f64, f64)>,
    /// Mass of the car `pedal_map` was taken on, kg. The pedal's travel sets a
    /// master-cylinder pressure, so a brake force: the map's z times this mass is the
    /// force the driver asks for, and z for this car is that over `mass_kg`.
    /// Proposed: the default plant's 1800 kg (Table 1).
    pub pedal_map_mass_kg: f64,
}

impl Default for VcuParams {
    fn default() -> Self {
        VcuParams {
            mass_kg: 1800.0,
            gravity_mps2: 9.81,
            wheel_radius_m: 0.36,
            wheelbase_m: 2.70,
            cog_height_m: 0.55,
            cog_to_rear_axle_m: 1.365,
            beta: 0.7,
            z_d: 0.4,
            z_e: 0.7,
            low_speed_kmh: 5.0,
            low_speed_hysteresis_kmh: 1.0,
            soc_max: 0.9,
            z_release: 0.005,
            caliper_rest_mpa: 0.05,
            rear_reducer_ratio: 9.0,
            rear_reducer_efficiency: 0.97,
            front_final_drive_ratio: 5.5,
            front_final_drive_efficiency: 0.97,
            cvt_efficiency: (0.93, 0.05, 0.82),
            cvt_ratio_range: (0.45, 2.5),
            cvt_motor_speed_rpm: 3770.0,
            regen_withdraw_s: 0.01,
            regen_resume_s: 0.5,
            handover_s: 0.15,
            brake_assist_rate_mm_per_s: 150.0,
            brake_assist_min_travel_mm: 8.0,
            brake_assist_window_s: 0.3,
            brake_assist_release_mm: 5.0,
            rolling_resistance: 0.012,
            drag_area_m2: 0.825,
            air_density_kgm3: 1.206,
            wheel_inertia_kgm2: 1.0,
            front_motor_inertia_kgm2: 0.04,
            rear_motor_inertia_kgm2: 0.04,
            pedal_map: vec![
                (0.0, 0.0),
                (8.03, 0.02),
                (11.81, 0.05),
                (14.31, 0.10),
                (16.16, 0.15),
                (17.84, 0.20),
                (20.77, 0.30),
                (23.37, 0.40),
                (25.81, 0.50),
                (28.11, 0.60),
                (30.28, 0.70),
                (32.35, 0.80),
                (34.33, 0.90),
                (36.26, 1.00),
            ],
            pedal_map_mass_kg: 1800.0,
        }
    }
}

use runtime::params::Range;

// `[params.vcu]` in a scenario file: the scalar calibration (the pedal map and
// the CVT's curves are tables, set in code).
runtime::section! {
    VcuParams {
        mass_kg => mass_kg: "kg", "Table 1 (1800); follows the car's [params.body] mass_kg unless set", Range::POSITIVE;
        gravity_mps2 => gravity_mps2: "m/s²", "9.81", Range::POSITIVE;
        wheel_radius_m => wheel_radius_m: "m", "Table 1 (0.36)", Range::POSITIVE;
        wheelbase_m => wheelbase_m: "m", "proposed (2.70)", Range::POSITIVE;
        cog_height_m => cog_height_m: "m", "proposed (0.55)", Range::POSITIVE;
        cog_to_rear_axle_m => cog_to_rear_axle_m: "m", "proposed (1.365)", Range::POSITIVE;
        beta => beta: "1", "eq. 1 (0.7)", Range::FRACTION;
        z_d => z_d: "1", "§2.2 (0.4)", Range::FRACTION;
        z_e => z_e: "1", "§2.2 (0.7)", Range::above(0.0, 2.0);
        low_speed_kmh => low_speed_kmh: "km/h", "proposed (5)", Range::NON_NEGATIVE;
        low_speed_hysteresis_kmh => low_speed_hysteresis_kmh: "km/h", "proposed (1)", Range::NON_NEGATIVE;
        soc_max => soc_max: "1", "proposed (0.9)", Range::FRACTION;
        z_release => z_release: "1", "proposed (0.005)", Range::between(0.0, 0.5);
        caliper_rest_mpa => caliper_rest_mpa: "MPa", "proposed (0.05)", Range::NON_NEGATIVE;
        rear_reducer_ratio => rear_reducer_ratio: "1", "proposed (9.0)", Range::POSITIVE;
        rear_reducer_efficiency => rear_reducer_efficiency: "1", "proposed (0.97)", Range::FRACTION;
        front_final_drive_ratio => front_final_drive_ratio: "1", "proposed (5.5), eq. 33", Range::POSITIVE;
        front_final_drive_efficiency => front_final_drive_efficiency: "1", "proposed (0.97)", Range::FRACTION;
        cvt_motor_speed_rpm => cvt_motor_speed_rpm: "r/min", "proposed (3770), eq. 33", Range::POSITIVE;
        regen_withdraw_s => regen_withdraw_s: "s", "proposed (0.01, one VCU period)", Range::between(0.0, 5.0);
        regen_resume_s => regen_resume_s: "s", "proposed (0.5)", Range::between(0.0, 60.0);
        handover_s => handover_s: "s", "proposed (0.15)", Range::between(0.0, 2.0);
        brake_assist_rate_mm_per_s => brake_assist_rate_mm_per_s: "mm/s", "proposed (150)", Range::POSITIVE;
        brake_assist_min_travel_mm => brake_assist_min_travel_mm: "mm", "proposed (8)", Range::NON_NEGATIVE;
        brake_assist_window_s => brake_assist_window_s: "s", "proposed (0.3)", Range::NON_NEGATIVE;
        brake_assist_release_mm => brake_assist_release_mm: "mm", "proposed (5)", Range::POSITIVE;
        rolling_resistance => rolling_resistance: "1", "proposed (0.012)", Range::between(0.0, 0.1);
        drag_area_m2 => drag_area_m2: "m²", "proposed (0.825)", Range::NON_NEGATIVE;
        air_density_kgm3 => air_density_kgm3: "kg/m³", "proposed (1.206)", Range::NON_NEGATIVE;
        wheel_inertia_kgm2 => wheel_inertia_kgm2: "kg·m²", "proposed (1.0)", Range::NON_NEGATIVE;
        front_motor_inertia_kgm2 => front_motor_inertia_kgm2: "kg·m²", "proposed (0.04)", Range::NON_NEGATIVE;
        rear_motor_inertia_kgm2 => rear_motor_inertia_kgm2: "kg·m²", "proposed (0.04)", Range::NON_NEGATIVE;
        pedal_map_mass_kg => pedal_map_mass_kg: "kg", "proposed: the mass of the car the pedal map was taken on (1800, Table 1)", Range::POSITIVE;
    }
}

impl VcuParams {
    /// The VCU's calibration for a scenario file's car: the defaults, the car's
    /// mass (`[params.body] mass_kg`: the VCU turns the driver's strength into
    /// force with it), then `[params.vcu]`. Errors name the file, the line and
    /// the field.
    pub fn from_scenario(
        doc: &runtime::toml_read::Doc<'_>,
    ) -> Result<VcuParams, runtime::params::ParamError> {
        runtime::params::scenario_calibration(
            doc,
            "vcu",
            VcuParams::default(),
            &[("body", "mass_kg", "mass_kg")],
            |p| p.check(),
        )
    }

    /// Checks across fields.
    pub fn check(&self) -> Result<(), String> {
        if self.cog_to_rear_axle_m >= self.wheelbase_m {
            return Err("cog_to_rear_axle_m must be shorter than wheelbase_m".into());
        }
        if self.z_d >= self.z_e {
            return Err("z_d must be below z_e".into());
        }
        Ok(())
    }

    /// Vehicle weight G, N.
    pub fn weight_n(&self) -> f64 {
        self.mass_kg * self.gravity_mps2
    }

    /// Distance from the centre of gravity to the front axle a, m.
    pub fn cog_to_front_axle_m(&self) -> f64 {
        self.wheelbase_m - self.cog_to_rear_axle_m
    }

    /// Road load the car meets at `speed_mps` without braking, N: f G + ½ ρ C_d A v².
    pub fn road_load_n(&self, speed_mps: f64) -> f64 {
        if speed_mps <= 0.0 {
            return 0.0;
        }
        self.rolling_resistance * self.weight_n()
            + 0.5 * self.air_density_kgm3 * self.drag_area_m2 * speed_mps * speed_mps
    }

    /// Mass equivalent of the rotating parts at the tyres, kg: (4 J_wheel + J_front
    /// (i_cvt i_f)² + J_rear i_r²) / r². To decelerate the car at g z the brakes
    /// decelerate these too: the demand is (m + this) g z, not G z. The front rotor
    /// counts at CVT ratio `cvt` (none when the ratio is unknown).
    pub fn rotating_mass_kg(&self, cvt: Option<f64>) -> f64 {
        let front = cvt.map_or(0.0, |i| {
            let n = i * self.front_final_drive_ratio;
            self.front_motor_inertia_kgm2 * n * n
        });
        let rear = self.rear_motor_inertia_kgm2 * self.rear_reducer_ratio * self.rear_reducer_ratio;
        (4.0 * self.wheel_inertia_kgm2 + front + rear) / (self.wheel_radius_m * self.wheel_radius_m)
    }

    /// β1, the front share along OD: the I curve's at z_D, (b + z_D h)/L.
    pub fn beta1(&self) -> f64 {
        (self.cog_to_rear_axle_m + self.z_d * self.cog_height_m) / self.wheelbase_m
    }

    /// Front axle braking force on the I curve at strength z, N: G z (b + z h)/L.
    pub fn i_curve_front_n(&self, z: f64) -> f64 {
        self.weight_n() * z * (self.cog_to_rear_axle_m + z * self.cog_height_m) / self.wheelbase_m
    }

    /// CVT efficiency at ratio i.
    pub fn cvt_efficiency_at(&self, i: f64) -> f64 {
        let (peak, curv, min) = self.cvt_efficiency;
        (peak - curv * (i - 1.0).powi(2)).clamp(min, peak)
    }

    /// Wheel force per N·m of front motor regenerative torque at CVT ratio i, N/(N·m).
    /// Generating, the wheels supply the losses: T_wheel = T_motor · i / η.
    pub fn front_force_per_nm(&self, cvt: f64) -> f64 {
        let eta = self.cvt_efficiency_at(cvt) * self.front_final_drive_efficiency;
        cvt * self.front_final_drive_ratio / (eta * self.wheel_radius_m)
    }

    /// Wheel force per N·m of rear motor regenerative torque, N/(N·m).
    pub fn rear_force_per_nm(&self) -> f64 {
        self.rear_reducer_ratio / (self.rear_reducer_efficiency * self.wheel_radius_m)
    }
}

/// Why braking is conventional.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConventionalReason {
    /// Not braking.
    Released,
    /// Braking strength above z_E.
    Emergency,
    /// Vehicle speed below the low-speed threshold.
    LowSpeed,
    /// The battery must not be charged.
    Battery,
    /// An input the strategy needs is not valid.
    InputInvalid,
    /// This application began on the master cylinder (or was under way when the
    /// VCU started): it stays there until the pedal is released.
    MasterCylinderApplication,
    /// The HCU was found not to follow the command (`crate::plausibility`): for the rest
    /// of the VCU's run.
    HcuImplausible,
}

/// The braking mode (§2.2).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Hydraulics only, on the β-line; the master cylinder brakes.
    Conventional(ConventionalReason),
    /// Motors first, hydraulics as supplement, pressure-coordinated.
    Regenerative,
}

/// What the mode decision looks at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ModeInputs {
    /// Braking strength the driver demands, 1.
    pub z: f64,
    /// Vehicle speed, km/h.
    pub speed_kmh: f64,
    /// State of charge, 1 (None: not valid).
    pub soc: Option<f64>,
    /// The battery accepts charge.
    pub charge_allowed: bool,
    /// Speed, pedal, HCU, MCU and TCU inputs all valid.
    pub inputs_valid: bool,
    /// The HCU has not been found to disobey the command (`crate::plausibility`).
    pub hcu_follows: bool,
    /// The brake-light switch is pressed (the pedal has left its rest).
    pub brake_switch: bool,
    /// The application under way began with the master cylinder feeding the
    /// wheels, or the VCU has not yet seen the pedal at rest since it started.
    /// Decoupling now would strand the fluid already in the calipers (the
    /// driver's braking) and read the pedal on the wrong characteristic.
    pub master_cylinder_application: bool,
}

impl Mode {
    /// The one transition function.
    pub fn next(self, i: &ModeInputs, p: &VcuParams) -> Mode {
        use ConventionalReason::*;
        if !i.inputs_valid {
            return Mode::Conventional(InputInvalid);
        }
        if !i.hcu_follows {
            return Mode::Conventional(HcuImplausible);
        }
        // Braking starts with the brake-light switch, before the strength is measurable: the
        // mode valves must switch before the master cylinder pushes fluid into the calipers,
        // or that fluid would later count as pedal travel.
        if i.z <= p.z_release && !i.brake_switch {
            return Mode::Conventional(Released);
        }
        if i.master_cylinder_application && self != Mode::Regenerative {
            return Mode::Conventional(MasterCylinderApplication);
        }
        if i.z > p.z_e {
            return Mode::Conventional(Emergency);
        }
        let battery_ok = i.charge_allowed && i.soc.is_some_and(|s| s < p.soc_max);
        if !battery_ok {
            return Mode::Conventional(Battery);
        }
        // Low speed, with hysteresis: leave regeneration below the threshold, and only
        // re-enter it clearly above.
        let low = match self {
            Mode::Regenerative => i.speed_kmh < p.low_speed_kmh,
            Mode::Conventional(_) => i.speed_kmh < p.low_speed_kmh + p.low_speed_hysteresis_kmh,
        };
        if low {
            return Mode::Conventional(LowSpeed);
        }
        Mode::Regenerative
    }
}

/// Force targets at the tyres, N (braking forces, ≥ 0).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Distribution {
    /// Front motor (regenerative).
    pub front_motor_n: f64,
    /// Rear motor (regenerative).
    pub rear_motor_n: f64,
    /// Front axle hydraulic.
    pub front_hydraulic_n: f64,
    /// Rear axle hydraulic.
    pub rear_hydraulic_n: f64,
}

impl Distribution {
    /// Total braking force, N.
    pub fn total_n(&self) -> f64 {
        self.front_motor_n + self.rear_motor_n + self.front_hydraulic_n + self.rear_hydraulic_n
    }
}

/// Brake assist: a panic stop read from the pedal's speed.
///
/// Drivers in an emergency press the pedal fast but, at first, not far enough; the
/// pedal's travel (and so z) lags their intent by the simulator's fill, 0.1-0.2 s.
/// A pedal moving faster than `brake_assist_rate_mm_per_s` past
/// `brake_assist_min_travel_mm`, within `brake_assist_window_s` of leaving its rest,
/// asks for full braking (z 1: the emergency mode, the
/// hydraulics at once, ABS holding each wheel at the road's limit) until the driver
/// eases off by `brake_assist_release_mm` or releases the pedal.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BrakeAssist {
    /// The pedal's travel rate, mm/s, on the sensor's clock.
    rate: runtime::rate::SenderRate,
    /// Time since the pedal left its rest, s.
    pressed_s: f64,
    /// Deepest travel since assist began, mm; `None` while not assisting.
    deepest_mm: Option<f64>,
}

/// One pedal reading: the travel and when the sensor took it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PedalSample {
    /// Travel at the pad, mm.
    pub travel_mm: f64,
    /// The sensor's clock: its cycles so far (`runtime::Rx::sender_cycles`).
    pub cycles: u64,
    /// The sensor's cycle, s (the DBC's cycle time of its message).
    pub cycle_s: f64,
}

impl BrakeAssist {
    /// True while assisting.
    pub fn active(&self) -> bool {
        self.deepest_mm.is_some()
    }

    /// One VCU step of `dt` s with the pedal's reading (none when the sensor is not valid:
    /// assist ends). The pedal's rate is taken on the sensor's clock, between its
    /// readings: how late a reading reached the VCU does not change it.
    pub fn step(&mut self, p: &VcuParams, pedal: Option<PedalSample>, dt: f64) -> bool {
        let Some(s) = pedal.filter(|s| s.travel_mm.is_finite()) else {
            *self = BrakeAssist::default();
            return false;
        };
        let x = s.travel_mm;
        // No new reading since the last step: no new rate.
        let rate = self.rate.update(x, s.cycles, s.cycle_s);
        // The pedal at rest: the brake-light switch's 0.2 mm (plant), with a margin.
        self.pressed_s = if x > 0.5 { self.pressed_s + dt } else { 0.0 };
        let early = self.pressed_s <= p.brake_assist_window_s;
        self.deepest_mm = match self.deepest_mm {
            Some(d) if x > d - p.brake_assist_release_mm && x > p.brake_assist_min_travel_mm => {
                Some(d.max(x))
            }
            Some(_) => None,
            None if early
                && rate > p.brake_assist_rate_mm_per_s
                && x > p.brake_assist_min_travel_mm =>
            {
                Some(x)
            }
            None => None,
        };
        self.active()
    }
}

/// The handover: a change of who brakes, made as a blend over time instead of a step.
///
/// When braking leaves the regenerative mode while the driver still brakes, the
/// split in use (its shares of the total) is blended into the new mode's split over
/// `handover_s`, the total following the demand throughout; the motors' part never
/// exceeds what they can give now, the rest goes to the hydraulics at once. So no
/// axle sees its force jump by the motors' share, which the calipers would overshoot
/// and an ABS read as a lock-up. The blend is of the force braking at the change: a
/// demand above it (a panic stop stepping from a light regenerative application to
/// full braking) is split the new mode's way at once. Blending the old shares of the
/// new total would put all of a panic stop on the rear wheels when only the rear motor
/// was braking before, so the rear locks first while the front builds for the blend's
/// 0.15 s. A release (`Released`) ends braking at once, and so
/// does a return to the master cylinder (invalid inputs): the driver's pedal then
/// brakes the whole demand at once, and motors still braking would add to it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Handover {
    /// Shares of the total force (front motor, rear motor, front and rear hydraulic) at the change.
    from: [f64; 4],
    /// The total force at the change, N.
    from_total_n: f64,
    /// Time since the change, s.
    elapsed_s: f64,
}

impl Handover {
    /// A handover from the split `from` (none when it carried no force).
    pub fn start(from: &Distribution) -> Option<Handover> {
        let total = from.total_n();
        (total > 1.0 && from.front_motor_n + from.rear_motor_n > 0.0).then(|| Handover {
            from: [
                from.front_motor_n / total,
                from.rear_motor_n / total,
                from.front_hydraulic_n / total,
                from.rear_hydraulic_n / total,
            ],
            from_total_n: total,
            elapsed_s: 0.0,
        })
    }

    /// True once the blend has reached the new split.
    pub fn done(&self, p: &VcuParams) -> bool {
        self.elapsed_s >= p.handover_s
    }

    /// Advance by `dt` and blend `to` (the new mode's split) with the split at the change,
    /// the motors limited to `front_max_n`, `rear_max_n` (their shortfall moves to the
    /// hydraulics of the same axle).
    pub fn step(
        &mut self,
        p: &VcuParams,
        to: &Distribution,
        front_max_n: f64,
        rear_max_n: f64,
        dt: f64,
    ) -> Distribution {
        self.elapsed_s += dt.max(0.0);
        let k = if p.handover_s > 0.0 {
            (self.elapsed_s / p.handover_s).clamp(0.0, 1.0)
        } else {
            1.0
        };
        let total = to.total_n();
        // Up to the force at the change: the old split blended into the new; above it,
        // the new split.
        let held = total.min(self.from_total_n);
        let new_part = if total > 0.0 {
            (held * k + (total - held)) / total
        } else {
            k
        };
        let mix = |share: f64, new: f64| share * held * (1.0 - k) + new * new_part;
        let front_motor = mix(self.from[0], to.front_motor_n);
        let rear_motor = mix(self.from[1], to.rear_motor_n);
        let (fm, rm) = (
            front_motor.min(front_max_n.max(0.0)),
            rear_motor.min(rear_max_n.max(0.0)),
        );
        Distribution {
            front_motor_n: fm,
            rear_motor_n: rm,
            front_hydraulic_n: mix(self.from[2], to.front_hydraulic_n) + (front_motor - fm),
            rear_hydraulic_n: mix(self.from[3], to.rear_hydraulic_n) + (rear_motor - rm),
        }
    }
}

/// Figure 3: split the demand G z between the motors and the hydraulics.
///
/// `front_max_n`, `rear_max_n`: the motors' regenerative force available at
/// the tyres now (A and B move with them). In the conventional mode the
/// whole demand is hydraulic on the β-line (eq. 1).
pub fn distribute(
    p: &VcuParams,
    mode: Mode,
    z: f64,
    front_max_n: f64,
    rear_max_n: f64,
) -> Distribution {
    let z = z.max(0.0);
    let g = p.weight_n();
    let f_req = g * z;
    match mode {
        Mode::Conventional(_) => Distribution {
            front_hydraulic_n: p.beta * f_req,
            rear_hydraulic_n: (1.0 - p.beta) * f_req,
            ..Distribution::default()
        },
        Mode::Regenerative => {
            let fr_max = rear_max_n.max(0.0);
            let ff_max = front_max_n.max(0.0);
            let beta1 = p.beta1();
            // Axle totals along O–A–B–C–D–E.
            let (front_total, rear_total) = if f_req <= fr_max {
                (0.0, f_req) // O–A: rear motor alone
            } else if f_req <= fr_max + ff_max || fr_max >= (1.0 - beta1) * f_req {
                // A–B: the front motor joins; B–C: then the front hydraulics; the rear stays at A.
                (f_req - fr_max, fr_max)
            } else if z <= p.z_d {
                (beta1 * f_req, (1.0 - beta1) * f_req) // C–D: along OD
            } else {
                let f = p.i_curve_front_n(z).min(f_req);
                (f, f_req - f) // D–E: along the I curve
            };
            let front_motor = front_total.min(ff_max);
            let rear_motor = rear_total.min(fr_max);
            Distribution {
                front_motor_n: front_motor,
                rear_motor_n: rear_motor,
                front_hydraulic_n: front_total - front_motor,
                rear_hydraulic_n: rear_total - rear_motor,
            }
        }
    }
}

/// Eq. 33: the CVT ratio that runs the front motor at `cvt_motor_speed_rpm` at `speed_mps`.
/// `None` at standstill (hold the ratio).
pub fn cvt_target(p: &VcuParams, speed_mps: f64) -> Option<f64> {
    if speed_mps < 0.5 {
        return None;
    }
    let v_kmh = speed_mps * 3.6;
    let i = 7.2 * p.cvt_motor_speed_rpm * core::f64::consts::PI * p.wheel_radius_m
        / (60.0 * p.front_final_drive_ratio * v_kmh);
    Some(i.clamp(p.cvt_ratio_range.0, p.cvt_ratio_range.1))
}

/// Braking strength from pedal travel (mm), by the pedal map (clamped to it), for this
/// car's mass: the map's strength times `pedal_map_mass_kg / mass_kg`.
pub fn pedal_to_z(p: &VcuParams, travel_mm: f64) -> f64 {
    let m = &p.pedal_map;
    if m.is_empty() || !travel_mm.is_finite() {
        return 0.0;
    }
    // The map's strength is the map car's: the same force on this car's weight.
    let scale = p.pedal_map_mass_kg / p.mass_kg;
    if travel_mm <= m[0].0 {
        return m[0].1 * scale;
    }
    for w in m.windows(2) {
        let ((t0, z0), (t1, z1)) = (w[0], w[1]);
        if travel_mm <= t1 {
            return (z0 + (z1 - z0) * (travel_mm - t0) / (t1 - t0)) * scale;
        }
    }
    m[m.len() - 1].1 * scale
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inputs(z: f64, v: f64) -> ModeInputs {
        ModeInputs {
            z,
            speed_kmh: v,
            soc: Some(0.7),
            charge_allowed: true,
            inputs_valid: true,
            hcu_follows: true,
            brake_switch: z > 0.0,
            master_cylinder_application: false,
        }
    }

    #[test]
    fn mode_discrimination() {
        let p = VcuParams::default();
        let m = Mode::Conventional(ConventionalReason::Released);
        assert_eq!(m.next(&inputs(0.3, 60.0), &p), Mode::Regenerative);
        assert_eq!(
            m.next(&inputs(0.8, 60.0), &p),
            Mode::Conventional(ConventionalReason::Emergency)
        );
        assert_eq!(
            m.next(&inputs(0.3, 3.0), &p),
            Mode::Conventional(ConventionalReason::LowSpeed)
        );
        assert_eq!(
            m.next(
                &ModeInputs {
                    soc: Some(0.95),
                    ..inputs(0.3, 60.0)
                },
                &p
            ),
            Mode::Conventional(ConventionalReason::Battery)
        );
        assert_eq!(
            m.next(
                &ModeInputs {
                    inputs_valid: false,
                    hcu_follows: true,
                    ..inputs(0.3, 60.0)
                },
                &p
            ),
            Mode::Conventional(ConventionalReason::InputInvalid)
        );
        // An application that began on the master cylinder stays there; a release ends it.
        let mc = ModeInputs {
            master_cylinder_application: true,
            ..inputs(0.3, 60.0)
        };
        assert_eq!(
            m.next(&mc, &p),
            Mode::Conventional(ConventionalReason::MasterCylinderApplication)
        );
        assert_eq!(
            m.next(
                &ModeInputs {
                    z: 0.0,
                    brake_switch: false,
                    ..mc
                },
                &p
            ),
            Mode::Conventional(ConventionalReason::Released)
        );
        // Hysteresis: 5.5 km/h keeps regeneration but does not start it.
        assert_eq!(
            Mode::Regenerative.next(&inputs(0.3, 5.5), &p),
            Mode::Regenerative
        );
        assert_eq!(
            m.next(&inputs(0.3, 5.5), &p),
            Mode::Conventional(ConventionalReason::LowSpeed)
        );
    }

    #[test]
    fn figure_3_regions() {
        let p = VcuParams::default();
        let g = p.weight_n();
        let (ff, fr) = (1600.0, 2259.0);
        // O–A.
        let d = distribute(&p, Mode::Regenerative, 1000.0 / g, ff, fr);
        assert_eq!(
            (
                d.rear_motor_n,
                d.front_motor_n,
                d.front_hydraulic_n + d.rear_hydraulic_n
            ),
            (1000.0, 0.0, 0.0)
        );
        // A–B.
        let d = distribute(&p, Mode::Regenerative, 3000.0 / g, ff, fr);
        assert_eq!(d.rear_motor_n, fr);
        assert!((d.front_motor_n - 741.0).abs() < 1e-9);
        // B–C: front hydraulics join, rear stays at A.
        let d = distribute(&p, Mode::Regenerative, 4500.0 / g, ff, fr);
        assert_eq!(
            (d.rear_motor_n, d.front_motor_n, d.rear_hydraulic_n),
            (fr, ff, 0.0)
        );
        assert!((d.total_n() - 4500.0).abs() < 1e-9);
        // C–D: along OD; the rear hydraulics join (eq. 2: z(C) = F_r,max / (G (1 − β1))).
        let z_c = fr / (g * (1.0 - p.beta1()));
        let d = distribute(&p, Mode::Regenerative, z_c + 0.05, ff, fr);
        assert!(d.rear_hydraulic_n > 0.0);
        assert!(((d.front_motor_n + d.front_hydraulic_n) / d.total_n() - p.beta1()).abs() < 1e-9);
        // D–E: on the I curve.
        let d = distribute(&p, Mode::Regenerative, 0.55, ff, fr);
        assert!(((d.front_motor_n + d.front_hydraulic_n) - p.i_curve_front_n(0.55)).abs() < 1e-6);
        // Conventional: the β-line.
        let d = distribute(
            &p,
            Mode::Conventional(ConventionalReason::Emergency),
            0.8,
            ff,
            fr,
        );
        assert!((d.front_hydraulic_n / d.total_n() - 0.7).abs() < 1e-12 && d.front_motor_n == 0.0);
        // The demand is always met.
        for k in 0..=70 {
            let z = k as f64 / 100.0;
            assert!((distribute(&p, Mode::Regenerative, z, ff, fr).total_n() - g * z).abs() < 1e-6);
        }
    }

    #[test]
    fn rotating_mass_by_hand() {
        let p = VcuParams::default();
        // (4 · 1.0 + 0.04 · (1.55 · 5.5)² + 0.04 · 9²) / 0.36² = (4 + 2.907 + 3.24) / 0.1296 kg.
        let m = p.rotating_mass_kg(Some(1.55));
        assert!((m - 78.30).abs() < 0.01, "{m}");
        // Without a CVT ratio the front rotor is left out.
        assert!((p.rotating_mass_kg(None) - 55.86).abs() < 0.01);
    }

    #[test]
    fn beta1_matches_the_notes() {
        // model-notes.md: β1 = 0.587 = (b + 0.4 h)/L.
        assert!((VcuParams::default().beta1() - 0.587).abs() < 0.001);
    }

    #[test]
    fn cvt_target_gives_the_papers_initial_ratio() {
        // Paper §5.1: initial CVT ratio 1.55 at 60 km/h; model-notes.md: eq. 33 with n ≈ 3770 r/min.
        let i = cvt_target(&VcuParams::default(), 60.0 / 3.6).expect("moving");
        assert!((i - 1.55).abs() < 0.01, "{i}");
    }

    #[test]
    fn pedal_map_interpolates_and_clamps() {
        let p = VcuParams::default();
        assert_eq!(pedal_to_z(&p, -1.0), 0.0);
        assert!((pedal_to_z(&p, 23.37) - 0.4).abs() < 1e-12);
        assert!((pedal_to_z(&p, (20.77 + 23.37) / 2.0) - 0.35).abs() < 1e-12);
        assert_eq!(pedal_to_z(&p, 200.0), 1.0);
        assert_eq!(pedal_to_z(&p, f64::NAN), 0.0);
    }

    #[test]
    fn pedal_to_z_is_the_maps_force_over_this_cars_weight() {
        let p = VcuParams {
            mass_kg: 2400.0,
            ..VcuParams::default()
        };
        assert!((pedal_to_z(&p, 23.37) - 0.4 * 1800.0 / 2400.0).abs() < 1e-12);
        assert!(
            (pedal_to_z(&p, 200.0) - 0.75).abs() < 1e-12,
            "clamped at the map's end, scaled"
        );
        assert!((pedal_to_z(&p, 0.0)).abs() < 1e-12);
    }

    #[test]
    fn brake_assist_takes_a_fast_pedal_for_a_panic_stop_until_the_driver_eases_off() {
        let p = VcuParams::default();
        let dt = 0.01;
        let mut sn = Sensor::new(dt);
        // A normal application: 25 mm/s to 30 mm: never.
        let mut ba = BrakeAssist::default();
        for k in 0..120 {
            assert!(
                !ba.step(&p, sn.at(0.25 * k as f64), dt),
                "slow pedal at step {k}"
            );
        }
        // A panic stop: 200 mm/s. Not within the free travel, then at once.
        let mut ba = BrakeAssist::default();
        let mut on_at = None;
        for k in 0..15 {
            let x = 2.0 * k as f64;
            if ba.step(&p, sn.at(x), dt) && on_at.is_none() {
                on_at = Some(x);
            }
        }
        let on_at = on_at.expect("assist");
        assert!(
            on_at > p.brake_assist_min_travel_mm && on_at <= 10.0,
            "{on_at}"
        );
        // Held (and rippling by 2 mm under ABS): on. Eased off by 5 mm from the deepest: off.
        assert!(
            ba.step(&p, sn.at(28.0), dt)
                && ba.step(&p, sn.at(27.0), dt)
                && ba.step(&p, sn.at(29.0), dt)
        );
        assert!(ba.step(&p, sn.at(26.5), dt), "2.5 mm below the deepest 29");
        assert!(!ba.step(&p, sn.at(23.9), dt), "5.1 mm below the deepest");
        assert!(
            !ba.step(&p, sn.at(24.0), dt),
            "and not again without a new fast stroke"
        );
        // A pedal sensor lost ends it.
        let mut ba = BrakeAssist::default();
        ba.step(&p, sn.at(0.0), dt);
        assert!(ba.step(&p, sn.at(10.0), dt), "1000 mm/s past 8 mm");
        assert!(!ba.step(&p, None, dt));
        assert!(!ba.active());
        // Fast but within the free travel (below 8 mm): no.
        let mut ba = BrakeAssist::default();
        ba.step(&p, sn.at(0.0), dt);
        assert!(!ba.step(&p, sn.at(7.5), dt));
        // A pedal held at 18 mm for a second that then sinks fast (the mode valves back on
        // the master cylinder): not the driver.
        let mut ba = BrakeAssist::default();
        for _ in 0..100 {
            ba.step(&p, sn.at(18.0), dt);
        }
        assert!(
            !ba.step(&p, sn.at(24.0), dt),
            "600 mm/s, 1 s into the application"
        );
        assert!(!ba.step(&p, sn.at(30.0), dt));
    }

    #[test]
    fn a_handover_blends_the_split_in_use_into_the_new_one() {
        let p = VcuParams::default();
        // Regeneration: 3 kN motors, 1 kN front hydraulics. The new split: 7 kN front, 3 kN rear.
        let from = Distribution {
            front_motor_n: 2000.0,
            rear_motor_n: 1000.0,
            front_hydraulic_n: 1000.0,
            rear_hydraulic_n: 0.0,
        };
        let to = Distribution {
            front_hydraulic_n: 7000.0,
            rear_hydraulic_n: 3000.0,
            ..Distribution::default()
        };
        let mut h = Handover::start(&from).expect("motors were braking");
        let dt = 0.01;
        let first = h.step(&p, &to, 1e6, 1e6, dt);
        // 1/15 of the way: the 4 kN braking at the change in the old split's shares (0.5,
        // 0.25, 0.25, 0) blended into the new one; the 6 kN more the demand asks for now in
        // the new split's (0.7, 0.3) at once.
        let k = dt / p.handover_s;
        assert!(
            (first.front_motor_n - 2000.0 * (1.0 - k)).abs() < 1e-9,
            "{first:?}"
        );
        assert!((first.rear_motor_n - 1000.0 * (1.0 - k)).abs() < 1e-9);
        let new_part = 4000.0 * k + 6000.0;
        assert!(
            (first.front_hydraulic_n - (1000.0 * (1.0 - k) + 0.7 * new_part)).abs() < 1e-9,
            "{first:?}"
        );
        assert!((first.rear_hydraulic_n - 0.3 * new_part).abs() < 1e-9);
        assert!(
            (first.total_n() - to.total_n()).abs() < 1e-9,
            "the total follows the demand"
        );
        // No demand at all: nothing, and nothing undefined.
        let mut h0 = Handover::start(&from).expect("motors");
        let none = h0.step(&p, &Distribution::default(), 1e6, 1e6, dt);
        assert_eq!(none, Distribution::default());
        // A demand that falls below the force at the change: all of it blended.
        let less = Distribution {
            front_hydraulic_n: 2100.0,
            rear_hydraulic_n: 900.0,
            ..Distribution::default()
        };
        let mut h3 = Handover::start(&from).expect("motors");
        let d = h3.step(&p, &less, 1e6, 1e6, dt);
        assert!((d.front_motor_n - 1500.0 * (1.0 - k)).abs() < 1e-9, "{d:?}");
        assert!((d.front_hydraulic_n - (750.0 * (1.0 - k) + 2100.0 * k)).abs() < 1e-9);
        assert!(!h.done(&p));
        // Motors that can give less now: their shortfall goes to their axle's hydraulics.
        let mut h2 = Handover::start(&from).expect("motors");
        let limited = h2.step(&p, &to, 1000.0, 0.0, dt);
        assert_eq!((limited.front_motor_n, limited.rear_motor_n), (1000.0, 0.0));
        assert!((limited.total_n() - to.total_n()).abs() < 1e-9);
        // After handover_s the new split alone.
        let mut last = first;
        for _ in 0..20 {
            last = h.step(&p, &to, 1e6, 1e6, dt);
        }
        assert!(h.done(&p));
        assert_eq!(last, to);
        // No handover from a split without motors, or without force.
        assert!(Handover::start(&to).is_none());
        assert!(Handover::start(&Distribution::default()).is_none());
    }

    #[test]
    fn the_calibrations_cross_checks() {
        let ok = VcuParams::default();
        assert_eq!(ok.check(), Ok(()));
        let p = VcuParams {
            cog_to_rear_axle_m: ok.wheelbase_m,
            ..VcuParams::default()
        };
        assert!(
            p.check().is_err(),
            "the centre of gravity on the front axle"
        );
        let p = VcuParams {
            cog_to_rear_axle_m: ok.wheelbase_m - 0.01,
            ..VcuParams::default()
        };
        assert_eq!(p.check(), Ok(()));
        let p = VcuParams {
            z_d: ok.z_e,
            ..VcuParams::default()
        };
        assert!(p.check().is_err(), "D at E");
        let p = VcuParams {
            z_d: ok.z_e - 0.01,
            ..VcuParams::default()
        };
        assert_eq!(p.check(), Ok(()));
    }

    #[test]
    fn vehicle_quantities_by_hand() {
        let p = VcuParams::default();
        assert!((p.cog_to_front_axle_m() - 1.335).abs() < 1e-12);
        // f G + ½ ρ C_d A v²: 0.012 · 1800 · 9.81 + 0.5 · 1.206 · 0.825 · 20².
        assert!(
            (p.road_load_n(20.0) - (211.896 + 198.99)).abs() < 1e-9,
            "{}",
            p.road_load_n(20.0)
        );
        assert_eq!(p.road_load_n(0.0), 0.0);
        assert_eq!(p.road_load_n(-3.0), 0.0);
        // The I curve's front force: G z (b + z h) / L at z 0.5.
        let f = 17_658.0 * 0.5 * (1.365 + 0.5 * 0.55) / 2.7;
        assert!((p.i_curve_front_n(0.5) - f).abs() < 1e-9);
        // CVT efficiency: 0.93 − 0.05 (i − 1)², within [0.82, 0.93].
        assert!((p.cvt_efficiency_at(1.0) - 0.93).abs() < 1e-12);
        assert!((p.cvt_efficiency_at(2.0) - 0.88).abs() < 1e-12);
        assert!((p.cvt_efficiency_at(3.0) - 0.82).abs() < 1e-12, "clamped");
        // Wheel force per N·m of front motor torque: i i_f / (η_cvt η_fd R).
        let k = 2.0 * 5.5 / (0.88 * 0.97 * 0.36);
        assert!((p.front_force_per_nm(2.0) - k).abs() < 1e-9);
        let k = 9.0 / (0.97 * 0.36);
        assert!((p.rear_force_per_nm() - k).abs() < 1e-9);
        // The rotating parts with heavier wheels: (4 · 2 + 0.04 (1.55 · 5.5)² + 0.04 · 81) / 0.36².
        let q = VcuParams {
            wheel_inertia_kgm2: 2.0,
            ..VcuParams::default()
        };
        let m = (8.0 + 0.04 * (1.55f64 * 5.5).powi(2) + 0.04 * 81.0) / (0.36 * 0.36);
        assert!((q.rotating_mass_kg(Some(1.55)) - m).abs() < 1e-9);
    }

    #[test]
    fn mode_thresholds_are_strict() {
        let p = VcuParams::default();
        // At z_E exactly: still regenerative; emergency above it.
        let at = ModeInputs {
            z: p.z_e,
            ..inputs(0.0, 60.0)
        };
        assert_eq!(Mode::Regenerative.next(&at, &p), Mode::Regenerative);
        // The battery at soc_max exactly must not be charged.
        let full = ModeInputs {
            soc: Some(p.soc_max),
            ..inputs(0.3, 60.0)
        };
        assert_eq!(
            Mode::Regenerative.next(&full, &p),
            Mode::Conventional(ConventionalReason::Battery)
        );
        // Low speed: regeneration stays down to 5 km/h, and is entered again from 6 km/h.
        let five = inputs(0.3, p.low_speed_kmh);
        assert_eq!(Mode::Regenerative.next(&five, &p), Mode::Regenerative);
        let six = inputs(0.3, p.low_speed_kmh + p.low_speed_hysteresis_kmh);
        assert_eq!(
            Mode::Conventional(ConventionalReason::LowSpeed).next(&six, &p),
            Mode::Regenerative
        );
        let below = inputs(0.3, p.low_speed_kmh + p.low_speed_hysteresis_kmh - 0.01);
        assert_eq!(
            Mode::Conventional(ConventionalReason::LowSpeed).next(&below, &p),
            Mode::Conventional(ConventionalReason::LowSpeed)
        );
    }

    #[test]
    fn brake_assist_thresholds_are_strict() {
        let p = VcuParams::default();
        // Exactly 150 mm/s (dyadic numbers, so the rate is exact): no.
        let dt = 0.0078125;
        let mut sn = Sensor::new(dt);
        let mut ba = BrakeAssist::default();
        ba.step(&p, sn.at(9.0), dt);
        assert!(!ba.step(&p, sn.at(9.0 + 150.0 * dt), dt));
        // A step without a new reading is no rate.
        let mut ba = BrakeAssist::default();
        ba.step(&p, sn.at(0.0), dt);
        assert!(!ba.step(&p, sn.again(20.0), dt));
        // A sensor of no cycle time gives no rate.
        let mut ba = BrakeAssist::default();
        let mut none = Sensor::new(0.0);
        ba.step(&p, none.at(0.0), dt);
        assert!(!ba.step(&p, none.at(20.0), dt));
        // A pedal resting at 0.5 mm is at rest: a fast stroke from there is a panic stop.
        let mut ba = BrakeAssist::default();
        for _ in 0..100 {
            ba.step(&p, sn.at(0.5), 0.01);
        }
        assert!(!ba.step(&p, sn.at(5.0), 0.01));
        assert!(
            ba.step(&p, sn.at(10.0), 0.01),
            "500 mm/s past 8 mm, 20 ms after leaving the rest"
        );
        // Eased off by exactly 5 mm from the deepest: off. Back at exactly 8 mm: off.
        assert!(ba.step(&p, sn.at(29.0), 0.01));
        assert!(!ba.step(&p, sn.at(24.0), 0.01));
        let mut ba = BrakeAssist::default();
        ba.step(&p, sn.at(0.0), 0.01);
        assert!(ba.step(&p, sn.at(9.0), 0.01));
        assert!(
            !ba.step(&p, sn.at(8.0), 0.01),
            "at the least travel it acts past"
        );
    }

    /// A pedal sensor sending one reading per cycle.
    struct Sensor {
        cycles: u64,
        cycle_s: f64,
    }

    impl Sensor {
        fn new(cycle_s: f64) -> Sensor {
            Sensor { cycles: 0, cycle_s }
        }

        /// The next cycle's reading.
        fn at(&mut self, travel_mm: f64) -> Option<PedalSample> {
            self.cycles += 1;
            self.again(travel_mm)
        }

        /// A reading of the cycle before (no new frame since).
        fn again(&self, travel_mm: f64) -> Option<PedalSample> {
            Some(PedalSample {
                travel_mm,
                cycles: self.cycles,
                cycle_s: self.cycle_s,
            })
        }
    }

    /// A VCU whose steps come late and then early (a real-time poll 6.9 ms late, the next
    /// on time) sees the pedal's readings as they were sent, 10 ms apart: a 55 mm/s
    /// application is not a panic stop, however the steps fall. On the VCU's own step
    /// times it read 0.55 mm in 3.1 ms, 177 mm/s.
    #[test]
    fn brake_assist_rate_is_on_the_sensors_clock_not_the_steps() {
        let p = VcuParams::default();
        let mut sn = Sensor::new(0.01);
        let mut ba = BrakeAssist::default();
        let mut x = 0.0;
        for k in 0..60 {
            x += 0.55;
            let dt = if k % 2 == 0 { 0.0169 } else { 0.0031 };
            assert!(!ba.step(&p, sn.at(x), dt), "step {k} at {x:.2} mm");
        }
        // Two readings in one step (one frame lost or a step late): the rate over both.
        let mut ba = BrakeAssist::default();
        ba.step(&p, sn.at(0.0), 0.01);
        sn.cycles += 1;
        assert!(
            !ba.step(&p, sn.at(3.3), 0.02),
            "165 mm/s over 20 ms is at 3.3 mm, not past 8"
        );
        sn.cycles += 1;
        assert!(
            ba.step(&p, sn.at(9.5), 0.02),
            "310 mm/s over 20 ms, past 8 mm"
        );
    }

    #[test]
    fn handover_edges() {
        let p = VcuParams::default();
        // No handover for a split of a newton or less, or without motors; any motor is one.
        let tiny = Distribution {
            front_motor_n: 0.5,
            rear_hydraulic_n: 0.5,
            ..Distribution::default()
        };
        assert!(Handover::start(&tiny).is_none());
        let rear_only = Distribution {
            rear_motor_n: 100.0,
            front_hydraulic_n: 300.0,
            rear_hydraulic_n: 500.0,
            ..Distribution::default()
        };
        let mut h = Handover::start(&rear_only).expect("the rear motor brakes");
        let to = Distribution {
            front_hydraulic_n: 630.0,
            rear_hydraulic_n: 270.0,
            ..Distribution::default()
        };
        // At once (no time yet): the old shares of the new total, the rear hydraulics 5/9.
        let d = h.step(&p, &to, 1e6, 1e6, 0.0);
        assert!((d.rear_hydraulic_n - 500.0).abs() < 1e-9, "{d:?}");
        assert!((d.rear_motor_n - 100.0).abs() < 1e-9);
        // A handover of no time is the new split at once, even in a step of no time.
        let q = VcuParams {
            handover_s: 0.0,
            ..VcuParams::default()
        };
        let mut h = Handover::start(&rear_only).expect("motor");
        assert_eq!(h.step(&q, &to, 1e6, 1e6, 0.0), to);
        assert!(h.done(&q));
    }

    #[test]
    fn a_panic_stop_from_a_light_regenerative_application_is_split_the_new_way() {
        // The rear motor alone braked 300 N when brake assist asked for 15 kN on the
        // β-line (11 kN front, 4 kN rear): the front's hydraulics get their share of the
        // increase at once, and the rear is not given the whole demand while the blend runs.
        let p = VcuParams::default();
        let light = Distribution {
            rear_motor_n: 300.0,
            ..Distribution::default()
        };
        let full = Distribution {
            front_hydraulic_n: 11000.0,
            rear_hydraulic_n: 4000.0,
            ..Distribution::default()
        };
        let mut h = Handover::start(&light).expect("the rear motor brakes");
        let d = h.step(&p, &full, 0.0, 0.0, 0.01);
        let increase = 15000.0 - 300.0;
        assert!(d.front_hydraulic_n >= 11000.0 / 15000.0 * increase, "{d:?}");
        assert!(d.rear_hydraulic_n <= 4000.0 + 300.0, "{d:?}");
        assert!((d.total_n() - 15000.0).abs() < 1e-9);
    }

    #[test]
    fn distribute_front_motor_joins_before_the_hydraulics() {
        // A–B of Figure 3: the rear motor at its limit, the front motor takes the rest while
        // it can, though the rear's share is below (1 − β1) of the demand.
        let p = VcuParams::default();
        let z = 3500.0 / p.weight_n();
        let d = distribute(&p, Mode::Regenerative, z, 3000.0, 1000.0);
        assert!((d.rear_motor_n - 1000.0).abs() < 1e-9, "{d:?}");
        assert!((d.front_motor_n - 2500.0).abs() < 1e-6);
        assert!(d.front_hydraulic_n.abs() < 1e-6 && d.rear_hydraulic_n == 0.0);
    }

    #[test]
    fn cvt_target_holds_only_below_half_a_metre_a_second() {
        let p = VcuParams::default();
        assert_eq!(cvt_target(&p, 0.49), None);
        assert_eq!(
            cvt_target(&p, 0.5),
            Some(p.cvt_ratio_range.1),
            "moving: the lowest gear"
        );
    }

    #[test]
    fn pedal_to_z_scales_the_maps_first_point_too() {
        let p = VcuParams {
            pedal_map: vec![(5.0, 0.1), (10.0, 0.5)],
            mass_kg: 3600.0,
            ..VcuParams::default()
        };
        assert!((pedal_to_z(&p, 2.0) - 0.05).abs() < 1e-12);
        assert!((pedal_to_z(&p, 7.5) - 0.15).abs() < 1e-12);
        assert!((pedal_to_z(&p, 20.0) - 0.25).abs() < 1e-12);
    }
}
