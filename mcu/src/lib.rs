//! The motor control unit (MCU), as a sans-IO node.
//!
//! Paper Figure 1: the MCU takes the VCU's torque targets for the front motor
//! (behind the CVT) and the rear motor (behind its reducer), commands the two
//! inverters on the hardware I/O network, and reports actual torques, motor
//! speeds and the regenerative torque available to the VCU.
//!
//! Architecture invariants:
//! - No IO and no clock: [`Mcu`] is driven through [`runtime::Node`].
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
use dbc::{Frame, Network, NodeId};
use runtime::health::Health;
use runtime::{Instant, Node, Outbox, Rx, Tx};

/// The MCU node.
#[derive(Debug)]
pub struct Mcu {
    vcu_cmd: Rx<VcuMotorCmd>,
    battery: Rx<BcuStatus>,
    speed: Rx<SnsSpeed>,
    inv_status: Rx<InvStatus>,
    inv_speed: Rx<InvSpeed>,
    status_tx: Tx<McuStatus>,
    regen_tx: Tx<McuRegenAvail>,
    speed_tx: Tx<McuMotorSpeed>,
    inverter_tx: Tx<McuInverterCmd>,
    unknown: u64,
    params: limits::McuParams,
    command_nm: [f64; 2],
    available: Option<limits::Available>,
    last_poll: Option<Instant>,
    /// The safe state `McuState` Fault (no valid inverter feedback: torque 0).
    fault: runtime::report::Episodes,
    /// No valid `VCU_MotorCmd`: no regenerative torque (the VCU's command lost).
    no_command: runtime::report::Episodes,
}

const NETWORKS: &[Network] = &[Network::Vehicle, Network::Io];

impl Mcu {
    /// An MCU with the default calibration, starting at `start`.
    pub fn new(start: Instant) -> Mcu {
        Mcu::with_params(start, limits::McuParams::default())
    }

    /// An MCU with calibration `params`.
    pub fn with_params(start: Instant, params: limits::McuParams) -> Mcu {
        Mcu {
            params,
            command_nm: [0.0; 2],
            available: None,
            last_poll: None,
            fault: Default::default(),
            no_command: Default::default(),
            vcu_cmd: Rx::new(start),
            battery: Rx::new(start),
            speed: Rx::new(start),
            inv_status: Rx::new(start),
            inv_speed: Rx::new(start),
            status_tx: Tx::new(start),
            regen_tx: Tx::new(start),
            speed_tx: Tx::new(start),
            inverter_tx: Tx::new(start),
            unknown: 0,
        }
    }

    fn inputs(&mut self) -> [&mut dyn Health; 5] {
        [
            &mut self.vcu_cmd,
            &mut self.battery,
            &mut self.speed,
            &mut self.inv_status,
            &mut self.inv_speed,
        ]
    }

    /// Frames rejected by any input (DLC, E2E, range).
    pub fn rejected(&mut self) -> u64 {
        self.inputs().iter().map(|h| h.counters().rejected()).sum()
    }

    /// Frames with IDs no DBC defines.
    pub fn unknown(&self) -> u64 {
        self.unknown
    }

    /// The torque commands sent to the inverters (front, rear), N·m.
    pub fn command_nm(&self) -> [f64; 2] {
        self.command_nm
    }

    /// One control step: limits, then the inverter command.
    fn control(&mut self, dt: f64) -> McuInverterCmd {
        let (Some(_inv), Some(speed)) = (self.inv_status.get(), self.inv_speed.get()) else {
            self.available = None;
            self.command_nm = [0.0; 2];
            return Self::safe_inverter_cmd();
        };
        let rpm = core::f64::consts::PI / 30.0;
        let omega = [
            speed.front_motor_speed_rpm * rpm,
            speed.rear_motor_speed_rpm * rpm,
        ];
        let v_kmh = self.speed.get().map_or(0.0, |s| s.vehicle_speed_kmh);
        let charge = self.battery.get().and_then(|b| {
            (b.charge_allowed == dbc::vehicle::bcu_status::ChargeAllowed::Allowed)
                .then_some(b.charge_power_limit_kw * 1000.0)
        });
        let avail = limits::available(&self.params, omega, v_kmh, charge);
        self.available = Some(avail);
        let p = &self.params;
        let target = match self.vcu_cmd.get() {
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
            inverter_enable: if target != [0.0, 0.0] || self.vcu_cmd.get().is_some() {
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

impl Node for Mcu {
    fn id(&self) -> NodeId {
        NodeId::Mcu
    }

    fn networks(&self) -> &'static [Network] {
        NETWORKS
    }

    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        let taken = match network {
            Network::Vehicle => {
                self.vcu_cmd.offer(now, frame)
                    || self.battery.offer(now, frame)
                    || self.speed.offer(now, frame)
            }
            Network::Io => self.inv_status.offer(now, frame) || self.inv_speed.offer(now, frame),
        };
        if !taken && dbc::lookup(network, frame.id()).is_none() {
            self.unknown += 1;
        }
    }

    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        runtime::health::update_all("MCU", self.inputs(), now);
        let dt = self
            .last_poll
            .map_or(0.01, |t| now.saturating_since(t).as_secs_f64());
        self.last_poll = Some(now);
        if self.inverter_tx.due(now) {
            let cmd = self.control(dt);
            self.fault.set(now, self.available.is_none());
            self.no_command.set(now, self.vcu_cmd.get().is_none());
            let _ = self.inverter_tx.send(&cmd, out);
        }
        if self.status_tx.due(now) {
            if let Some(inv) = self.inv_status.get() {
                let limited = self.vcu_cmd.get().is_some_and(|c| {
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
                    vcu_cmd_valid: if self.vcu_cmd.get().is_some() {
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
            if let Some(s) = self.inv_speed.get() {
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

    fn input_counters(&mut self) -> Vec<(&'static str, runtime::RxCounters)> {
        self.inputs()
            .iter()
            .map(|h| (h.info().name, *h.counters()))
            .collect()
    }

    fn account(&self, now: Instant, report: &mut runtime::report::StopReport) {
        use runtime::report::FallbackReport;
        report.fallbacks.extend([
            FallbackReport::new("McuState Fault", &self.fault, now),
            FallbackReport::new("no valid VCU_MotorCmd (torque 0)", &self.no_command, now),
        ]);
    }
}
