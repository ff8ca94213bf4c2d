//! The motor control unit (MCU), as a sans-IO node.
//!
//! Paper Figure 1: the MCU takes the VCU's torque targets for the front motor
//! (behind the CVT) and the rear motor (behind its reducer), commands the two
//! inverters on the hardware I/O network, and reports actual torques, motor
//! speeds and the regenerative torque available to the VCU.
//!
//! Architecture invariants:
//! - No IO and no clock: [`Mcu`] is the one ECU shape ([`runtime::Ecu`]) around
//!   [`McuApp`], driven through [`runtime::Node`].
//! - Values read from the inverters are forwarded only while valid; a stale
//!   source means the vehicle-network message is not sent.
//!
//! Normal operation: the VCU's torque targets, limited per motor by
//! [`limits::available`] (peak torque, then peak power; battery charge
//! allowed and charging power; fade below 20 km/h), go to the inverters;
//! the available torque is reported to the VCU.
//!
//! Degraded: when `VCU_MotorCmd` is lost, the torque command ramps to zero
//! (`loss_ramp_nm_per_s`). Without valid inverter feedback or battery status
//! no regeneration is offered.
//!
//! Safe state (documented in the README): inverters disabled, zero torque,
//! no regenerative torque offered (`McuState` Fault, `RegenLimitReason` Fault):
//! the inverters' status is not valid.

pub mod limits;

use dbc::io::{mcu_inverter_cmd, InvSpeed, InvStatus, McuInverterCmd};
use dbc::vehicle::{
    mcu_regen_avail, mcu_status, BcuStatus, McuMotorSpeed, McuRegenAvail, McuStatus, SnsSpeed,
    VcuMotorCmd,
};
use dbc::{Network, NodeId};
use runtime::uds::{self, Did, Dtc};
use runtime::{Application, Instant, Outbox, Tx};

runtime::receivers! {
    /// What the MCU reads.
    pub struct Inputs {
        /// The VCU's torque targets.
        pub vcu_cmd: VcuMotorCmd,
        /// The battery's charge limits.
        pub battery: BcuStatus,
        /// Vehicle speed (the low-speed fade).
        pub speed: SnsSpeed,
        /// The inverters' actual torques.
        pub inv_status: InvStatus,
        /// The motors' speeds.
        pub inv_speed: InvSpeed,
    }
}

/// The MCU: its application in the one ECU shape.
pub type Mcu = runtime::Ecu<McuApp>;

/// The MCU's application: torque limits and the inverter command.
#[derive(Debug)]
pub struct McuApp {
    rx: Inputs,
    status_tx: Tx<McuStatus>,
    regen_tx: Tx<McuRegenAvail>,
    speed_tx: Tx<McuMotorSpeed>,
    inverter_tx: Tx<McuInverterCmd>,
    params: limits::McuParams,
    command_nm: [f64; 2],
    available: Option<limits::Available>,
    /// The safe state `McuState` Fault (no valid inverter feedback: torque 0).
    fault: runtime::report::Episodes,
    /// No valid `VCU_MotorCmd`: no regenerative torque (the VCU's command lost).
    no_command: runtime::report::Episodes,
    /// It has had valid inverter feedback once (its safe state is judged from then on).
    operational: bool,
}

const NETWORKS: &[Network] = &[Network::Vehicle, Network::Io];

/// The MCU's safe state entered (`McuState` Fault: no valid inverter feedback), SAE
/// J2012's P0A1B "drive motor A control module" with failure type 0x96 (proposed).
pub const DTC_SAFE_STATE: Dtc = Dtc::new('P', 0x0A1B, uds::ftb::INTERNAL);

impl McuApp {
    /// The torque commands sent to the inverters (front, rear), N·m.
    pub fn command_nm(&self) -> [f64; 2] {
        self.command_nm
    }

    /// The regenerative torque available (front, rear), N·m, and why it is limited; None
    /// without valid inverter feedback.
    pub fn available(&self) -> Option<limits::Available> {
        self.available
    }

    /// One control step: limits, then the inverter command.
    fn control(&mut self, dt: f64) -> McuInverterCmd {
        let (Some(_inv), Some(speed)) = (self.rx.inv_status.get(), self.rx.inv_speed.get()) else {
            self.available = None;
            self.command_nm = [0.0; 2];
            return Self::safe_inverter_cmd();
        };
        let rpm = core::f64::consts::PI / 30.0;
        let omega = [
            speed.front_motor_speed_rpm * rpm,
            speed.rear_motor_speed_rpm * rpm,
        ];
        let v_kmh = self.rx.speed.get().map_or(0.0, |s| s.vehicle_speed_kmh);
        let charge = self.rx.battery.get().and_then(|b| {
            (b.charge_allowed == dbc::vehicle::bcu_status::ChargeAllowed::Allowed)
                .then_some(b.charge_power_limit_kw * 1000.0)
        });
        let avail = limits::available(&self.params, omega, v_kmh, charge);
        self.available = Some(avail);
        let p = &self.params;
        let target = match self.rx.vcu_cmd.get() {
            Some(c) if c.regen_enable == dbc::vehicle::vcu_motor_cmd::RegenEnable::Enabled => [
                c.front_motor_trq_tgt_nm
                    .clamp(-avail.front_nm, p.front_peak_torque_nm),
                c.rear_motor_trq_tgt_nm
                    .clamp(-avail.rear_nm, p.rear_peak_torque_nm),
            ],
            Some(_) => [0.0, 0.0],
            None => {
                // Command lost: ramp to zero.
                let step = p.loss_ramp_nm_per_s * dt;
                [
                    self.command_nm[0] - self.command_nm[0].clamp(-step, step),
                    self.command_nm[1] - self.command_nm[1].clamp(-step, step),
                ]
            }
        };
        self.command_nm = target;
        McuInverterCmd {
            inverter_enable: if target != [0.0, 0.0] || self.rx.vcu_cmd.get().is_some() {
                mcu_inverter_cmd::InverterEnable::Enabled
            } else {
                mcu_inverter_cmd::InverterEnable::Disabled
            },
            front_trq_cmd_nm: target[0],
            rear_trq_cmd_nm: target[1],
        }
    }

    /// The inverter command of the safe state: disabled, zero torque.
    pub fn safe_inverter_cmd() -> McuInverterCmd {
        McuInverterCmd {
            inverter_enable: mcu_inverter_cmd::InverterEnable::Disabled,
            front_trq_cmd_nm: 0.0,
            rear_trq_cmd_nm: 0.0,
        }
    }
}

impl Application for McuApp {
    const NODE: NodeId = NodeId::Mcu;
    const NETWORKS: &'static [Network] = NETWORKS;
    type Params = limits::McuParams;
    type Receivers = Inputs;

    fn start(start: Instant, params: limits::McuParams) -> McuApp {
        McuApp {
            rx: Inputs::new(start),
            status_tx: Tx::new(start),
            regen_tx: Tx::new(start),
            speed_tx: Tx::new(start),
            inverter_tx: Tx::new(start),
            params,
            command_nm: [0.0; 2],
            available: None,
            fault: Default::default(),
            no_command: Default::default(),
            operational: false,
        }
    }

    fn params(&self) -> limits::McuParams {
        self.params
    }

    fn set_params(&mut self, params: limits::McuParams) {
        self.params = params;
    }

    fn check_params(params: &limits::McuParams) -> Result<(), String> {
        params.check()
    }

    fn receivers(&mut self) -> &mut Inputs {
        &mut self.rx
    }

    fn receivers_ref(&self) -> &Inputs {
        &self.rx
    }

    fn step(&mut self, now: Instant, dt: f64, out: &mut Outbox) {
        if self.inverter_tx.due(now) {
            let cmd = self.control(dt);
            self.fault.set(now, self.available.is_none());
            self.operational |= self.available.is_some();
            self.no_command.set(now, self.rx.vcu_cmd.get().is_none());
            let _ = self.inverter_tx.send(&cmd, out);
        }
        if self.status_tx.due(now) {
            if let Some(inv) = self.rx.inv_status.get() {
                let limited = self.rx.vcu_cmd.get().is_some_and(|c| {
                    (c.front_motor_trq_tgt_nm - self.command_nm[0]).abs() > 0.5
                        || (c.rear_motor_trq_tgt_nm - self.command_nm[1]).abs() > 0.5
                });
                let m = McuStatus {
                    mcu_state: if self.available.is_none() {
                        mcu_status::McuState::Fault
                    } else if limited {
                        mcu_status::McuState::Derated
                    } else {
                        mcu_status::McuState::Ready
                    },
                    vcu_cmd_valid: if self.rx.vcu_cmd.get().is_some() {
                        mcu_status::VcuCmdValid::Valid
                    } else {
                        mcu_status::VcuCmdValid::Invalid
                    },
                    front_motor_trq_act_nm: inv.front_trq_act_nm,
                    rear_motor_trq_act_nm: inv.rear_trq_act_nm,
                };
                let _ = self.status_tx.send(&m, out);
            }
        }
        if self.regen_tx.due(now) {
            use mcu_regen_avail::RegenLimitReason as R;
            let m = match self.available {
                Some(a) => McuRegenAvail {
                    regen_limit_reason: match a.limit {
                        limits::Limit::None => R::None,
                        limits::Limit::MotorTorque => R::MotorTorque,
                        limits::Limit::MotorPower => R::MotorPower,
                        limits::Limit::Battery => R::Battery,
                        limits::Limit::LowSpeed => R::LowSpeed,
                    },
                    front_regen_trq_max_nm: a.front_nm,
                    rear_regen_trq_max_nm: a.rear_nm,
                }
                .saturating(),
                None => McuRegenAvail {
                    regen_limit_reason: R::Fault,
                    front_regen_trq_max_nm: 0.0,
                    rear_regen_trq_max_nm: 0.0,
                },
            };
            let _ = self.regen_tx.send(&m, out);
        }
        if self.speed_tx.due(now) {
            if let Some(s) = self.rx.inv_speed.get() {
                let m = McuMotorSpeed {
                    front_motor_speed_rpm: s.front_motor_speed_rpm.round(),
                    rear_motor_speed_rpm: s.rear_motor_speed_rpm.round(),
                }
                .saturating();
                let _ = self.speed_tx.send(&m, out);
            }
        }
    }

    fn poll_at(&self) -> Instant {
        self.inverter_tx
            .poll_at()
            .min(self.status_tx.poll_at())
            .min(self.regen_tx.poll_at())
            .min(self.speed_tx.poll_at())
    }

    fn account(&self, now: Instant, report: &mut runtime::report::StopReport) {
        use runtime::report::FallbackReport;
        report.fallbacks.extend([
            FallbackReport::new("McuState Fault", &self.fault, now),
            FallbackReport::new("no valid VCU_MotorCmd (torque 0)", &self.no_command, now),
        ]);
    }

    fn data() -> &'static [Did<McuApp>] {
        DIDS
    }

    fn own_dtcs() -> Vec<uds::DtcInfo> {
        vec![uds::DtcInfo {
            dtc: DTC_SAFE_STATE,
            what: "MCU: safe state McuState Fault (no valid inverter feedback: inverters off)"
                .into(),
        }]
    }

    fn monitors(&self, report: &mut dyn FnMut(Dtc, bool)) {
        // Judged once the MCU has had valid inverter feedback: its start-up is no fault.
        if self.operational {
            report(DTC_SAFE_STATE, self.available.is_none());
        }
    }

    fn snapshot(&self) -> uds::Snapshot {
        uds::Snapshot {
            speed_kmh: self.rx.speed.get().map(|s| s.vehicle_speed_kmh),
            ..Default::default()
        }
    }
}

const NAN4: [f64; 4] = [f64::NAN; 4];

/// The MCU's live values (docs/diagnostics.md).
static DIDS: &[Did<McuApp>] = &[
    Did {
        id: 0x0301,
        name: "motor torque commands to the inverters (front, rear)",
        unit: "N·m",
        scale: 0.1,
        bytes: 2,
        signed: true,
        count: 2,
        read: |m| [m.command_nm[0], m.command_nm[1], f64::NAN, f64::NAN],
    },
    Did {
        id: 0x0304,
        name: "motor torques the inverters report (front, rear)",
        unit: "N·m",
        scale: 0.1,
        bytes: 2,
        signed: true,
        count: 2,
        read: |m| {
            m.rx.inv_status.get().map_or(NAN4, |i| {
                [i.front_trq_act_nm, i.rear_trq_act_nm, f64::NAN, f64::NAN]
            })
        },
    },
    Did {
        id: 0x0302,
        name: "regenerative torque available (front, rear)",
        unit: "N·m",
        scale: 0.1,
        bytes: 2,
        signed: false,
        count: 2,
        read: |m| m.available.map_or(NAN4, |a| [a.front_nm, a.rear_nm, f64::NAN, f64::NAN]),
    },
    Did {
        id: 0x0303,
        name: "regeneration limit reason (0 none, 1 motor torque, 2 motor power, 3 battery, 4 low speed; not available: no valid inverter feedback)",
        unit: "",
        scale: 1.0,
        bytes: 1,
        signed: false,
        count: 1,
        read: |m| {
            let r = m.available.map_or(f64::NAN, |a| match a.limit {
                limits::Limit::None => 0.0,
                limits::Limit::MotorTorque => 1.0,
                limits::Limit::MotorPower => 2.0,
                limits::Limit::Battery => 3.0,
                limits::Limit::LowSpeed => 4.0,
            });
            [r, f64::NAN, f64::NAN, f64::NAN]
        },
    },
];
