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
mod control;
mod params;
pub mod plausibility;
pub mod prefill;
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

pub use params::{BrakeGeometry, HcuParams};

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
    prefill_params: prefill::PrefillParams,
    prefill: prefill::Prefill,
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
            prefill_params: params.prefill,
            prefill: prefill::Prefill::default(),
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
            // Every field within the DBC's range as it is sent.
            let (front, rear) = self.control(now);
            let (front, rear) = (front.saturating(), rear.saturating());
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
            what: "valve and pump test, at standstill only (else 0x22): wheel by wheel (FL, FR, RL, RR) the pump and inlet build towards 3 MPa for 0.4 s, the outlet dumps for 0.3 s; the result holds per wheel the pressure after the build and after the dump (2 bytes each, 0.01 MPa) and a verdict (0 passed, 1 no pressure built, 2 not dumped), then the overall verdict (0 passed); about 2.8 s, answered 0x78 meanwhile; a phase the wheel pressures' loss interrupts (the safe state takes the valves meanwhile) runs again from its start, and the test aborts (0x10) when they stay lost for 0.1 s or cut one phase a fifth time",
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
