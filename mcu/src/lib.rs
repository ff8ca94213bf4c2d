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
//! Safe state (documented in the README): inverters disabled, zero torque,
//! no regenerative torque offered (`McuState` Fault, `RegenLimitReason`
//! Fault). Until the regeneration limits land, the MCU stays in it.

use dbc::io::{mcu_inverter_cmd, InvSpeed, InvStatus, McuInverterCmd};
use dbc::vehicle::{
    mcu_regen_avail, mcu_status, BcuStatus, McuMotorSpeed, McuRegenAvail, McuStatus, SnsSpeed,
    VcuMotorCmd,
};
use dbc::{Frame, Network, NodeId};
use runtime::health::{Health, RxEvent};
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
}

const NETWORKS: &[Network] = &[Network::Vehicle, Network::Io];

impl Mcu {
    /// An MCU starting at `start`.
    pub fn new(start: Instant) -> Mcu {
        Mcu {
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
        for h in self.inputs() {
            match h.update(now) {
                Some(RxEvent::TimedOut { never_received }) => tracing::warn!(
                    node = "MCU",
                    input = h.info().name,
                    "input {}",
                    if never_received {
                        "missing: never received"
                    } else {
                        "stale: timed out"
                    }
                ),
                Some(RxEvent::BecameValid) => {
                    tracing::info!(node = "MCU", input = h.info().name, "input valid")
                }
                None => {}
            }
        }
        if self.inverter_tx.due(now) {
            let _ = self.inverter_tx.send(&Self::safe_inverter_cmd(), out);
        }
        if self.status_tx.due(now) {
            if let Some(inv) = self.inv_status.get() {
                let m = McuStatus {
                    mcu_state: mcu_status::McuState::Fault,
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
            let m = McuRegenAvail {
                regen_limit_reason: mcu_regen_avail::RegenLimitReason::Fault,
                front_regen_trq_max_nm: 0.0,
                rear_regen_trq_max_nm: 0.0,
            };
            let _ = self.regen_tx.send(&m, out);
        }
        if self.speed_tx.due(now) {
            if let Some(s) = self.inv_speed.get() {
                let cap = |v: f64| v.round().clamp(-15_000.0, 15_000.0);
                let m = McuMotorSpeed {
                    front_motor_speed_rpm: cap(s.front_motor_speed_rpm),
                    rear_motor_speed_rpm: cap(s.rear_motor_speed_rpm),
                };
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
}
