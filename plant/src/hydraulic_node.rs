//! The hydraulic unit as a node on the hardware I/O network (DBC node HU).
//!
//! It takes the HCU's valve-drive frames and sends the pressure sensors'
//! readings. When valve-drive frames stop arriving (or fail their E2E
//! check) for three cycle times, it de-energises every valve by itself: the
//! hardware fail-safe, in which the master cylinder brakes the car
//! ([`crate::valve_drive`], shared with the car's plant).

use dbc::io::{HuStatus, HuWheelPressure};
use dbc::{Frame, MessageInfo, Network, NodeId};
use runtime::{Instant, Node, Outbox, Tx};

use crate::hydraulics::{HydraulicParams, HydraulicUnit, NonFinite};

/// One recorded sample of the hydraulic unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Time, µs.
    pub t_us: u64,
    /// True wheel-cylinder pressures (FL, FR, RL, RR), Pa.
    pub wheel_pa: [f64; 4],
    /// Master-cylinder pressure, Pa.
    pub master_pa: f64,
}

/// The HU node.
#[derive(Debug)]
pub struct HydraulicNode {
    unit: HydraulicUnit,
    drive: crate::valve_drive::ValveDrive,
    pressure_tx: Tx<HuWheelPressure>,
    status_tx: Tx<HuStatus>,
    error: Option<NonFinite>,
    trace: Vec<Sample>,
    trace_every_us: u64,
    trace_next_us: u64,
}

const NETWORKS: &[Network] = &[Network::Io];

impl HydraulicNode {
    /// A de-energised unit at rest; `trace_every_us` > 0 records a [`Sample`]
    /// that often, with room reserved for `trace_capacity` samples.
    pub fn new(
        start: Instant,
        params: HydraulicParams,
        trace_every_us: u64,
        trace_capacity: usize,
    ) -> HydraulicNode {
        HydraulicNode {
            unit: HydraulicUnit::new(params),
            drive: crate::valve_drive::ValveDrive::new(start),
            pressure_tx: Tx::new(start),
            status_tx: Tx::new(start),
            error: None,
            trace: Vec::with_capacity(if trace_every_us > 0 {
                trace_capacity
            } else {
                0
            }),
            trace_every_us,
            trace_next_us: 0,
        }
    }

    /// The hydraulic unit.
    pub fn unit(&self) -> &HydraulicUnit {
        &self.unit
    }

    /// The driver's force on the pedal, N.
    pub fn set_pedal_force(&mut self, force_n: f64) {
        self.unit.set_pedal_force(force_n);
    }

    /// True while the valves are de-energised because no valid valve drive arrives.
    pub fn in_failsafe(&self) -> bool {
        self.drive.in_failsafe()
    }

    /// The error that stopped the integration, if any.
    pub fn error(&self) -> Option<NonFinite> {
        self.error
    }

    /// Recorded samples.
    pub fn trace(&self) -> &[Sample] {
        &self.trace
    }

    fn advance(&mut self, now: Instant) {
        if self.error.is_some() {
            return;
        }
        let target = now.as_micros();
        while self.unit.now_us() + self.unit.step_us() <= target {
            if let Err(e) = self.unit.step() {
                tracing::error!(node = "HU", "{e}");
                self.error = Some(e);
                return;
            }
            let t = self.unit.now_us();
            if self.trace_every_us > 0 && t >= self.trace_next_us {
                self.trace_next_us = t + self.trace_every_us;
                self.trace.push(Sample {
                    t_us: t,
                    wheel_pa: self.unit.wheel_pressures_pa(),
                    master_pa: self.unit.master_pa(),
                });
            }
        }
    }

    fn refresh(&mut self, now: Instant) {
        self.drive.update("HU", now);
        let c = self.drive.commands();
        if c != *self.unit.commands() {
            self.unit.apply(&c);
        }
    }
}

impl Node for HydraulicNode {
    fn id(&self) -> NodeId {
        NodeId::Hu
    }

    fn networks(&self) -> &'static [Network] {
        NETWORKS
    }

    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        if network != Network::Io {
            return;
        }
        self.advance(now);
        if self.drive.offer(now, frame) {
            self.refresh(now);
        }
    }

    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        self.advance(now);
        self.refresh(now);
        if self.pressure_tx.due(now) {
            let s = self.unit.sensors_pa();
            let mut m = HuWheelPressure::default();
            m.set_pressure_per_wheel_mpa(core::array::from_fn(|k| s[k] * 1e-6));
            let m = m.saturating();
            let _ = self.pressure_tx.send(&m, out);
        }
        if self.status_tx.due(now) {
            let s = self.unit.sensors_pa();
            let m = HuStatus {
                master_cyl_pressure_mpa: s[4] * 1e-6,
                pump_speed_rpm: self.unit.pump_rpm().round(),
                accumulator_volume_cm3: self.unit.accumulator_m3() * 1e6,
                simulator_travel_mm: self.unit.simulator_travel_m() * 1e3,
            }
            .saturating();
            let _ = self.status_tx.send(&m, out);
        }
    }

    fn poll_at(&self) -> Instant {
        self.pressure_tx.poll_at().min(self.status_tx.poll_at())
    }

    fn transmits(&self, message: &MessageInfo) -> bool {
        message.transmitter == NodeId::Hu
    }
}
