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

mod decision;
pub mod plausibility;
pub mod strategy;

pub use decision::{safe_outputs, Decision, Inputs, Outputs, Strategy};

use dbc::vehicle::{
    vcu_brake_cmd, vcu_motor_cmd, vcu_status, BcuStatus, HcuStatus, HcuWheelPressure,
    HcuWheelSpeed, McuRegenAvail, McuStatus, SnsPedal, SnsSpeed, TcuStatus, VcuBrakeCmd, VcuCvtCmd,
    VcuMotorCmd, VcuStatus,
};
use dbc::{Network, NodeId};
use runtime::ecu::ReceiverSet;
use runtime::uds::{self, Did, Dtc};
use runtime::{Application, Instant, Outbox, Tx};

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
        // Ranges from the DBC (saturating): a demand past 30 kN or a reject count past
        // 65,535 is sent at the field's end.
        VcuStatus {
            vcu_state,
            hcu_inputs_valid: HcuInputsValid::from_bool(hcu),
            mcu_inputs_valid: McuInputsValid::from_bool(mcu),
            bcu_inputs_valid: BcuInputsValid::from_bool(bcu),
            tcu_inputs_valid: TcuInputsValid::from_bool(tcu),
            sns_inputs_valid: SnsInputsValid::from_bool(sns),
            brake_force_req_n: self
                .strategy
                .last()
                .map_or(0.0, |d| d.z * self.strategy.params().weight_n()),
            regen_force_req_n: self
                .strategy
                .last()
                .map_or(0.0, |d| d.forces.front_motor_n + d.forces.rear_motor_n),
            rx_reject_count: self.rx.rejected() as f64,
        }
        .saturating()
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
        assert_eq!(d.regen_scale, [0.0; 2]);
        assert_eq!(d.forces.front_motor_n + d.forces.rear_motor_n, 0.0, "{d:?}");
        // ABS quiet for 0.49 s: still none; then it ramps back over handover_s.
        for _ in 0..49 {
            step(&mut s, inputs(20.0, false), dt);
        }
        assert_eq!(s.last().expect("decided").regen_scale, [0.0; 2]);
        for _ in 0..5 {
            step(&mut s, inputs(20.0, false), dt);
        }
        let back = s.last().expect("decided").regen_scale;
        assert!(
            back[0] > 0.0 && back[0] < 1.0 && back[1] == back[0],
            "ramping back: {back:?}"
        );
        for _ in 0..20 {
            step(&mut s, inputs(20.0, false), dt);
        }
        let d = s.last().expect("decided");
        assert_eq!(d.regen_scale, [1.0; 2]);
        assert!(d.forces.rear_motor_n > 1000.0, "{d:?}");
        // ABS again, briefly: quiet resets.
        step(&mut s, inputs(20.0, true), dt);
        step(&mut s, inputs(20.0, false), dt);
        assert_eq!(s.last().expect("decided").regen_scale, [0.0; 2]);
    }

    /// ABS on a front wheel withdraws the front motor only: the rear motor brakes on, its
    /// share as before; ABS on a rear wheel then withdraws the rear's too.
    #[test]
    fn abs_on_one_axle_withdraws_that_axles_motor_only() {
        use dbc::vehicle::hcu_status::AbsActiveFl;
        let mut s = Strategy::new(strategy::VcuParams::default());
        let dt = 0.01;
        for k in 0..=80 {
            step(&mut s, inputs(0.25 * k as f64, false), dt);
        }
        let before = s.last().expect("decided");
        assert!(
            before.forces.front_motor_n > 100.0 && before.forces.rear_motor_n > 1000.0,
            "{before:?}"
        );
        let on = |wheels: [bool; 4]| {
            let mut i = inputs(20.0, true);
            if let Some(h) = i.hcu.as_mut() {
                h.set_abs_active_per_wheel(wheels.map(AbsActiveFl::from_bool));
            }
            i
        };
        step(&mut s, on([true, false, false, false]), dt);
        let d = s.last().expect("decided");
        assert_eq!(d.regen_scale, [0.0, 1.0]);
        assert_eq!(d.forces.front_motor_n, 0.0, "{d:?}");
        assert!(
            (d.forces.rear_motor_n - before.forces.rear_motor_n).abs() < 1e-9,
            "{d:?} vs {before:?}"
        );
        // The rear's share never grows while ABS acts on the front: still what it was.
        for _ in 0..10 {
            step(&mut s, on([false, true, false, false]), dt);
        }
        let d = s.last().expect("decided");
        assert!(
            d.forces.rear_motor_n <= before.forces.rear_motor_n + 1e-9,
            "{d:?}"
        );
        step(&mut s, on([false, false, false, true]), dt);
        let d = s.last().expect("decided");
        assert_eq!(d.regen_scale, [0.0, 0.0]);
        assert_eq!(d.forces.front_motor_n + d.forces.rear_motor_n, 0.0, "{d:?}");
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
