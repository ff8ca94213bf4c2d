//! The node interface: frames and `now` in, frames out.

use dbc::{Frame, MessageInfo, Network, NodeId};

use crate::time::Instant;

/// Frames a node hands out during one `poll`, each tagged with its network.
///
/// Reused across polls: it never shrinks, so a running system does not allocate.
#[derive(Debug, Default)]
pub struct Outbox {
    frames: Vec<(Network, Frame)>,
}

impl Outbox {
    /// An empty outbox.
    pub fn new() -> Outbox {
        Outbox {
            frames: Vec::with_capacity(32),
        }
    }

    /// Queue a frame for `network`.
    pub fn push(&mut self, network: Network, frame: Frame) {
        self.frames.push((network, frame));
    }

    /// Take every queued frame, oldest first.
    pub fn drain(&mut self) -> impl Iterator<Item = (Network, Frame)> + '_ {
        self.frames.drain(..)
    }

    /// Queued frames.
    pub fn frames(&self) -> &[(Network, Frame)] {
        &self.frames
    }

    /// Number of queued frames.
    pub fn len(&self) -> usize {
        self.frames.len()
    }

    /// True when nothing is queued.
    pub fn is_empty(&self) -> bool {
        self.frames.is_empty()
    }

    /// Drop every queued frame.
    pub fn clear(&mut self) {
        self.frames.clear();
    }
}

/// A sans-IO CAN node: an ECU or the plant.
///
/// The driver (memory bus or SocketCAN loop) calls `handle_frame` for every
/// frame received on a network the node is on, and `poll` no later than
/// `poll_at`. A node never reads a clock: `now` is all it knows of time, and
/// `now` never goes backwards between calls.
pub trait Node {
    /// The DBC node this is, for logs and for the transmitter check.
    fn id(&self) -> NodeId;

    /// The networks the node is attached to.
    fn networks(&self) -> &'static [Network];

    /// A frame arrived on `network` at `now`.
    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame);

    /// Advance to `now`: run due tasks, write frames to `out`.
    fn poll(&mut self, now: Instant, out: &mut Outbox);

    /// When `poll` has work next. After `poll(now)` this must be later than `now`.
    fn poll_at(&self) -> Instant;

    /// True when the DBC assigns `message` to this node (a node standing in
    /// for several DBC nodes, like the plant, says so here).
    fn transmits(&self, message: &MessageInfo) -> bool {
        message.transmitter == self.id()
    }

    /// True when this node takes `message` from the bus: by default when the DBC names it
    /// a receiver of one of its signals. A driver may have the kernel filter out the rest.
    fn receives(&self, message: &MessageInfo) -> bool {
        !message.lockstep_only && message.receivers.contains(&self.id())
    }

    /// Each received message's counts (accepted, lost before an accepted frame,
    /// rejected, timeouts), for the driver's report when the node stops.
    fn input_counters(&mut self) -> Vec<(&'static str, crate::health::RxCounters)> {
        Vec::new()
    }

    /// The node's part of its stop report ([`crate::report`]) as of `now`: each safe state
    /// or fall-back it has (and, for the plant, the scenario's run). By default nothing.
    fn account(&self, now: Instant, report: &mut crate::report::StopReport) {
        let _ = (now, report);
    }

    /// A frame of `message` failed SecOC authentication at `now` before it reached the node
    /// ([`crate::secoc::Secured`]): true when the node counted it as its input's rejection
    /// (an ECU: the health counters, the stop report and the fault memory); by default
    /// false, and the wrapper counts it.
    fn unauthentic(&mut self, now: Instant, message: &'static MessageInfo) -> bool {
        let _ = (now, message);
        false
    }

    /// The node itself, for a harness that reads its state beside the bus (a figure's
    /// values that are not on the wire, e.g. the HCU's pressure targets): an ECU gives
    /// itself, a wrapper what it wraps (none while a scripted crash holds it); by default
    /// none.
    fn as_any(&self) -> Option<&dyn core::any::Any> {
        None
    }
}

impl<N: Node + ?Sized> Node for Box<N> {
    fn id(&self) -> NodeId {
        (**self).id()
    }
    fn networks(&self) -> &'static [Network] {
        (**self).networks()
    }
    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        (**self).handle_frame(now, network, frame);
    }
    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        (**self).poll(now, out);
    }
    fn poll_at(&self) -> Instant {
        (**self).poll_at()
    }
    fn transmits(&self, message: &MessageInfo) -> bool {
        (**self).transmits(message)
    }
    fn receives(&self, message: &MessageInfo) -> bool {
        (**self).receives(message)
    }
    fn input_counters(&mut self) -> Vec<(&'static str, crate::health::RxCounters)> {
        (**self).input_counters()
    }
    fn account(&self, now: Instant, report: &mut crate::report::StopReport) {
        (**self).account(now, report);
    }
    fn unauthentic(&mut self, now: Instant, message: &'static MessageInfo) -> bool {
        (**self).unauthentic(now, message)
    }
    fn as_any(&self) -> Option<&dyn core::any::Any> {
        (**self).as_any()
    }
}
