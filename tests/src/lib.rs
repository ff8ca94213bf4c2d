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
}
