//! Helpers for the system tests in `tests/tests/`.

use dbc::{CanMessage, Frame, Network};
use runtime::{Instant, Node, Outbox};

/// A node that records every frame it receives, with the time, and sends nothing.
#[derive(Debug, Default)]
pub struct Probe {
    /// Received frames.
    pub frames: Vec<(Instant, Network, Frame)>,
}

impl Probe {
    /// Frames of one message, decoded, with arrival times.
    pub fn decoded<M: CanMessage>(&self) -> Vec<(Instant, M)> {
        self.frames
            .iter()
            .filter(|(_, n, f)| *n == M::INFO.network && f.id() == M::INFO.can_id())
            .filter_map(|(t, _, f)| M::decode(f.data()).ok().map(|m| (*t, m)))
            .collect()
    }

    /// Arrival times of one message.
    pub fn times_of(&self, info: &dbc::MessageInfo) -> Vec<Instant> {
        self.frames
            .iter()
            .filter(|(_, n, f)| *n == info.network && f.id() == info.can_id())
            .map(|(t, _, _)| *t)
            .collect()
    }
}

impl Node for Probe {
    fn id(&self) -> dbc::NodeId {
        // The probe sends nothing, so the name only appears in logs.
        dbc::NodeId::Vcu
    }
    fn networks(&self) -> &'static [Network] {
        Network::ALL
    }
    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        self.frames.push((now, network, *frame));
    }
    fn poll(&mut self, _now: Instant, _out: &mut Outbox) {}
    fn poll_at(&self) -> Instant {
        Instant::from_micros(u64::MAX)
    }
    fn as_any(&self) -> Option<&dyn core::any::Any> {
        Some(self)
    }
}

/// The [`Probe`] a car was given as its tap `k`, read while the car runs.
pub fn probe_of<'a>(car: &'a rig::scenario::Car<'_>, k: usize) -> &'a Probe {
    car.tap(k)
        .and_then(Node::as_any)
        .and_then(|a| a.downcast_ref::<Probe>())
        .expect("a probe at that tap")
}

/// A bus log to read after the run.
pub use runtime::candump::MemoryLog as Shared;

/// xorshift64*, seeded: random but reproducible test input.
#[derive(Clone, Debug)]
pub struct Rng(pub u64);

impl Rng {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }

    /// A number in `0..n` (0 when `n` is 0).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n.max(1) as u64) as usize
    }
}

/// A scenario's car (with another initial SOC if given) and its longest run, ms.
pub fn car(s: &rig::scenario::Scenario, soc: Option<f64>) -> (plant::world::World, u64) {
    let rig::scenario::Kind::Vehicle {
        initial,
        road,
        driver,
        max_time_s,
        params,
        ..
    } = &s.kind
    else {
        panic!("{}: not a car scenario", s.name)
    };
    let mut init = *initial;
    if let Some(soc) = soc {
        init.soc = soc;
    }
    let world = plant::world::World::new(
        Instant::ZERO,
        **params,
        init,
        *road,
        driver.clone(),
        0,
        *max_time_s,
    );
    (world, (*max_time_s * 1000.0) as u64)
}

/// The largest wheel deceleration (R dω/dt between 10 ms samples) from 50 ms before to
/// 300 ms after the motors start handing over (their torque first below 0.9 of its largest
/// after 1 s), m/s²: the jolt of a handover (`tests/tests/handover.rs`).
pub fn wheel_decel_at_the_change(o: &rig::scenario::Output) -> f64 {
    let motors = |x: &plant::world::WorldSample| x.motor_nm[0].abs() + x.motor_nm[1].abs();
    let most = o
        .trace
        .iter()
        .filter(|x| x.t_s > 0.9)
        .map(motors)
        .fold(0.0, f64::max);
    let change = o
        .trace
        .iter()
        .find(|x| x.t_s > 1.0 && motors(x) < 0.9 * most)
        .expect("the motors hand over")
        .t_s;
    let r = plant::world::PlantParams::paper().car.wheel.radius_m;
    o.trace
        .windows(2)
        .filter(|w| (change - 0.05..=change + 0.3).contains(&w[1].t_s))
        .flat_map(|w| {
            (0..4).map(move |k| {
                -(w[1].omega_radps[k] - w[0].omega_radps[k]) * r / (w[1].t_s - w[0].t_s)
            })
        })
        .fold(0.0, f64::max)
}
