//! Many nodes on one virtual bus per network, in one process, on virtual time.
//!
//! Deterministic: nodes are polled in the order given, frames sent at the
//! same instant are delivered in CAN arbitration order (lower ID first, then
//! in the order sent), and time jumps from one deadline to the next, so a run
//! is as fast as the nodes' code and gives the same bytes every time.
//! Delivery is instantaneous; a frame reaches every other node on its
//! network, never its sender (as SocketCAN without `CAN_RAW_RECV_OWN_MSGS`).

use std::io::Write;

use dbc::{Frame, Id, Network};

use crate::candump::{FrameSink, Recorder};
use crate::node::{Node, Outbox};
use crate::time::Instant;

/// Rounds of frame exchange allowed at one instant before the run stops.
const MAX_ROUNDS_PER_INSTANT: usize = 64;

/// What stopped a run.
#[derive(Debug)]
pub enum BusError {
    /// Nodes kept answering each other at one instant.
    Livelock {
        /// When.
        at: Instant,
    },
    /// A node's `poll_at` did not move past `now` after `poll`.
    NodeStuck {
        /// Which node (its DBC name).
        node: &'static str,
        /// When.
        at: Instant,
    },
    /// The recorder could not write.
    Record(std::io::Error),
}

impl core::fmt::Display for BusError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            BusError::Livelock { at } => write!(
                f,
                "nodes kept exchanging frames at {at} without time advancing"
            ),
            BusError::NodeStuck { node, at } => write!(
                f,
                "node {node} asked to be polled again at {at} after polling at {at}"
            ),
            BusError::Record(e) => write!(f, "cannot write the bus log: {e}"),
        }
    }
}

impl std::error::Error for BusError {}

/// Traffic counts of a run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct BusStats {
    /// Frames sent.
    pub frames: u64,
    /// Frames whose ID the sender's network does not define, or that the DBC
    /// assigns to another transmitter.
    pub foreign: u64,
}

/// The memory bus.
pub struct MemoryBus {
    now: Instant,
    out: Outbox,
    batch: Vec<(Network, Frame, usize)>,
    recorder: Option<Box<dyn FrameSink>>,
    stats: BusStats,
}

impl core::fmt::Debug for MemoryBus {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("MemoryBus")
            .field("now", &self.now)
            .field("stats", &self.stats)
            .finish()
    }
}

impl Default for MemoryBus {
    fn default() -> Self {
        Self::new()
    }
}

/// Order of frames sent at one instant: CAN arbitration.
pub(crate) fn arbitration_key(id: Id) -> (u32, u8, u32) {
    match id {
        Id::Standard(s) => (u32::from(s.as_raw()), 0, 0),
        // An extended frame's first 11 bits arbitrate first; its SRR/IDE bits lose to a standard frame.
        Id::Extended(e) => (e.as_raw() >> 18, 1, e.as_raw() & 0x3FFFF),
    }
}

impl MemoryBus {
    /// A bus at time zero.
    pub fn new() -> MemoryBus {
        MemoryBus {
            now: Instant::ZERO,
            out: Outbox::new(),
            batch: Vec::with_capacity(64),
            recorder: None,
            stats: BusStats::default(),
        }
    }

    /// Record every frame in `candump -L` format, interfaces named as the DBCs' defaults,
    /// time 0 at [`VIRTUAL_EPOCH_US`](crate::candump::VIRTUAL_EPOCH_US).
    pub fn record_to(&mut self, w: Box<dyn Write>) {
        self.record_with(Box::new(Recorder::new(w, crate::candump::VIRTUAL_EPOCH_US)));
    }

    /// Hand every frame to `sink` (e.g. a [`Batcher`](crate::candump::Batcher) that
    /// formats elsewhere).
    pub fn record_with(&mut self, sink: Box<dyn FrameSink>) {
        self.recorder = Some(sink);
    }

    /// Flush the recorder, if any.
    pub fn finish(&mut self) -> Result<(), BusError> {
        if let Some(mut r) = self.recorder.take() {
            r.finish().map_err(BusError::Record)?;
        }
        Ok(())
    }

    /// The bus's time.
    pub fn now(&self) -> Instant {
        self.now
    }

    /// Traffic counts so far.
    pub fn stats(&self) -> BusStats {
        self.stats
    }

    /// Run `nodes` until `end` (inclusive). The caller keeps the nodes and can
    /// inspect them between runs.
    pub fn run_until(&mut self, nodes: &mut [&mut dyn Node], end: Instant) -> Result<(), BusError> {
        loop {
            let Some(t) = nodes.iter().map(|n| n.poll_at()).min() else {
                self.now = end;
                return Ok(());
            };
            if t > end {
                self.now = self.now.max(end);
                return Ok(());
            }
            self.now = self.now.max(t);
            self.settle(nodes)?;
        }
    }

    /// Poll every due node at `now` and deliver their frames until nobody has more.
    fn settle(&mut self, nodes: &mut [&mut dyn Node]) -> Result<(), BusError> {
        let now = self.now;
        // Every log line of the nodes at this instant says when it is (virtual time).
        crate::logtime::set(now);
        for _ in 0..MAX_ROUNDS_PER_INSTANT {
            for (i, n) in nodes.iter_mut().enumerate() {
                if n.poll_at() <= now {
                    n.poll(now, &mut self.out);
                    if n.poll_at() <= now && self.out.is_empty() {
                        return Err(BusError::NodeStuck {
                            node: n.id().name(),
                            at: now,
                        });
                    }
                    for (net, f) in self.out.drain() {
                        self.batch.push((net, f, i));
                    }
                }
            }
            if self.batch.is_empty() {
                return Ok(());
            }
            self.batch.sort_by_key(|(_, f, _)| arbitration_key(f.id()));
            let mut batch = std::mem::take(&mut self.batch);
            for (net, f, src) in batch.drain(..) {
                self.stats.frames += 1;
                match dbc::lookup(net, f.id()) {
                    Some(m) if nodes[src].transmits(m) => {}
                    _ => self.stats.foreign += 1,
                }
                if let Some(r) = &mut self.recorder {
                    r.record(now, net, &f).map_err(BusError::Record)?;
                }
                for (j, n) in nodes.iter_mut().enumerate() {
                    if j != src && n.networks().contains(&net) {
                        n.handle_frame(now, net, &f);
                    }
                }
            }
            self.batch = batch;
        }
        Err(BusError::Livelock { at: now })
    }
}
