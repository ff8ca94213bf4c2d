//! The hydraulic control unit (HCU), as a sans-IO node.
//!
//! Paper §2.1 and Figure 5: the HCU is the ABS hydraulic unit's controller.
//! On the hardware I/O network it drives the inlet and outlet valves, the
//! mode-switching valves and the reflux pump, and reads the wheel-cylinder
//! and master-cylinder pressure sensors and the wheel-speed sensors. On the
//! vehicle network it takes the VCU's braking command and reports its state,
//! the wheel pressures and the wheel speeds.
//!
//! Architecture invariants:
//! - No IO and no clock: [`Hcu`] is driven through [`runtime::Node`].
//! - Sensor values are forwarded only while their source message is valid: a
//!   vehicle-network message whose input is stale is not sent at all, so its
//!   receivers time out instead of reading a frozen value.
//!
//! Modes:
//! - Coordinated: the VCU commands the decoupled mode (`ModeValveCmd`
//!   Decoupled) and the wheel-pressure sensors are valid. Valve 1 opens to the
//!   stroke simulator, valves 2/3 close, the pump runs as the VCU asks, and
//!   each wheel's pressure follows the target made from the VCU's axle force
//!   ([`pressure`], eqs. 31–32).
//! - Conventional: anything else with valid sensors. Every valve
//!   de-energised, drivers powered (ready for ABS); the master cylinder brakes.
//! - ABS ([`abs`]) acts in the coordinated and the conventional mode, on the
//!   HCU's own wheel-speed sensors, against a reference speed ([`reference`](mod@reference))
//!   that takes the over-ground speed sensor while it is valid and goes on
//!   from the wheels without it: losing `SNS_Speed` does not switch ABS off.
//! - Fault, the safe state (documented in the README): the wheel-pressure
//!   sensors are not valid. The valve drivers are disabled: every valve
//!   de-energised (inlets open, outlets closed, valves 2/3 open, valve 1
//!   closed), pump off; the master cylinder brakes the car.

pub mod abs;
pub mod command;
pub mod plausibility;
pub mod pressure;
pub mod reference;
pub mod routine;
pub mod split;

use dbc::io::{
    hcu_valve_drive_front, hcu_valve_drive_rear, HcuValveDriveFront, HcuValveDriveRear, HuStatus,
    HuWheelPressure, WssWheelSpeed,
};
use dbc::vehicle::{
    hcu_status, HcuStatus, HcuWheelPressure, HcuWheelSpeed, SnsPedal, SnsSpeed, VcuBrakeCmd,
};
use dbc::{CanMessage, Network, NodeId};
use runtime::uds::{self, Did, Dtc};
use runtime::{Application, Instant, Outbox, Tx};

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
        exit_speed_kmh => abs.exit_speed_kmh: "km/h", "§5.4 (10)", Range::NON_NEGATIVE;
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

/// The HCU's operating mode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// Valves de-energised, drivers powered; the master cylinder brakes.
    Conventional,
    /// Pressure-coordinated control of every wheel.
    Coordinated,
    /// Safe state: drivers off.
    Fault,
}

runtime::receivers! {
    /// What the HCU reads.
    pub struct Inputs {
        /// The VCU's braking command.
        pub vcu_cmd: VcuBrakeCmd,
        /// The brake pedal.
        pub pedal: SnsPedal,
        /// Vehicle speed over ground.
        pub speed: SnsSpeed,
        /// Yaw rate and accelerations.
        pub inertial: dbc::vehicle::SnsInertial,
        /// The wheel-cylinder pressure sensors.
        pub wheel_pressure: HuWheelPressure,
        /// The wheel-speed sensors.
        pub wheel_speed: WssWheelSpeed,
        /// The hydraulic unit's master cylinder and pump.
        pub hu_status: HuStatus,
    }
}

/// The HCU: its application in the one ECU shape.
pub type Hcu = runtime::Ecu<HcuApp>;

/// The HCU's safe state entered (`HcuMode` Fault: no valid wheel pressures, drivers off),
/// C1000-96 (proposed: a manufacturer-specific chassis code).
pub const DTC_SAFE_STATE: Dtc = Dtc::new('C', 0x1000, uds::ftb::INTERNAL);

/// The HCU's application: pressure control, ABS, the mode valves and the pump.
#[derive(Debug)]
pub struct HcuApp {
    geometry: BrakeGeometry,
    control: pressure::PressureControlParams,
    controllers: [pressure::PressureController; 4],
    abs_params: abs::AbsParams,
    abs: [abs::WheelAbs; 4],
    split_params: split::SplitParams,
    split: split::Split,
    reference: reference::Reference,
    /// When the wheel-speed sample the ABS last used arrived.
    wheel_sample_at: Option<Instant>,
    /// The reflux pump as last commanded (HCU_ValveDriveRear.PumpCmd).
    pump_on: bool,
    mode: Mode,
    targets_mpa: [f64; 4],
    setpoints_mpa: [f64; 4],
    params: HcuParams,
    rx: Inputs,
    status_tx: Tx<HcuStatus>,
    pressure_tx: Tx<HcuWheelPressure>,
    wheel_speed_tx: Tx<HcuWheelSpeed>,
    front_tx: Tx<HcuValveDriveFront>,
    rear_tx: Tx<HcuValveDriveRear>,
    /// The safe state `HcuMode` Fault (no valid wheel pressures: drivers off).
    fault: runtime::report::Episodes,
    /// The VCU's command refused as implausible ([`command::CommandCheck`]).
    refused: runtime::report::Episodes,
    /// The plausibility monitors (fault memory).
    plausible: plausibility::Monitors,
    /// The check of the VCU's command against the pedal.
    command_check: command::CommandCheck,
    /// It has left its safe state once (the safe state is judged from then on).
    operational: bool,
    /// A tester's short-term adjustment of each wheel's valves (0x2F), at standstill.
    io: [Option<pressure::ValveDuty>; 4],
    /// The valve and pump test while it runs, and its latest result.
    routine: Option<routine::ValveTest>,
    routine_result: Option<Result<Vec<u8>, u8>>,
}

const NETWORKS: &[Network] = &[Network::Vehicle, Network::Io];

impl HcuApp {
    /// True while ABS acts on any wheel.
    pub fn abs_active(&self) -> bool {
        self.abs.iter().any(abs::WheelAbs::active)
    }

    /// The wheels ABS acts on.
    pub fn abs_wheels_active(&self) -> runtime::WheelSet {
        runtime::WheelSet::from_fn(|k| self.abs[k].active())
    }

    /// The ABS's reference speed of the last control step, m/s ([`reference`](mod@reference)).
    pub fn reference_mps(&self) -> Option<f64> {
        self.reference.speed_mps()
    }

    /// Each wheel's ABS (FL, FR, RL, RR).
    pub fn abs_wheels(&self) -> &[abs::WheelAbs; 4] {
        &self.abs
    }

    /// Why the VCU's command is refused as implausible, if it is.
    pub fn command_refused(&self) -> Option<command::Disagreement> {
        self.command_check.refused()
    }

    /// The mode of the last control step.
    pub fn mode(&self) -> Mode {
        self.mode
    }

    /// Wheel-pressure targets of the last control step (FL, FR, RL, RR), MPa.
    pub fn targets_mpa(&self) -> [f64; 4] {
        self.targets_mpa
    }

    /// The pressure each wheel was driven towards in the last control step (FL, FR, RL,
    /// RR), MPa: the driver's target ([`HcuApp::targets_mpa`]), or under ABS the ABS's own:
    /// its re-apply target, 0 while it dumps, the present pressure while it holds.
    pub fn setpoints_mpa(&self) -> [f64; 4] {
        self.setpoints_mpa
    }

    /// The car stands: the speed sensor and every wheel below
    /// [`routine::STANDSTILL_KMH`] (what a tester's routine or adjustment needs).
    fn standing(&self) -> bool {
        let still = self
            .rx
            .speed
            .get()
            .is_some_and(|s| s.vehicle_speed_kmh.abs() < routine::STANDSTILL_KMH);
        let wheels_still = self.rx.wheel_speed.get().is_some_and(|w| {
            let k = self.geometry.wheel_radius_m * 3.6;
            w.wheel_speed_per_wheel_radps()
                .iter()
                .all(|o| (o * k).abs() < routine::STANDSTILL_KMH)
        });
        still && wheels_still
    }

    /// The VCU's command the HCU takes: valid, and not refused as implausible
    /// ([`command::CommandCheck`]).
    fn command(&self) -> Option<&VcuBrakeCmd> {
        self.rx
            .vcu_cmd
            .get()
            .filter(|_| self.command_check.refused().is_none())
    }

    fn next_mode(&self) -> Mode {
        if self.rx.wheel_pressure.get().is_none() {
            return Mode::Fault;
        }
        match self.command() {
            Some(c) if c.mode_valve_cmd == dbc::vehicle::vcu_brake_cmd::ModeValveCmd::Decoupled => {
                Mode::Coordinated
            }
            _ => Mode::Conventional,
        }
    }

    /// One control step: valve drive for the next period.
    fn control(&mut self, now: Instant) -> (HcuValveDriveFront, HcuValveDriveRear) {
        self.command_check
            .step(now, self.rx.pedal.get(), self.rx.vcu_cmd.get());
        self.refused
            .set(now, self.command_check.refused().is_some());
        // The valve and pump test, while it runs, drives the valves itself (coordinated);
        // it ends with its result, or aborts with the wheel pressure sensors.
        let routine = match (&mut self.routine, self.rx.wheel_pressure.get()) {
            (Some(test), Some(p)) => {
                let c = test.step(now, p.pressure_per_wheel_mpa());
                if c.is_none() {
                    self.routine_result = test.result().map(Ok);
                    self.routine = None;
                    tracing::info!(node = "HCU", "valve and pump test done");
                }
                c
            }
            (Some(_), None) => {
                self.routine = None;
                self.routine_result = Some(Err(runtime::uds::nrc::GENERAL_REJECT));
                tracing::warn!(
                    node = "HCU",
                    "valve and pump test aborted: no valid wheel pressures"
                );
                None
            }
            (None, _) => None,
        };
        let mode = match routine {
            Some(_) => Mode::Coordinated,
            None => self.next_mode(),
        };
        self.fault.set(now, mode == Mode::Fault);
        self.operational |= mode != Mode::Fault;
        if mode != self.mode {
            tracing::info!(node = "HCU", from = ?self.mode, to = ?mode, "mode change");
            for c in &mut self.controllers {
                c.reset();
            }
            self.mode = mode;
        }
        let (mut front, mut rear) = Self::safe_valve_drive();
        self.pump_on = false;
        let hz = self.control.pwm_hz.clamp(10.0, 250.0).round();
        front.pwm_freq_hz = hz;
        rear.pwm_freq_hz = hz;
        let dt = HcuValveDriveFront::INFO.cycle_time_us() as f64 * 1e-6;
        let Some(p) = self.rx.wheel_pressure.get().copied() else {
            // Fault: no valid pressure sensors, drivers off, ABS off.
            self.targets_mpa = [0.0; 4];
            self.setpoints_mpa = [0.0; 4];
            self.abs = [abs::WheelAbs::default(); 4];
            self.wheel_sample_at = None;
            return (front, rear);
        };
        let measured = p.pressure_per_wheel_mpa();
        if let Some(r) = routine {
            self.targets_mpa = r.targets_mpa;
            let mut actions = [abs::Action::Normal; 4];
            if let Some(w) = r.dump {
                actions[w] = abs::Action::Dump;
            }
            self.setpoints_mpa = core::array::from_fn(|k| match actions[k] {
                abs::Action::Dump => 0.0,
                _ => r.targets_mpa[k],
            });
            let duty = self.valve_duties(mode, &actions, measured, dt);
            self.drive(mode, &duty, r.pump, false, &mut front, &mut rear);
            return (front, rear);
        }
        let cmd = self.command().copied();
        self.targets_mpa = self.driver_targets(mode, cmd);
        let mut actions = self.abs_actions(now, measured, cmd, dt);
        let any_abs = self.abs.iter().any(abs::WheelAbs::active);
        let setpoints = |actions: &[abs::Action; 4], targets: &[f64; 4]| {
            core::array::from_fn(|k| match actions[k] {
                abs::Action::Hold => measured[k],
                abs::Action::Dump => 0.0,
                abs::Action::Track(t) => t,
                abs::Action::Build | abs::Action::Normal => targets[k],
            })
        };
        // Split μ: an axle's wheels part only as far and as fast as the yaw allows.
        let active = self.abs.map(|a| a.active());
        self.split.step(
            &self.split_params,
            active,
            measured,
            setpoints(&actions, &self.targets_mpa),
            &mut actions,
            self.rx.inertial.get().map(|i| i.yaw_rate_radps),
            dt,
        );
        self.setpoints_mpa = setpoints(&actions, &self.targets_mpa);
        for k in 0..4 {
            let driven = mode == Mode::Coordinated && actions[k] == abs::Action::Normal;
            self.plausible
                .pressure(now, k, driven, measured[k], self.targets_mpa[k]);
        }
        let mut duty = self.valve_duties(mode, &actions, measured, dt);
        if self.io.iter().any(Option::is_some) {
            if self.standing() {
                for (d, io) in duty.iter_mut().zip(self.io) {
                    if let Some(io) = io {
                        *d = io;
                    }
                }
            } else {
                tracing::warn!(node = "HCU", "valve adjustment released: the car moves");
                self.io = [None; 4];
            }
        }
        let pump_asked =
            cmd.is_some_and(|c| c.pump_cmd == dbc::vehicle::vcu_brake_cmd::PumpCmd::On);
        self.drive(mode, &duty, pump_asked, any_abs, &mut front, &mut rear);
        (front, rear)
    }

    /// The driver's pressure per wheel, MPa: the VCU's target in the coordinated mode, the
    /// master cylinder's in the conventional mode.
    fn driver_targets(&self, mode: Mode, cmd: Option<VcuBrakeCmd>) -> [f64; 4] {
        match (mode, cmd) {
            (Mode::Coordinated, Some(c)) => {
                let gf = self.geometry.wheel_gain_n_per_pa(true) * 2.0 * 1e6;
                let gr = self.geometry.wheel_gain_n_per_pa(false) * 2.0 * 1e6;
                let (tf, tr) = (c.front_hyd_force_tgt_n / gf, c.rear_hyd_force_tgt_n / gr);
                [tf, tf, tr, tr]
            }
            _ => {
                [self.rx
                    .hu_status
                    .get()
                    .map_or(0.0, |h| h.master_cyl_pressure_mpa); 4]
            }
        }
    }

    /// Each wheel's ABS, on the HCU's own wheel-speed sensors, in either mode; the
    /// reference speed takes the over-ground sensor while it is valid and goes on from the
    /// wheels without it.
    fn abs_actions(
        &mut self,
        now: Instant,
        measured: [f64; 4],
        cmd: Option<VcuBrakeCmd>,
        dt: f64,
    ) -> [abs::Action; 4] {
        let mut actions = [abs::Action::Normal; 4];
        match self.rx.wheel_speed.get().copied() {
            Some(w) => {
                let omega = w.wheel_speed_per_wheel_radps();
                let ground = self.rx.speed.get().map(|v| reference::Ground {
                    speed_mps: v.vehicle_speed_kmh / 3.6,
                    accel_mps2: v.long_accel_mps2,
                    age_s: self
                        .rx
                        .speed
                        .accepted_at()
                        .map_or(0.0, |at| now.saturating_since(at).as_micros() as f64 * 1e-6),
                });
                let r = self.abs_params.wheel_radius_m;
                let all_in_abs = self.abs.iter().all(abs::WheelAbs::active);
                // The deceleration the calipers impose: Σ force per pascal × pressure over m.
                let (gf, gr) = (
                    self.geometry.wheel_gain_n_per_pa(true),
                    self.geometry.wheel_gain_n_per_pa(false),
                );
                let brakes_mps2 =
                    (gf * (measured[0] + measured[1]) + gr * (measured[2] + measured[3])) * 1e6
                        / self.abs_params.vehicle_mass_kg;
                let v_ref = self.reference.step(
                    &self.abs_params,
                    ground,
                    omega.map(|o| o * r),
                    all_in_abs,
                    brakes_mps2,
                    dt,
                );
                // The wheel speeds' own spacing: 0 when no new sample came since the last step.
                let sample_at = self.rx.wheel_speed.accepted_at();
                let sample_dt = match (sample_at, self.wheel_sample_at) {
                    (Some(a), Some(b)) => a.saturating_since(b).as_micros() as f64 * 1e-6,
                    _ => dt,
                };
                self.wheel_sample_at = sample_at;
                // The driver brakes: the VCU asks for strength, or the master cylinder has pressure.
                let ap = &self.abs_params;
                let braking = cmd.is_some_and(|c| c.brake_strength_req > ap.braking_strength_min)
                    || self
                        .rx
                        .hu_status
                        .get()
                        .is_some_and(|h| h.master_cyl_pressure_mpa > ap.braking_master_min_mpa);
                for k in 0..4 {
                    self.plausible.speed(now, k, braking, omega[k] * r, v_ref);
                    let was = self.abs[k].active();
                    let input = abs::WheelInput {
                        omega: omega[k],
                        sample_dt,
                        v_ref,
                        pressure_mpa: measured[k],
                        target_mpa: self.targets_mpa[k],
                        braking,
                    };
                    actions[k] = self.abs[k].step(&self.abs_params, input, dt);
                    if self.abs[k].active() != was {
                        tracing::debug!(node = "HCU", wheel = k, active = !was, "ABS");
                        self.controllers[k].reset();
                    }
                }
            }
            None => {
                self.abs = [abs::WheelAbs::default(); 4];
                self.reference = reference::Reference::default();
                self.wheel_sample_at = None;
            }
        }
        actions
    }

    /// The valves' duty per wheel: what ABS says, or the pressure controller towards the
    /// driver's target (coordinated) or the master cylinder through the open inlet
    /// (conventional).
    fn valve_duties(
        &mut self,
        mode: Mode,
        actions: &[abs::Action; 4],
        measured: [f64; 4],
        dt: f64,
    ) -> [pressure::ValveDuty; 4] {
        let mut duty = [pressure::ValveDuty::DEENERGISED; 4];
        for k in 0..4 {
            let (params, front) = (&self.control, k < 2);
            let tracking = matches!(actions[k], abs::Action::Track(_))
                || actions[k] == abs::Action::Normal && mode == Mode::Coordinated;
            if !tracking {
                // A controller that does not drive its wheel this step starts afresh when it
                // does again: its target's history and integrator belong to another phase.
                self.controllers[k].reset();
            }
            duty[k] = match actions[k] {
                abs::Action::Hold => pressure::ValveDuty::HOLD,
                abs::Action::Dump => pressure::ValveDuty {
                    inlet: 1.0,
                    outlet: 1.0,
                },
                abs::Action::Build => pressure::ValveDuty {
                    inlet: 0.0,
                    outlet: 0.0,
                },
                abs::Action::Track(t) => {
                    self.controllers[k].update(params, front, t, measured[k], dt)
                }
                abs::Action::Normal if mode == Mode::Coordinated => {
                    self.controllers[k].update(params, front, self.targets_mpa[k], measured[k], dt)
                }
                // Conventional: the master cylinder feeds the wheel through its open inlet.
                abs::Action::Normal => pressure::ValveDuty::DEENERGISED,
            };
        }
        duty
    }

    /// The valve-drive frames for `duty`, the mode valves and the reflux pump.
    fn drive(
        &mut self,
        mode: Mode,
        duty: &[pressure::ValveDuty; 4],
        pump_asked: bool,
        any_abs: bool,
        front: &mut HcuValveDriveFront,
        rear: &mut HcuValveDriveRear,
    ) {
        let pct = |x: f64| (x * 200.0).round() / 2.0;
        front.drive_enable = hcu_valve_drive_front::DriveEnable::Enabled;
        rear.drive_enable = hcu_valve_drive_rear::DriveEnable::Enabled;
        front.inlet_duty_fl_pct = pct(duty[0].inlet);
        front.outlet_duty_fl_pct = pct(duty[0].outlet);
        front.inlet_duty_fr_pct = pct(duty[1].inlet);
        front.outlet_duty_fr_pct = pct(duty[1].outlet);
        rear.inlet_duty_rl_pct = pct(duty[2].inlet);
        rear.outlet_duty_rl_pct = pct(duty[2].outlet);
        rear.inlet_duty_rr_pct = pct(duty[3].inlet);
        rear.outlet_duty_rr_pct = pct(duty[3].outlet);
        if mode == Mode::Coordinated {
            front.mode_valve2 = hcu_valve_drive_front::ModeValve2::Energised;
            rear.mode_valve1 = hcu_valve_drive_rear::ModeValve1::Energised;
            rear.mode_valve3 = hcu_valve_drive_rear::ModeValve3::Energised;
        }
        // The reflux pump returns what ABS dumps, in either mode.
        rear.pump_cmd = if (mode == Mode::Coordinated && pump_asked) || any_abs {
            hcu_valve_drive_rear::PumpCmd::On
        } else {
            hcu_valve_drive_rear::PumpCmd::Off
        };
        self.pump_on = rear.pump_cmd == hcu_valve_drive_rear::PumpCmd::On;
    }

    /// The valve drive of the safe state: drivers disabled, every valve de-energised, pump off.
    pub fn safe_valve_drive() -> (HcuValveDriveFront, HcuValveDriveRear) {
        (
            HcuValveDriveFront {
                drive_enable: hcu_valve_drive_front::DriveEnable::Disabled,
                mode_valve2: hcu_valve_drive_front::ModeValve2::Deenergised,
                inlet_duty_fl_pct: 0.0,
                outlet_duty_fl_pct: 0.0,
                inlet_duty_fr_pct: 0.0,
                outlet_duty_fr_pct: 0.0,
                ..HcuValveDriveFront::default()
            },
            HcuValveDriveRear {
                drive_enable: hcu_valve_drive_rear::DriveEnable::Disabled,
                mode_valve1: hcu_valve_drive_rear::ModeValve1::Deenergised,
                mode_valve3: hcu_valve_drive_rear::ModeValve3::Deenergised,
                pump_cmd: hcu_valve_drive_rear::PumpCmd::Off,
                inlet_duty_rl_pct: 0.0,
                outlet_duty_rl_pct: 0.0,
                inlet_duty_rr_pct: 0.0,
                outlet_duty_rr_pct: 0.0,
                ..HcuValveDriveRear::default()
            },
        )
    }

    fn status(&self) -> HcuStatus {
        use hcu_status::*;
        let (front, rear) = self
            .rx
            .wheel_pressure
            .get()
            .map_or((0.0, 0.0), |p| self.geometry.axle_forces_n(p));
        let coordinated = self.mode == Mode::Coordinated;
        let abs = self.abs_wheels_active();
        let mut s = HcuStatus {
            hcu_mode: match self.mode {
                Mode::Conventional => HcuMode::Conventional,
                Mode::Coordinated => HcuMode::Coordinated,
                Mode::Fault => HcuMode::Fault,
            },
            abs_active: AbsActive::from_bool(!abs.is_empty()),
            mode_valve_state: if coordinated {
                ModeValveState::Decoupled
            } else {
                ModeValveState::MasterCylinder
            },
            // As commanded to the hydraulic unit (HCU_ValveDriveRear.PumpCmd), ABS included.
            pump_state: PumpState::from_bool(self.pump_on),
            vcu_cmd_valid: VcuCmdValid::from_bool(self.command().is_some()),
            front_hyd_force_act_n: front,
            rear_hyd_force_act_n: rear,
            ..HcuStatus::default()
        };
        s.set_abs_active_per_wheel(core::array::from_fn(|k| AbsActiveFl::from_bool(abs.has(k))));
        s.saturating()
    }
}

impl Application for HcuApp {
    const NODE: NodeId = NodeId::Hcu;
    const NETWORKS: &'static [Network] = NETWORKS;
    type Params = HcuParams;
    type Receivers = Inputs;

    fn start(start: Instant, params: HcuParams) -> HcuApp {
        HcuApp {
            geometry: params.geometry,
            control: params.pressure,
            controllers: [pressure::PressureController::default(); 4],
            abs_params: params.abs,
            abs: [abs::WheelAbs::default(); 4],
            split_params: params.split,
            split: split::Split::default(),
            reference: reference::Reference::default(),
            wheel_sample_at: None,
            pump_on: false,
            mode: Mode::Fault,
            targets_mpa: [0.0; 4],
            setpoints_mpa: [0.0; 4],
            params,
            rx: Inputs::new(start),
            status_tx: Tx::new(start),
            pressure_tx: Tx::new(start),
            wheel_speed_tx: Tx::new(start),
            front_tx: Tx::new(start),
            rear_tx: Tx::new(start),
            fault: Default::default(),
            refused: Default::default(),
            plausible: plausibility::Monitors::default(),
            command_check: command::CommandCheck::default(),
            operational: false,
            io: [None; 4],
            routine: None,
            routine_result: None,
        }
    }

    fn params(&self) -> HcuParams {
        self.params
    }

    fn set_params(&mut self, mut params: HcuParams) {
        // check_params held: settle only syncs the ABS's wheel radius.
        let _ = params.settle();
        self.geometry = params.geometry;
        self.control = params.pressure;
        self.abs_params = params.abs;
        self.split_params = params.split;
        self.params = params;
    }

    fn check_params(params: &HcuParams) -> Result<(), String> {
        params.clone().settle()
    }

    fn receivers(&mut self) -> &mut Inputs {
        &mut self.rx
    }

    fn receivers_ref(&self) -> &Inputs {
        &self.rx
    }

    fn step(&mut self, now: Instant, _dt: f64, out: &mut Outbox) {
        let front_due = self.front_tx.due(now);
        let rear_due = self.rear_tx.due(now);
        if front_due || rear_due {
            let (front, rear) = self.control(now);
            if front_due {
                let _ = self.front_tx.send(&front, out);
            }
            if rear_due {
                let _ = self.rear_tx.send(&rear, out);
            }
        }
        if self.status_tx.due(now) {
            let s = self.status();
            let _ = self.status_tx.send(&s, out);
        }
        if self.pressure_tx.due(now) {
            if let Some(p) = self.rx.wheel_pressure.get() {
                let mut m = HcuWheelPressure::default();
                m.set_pressure_per_wheel_mpa(p.pressure_per_wheel_mpa());
                let _ = self.pressure_tx.send(&m, out);
            }
        }
        if self.wheel_speed_tx.due(now) {
            if let Some(w) = self.rx.wheel_speed.get() {
                let k = self.geometry.wheel_radius_m * 3.6;
                let mut m = HcuWheelSpeed::default();
                m.set_wheel_speed_per_wheel_kmh(w.wheel_speed_per_wheel_radps().map(|v| v * k));
                let m = m.saturating();
                let _ = self.wheel_speed_tx.send(&m, out);
            }
        }
    }

    fn poll_at(&self) -> Instant {
        self.front_tx
            .poll_at()
            .min(self.rear_tx.poll_at())
            .min(self.status_tx.poll_at())
            .min(self.pressure_tx.poll_at())
            .min(self.wheel_speed_tx.poll_at())
    }

    fn account(&self, now: Instant, report: &mut runtime::report::StopReport) {
        use runtime::report::FallbackReport;
        report.fallbacks.extend([
            FallbackReport::new("HcuMode Fault", &self.fault, now),
            FallbackReport::new("VCU command refused (implausible)", &self.refused, now),
        ]);
    }

    fn data() -> &'static [Did<HcuApp>] {
        DIDS
    }

    fn own_dtcs() -> Vec<uds::DtcInfo> {
        let mut v = vec![uds::DtcInfo {
            dtc: DTC_SAFE_STATE,
            what: "HCU: safe state HcuMode Fault (no valid wheel pressures: valve drivers off)"
                .into(),
        }];
        v.extend(plausibility::dtcs());
        v.push(command::dtc_info());
        v
    }

    fn monitors(&self, report: &mut dyn FnMut(Dtc, bool)) {
        // The safe state is judged once the HCU has left it: its start-up is no fault.
        if self.operational {
            report(DTC_SAFE_STATE, self.mode == Mode::Fault);
        }
        self.plausible.report(report);
        if let Some(f) = self.command_check.failed() {
            report(command::command_dtc(), f);
        }
    }

    fn routines() -> &'static [uds::Routine] {
        &[uds::Routine {
            id: routine::ID,
            what: "valve and pump test, at standstill only (else 0x22): wheel by wheel (FL, FR, RL, RR) the pump and inlet build towards 3 MPa for 0.4 s, the outlet dumps for 0.3 s; the result holds per wheel the pressure after the build and after the dump (2 bytes each, 0.01 MPa) and a verdict (0 passed, 1 no pressure built, 2 not dumped), then the overall verdict (0 passed); about 2.8 s, answered 0x78 meanwhile",
        }]
    }

    fn start_routine(&mut self, now: Instant, id: u16, _args: &[u8]) -> Result<(), u8> {
        use runtime::uds::nrc;
        if id != routine::ID {
            return Err(nrc::REQUEST_OUT_OF_RANGE);
        }
        if !self.standing() || self.rx.wheel_pressure.get().is_none() {
            return Err(nrc::CONDITIONS_NOT_CORRECT);
        }
        tracing::warn!(node = "HCU", "valve and pump test started by the tester");
        self.routine = Some(routine::ValveTest::new(now));
        self.routine_result = None;
        Ok(())
    }

    fn io_controls() -> &'static [uds::IoControl] {
        &[
            uds::IoControl { id: 0x0280, state_len: 2, what: "FL wheel's valves: inlet and outlet energised duty, % (inlet 100 closes it, outlet 100 opens it); at standstill only (else 0x22), released when the car moves or the session ends" },
            uds::IoControl { id: 0x0281, state_len: 2, what: "FR wheel's valves, as 0x0280" },
            uds::IoControl { id: 0x0282, state_len: 2, what: "RL wheel's valves, as 0x0280" },
            uds::IoControl { id: 0x0283, state_len: 2, what: "RR wheel's valves, as 0x0280" },
        ]
    }

    fn io_control(
        &mut self,
        _now: Instant,
        id: u16,
        option: u8,
        state: &[u8],
    ) -> Result<Vec<u8>, u8> {
        use runtime::uds::nrc;
        let k = usize::from(id.wrapping_sub(0x0280));
        if k >= 4 {
            return Err(nrc::REQUEST_OUT_OF_RANGE);
        }
        match (option, state) {
            (0x00, _) => self.io[k] = None,
            (0x03, &[inlet, outlet]) => {
                if inlet > 100 || outlet > 100 {
                    return Err(nrc::REQUEST_OUT_OF_RANGE);
                }
                if !self.standing() || self.rx.wheel_pressure.get().is_none() {
                    return Err(nrc::CONDITIONS_NOT_CORRECT);
                }
                tracing::warn!(
                    node = "HCU",
                    wheel = k,
                    inlet,
                    outlet,
                    "valves adjusted by the tester"
                );
                self.io[k] = Some(pressure::ValveDuty {
                    inlet: f64::from(inlet) / 100.0,
                    outlet: f64::from(outlet) / 100.0,
                });
            }
            _ => return Err(nrc::REQUEST_OUT_OF_RANGE),
        }
        let d = self.io[k].unwrap_or(pressure::ValveDuty::DEENERGISED);
        Ok(vec![
            (d.inlet * 100.0).round() as u8,
            (d.outlet * 100.0).round() as u8,
        ])
    }

    fn release_io(&mut self) {
        if self.io.iter().any(Option::is_some) {
            tracing::info!(
                node = "HCU",
                "valve adjustments released (the session ended)"
            );
        }
        self.io = [None; 4];
    }

    fn routine_result(&self, id: u16) -> Option<Result<Vec<u8>, u8>> {
        (id == routine::ID && self.routine.is_none())
            .then(|| self.routine_result.clone())
            .flatten()
    }

    fn snapshot(&self) -> uds::Snapshot {
        uds::Snapshot {
            speed_kmh: self.rx.speed.get().map(|s| s.vehicle_speed_kmh),
            pedal_mm: self.rx.pedal.get().map(|p| p.pedal_travel_mm),
            ..Default::default()
        }
    }
}

const NAN: f64 = f64::NAN;

/// The HCU's live values (docs/diagnostics.md).
static DIDS: &[Did<HcuApp>] = &[
    Did {
        id: 0x0201,
        name: "wheel-cylinder pressures (FL, FR, RL, RR)",
        unit: "MPa",
        scale: 0.01,
        bytes: 2,
        signed: false,
        count: 4,
        read: |h| {
            h.rx.wheel_pressure
                .get()
                .map_or([NAN; 4], |p| p.pressure_per_wheel_mpa())
        },
    },
    Did {
        id: 0x0202,
        name: "ABS acting per wheel (FL, FR, RL, RR: 1 acting, 0 not)",
        unit: "",
        scale: 1.0,
        bytes: 1,
        signed: false,
        count: 4,
        read: |h| {
            let a = h.abs_wheels_active();
            core::array::from_fn(|k| f64::from(u8::from(a.has(k))))
        },
    },
    Did {
        id: 0x0203,
        name: "ABS reference speed",
        unit: "km/h",
        scale: 0.01,
        bytes: 2,
        signed: false,
        count: 1,
        read: |h| [h.reference_mps().map_or(NAN, |v| v * 3.6), NAN, NAN, NAN],
    },
    Did {
        id: 0x0204,
        name: "operating mode (0 conventional, 1 coordinated, 2 fault)",
        unit: "",
        scale: 1.0,
        bytes: 1,
        signed: false,
        count: 1,
        read: |h| {
            let m = match h.mode {
                Mode::Conventional => 0.0,
                Mode::Coordinated => 1.0,
                Mode::Fault => 2.0,
            };
            [m, NAN, NAN, NAN]
        },
    },
    Did {
        id: 0x0205,
        name: "pressure targets (FL, FR, RL, RR)",
        unit: "MPa",
        scale: 0.01,
        bytes: 2,
        signed: false,
        count: 4,
        read: |h| h.targets_mpa,
    },
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn front_share_of_brake_gain_is_the_beta_line() {
        // model-notes.md: with the corrected diameters the front share is 0.697, the paper's β = 0.7.
        let g = BrakeGeometry::default();
        let f = g.wheel_gain_n_per_pa(true);
        let r = g.wheel_gain_n_per_pa(false);
        let beta = f / (f + r);
        assert!((beta - 0.697).abs() < 0.001, "{beta}");
    }
}
