//! The vehicle control unit (VCU), as a sans-IO node.
//!
//! Paper §2 and Figure 1: the VCU reads pedal travel, vehicle speed, SOC and
//! the CVT ratio from the vehicle network, the motors' available regenerative
//! torque from the MCU and the hydraulic state from the HCU, and sends the
//! braking command to the HCU, the torque command to the MCU and the CVT
//! target ratio to the TCU.
//!
//! Architecture invariants:
//! - No IO and no clock: [`Vcu`] is driven through [`runtime::Node`].
//! - Parse, decide, emit: [`Inputs`] (validated values from the bus) →
//!   [`Strategy::step`] (plain functions of [`strategy`]) → [`Outputs`] → the
//!   DBC's typed messages.
//! - An input that is not valid is `None` in [`Inputs`]; the strategy uses its
//!   documented substitute:
//!   - pedal, speed or HCU status invalid: conventional mode (the safe state);
//!   - battery status invalid, or charge not allowed: conventional mode;
//!   - MCU status or available torque invalid: no regenerative request, the
//!     whole demand goes to the hydraulics (regenerative = pressure-coordinated mode);
//!   - transmission status invalid: no front-motor regeneration (the ratio is unknown).
//! - An application that began on the master cylinder, or that was under way
//!   when the VCU started (a restart), stays on it until the pedal is released:
//!   decoupling mid-application would strand the driver's fluid in the calipers
//!   and read the pedal on the stroke simulator's characteristic.
//!
//! The safe state ([`safe_outputs`]): conventional mode, mode valves
//! de-energised (the master cylinder brakes the car), pump off, no motor
//! torque, no regeneration, CVT target holding the actual ratio.

pub mod plausibility;
pub mod strategy;

use dbc::vehicle::{
    vcu_brake_cmd, vcu_motor_cmd, vcu_status, BcuStatus, HcuStatus, HcuWheelPressure,
    HcuWheelSpeed, McuRegenAvail, McuStatus, SnsPedal, SnsSpeed, TcuStatus, VcuBrakeCmd, VcuCvtCmd,
    VcuMotorCmd, VcuStatus,
};
use dbc::{Network, NodeId};
use runtime::ecu::ReceiverSet;
use runtime::uds::{self, Did, Dtc};
use runtime::{Application, Instant, Outbox, Tx};

/// CVT ratio the VCU asks for while it has never heard the TCU (the DBC's
/// start value of `TCU_Status.CvtRatioAct`, so the request changes nothing).
fn cvt_ratio_default() -> f64 {
    TcuStatus::default().cvt_ratio_act
}

/// Validated inputs of one control step. `None`: not valid now.
#[derive(Clone, Copy, Debug, Default)]
pub struct Inputs {
    /// Brake pedal.
    pub pedal: Option<SnsPedal>,
    /// The pedal sensor's clock for `pedal`: its cycles so far ([`runtime::Rx::sender_cycles`]).
    pub pedal_cycles: u64,
    /// Vehicle speed.
    pub speed: Option<SnsSpeed>,
    /// Battery.
    pub battery: Option<BcuStatus>,
    /// Transmission.
    pub transmission: Option<TcuStatus>,
    /// HCU state.
    pub hcu: Option<HcuStatus>,
    /// Wheel-cylinder pressures.
    pub pressures: Option<HcuWheelPressure>,
    /// Wheel speeds.
    pub wheel_speeds: Option<HcuWheelSpeed>,
    /// Motor state.
    pub mcu: Option<McuStatus>,
    /// Available regenerative torque.
    pub regen: Option<McuRegenAvail>,
}

/// What the VCU commands in one control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs {
    /// To the HCU.
    pub brake: VcuBrakeCmd,
    /// To the MCU.
    pub motor: VcuMotorCmd,
    /// To the TCU.
    pub cvt: VcuCvtCmd,
}

/// The safe state: the master cylinder brakes the car, motors produce no torque.
pub fn safe_outputs(inputs: &Inputs) -> Outputs {
    Outputs {
        brake: VcuBrakeCmd {
            brake_mode: vcu_brake_cmd::BrakeMode::Conventional,
            mode_valve_cmd: vcu_brake_cmd::ModeValveCmd::MasterCylinder,
            pump_cmd: vcu_brake_cmd::PumpCmd::Off,
            front_hyd_force_tgt_n: 0.0,
            rear_hyd_force_tgt_n: 0.0,
            brake_strength_req: 0.0,
            clutch_cmd: vcu_brake_cmd::ClutchCmd::Disengaged,
            brake_mode_reason: vcu_brake_cmd::BrakeModeReason::InputInvalid,
        },
        motor: VcuMotorCmd {
            regen_enable: vcu_motor_cmd::RegenEnable::Disabled,
            front_motor_trq_tgt_nm: 0.0,
            rear_motor_trq_tgt_nm: 0.0,
        },
        cvt: VcuCvtCmd {
            cvt_ratio_tgt: inputs
                .transmission
                .map_or_else(cvt_ratio_default, |t| t.cvt_ratio_act),
        },
    }
}

/// What the strategy decided in its last step, for reports and tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// Braking mode.
    pub mode: strategy::Mode,
    /// Braking strength read from the pedal.
    pub z: f64,
    /// Force split at the tyres, after the shortfall of the motors moved to the hydraulics.
    pub forces: strategy::Distribution,
    /// Fraction of the regenerative force still allowed (falls to 0 once ABS acts).
    pub regen_scale: f64,
    /// A handover from the regenerative mode is under way ([`strategy::Handover`]).
    pub handover: bool,
    /// Brake assist asks for full braking ([`strategy::BrakeAssist`]).
    pub assisted: bool,
}

/// The braking strategy with its state (mode, regeneration withdrawal).
#[derive(Clone, Debug)]
pub struct Strategy {
    params: strategy::VcuParams,
    mode: strategy::Mode,
    regen_scale: f64,
    /// Time since ABS last acted, s.
    abs_quiet_s: f64,
    assist: strategy::BrakeAssist,
    handover: Option<strategy::Handover>,
    decoupled: bool,
    /// See [`strategy::ModeInputs::master_cylinder_application`]; true at start
    /// until the pedal is seen at rest.
    master_cylinder_application: bool,
    /// Does the HCU follow the command ([`plausibility`])?
    hcu_check: plausibility::HcuCheck,
    /// The braking command of the last step.
    sent: Option<VcuBrakeCmd>,
    last: Option<Decision>,
}

impl Strategy {
    /// In the conventional mode, regeneration allowed.
    pub fn new(params: strategy::VcuParams) -> Strategy {
        Strategy {
            params,
            mode: strategy::Mode::Conventional(strategy::ConventionalReason::Released),
            regen_scale: 1.0,
            abs_quiet_s: 0.0,
            assist: strategy::BrakeAssist::default(),
            handover: None,
            decoupled: false,
            master_cylinder_application: true,
            hcu_check: plausibility::HcuCheck::default(),
            sent: None,
            last: None,
        }
    }

    /// The calibration.
    pub fn params(&self) -> &strategy::VcuParams {
        &self.params
    }

    /// The last decision.
    pub fn last(&self) -> Option<Decision> {
        self.last
    }

    /// The check that the HCU follows the command.
    pub fn hcu_check(&self) -> &plausibility::HcuCheck {
        &self.hcu_check
    }

    /// One control step of `dt` seconds.
    pub fn step(&mut self, i: &Inputs, dt: f64) -> Outputs {
        let p = &self.params;
        let z = i
            .pedal
            .map_or(0.0, |m| strategy::pedal_to_z(p, m.pedal_travel_mm));
        // A panic stop (the pedal pressed fast) asks for full braking at once.
        let reading = i.pedal.map(|m| strategy::PedalSample {
            travel_mm: m.pedal_travel_mm,
            cycles: i.pedal_cycles,
            cycle_s: <SnsPedal as dbc::CanMessage>::INFO.cycle_time_us() as f64 * 1e-6,
        });
        let assisted = self.assist.step(p, reading, dt);
        if assisted && !self.last.is_some_and(|l| l.assisted) {
            tracing::info!(node = "VCU", z, "brake assist: a panic stop, full braking");
        }
        let z = if assisted { z.max(1.0) } else { z };
        let speed_mps = i.speed.map_or(0.0, |s| s.vehicle_speed_kmh / 3.6);
        let cvt_act = i.transmission.map(|t| t.cvt_ratio_act);
        let abs_active = i
            .hcu
            .is_some_and(|h| h.abs_active == dbc::vehicle::hcu_status::AbsActive::Active);
        self.hcu_check.step(self.sent.as_ref(), i.hcu.as_ref(), dt);
        let mode_inputs = self.mode_inputs(i, z, speed_mps);
        let mode = self.next_mode(&mode_inputs, z, speed_mps);
        self.update_regen_scale(abs_active, z, mode_inputs.brake_switch, dt);
        let (front_max, rear_max) = self.regen_limits(i, cvt_act, abs_active);
        let p = &self.params;
        let mut d = strategy::distribute(
            p,
            mode,
            brakes_demand(p, z, cvt_act, speed_mps),
            front_max,
            rear_max,
        );
        let regenerative = mode == strategy::Mode::Regenerative;
        let decoupled = self.mode_valves(regenerative, &mode_inputs, z);
        // The handover blends the hydraulics the VCU commands into the motors' share; back on
        // the master cylinder the driver's pedal brakes the whole demand at once, and the
        // motors stop at once.
        if !decoupled {
            self.handover = None;
        }
        if let Some(h) = &mut self.handover {
            d = h.step(&self.params, &d, front_max, rear_max, dt);
            if h.done(&self.params) {
                self.handover = None;
            }
        }
        let outputs = commands(&self.params, mode, decoupled, &d, z, cvt_act, speed_mps);
        self.last = Some(Decision {
            mode,
            z,
            forces: d,
            regen_scale: self.regen_scale,
            handover: self.handover.is_some(),
            assisted,
        });
        self.sent = Some(outputs.brake);
        outputs
    }

    /// What the braking mode is decided on; ends a master-cylinder application once the
    /// pedal is at rest and the calipers are empty.
    fn mode_inputs(&mut self, i: &Inputs, z: f64, speed_mps: f64) -> strategy::ModeInputs {
        let p = &self.params;
        let brake_switch = i
            .pedal
            .is_some_and(|m| m.brake_switch == dbc::vehicle::sns_pedal::BrakeSwitch::Pressed);
        // The application has ended when the pedal is at rest and the calipers are empty.
        // The pedal alone does not say it: on the master cylinder, caliper pressure can
        // push the pedal back to its rest while the driver still brakes.
        // Unknown pressures (a restarted HCU before its sensors are valid) are not empty.
        let calipers_empty = i.pressures.is_some_and(|w| {
            w.pressure_per_wheel_mpa()
                .iter()
                .all(|&x| x <= p.caliper_rest_mpa)
        });
        if i.pedal.is_some() && z <= p.z_release && !brake_switch && calipers_empty {
            self.master_cylinder_application = false;
        }
        strategy::ModeInputs {
            z,
            speed_kmh: speed_mps * 3.6,
            soc: i.battery.map(|b| b.soc_pct / 100.0),
            charge_allowed: i.battery.is_some_and(|b| {
                b.charge_allowed == dbc::vehicle::bcu_status::ChargeAllowed::Allowed
            }),
            inputs_valid: i.pedal.is_some() && i.speed.is_some() && i.hcu.is_some(),
            hcu_follows: self.hcu_check.refused().is_none(),
            brake_switch,
            master_cylinder_application: self.master_cylinder_application,
        }
    }

    /// The braking mode after this step; leaving regeneration with the pedal held starts
    /// the handover of the motors' share.
    fn next_mode(
        &mut self,
        inputs: &strategy::ModeInputs,
        z: f64,
        speed_mps: f64,
    ) -> strategy::Mode {
        use strategy::{ConventionalReason, Handover, Mode};
        let mode = self.mode.next(inputs, &self.params);
        if mode != self.mode {
            tracing::info!(node = "VCU", from = ?self.mode, to = ?mode, z, speed_kmh = speed_mps * 3.6, "braking mode");
            // Leaving regeneration with the pedal held: hand the motors' share over.
            self.handover = match (self.mode, mode) {
                (Mode::Regenerative, Mode::Conventional(r))
                    if r != ConventionalReason::Released =>
                {
                    self.last.and_then(|l| Handover::start(&l.forces))
                }
                _ => None,
            };
            self.mode = mode;
        }
        mode
    }

    /// Regeneration is withdrawn once ABS acts; it is allowed again after a release, or
    /// ramped back in once ABS has been quiet for `regen_resume_s` (a wheel that slipped
    /// once, on a patch or a jolt, does not cost the rest of the stop's recovery).
    fn update_regen_scale(&mut self, abs_active: bool, z: f64, brake_switch: bool, dt: f64) {
        let p = &self.params;
        if abs_active {
            self.abs_quiet_s = 0.0;
            self.regen_scale = (self.regen_scale - dt / p.regen_withdraw_s.max(1e-3)).max(0.0);
        } else if z <= p.z_release && !brake_switch {
            self.regen_scale = 1.0;
        } else {
            self.abs_quiet_s += dt;
            if self.abs_quiet_s >= p.regen_resume_s {
                self.regen_scale = (self.regen_scale + dt / p.handover_s.max(1e-3)).min(1.0);
            }
        }
    }

    /// The regenerative force the motors can give at the tyres now (front, rear), N.
    fn regen_limits(&self, i: &Inputs, cvt_act: Option<f64>, abs_active: bool) -> (f64, f64) {
        let p = &self.params;
        let (front_max, rear_max) = match i.regen {
            Some(r) => (
                cvt_act.map_or(0.0, |c| r.front_regen_trq_max_nm * p.front_force_per_nm(c)),
                r.rear_regen_trq_max_nm * p.rear_force_per_nm(),
            ),
            None => (0.0, 0.0),
        };
        let (mut front_max, mut rear_max) =
            (front_max * self.regen_scale, rear_max * self.regen_scale);
        if abs_active {
            // Withdrawn from the force in use, not from the limit: under ABS the motors'
            // share never grows (on ice a rising demand under a falling limit locked the
            // wheels on motor torque alone, which the HCU cannot release).
            let in_use = self.last.map_or((0.0, 0.0), |l| {
                (l.forces.front_motor_n, l.forces.rear_motor_n)
            });
            front_max = front_max.min(in_use.0);
            rear_max = rear_max.min(in_use.1);
        }
        (front_max, rear_max)
    }

    /// The mode valves: decoupled in the regenerative mode, and kept decoupled until the
    /// brake is released once an application started decoupled, so that the pedal does not
    /// kick back when the calipers (pressurised by the pump) meet the master cylinder again.
    /// Invalid inputs and an HCU that does not follow always return to the master cylinder.
    /// True when decoupled.
    fn mode_valves(&mut self, regenerative: bool, inputs: &strategy::ModeInputs, z: f64) -> bool {
        let pressed = z > self.params.z_release || inputs.brake_switch;
        let decoupled = regenerative
            || (self.decoupled && inputs.inputs_valid && inputs.hcu_follows && pressed);
        self.decoupled = decoupled;
        if pressed && !decoupled {
            // Braking on the master cylinder: stay there until the pedal is released.
            self.master_cylinder_application = true;
        }
        decoupled
    }
}

/// The driver asks for a deceleration g z of the car, rotating parts and all; the road
/// already gives part of it, so the brakes supply (m + m_rot) g z minus the road load
/// (paper eq. 1 takes F_b,req = G z, with neither). As a braking strength of the brakes.
fn brakes_demand(p: &strategy::VcuParams, z: f64, cvt_act: Option<f64>, speed_mps: f64) -> f64 {
    if z > p.z_release {
        let inertia = 1.0 + p.rotating_mass_kg(cvt_act) / p.mass_kg;
        (z * inertia - p.road_load_n(speed_mps) / p.weight_n()).max(0.0)
    } else {
        0.0
    }
}

/// The three commands of a step's decision.
fn commands(
    p: &strategy::VcuParams,
    mode: strategy::Mode,
    decoupled: bool,
    d: &strategy::Distribution,
    z: f64,
    cvt_act: Option<f64>,
    speed_mps: f64,
) -> Outputs {
    let regenerative = mode == strategy::Mode::Regenerative;
    // The motors brake in the regenerative mode and while they hand their share over.
    let motors = regenerative || d.front_motor_n + d.rear_motor_n > 0.0;
    let front_trq = if motors {
        cvt_act.map_or(0.0, |c| -d.front_motor_n / p.front_force_per_nm(c))
    } else {
        0.0
    };
    let rear_trq = if motors {
        -d.rear_motor_n / p.rear_force_per_nm()
    } else {
        0.0
    };
    Outputs {
        brake: VcuBrakeCmd {
            brake_mode: if regenerative {
                vcu_brake_cmd::BrakeMode::Regenerative
            } else {
                vcu_brake_cmd::BrakeMode::Conventional
            },
            mode_valve_cmd: if decoupled {
                vcu_brake_cmd::ModeValveCmd::Decoupled
            } else {
                vcu_brake_cmd::ModeValveCmd::MasterCylinder
            },
            pump_cmd: if decoupled {
                vcu_brake_cmd::PumpCmd::On
            } else {
                vcu_brake_cmd::PumpCmd::Off
            },
            front_hyd_force_tgt_n: d.front_hydraulic_n,
            rear_hyd_force_tgt_n: d.rear_hydraulic_n,
            brake_strength_req: z,
            clutch_cmd: vcu_brake_cmd::ClutchCmd::Disengaged,
            brake_mode_reason: mode_reason(mode),
        }
        .saturating(),
        motor: VcuMotorCmd {
            regen_enable: if motors {
                vcu_motor_cmd::RegenEnable::Enabled
            } else {
                vcu_motor_cmd::RegenEnable::Disabled
            },
            front_motor_trq_tgt_nm: front_trq,
            rear_motor_trq_tgt_nm: rear_trq,
        }
        .saturating(),
        cvt: VcuCvtCmd {
            cvt_ratio_tgt: strategy::cvt_target(p, speed_mps)
                .or(cvt_act)
                .unwrap_or_else(cvt_ratio_default),
        }
        .saturating(),
    }
}

runtime::receivers! {
    /// The VCU's received messages and their health.
    pub struct Receivers {
        /// Brake pedal.
        pub pedal: SnsPedal,
        /// Vehicle speed.
        pub speed: SnsSpeed,
        /// Battery.
        pub battery: BcuStatus,
        /// Transmission.
        pub transmission: TcuStatus,
        /// HCU state.
        pub hcu: HcuStatus,
        /// Wheel-cylinder pressures.
        pub pressures: HcuWheelPressure,
        /// Wheel speeds.
        pub wheel_speeds: HcuWheelSpeed,
        /// Motor state.
        pub mcu: McuStatus,
        /// Available regenerative torque.
        pub regen: McuRegenAvail,
    }
}

impl Receivers {
    fn inputs(&self) -> Inputs {
        Inputs {
            pedal: self.pedal.get().copied(),
            pedal_cycles: self.pedal.sender_cycles(),
            speed: self.speed.get().copied(),
            battery: self.battery.get().copied(),
            transmission: self.transmission.get().copied(),
            hcu: self.hcu.get().copied(),
            pressures: self.pressures.get().copied(),
            wheel_speeds: self.wheel_speeds.get().copied(),
            mcu: self.mcu.get().copied(),
            regen: self.regen.get().copied(),
        }
    }
}

/// The VCU: its application in the one ECU shape.
pub type Vcu = runtime::Ecu<VcuApp>;

/// The VCU's application: the braking strategy and its commands.
#[derive(Debug)]
pub struct VcuApp {
    rx: Receivers,
    brake_tx: Tx<VcuBrakeCmd>,
    motor_tx: Tx<VcuMotorCmd>,
    cvt_tx: Tx<VcuCvtCmd>,
    status_tx: Tx<VcuStatus>,
    outputs: Option<Outputs>,
    ever_all_valid: bool,
    strategy: Strategy,
    /// `VcuState` Degraded: an input lost after all had been valid.
    degraded: runtime::report::Episodes,
    /// The braking mode's fall-back, `Conventional(InputInvalid)`.
    input_invalid: runtime::report::Episodes,
    /// The HCU found not to follow: `Conventional(HcuImplausible)`.
    hcu_implausible: runtime::report::Episodes,
}

impl VcuApp {
    /// The strategy's last decision.
    pub fn decision(&self) -> Option<Decision> {
        self.strategy.last()
    }

    /// The inputs as the last control step saw them.
    pub fn inputs(&self) -> Inputs {
        self.rx.inputs()
    }

    /// The last outputs.
    pub fn outputs(&self) -> Option<Outputs> {
        self.outputs
    }

    fn status(&self, inputs: &Inputs) -> VcuStatus {
        use vcu_status::*;
        let hcu =
            inputs.hcu.is_some() && inputs.pressures.is_some() && inputs.wheel_speeds.is_some();
        let mcu = inputs.mcu.is_some() && inputs.regen.is_some();
        let bcu = inputs.battery.is_some();
        let tcu = inputs.transmission.is_some();
        let sns = inputs.pedal.is_some() && inputs.speed.is_some();
        let vcu_state = if hcu && mcu && bcu && tcu && sns {
            VcuState::Run
        } else if self.ever_all_valid {
            VcuState::Degraded
        } else {
            VcuState::Init
        };
        VcuStatus {
            vcu_state,
            hcu_inputs_valid: if hcu {
                HcuInputsValid::Valid
            } else {
                HcuInputsValid::Invalid
            },
            mcu_inputs_valid: if mcu {
                McuInputsValid::Valid
            } else {
                McuInputsValid::Invalid
            },
            bcu_inputs_valid: if bcu {
                BcuInputsValid::Valid
            } else {
                BcuInputsValid::Invalid
            },
            tcu_inputs_valid: if tcu {
                TcuInputsValid::Valid
            } else {
                TcuInputsValid::Invalid
            },
            sns_inputs_valid: if sns {
                SnsInputsValid::Valid
            } else {
                SnsInputsValid::Invalid
            },
            brake_force_req_n: self.strategy.last().map_or(0.0, |d| {
                (d.z * self.strategy.params().weight_n()).clamp(0.0, 30_000.0)
            }),
            regen_force_req_n: self.strategy.last().map_or(0.0, |d| {
                (d.forces.front_motor_n + d.forces.rear_motor_n).clamp(0.0, 30_000.0)
            }),
            rx_reject_count: self.rx.rejected().min(65_535) as f64,
        }
    }
}

const NETWORKS: &[Network] = &[Network::Vehicle];

impl Application for VcuApp {
    const NODE: NodeId = NodeId::Vcu;
    const NETWORKS: &'static [Network] = NETWORKS;
    type Params = strategy::VcuParams;
    type Receivers = Receivers;

    fn start(start: Instant, params: strategy::VcuParams) -> VcuApp {
        VcuApp {
            strategy: Strategy::new(params),
            rx: Receivers::new(start),
            brake_tx: Tx::new(start),
            motor_tx: Tx::new(start),
            cvt_tx: Tx::new(start),
            status_tx: Tx::new(start),
            outputs: None,
            ever_all_valid: false,
            degraded: Default::default(),
            input_invalid: Default::default(),
            hcu_implausible: Default::default(),
        }
    }

    fn params(&self) -> strategy::VcuParams {
        self.strategy.params().clone()
    }

    fn set_params(&mut self, params: strategy::VcuParams) {
        self.strategy.params = params;
    }

    fn check_params(params: &strategy::VcuParams) -> Result<(), String> {
        params.check()
    }

    fn receivers(&mut self) -> &mut Receivers {
        &mut self.rx
    }

    fn receivers_ref(&self) -> &Receivers {
        &self.rx
    }

    fn step(&mut self, now: Instant, dt: f64, out: &mut Outbox) {
        let inputs = self.rx.inputs();
        let outputs = self.strategy.step(&inputs, dt);
        let status = self.status(&inputs);
        if status.vcu_state == vcu_status::VcuState::Run {
            self.ever_all_valid = true;
        }
        self.degraded
            .set(now, status.vcu_state == vcu_status::VcuState::Degraded);
        self.input_invalid.set(
            now,
            self.strategy.mode
                == strategy::Mode::Conventional(strategy::ConventionalReason::InputInvalid),
        );
        self.hcu_implausible.set(
            now,
            self.strategy.mode
                == strategy::Mode::Conventional(strategy::ConventionalReason::HcuImplausible),
        );
        if self.brake_tx.due(now) {
            let _ = self.brake_tx.send(&outputs.brake, out);
        }
        if self.motor_tx.due(now) {
            let _ = self.motor_tx.send(&outputs.motor, out);
        }
        if self.cvt_tx.due(now) {
            let _ = self.cvt_tx.send(&outputs.cvt, out);
        }
        if self.status_tx.due(now) {
            let _ = self.status_tx.send(&status, out);
        }
        self.outputs = Some(outputs);
    }

    fn poll_at(&self) -> Instant {
        self.brake_tx
            .poll_at()
            .min(self.motor_tx.poll_at())
            .min(self.cvt_tx.poll_at())
            .min(self.status_tx.poll_at())
    }

    fn account(&self, now: Instant, report: &mut runtime::report::StopReport) {
        use runtime::report::FallbackReport;
        report.fallbacks.extend([
            FallbackReport::new("VcuState Degraded", &self.degraded, now),
            FallbackReport::new("Conventional(InputInvalid)", &self.input_invalid, now),
            FallbackReport::new("Conventional(HcuImplausible)", &self.hcu_implausible, now),
        ]);
    }

    fn data() -> &'static [Did<VcuApp>] {
        DIDS
    }

    fn own_dtcs() -> Vec<uds::DtcInfo> {
        vec![
            uds::DtcInfo {
                dtc: DTC_SAFE_STATE,
                what: "VCU: braking mode fell back to Conventional(InputInvalid) (the safe state)"
                    .into(),
            },
            uds::DtcInfo {
                dtc: plausibility::dtc(),
                what: "VCU: the HCU does not follow the decoupled-mode command for 0.5 s (not coordinating, or its force off by more than 1.5 kN and 30 %): braking on the master cylinder".into(),
            },
        ]
    }

    fn monitors(&self, report: &mut dyn FnMut(Dtc, bool)) {
        // A fall-back is judged once the VCU has run with every input valid: its start-up,
        // before its inputs are valid, is no fault.
        if !self.ever_all_valid {
            return;
        }
        if let Some(d) = self.strategy.last() {
            let safe =
                d.mode == strategy::Mode::Conventional(strategy::ConventionalReason::InputInvalid);
            report(DTC_SAFE_STATE, safe);
        }
        if let Some(f) = self.strategy.hcu_check().failed() {
            report(plausibility::dtc(), f);
        }
    }

    fn snapshot(&self) -> uds::Snapshot {
        uds::Snapshot {
            speed_kmh: self.rx.speed.get().map(|s| s.vehicle_speed_kmh),
            pedal_mm: self.rx.pedal.get().map(|p| p.pedal_travel_mm),
            ..Default::default()
        }
    }
}

/// The VCU's safe state entered (braking mode `Conventional(InputInvalid)`),
/// P1A00-96 (proposed: a manufacturer-specific powertrain code).
pub const DTC_SAFE_STATE: Dtc = Dtc::new('P', 0x1A00, uds::ftb::INTERNAL);

const NAN: f64 = f64::NAN;

/// The mode as `VCU_BrakeCmd.BrakeModeReason` says it.
fn mode_reason(m: strategy::Mode) -> vcu_brake_cmd::BrakeModeReason {
    use strategy::{ConventionalReason as C, Mode};
    use vcu_brake_cmd::BrakeModeReason as R;
    match m {
        Mode::Regenerative => R::Regenerative,
        Mode::Conventional(C::Released) => R::Released,
        Mode::Conventional(C::Emergency) => R::Emergency,
        Mode::Conventional(C::LowSpeed) => R::LowSpeed,
        Mode::Conventional(C::Battery) => R::Battery,
        Mode::Conventional(C::InputInvalid) => R::InputInvalid,
        Mode::Conventional(C::MasterCylinderApplication) => R::MasterCylinderApplication,
        Mode::Conventional(C::HcuImplausible) => R::HcuImplausible,
    }
}

fn mode_number(m: strategy::Mode) -> f64 {
    use strategy::{ConventionalReason as C, Mode};
    match m {
        Mode::Regenerative => 0.0,
        Mode::Conventional(C::Released) => 1.0,
        Mode::Conventional(C::Emergency) => 2.0,
        Mode::Conventional(C::LowSpeed) => 3.0,
        Mode::Conventional(C::Battery) => 4.0,
        Mode::Conventional(C::InputInvalid) => 5.0,
        Mode::Conventional(C::MasterCylinderApplication) => 6.0,
        Mode::Conventional(C::HcuImplausible) => 7.0,
    }
}

fn forces(v: &VcuApp) -> [f64; 4] {
    v.strategy.last().map_or([NAN; 4], |d| {
        let f = d.forces;
        [
            f.front_motor_n,
            f.rear_motor_n,
            f.front_hydraulic_n,
            f.rear_hydraulic_n,
        ]
    })
}

/// The VCU's live values (docs/diagnostics.md).
static DIDS: &[Did<VcuApp>] = &[
    Did {
        id: 0x0101,
        name: "braking mode (0 regenerative; conventional: 1 released, 2 emergency, 3 low speed, 4 battery, 5 input invalid, 6 master-cylinder application, 7 HCU implausible)",
        unit: "",
        scale: 1.0,
        bytes: 1,
        signed: false,
        count: 1,
        read: |v| [v.strategy.last().map_or(NAN, |d| mode_number(d.mode)), NAN, NAN, NAN],
    },
    Did {
        id: 0x0102,
        name: "braking strength z read from the pedal",
        unit: "1",
        scale: 0.001,
        bytes: 2,
        signed: false,
        count: 1,
        read: |v| [v.strategy.last().map_or(NAN, |d| d.z), NAN, NAN, NAN],
    },
    Did {
        id: 0x0103,
        name: "force split at the tyres (front motor, rear motor, front hydraulic, rear hydraulic)",
        unit: "N",
        scale: 1.0,
        bytes: 2,
        signed: false,
        count: 4,
        read: forces,
    },
    Did {
        id: 0x0104,
        name: "CVT target ratio",
        unit: "1",
        scale: 0.001,
        bytes: 2,
        signed: false,
        count: 1,
        read: |v| [v.outputs.map_or(NAN, |o| o.cvt.cvt_ratio_tgt), NAN, NAN, NAN],
    },
];

#[cfg(test)]
mod tests {
    use super::*;
    use dbc::vehicle::{bcu_status, hcu_status};

    /// A car at 60 km/h, battery at 0.7 accepting charge, the pedal at `travel_mm`.
    fn inputs(travel_mm: f64, abs: bool) -> Inputs {
        Inputs {
            pedal: Some(SnsPedal {
                pedal_travel_mm: travel_mm,
                brake_switch: if travel_mm > 0.2 {
                    dbc::vehicle::sns_pedal::BrakeSwitch::Pressed
                } else {
                    dbc::vehicle::sns_pedal::BrakeSwitch::Released
                },
            }),
            pedal_cycles: 0,
            speed: Some(SnsSpeed {
                vehicle_speed_kmh: 60.0,
                long_accel_mps2: -3.0,
            }),
            battery: Some(BcuStatus {
                soc_pct: 70.0,
                charge_allowed: bcu_status::ChargeAllowed::Allowed,
                ..BcuStatus::default()
            }),
            transmission: Some(TcuStatus {
                cvt_ratio_act: 1.5,
                ..TcuStatus::default()
            }),
            hcu: Some(HcuStatus {
                abs_active: if abs {
                    hcu_status::AbsActive::Active
                } else {
                    hcu_status::AbsActive::Inactive
                },
                ..HcuStatus::default()
            }),
            pressures: Some(HcuWheelPressure::default()),
            wheel_speeds: Some(HcuWheelSpeed::default()),
            mcu: Some(McuStatus::default()),
            regen: Some(McuRegenAvail {
                front_regen_trq_max_nm: 100.0,
                rear_regen_trq_max_nm: 100.0,
                ..McuRegenAvail::default()
            }),
        }
    }

    /// One step with an HCU that did what it was last commanded (its status made from the
    /// command sent at the step before).
    fn step(s: &mut Strategy, mut i: Inputs, dt: f64) -> Outputs {
        if let (Some(h), Some(c)) = (i.hcu.as_mut(), s.sent) {
            let decoupled =
                c.mode_valve_cmd == dbc::vehicle::vcu_brake_cmd::ModeValveCmd::Decoupled;
            h.hcu_mode = if decoupled {
                hcu_status::HcuMode::Coordinated
            } else {
                hcu_status::HcuMode::Conventional
            };
            h.vcu_cmd_valid = hcu_status::VcuCmdValid::Valid;
            h.front_hyd_force_act_n = c.front_hyd_force_tgt_n;
            h.rear_hyd_force_act_n = c.rear_hyd_force_tgt_n;
        }
        s.step(&i, dt)
    }

    /// An HCU that stays on the master cylinder while the VCU commands the decoupled mode:
    /// after 0.5 s the VCU brakes on the master cylinder too, motors off, for good.
    #[test]
    fn an_hcu_that_does_not_follow_ends_regeneration_for_the_run() {
        let mut s = Strategy::new(strategy::VcuParams::default());
        let dt = 0.01;
        for k in 0..=80 {
            step(&mut s, inputs(0.25 * k as f64, false), dt);
        }
        assert_eq!(
            s.last().expect("decided").mode,
            strategy::Mode::Regenerative
        );
        let stuck = |_: &Strategy| Inputs {
            hcu: Some(HcuStatus {
                hcu_mode: hcu_status::HcuMode::Conventional,
                vcu_cmd_valid: hcu_status::VcuCmdValid::Valid,
                ..HcuStatus::default()
            }),
            ..inputs(20.0, false)
        };
        let mut at = None;
        for k in 0..60 {
            let out = s.step(&stuck(&s), dt);
            if at.is_none()
                && s.last().expect("decided").mode
                    == strategy::Mode::Conventional(strategy::ConventionalReason::HcuImplausible)
            {
                at = Some(k);
                assert_eq!(
                    out.brake.mode_valve_cmd,
                    dbc::vehicle::vcu_brake_cmd::ModeValveCmd::MasterCylinder
                );
            }
        }
        // The check runs on the command sent the step before: 50 steps of 10 ms.
        assert!(at.is_some_and(|k| (49..=51).contains(&k)), "{at:?}");
        assert_eq!(
            s.hcu_check().refused(),
            Some(plausibility::Disagreement::NotCoordinating)
        );
        // The HCU follows again, the pedal released and pressed: still on the master cylinder.
        step(&mut s, inputs(0.0, false), dt);
        for _ in 0..50 {
            let out = step(&mut s, inputs(20.0, false), dt);
            assert_eq!(out.motor.front_motor_trq_tgt_nm, 0.0);
            assert_eq!(out.motor.rear_motor_trq_tgt_nm, 0.0);
        }
        assert_eq!(
            s.last().expect("decided").mode,
            strategy::Mode::Conventional(strategy::ConventionalReason::HcuImplausible)
        );
    }

    #[test]
    fn regeneration_goes_within_a_period_of_abs_and_comes_back_after_a_quiet_half_second() {
        let mut s = Strategy::new(strategy::VcuParams::default());
        let dt = 0.01;
        // Slow application to 20 mm (z ≈ 0.26): regenerative, the motors brake.
        for k in 0..=80 {
            step(&mut s, inputs(0.25 * k as f64, false), dt);
        }
        let before = s.last().expect("decided");
        assert_eq!(before.mode, strategy::Mode::Regenerative);
        assert!(before.forces.rear_motor_n > 1000.0, "{before:?}");
        // ABS acts: within one VCU period the motors' share is gone, never more than in use.
        step(&mut s, inputs(20.0, true), dt);
        let d = s.last().expect("decided");
        assert_eq!(d.regen_scale, 0.0);
        assert_eq!(d.forces.front_motor_n + d.forces.rear_motor_n, 0.0, "{d:?}");
        // ABS quiet for 0.49 s: still none; then it ramps back over handover_s.
        for _ in 0..49 {
            step(&mut s, inputs(20.0, false), dt);
        }
        assert_eq!(s.last().expect("decided").regen_scale, 0.0);
        for _ in 0..5 {
            step(&mut s, inputs(20.0, false), dt);
        }
        let back = s.last().expect("decided").regen_scale;
        assert!(back > 0.0 && back < 1.0, "ramping back: {back}");
        for _ in 0..20 {
            step(&mut s, inputs(20.0, false), dt);
        }
        let d = s.last().expect("decided");
        assert_eq!(d.regen_scale, 1.0);
        assert!(d.forces.rear_motor_n > 1000.0, "{d:?}");
        // ABS again, briefly: quiet resets.
        step(&mut s, inputs(20.0, true), dt);
        step(&mut s, inputs(20.0, false), dt);
        assert_eq!(s.last().expect("decided").regen_scale, 0.0);
    }

    #[test]
    fn a_panic_stop_asks_for_full_braking_and_leaves_regeneration() {
        let mut s = Strategy::new(strategy::VcuParams::default());
        let dt = 0.01;
        step(&mut s, inputs(0.0, false), dt);
        let mut assisted_at = None;
        for k in 1..=15 {
            // One pedal reading per step.
            let i = Inputs {
                pedal_cycles: k,
                ..inputs(2.0 * k as f64, false)
            };
            let out = step(&mut s, i, dt);
            if s.last().expect("decided").assisted && assisted_at.is_none() {
                assisted_at = Some(k);
                assert_eq!(out.brake.brake_strength_req, 1.0);
                assert_eq!(
                    s.last().expect("decided").mode,
                    strategy::Mode::Conventional(strategy::ConventionalReason::Emergency)
                );
            }
        }
        assert!(assisted_at.is_some_and(|k| k <= 5), "{assisted_at:?}");
    }
}
