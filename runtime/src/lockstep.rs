//! The lockstep clock: nodes in separate processes on a real bus, on virtual
//! time, giving the same bytes as the [`MemoryBus`](crate::MemoryBus).
//!
//! The plant is the time master ([`Master`]); every ECU is a [`Follower`].
//! Time advances in ticks of `SIM_Sync`'s cycle time (the DBC's; every cycle
//! time is a whole multiple of it). One tick T:
//!
//! 1. the master has every frame of tick T-1 (each follower's `*_Tick` Done
//!    acknowledgement says how many it sent per network), hands them to its
//!    node in arbitration order with `now` = T-1, and sends `SIM_Sync(T)` with
//!    the number of acknowledgements and of its own frames of T-1;
//! 2. the master polls its node at T (if due) and sends its frames;
//! 3. each follower, on `SIM_Sync(T)`, waits until it holds every frame of
//!    T-1 that the acknowledgements and the SYNC announce, hands them to its
//!    node in arbitration order with `now` = T-1, polls the node at T (if due),
//!    sends its frames and then its acknowledgement of T.
//!
//! That is exactly what the memory bus does at each instant: every due node
//! polls with what was sent before, then every frame of the instant is
//! delivered in arbitration order. Frames are told apart by tick through
//! counts, not arrival order: SocketCAN keeps one sender's frames on one
//! interface in order (first in, first out), and that is all this relies on.
//! Frames that no DBC assigns, or that claim to be one's own, are handed over
//! at the next tick as they came (a lockstep run needs a clean bus; the
//! hostile-bus tests run in real time).
//!
//! The state machines are sans-IO: frames and the wall-clock time (for the
//! start and answer timeouts, and the Ready beacon) go in, frames come out.

use std::collections::VecDeque;

use dbc::{CanMessage, Frame, MessageInfo, Network, NodeId, ALL_MESSAGES};

use crate::membus::arbitration_key;
use crate::node::{Node, Outbox};
use crate::time::{Duration, Instant};

mod master;
pub use master::*;

/// The SYNC message (`SIM_Sync`).
pub fn sync_message() -> &'static MessageInfo {
    <dbc::vehicle::SimSync as CanMessage>::INFO
}

/// The tick period: `SIM_Sync`'s cycle time.
pub fn tick_period() -> Duration {
    Duration::from_micros(sync_message().cycle_time_us())
}

/// A node's lockstep acknowledgement (`VCU_Tick`, ...), if it can be a follower.
pub fn ack_message(node: NodeId) -> Option<&'static MessageInfo> {
    ALL_MESSAGES
        .iter()
        .copied()
        .find(|m| m.lockstep_only && m.transmitter == node && m.id != sync_message().id)
}

/// The party (process) that sends a DBC node's frames: a follower ECU, or the master
/// (`SIM`) for every node the plant stands in for.
fn party_of(transmitter: NodeId) -> NodeId {
    if ack_message(transmitter).is_some() {
        transmitter
    } else {
        sync_message().transmitter
    }
}

/// Time of tick `t`, counted from `origin`.
fn tick_time(origin: u32, t: u32) -> Instant {
    Instant::from_micros(u64::from(t.saturating_sub(origin)) * tick_period().as_micros())
}

/// The wall-clock interval of the Ready beacon before a follower joins.
pub const READY_EVERY: Duration = Duration::from_millis(100);

/// The content of a clock message (`SIM_Sync` or an acknowledgement).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Clock {
    /// Tick.
    pub tick: u32,
    /// `SIM_Sync`: End. Acknowledgement: Done (else Ready).
    pub flag: bool,
    /// `SIM_Sync` only: acknowledgements of the previous tick.
    pub acks: u8,
    /// Frames sent per network, in [`Network::ALL`] order.
    pub frames: [u8; 2],
}

fn frames_signal(net: Network) -> &'static str {
    match net {
        Network::Vehicle => "FramesVehicle",
        Network::Io => "FramesIo",
    }
}

fn net_index(net: Network) -> usize {
    Network::ALL.iter().position(|&n| n == net).unwrap_or(0)
}

impl Clock {
    /// Encode as `info` (a clock message), or `None` when `info` is not one.
    pub fn encode(&self, info: &'static MessageInfo) -> Option<Frame> {
        let mut data = [0u8; 8];
        let mut put = |name: &str, raw: i64| -> Option<()> {
            let s = info.signal(name)?;
            s.raw_is_valid(raw).then(|| s.insert_raw(&mut data, raw))
        };
        put("Tick", i64::from(self.tick))?;
        put("State", i64::from(self.flag))?;
        if info.id == sync_message().id {
            put("Acks", i64::from(self.acks))?;
        }
        for &net in Network::ALL {
            put(frames_signal(net), i64::from(self.frames[net_index(net)]))?;
        }
        Frame::new(info.can_id(), &data[..usize::from(info.dlc)])
    }

    /// Decode a clock message.
    pub fn decode(info: &'static MessageInfo, frame: &Frame) -> Option<Clock> {
        if frame.len() != usize::from(info.dlc) {
            return None;
        }
        let get = |name: &str| -> Option<i64> {
            let s = info.signal(name)?;
            let raw = s.extract_raw(frame.data());
            s.raw_is_valid(raw).then_some(raw)
        };
        let mut c = Clock {
            tick: u32::try_from(get("Tick")?).ok()?,
            flag: get("State")? == 1,
            acks: 0,
            frames: [0; 2],
        };
        if info.id == sync_message().id {
            c.acks = u8::try_from(get("Acks")?).ok()?;
        }
        for &net in Network::ALL {
            c.frames[net_index(net)] = u8::try_from(get(frames_signal(net))?).ok()?;
        }
        Some(c)
    }
}

/// Frames of one sender on one network, in the order they came.
#[derive(Debug)]
struct Lane {
    party: NodeId,
    net: Network,
    frames: VecDeque<Frame>,
    /// Frames announced for ticks already due and not yet handed over.
    owed: usize,
}

/// What a receiver holds: frames by sender and network, the announcements of how many
/// each sent per tick, and stray frames.
#[derive(Debug)]
struct Inbox {
    me: NodeId,
    networks: &'static [Network],
    lanes: Vec<Lane>,
    /// (sender, tick, frames per network) not yet applied.
    announced: Vec<(NodeId, u32, [u8; 2])>,
    stray: Vec<(Network, Frame)>,
    batch: Vec<(Network, Frame)>,
}

/// What an incoming frame was.
enum Incoming {
    Sync(Clock),
    Ack(NodeId, Clock),
    Data,
}

impl Inbox {
    fn new(me: NodeId, networks: &'static [Network]) -> Inbox {
        Inbox {
            me,
            networks,
            lanes: Vec::new(),
            announced: Vec::new(),
            stray: Vec::new(),
            batch: Vec::with_capacity(64),
        }
    }

    /// Sort a frame in; clock messages are returned, not kept.
    fn take(&mut self, net: Network, frame: &Frame) -> Incoming {
        let Some(m) = dbc::lookup(net, frame.id()) else {
            self.stray.push((net, *frame));
            return Incoming::Data;
        };
        if m.lockstep_only {
            return match Clock::decode(m, frame) {
                Some(c) if m.id == sync_message().id => Incoming::Sync(c),
                Some(c) if m.transmitter != self.me => Incoming::Ack(m.transmitter, c),
                _ => Incoming::Data,
            };
        }
        // A tester is no party of the clock: its requests are handed on at the next release.
        let party = party_of(m.transmitter);
        if m.diag == Some(dbc::DiagRole::Request)
            || party == self.me
            || !self.networks.contains(&net)
        {
            self.stray.push((net, *frame));
            return Incoming::Data;
        }
        self.lane(party, net).frames.push_back(*frame);
        Incoming::Data
    }

    fn lane(&mut self, party: NodeId, net: Network) -> &mut Lane {
        let i = match self
            .lanes
            .iter()
            .position(|l| l.party == party && l.net == net)
        {
            Some(i) => i,
            None => {
                self.lanes.push(Lane {
                    party,
                    net,
                    frames: VecDeque::with_capacity(16),
                    owed: 0,
                });
                self.lanes.len() - 1
            }
        };
        &mut self.lanes[i]
    }

    fn announce(&mut self, party: NodeId, tick: u32, frames: [u8; 2]) {
        if party != self.me {
            self.announced.push((party, tick, frames));
        }
    }

    /// Count every announcement of ticks up to `tick` as owed.
    fn apply_through(&mut self, tick: u32) {
        let mut i = 0;
        while i < self.announced.len() {
            let (party, t, frames) = self.announced[i];
            if t <= tick {
                self.announced.swap_remove(i);
                for &net in self.networks {
                    let n = usize::from(frames[net_index(net)]);
                    if n > 0 {
                        self.lane(party, net).owed += n;
                    }
                }
            } else {
                i += 1;
            }
        }
    }

    /// True when every owed frame has come.
    fn complete(&self) -> bool {
        self.lanes.iter().all(|l| l.frames.len() >= l.owed)
    }

    /// Lanes still short of frames: (sender, network, missing).
    fn short(&self) -> impl Iterator<Item = (NodeId, Network, usize)> + '_ {
        self.lanes
            .iter()
            .filter(|l| l.frames.len() < l.owed)
            .map(|l| (l.party, l.net, l.owed - l.frames.len()))
    }

    /// Hand the owed frames (and the strays) to `node` at `now`, in arbitration order.
    fn deliver<N: Node + ?Sized>(&mut self, node: &mut N, now: Instant) {
        self.batch.append(&mut self.stray);
        for l in &mut self.lanes {
            let n = l.owed.min(l.frames.len());
            self.batch.extend(l.frames.drain(..n).map(|f| (l.net, f)));
            l.owed = 0;
        }
        // Stable: one sender's frames of one ID keep their order, as on the memory bus.
        self.batch.sort_by_key(|(_, f)| arbitration_key(f.id()));
        for (net, f) in self.batch.drain(..) {
            node.handle_frame(now, net, &f);
        }
    }

    /// Forget what `party` sent (it restarted, or was dropped): those frames belong to no tick.
    fn forget(&mut self, party: NodeId) {
        self.lanes.retain(|l| l.party != party);
        self.announced.retain(|(p, _, _)| *p != party);
    }

    /// Forget everything received so far (a follower joining late).
    fn reset(&mut self) {
        self.lanes.clear();
        self.announced.clear();
        self.stray.clear();
    }
}

/// Poll `node` at `now` if due; push its frames to `out`; the count per network.
fn poll_counted<N: Node + ?Sized>(node: &mut N, now: Instant, out: &mut Outbox) -> [u8; 2] {
    let before = out.len();
    if node.poll_at() <= now {
        node.poll(now, out);
    }
    let mut n = [0u8; 2];
    for (net, _) in &out.frames()[before..] {
        let k = &mut n[net_index(*net)];
        *k = k.saturating_add(1);
    }
    n
}

/// What a [`Follower`] or [`Master`] did with a `drive`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Drive {
    /// Waiting for frames (or for the wall clock).
    Waiting,
    /// The run is over.
    Ended,
}

/// A lockstep participant, as a driver sees it.
pub trait Lockstep {
    /// The node's name, for logs.
    fn name(&self) -> &'static str;
    /// The networks to attach.
    fn networks(&self) -> &'static [Network];
    /// A frame from the bus.
    fn handle_frame(&mut self, network: Network, frame: &Frame);
    /// Do all the work that is possible now; `wall` is the wall-clock time since the driver started.
    fn drive(&mut self, wall: Instant, out: &mut Outbox) -> Drive;
    /// When `drive` must be called again even if no frame comes (wall clock).
    fn wake_at(&self) -> Option<Instant>;
    /// The clock messages on `network` whose arrival can let `drive` go on: while
    /// [`waits_for_frames`](Lockstep::waits_for_frames) is false, a driver need not wake
    /// for any other frame (it takes them all, in order, at the next wake-up).
    fn wakes_on(&self, network: Network) -> Vec<(u32, bool)>;
    /// True when `drive` waits for a frame that is not one of [`wakes_on`](Lockstep::wakes_on)'s.
    fn waits_for_frames(&self) -> bool;
}

/// The identifiers of `msgs` on `network`, for a kernel filter.
fn ids_on<'a>(network: Network, msgs: impl Iterator<Item = &'a MessageInfo>) -> Vec<(u32, bool)> {
    msgs.filter(|m| m.network == network)
        .map(|m| (m.id, m.extended))
        .collect()
}

/// An ECU on the lockstep clock.
#[derive(Debug)]
pub struct Follower<N> {
    node: N,
    ack: &'static MessageInfo,
    inbox: Inbox,
    syncs: VecDeque<Clock>,
    /// The tick of the first SYNC taken: the node's time zero.
    origin: Option<u32>,
    last_done: Option<u32>,
    /// Per other follower, the last tick it finished.
    others: Vec<(NodeId, u32)>,
    next_ready: Instant,
    ended: bool,
    ticks: u64,
}

impl<N: Node> Follower<N> {
    /// Wrap `node`; `None` when the DBC gives it no acknowledgement message.
    pub fn new(node: N) -> Option<Follower<N>> {
        let me = node.id();
        let ack = ack_message(me)?;
        let networks = node.networks();
        Some(Follower {
            node,
            ack,
            inbox: Inbox::new(me, networks),
            syncs: VecDeque::with_capacity(4),
            origin: None,
            last_done: None,
            others: Vec::new(),
            next_ready: Instant::ZERO,
            ended: false,
            ticks: 0,
        })
    }

    /// The node.
    pub fn node(&self) -> &N {
        &self.node
    }

    /// Ticks run.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// The tick it joined at, once it has.
    pub fn joined_at(&self) -> Option<u32> {
        self.origin
    }

    fn acked(&self, tick: u32) -> usize {
        let others = self.others.iter().filter(|(_, t)| *t >= tick).count();
        others + usize::from(self.last_done.is_some_and(|t| t >= tick))
    }

    fn step(&mut self, tick: u32, out: &mut Outbox) {
        let origin = self.origin.unwrap_or(tick);
        let now = tick_time(origin, tick);
        crate::logtime::set(now);
        let frames = poll_counted(&mut self.node, now, out);
        let ack = Clock {
            tick,
            flag: true,
            acks: 0,
            frames,
        };
        if let Some(f) = ack.encode(self.ack) {
            out.push(self.ack.network, f);
        }
        self.last_done = Some(tick);
        self.ticks += 1;
    }
}

impl<N: Node> Lockstep for Follower<N> {
    fn name(&self) -> &'static str {
        self.node.id().name()
    }

    fn networks(&self) -> &'static [Network] {
        self.node.networks()
    }

    fn handle_frame(&mut self, network: Network, frame: &Frame) {
        match self.inbox.take(network, frame) {
            Incoming::Sync(c) => {
                if self.origin.is_none() && self.syncs.is_empty() && c.tick > 0 {
                    // Joining a run under way: what came before belongs to no tick of ours.
                    self.inbox.reset();
                }
                self.syncs.push_back(c);
            }
            Incoming::Ack(from, c) if c.flag => {
                self.inbox.announce(from, c.tick, c.frames);
                match self.others.iter_mut().find(|(n, _)| *n == from) {
                    Some((_, t)) => *t = (*t).max(c.tick),
                    None => self.others.push((from, c.tick)),
                }
            }
            // A Ready beacon: that node (re)starts; what it sent before belongs to no tick.
            Incoming::Ack(from, _) => self.inbox.forget(from),
            Incoming::Data => {}
        }
    }

    fn drive(&mut self, wall: Instant, out: &mut Outbox) -> Drive {
        if self.ended {
            return Drive::Ended;
        }
        if self.origin.is_none() && wall >= self.next_ready {
            self.next_ready = wall + READY_EVERY;
            let ready = Clock {
                tick: 0,
                flag: false,
                acks: 0,
                frames: [0; 2],
            };
            if let Some(f) = ready.encode(self.ack) {
                out.push(self.ack.network, f);
            }
        }
        while let Some(&sync) = self.syncs.front() {
            if sync.flag {
                self.ended = true;
                tracing::info!(
                    node = self.name(),
                    tick = sync.tick,
                    ticks = self.ticks,
                    "lockstep: the run is over"
                );
                return Drive::Ended;
            }
            let Some(origin) = self.origin else {
                self.syncs.pop_front();
                self.origin = Some(sync.tick);
                tracing::info!(node = self.name(), tick = sync.tick, "lockstep: joined");
                self.step(sync.tick, out);
                continue;
            };
            if self.last_done.is_some_and(|d| sync.tick <= d) {
                self.syncs.pop_front();
                continue;
            }
            let prev = sync.tick.saturating_sub(1);
            // The master's own frames of T-1, announced by the SYNC (applied once).
            if self.acked(prev) < usize::from(sync.acks) {
                return Drive::Waiting;
            }
            self.inbox
                .announce(sync_message().transmitter, prev, sync.frames);
            self.inbox.apply_through(prev);
            // Joining late, the first tick's frames may have come before the SYNC and
            // been forgotten: take what is there (a rejoin is not bit-exact).
            let late_join = origin > 0 && sync.tick <= origin + 1;
            if !self.inbox.complete() && !late_join {
                // Keep the SYNC's announcement applied; wait for the frames.
                self.syncs[0].frames = [0; 2];
                self.syncs[0].acks = 0;
                return Drive::Waiting;
            }
            self.syncs.pop_front();
            {
                let t = tick_time(origin, prev);
                crate::logtime::set(t);
                self.inbox.deliver(&mut self.node, t);
            }
            self.step(sync.tick, out);
        }
        Drive::Waiting
    }

    fn wake_at(&self) -> Option<Instant> {
        (self.origin.is_none() && !self.ended).then_some(self.next_ready)
    }

    fn wakes_on(&self, network: Network) -> Vec<(u32, bool)> {
        // Each SYNC comes after every acknowledgement it counts (the master had them
        // first) and after the frames they announce, or they are waited for.
        ids_on(network, std::iter::once(sync_message()))
    }

    fn waits_for_frames(&self) -> bool {
        // A SYNC still queued after `drive`: its tick waits for announced frames.
        !self.ended && !self.syncs.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_cycle_time_is_a_whole_number_of_ticks() {
        // Else a node's poll_at would fall between ticks and lockstep would differ
        // from the memory bus.
        let tick = tick_period().as_micros();
        assert!(tick > 0);
        for m in ALL_MESSAGES {
            assert_eq!(m.cycle_time_us() % tick, 0, "{}", m.name);
        }
    }

    #[test]
    fn every_ecu_has_an_acknowledgement_and_the_stand_ins_belong_to_the_master() {
        for n in [NodeId::Vcu, NodeId::Hcu, NodeId::Mcu] {
            let a = ack_message(n).expect("an acknowledgement");
            assert!(a.lockstep_only && a.network == sync_message().network);
            assert_eq!(party_of(n), n);
        }
        for n in [
            NodeId::Bcu,
            NodeId::Tcu,
            NodeId::Sns,
            NodeId::Hu,
            NodeId::Wss,
            NodeId::Inv,
        ] {
            assert!(ack_message(n).is_none());
            assert_eq!(party_of(n), NodeId::Sim);
        }
    }

    #[test]
    fn clock_messages_round_trip_and_reject_bad_frames() {
        let c = Clock {
            tick: 4_000_000_123,
            flag: true,
            acks: 3,
            frames: [7, 255],
        };
        let f = c.encode(sync_message()).expect("encodes");
        assert_eq!(Clock::decode(sync_message(), &f), Some(c));
        let ack = ack_message(NodeId::Hcu).expect("HCU_Tick");
        let a = Clock { acks: 0, ..c };
        let f = a.encode(ack).expect("encodes");
        assert_eq!(Clock::decode(ack, &f), Some(a));
        // Wrong length: not a clock message.
        let short = Frame::new(ack.can_id(), &f.data()[..4]).expect("frame");
        assert_eq!(Clock::decode(ack, &short), None);
        // A message without the clock's signals does not encode as one.
        assert!(c
            .encode(<dbc::vehicle::VcuBrakeCmd as CanMessage>::INFO)
            .is_none());
    }
}
