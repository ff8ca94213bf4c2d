//! The hydraulic unit's side of the valve drive: the HCU's two valve-drive
//! messages (`HCU_ValveDriveFront`, `HCU_ValveDriveRear`), checked like every
//! received message ([`runtime::Rx`]: E2E, range, timeout), and the hardware
//! fail-safe: unless both are valid, every valve and the pump are de-energised
//! ([`Commands::DEENERGISED`]: inlets open, outlets shut, the isolation valves
//! open, the simulator valve shut, so the master cylinder brakes the car).
//! The car's plant (`world`) and the §3.6 bench's unit (`hydraulic_node`) both
//! take their commands from here.

use dbc::io::{hcu_valve_drive_front as f, hcu_valve_drive_rear as r};
use dbc::io::{HcuValveDriveFront, HcuValveDriveRear};
use dbc::Frame;
use runtime::health::{Health, RxEvent};
use runtime::{Instant, Rx};

use crate::hydraulics::Commands;

impl Commands {
    /// The commands the two valve-drive messages carry.
    pub fn from_drive(a: &HcuValveDriveFront, b: &HcuValveDriveRear) -> Commands {
        Commands {
            front_enabled: a.drive_enable == f::DriveEnable::Enabled,
            rear_enabled: b.drive_enable == r::DriveEnable::Enabled,
            inlet_duty: [
                a.inlet_duty_fl_pct / 100.0,
                a.inlet_duty_fr_pct / 100.0,
                b.inlet_duty_rl_pct / 100.0,
                b.inlet_duty_rr_pct / 100.0,
            ],
            outlet_duty: [
                a.outlet_duty_fl_pct / 100.0,
                a.outlet_duty_fr_pct / 100.0,
                b.outlet_duty_rl_pct / 100.0,
                b.outlet_duty_rr_pct / 100.0,
            ],
            valve1: b.mode_valve1 == r::ModeValve1::Energised,
            valve2: a.mode_valve2 == f::ModeValve2::Energised,
            valve3: b.mode_valve3 == r::ModeValve3::Energised,
            pump: b.pump_cmd == r::PumpCmd::On,
            pwm_hz: a.pwm_freq_hz,
        }
    }
}

/// The valve drive as the hydraulic unit receives it.
#[derive(Clone, Debug)]
pub struct ValveDrive {
    front: Rx<HcuValveDriveFront>,
    rear: Rx<HcuValveDriveRear>,
}

impl ValveDrive {
    /// Expecting both messages from `start` on (they time out from there).
    pub fn new(start: Instant) -> ValveDrive {
        ValveDrive {
            front: Rx::new(start),
            rear: Rx::new(start),
        }
    }

    /// Take a frame of either message; false when it is neither.
    pub fn offer(&mut self, now: Instant, frame: &Frame) -> bool {
        self.front.offer(now, frame) || self.rear.offer(now, frame)
    }

    /// Re-evaluate both at `now`, logging each change once as `node`'s.
    pub fn update(&mut self, node: &'static str, now: Instant) {
        runtime::health::update_each(self.inputs(), now, |h, e| match e {
            RxEvent::TimedOut { .. } => tracing::warn!(
                node,
                input = h.info().name,
                "valve drive lost: hardware fail-safe applies (valves de-energised)"
            ),
            RxEvent::BecameValid => {
                tracing::info!(node, input = h.info().name, "valve drive valid")
            }
        });
    }

    /// What the valves do now: the HCU's drive while both messages are valid, else the
    /// hardware fail-safe.
    pub fn commands(&self) -> Commands {
        match (self.front.get(), self.rear.get()) {
            (Some(a), Some(b)) => Commands::from_drive(a, b),
            _ => Commands::DEENERGISED,
        }
    }

    /// True while the fail-safe applies.
    pub fn in_failsafe(&self) -> bool {
        self.front.get().is_none() || self.rear.get().is_none()
    }

    /// Both messages' health, for the node's reports.
    pub fn inputs(&mut self) -> [&mut dyn Health; 2] {
        [&mut self.front, &mut self.rear]
    }

    /// Both messages' health, read only.
    pub fn health(&self) -> [&dyn Health; 2] {
        [&self.front, &self.rear]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dbc::CanMessage;

    fn front(counter: u8, duty: f64) -> Frame {
        HcuValveDriveFront {
            drive_enable: f::DriveEnable::Enabled,
            inlet_duty_fl_pct: duty,
            inlet_duty_fr_pct: 10.0,
            outlet_duty_fl_pct: 20.0,
            outlet_duty_fr_pct: 30.0,
            mode_valve2: f::ModeValve2::Energised,
            pwm_freq_hz: 60.0,
        }
        .to_frame(counter)
        .expect("encodes")
    }

    fn rear(counter: u8) -> Frame {
        HcuValveDriveRear {
            drive_enable: r::DriveEnable::Enabled,
            inlet_duty_rl_pct: 40.0,
            inlet_duty_rr_pct: 50.0,
            outlet_duty_rl_pct: 60.0,
            outlet_duty_rr_pct: 70.0,
            mode_valve1: r::ModeValve1::Energised,
            mode_valve3: r::ModeValve3::Energised,
            pump_cmd: r::PumpCmd::On,
            ..HcuValveDriveRear::default()
        }
        .to_frame(counter)
        .expect("encodes")
    }

    #[test]
    fn the_drive_as_commanded_while_both_messages_are_valid() {
        let mut d = ValveDrive::new(Instant::ZERO);
        assert_eq!(d.commands(), Commands::DEENERGISED, "nothing heard yet");
        assert!(d.in_failsafe());
        for k in 0..2u8 {
            let t = Instant::from_millis(5 * u64::from(k));
            assert!(d.offer(t, &front(k, 80.0)));
            assert!(d.offer(t, &rear(k)));
        }
        d.update("HU", Instant::from_millis(6));
        assert!(!d.in_failsafe());
        let c = d.commands();
        assert!(c.front_enabled && c.rear_enabled && c.valve1 && c.valve2 && c.valve3 && c.pump);
        assert_eq!(c.inlet_duty, [0.8, 0.1, 0.4, 0.5]);
        assert_eq!(c.outlet_duty, [0.2, 0.3, 0.6, 0.7]);
        assert_eq!(c.pwm_hz, 60.0);
        // Neither message takes a foreign frame.
        let other = Frame::new(dbc::vehicle::SnsPedal::INFO.can_id(), &[0; 4]).expect("frame");
        assert!(!d.offer(Instant::from_millis(6), &other));
    }

    #[test]
    fn either_message_lost_is_the_hardware_fail_safe() {
        for lose_front in [true, false] {
            let mut d = ValveDrive::new(Instant::ZERO);
            for k in 0..2u8 {
                let t = Instant::from_millis(5 * u64::from(k));
                d.offer(t, &front(k, 80.0));
                d.offer(t, &rear(k));
            }
            d.update("HU", Instant::from_millis(6));
            assert!(!d.in_failsafe());
            // One of them goes on, the other stops: 3 cycles (15 ms) later, the fail-safe.
            for k in 2..8u8 {
                let t = Instant::from_millis(5 * u64::from(k));
                if lose_front {
                    d.offer(t, &rear(k));
                } else {
                    d.offer(t, &front(k, 80.0));
                }
                d.update("HU", t);
            }
            assert!(d.in_failsafe(), "lose front: {lose_front}");
            assert_eq!(d.commands(), Commands::DEENERGISED);
            assert_eq!(
                d.health()
                    .iter()
                    .map(|h| h.counters().timeouts)
                    .sum::<u64>(),
                1
            );
        }
    }

    #[test]
    fn de_energised_is_what_the_master_cylinder_needs() {
        let c = Commands::DEENERGISED;
        assert!(
            !c.front_enabled && !c.rear_enabled && !c.valve1 && !c.valve2 && !c.valve3 && !c.pump
        );
        assert_eq!((c.inlet_duty, c.outlet_duty), ([0.0; 4], [0.0; 4]));
    }
}
