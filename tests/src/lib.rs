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

/// A `Write` into a shared buffer (a bus log to read after the run).
#[derive(Clone, Debug, Default)]
pub struct Shared(pub std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

impl Shared {
    /// Everything written so far, as text.
    pub fn text(&self) -> String {
        self.0
            .lock()
            .map(|b| String::from_utf8_lossy(&b).into_owned())
            .unwrap_or_default()
    }
}

impl std::io::Write for Shared {
    fn write(&mut self, b: &[u8]) -> std::io::Result<usize> {
        self.0
            .lock()
            .map_err(|_| std::io::Error::other("poisoned"))?
            .extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> std::io::Result<()> {
        Ok(())
    }
}
