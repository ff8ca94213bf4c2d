//! The lockstep master: it ticks the bus's virtual clock and waits, each tick, for
//! every follower's acknowledgement and announced frames.

use super::*;

/// One follower as the master tracks it.
#[derive(Clone, Copy, Debug)]
pub(super) struct Member {
    node: NodeId,
    /// Heard Ready (or Done) since the start.
    present: bool,
    /// Receives SYNCs and must answer each.
    member: bool,
    last_done: Option<u32>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Phase {
    /// Before the first SYNC.
    Start,
    /// SYNC(tick) sent and the master polled at `tick`; waiting for tick's frames.
    Collect {
        tick: u32,
        since: Instant,
        ending: bool,
    },
    Ended,
}

/// The time master: the plant.
#[derive(Debug)]
pub struct Master<N> {
    node: N,
    done: fn(&N) -> bool,
    inbox: Inbox,
    members: Vec<Member>,
    phase: Phase,
    start_timeout: Duration,
    answer_timeout: Duration,
    /// Frames the master's node sent at the tick being collected.
    own: [u8; 2],
    ticks: u64,
    dropped: Vec<(NodeId, u32)>,
    foreign_syncs: u64,
}

impl<N: Node> Master<N> {
    /// The master of `followers`: it starts once each has said Ready (or after
    /// `start_timeout` of wall-clock time), drops a follower that does not finish a tick
    /// within `answer_timeout`, and ends the run at the tick where `done(node)` is true.
    pub fn new(
        node: N,
        followers: &[NodeId],
        done: fn(&N) -> bool,
        start_timeout: Duration,
        answer_timeout: Duration,
    ) -> Master<N> {
        let networks = node.networks();
        Master {
            inbox: Inbox::new(sync_message().transmitter, networks),
            node,
            done,
            members: followers
                .iter()
                .map(|&node| Member {
                    node,
                    present: false,
                    member: false,
                    last_done: None,
                })
                .collect(),
            phase: Phase::Start,
            start_timeout,
            answer_timeout,
            own: [0; 2],
            ticks: 0,
            dropped: Vec::new(),
            foreign_syncs: 0,
        }
    }

    /// The node.
    pub fn node(&self) -> &N {
        &self.node
    }

    /// The node, to take its results.
    pub fn node_mut(&mut self) -> &mut N {
        &mut self.node
    }

    /// Ticks run.
    pub fn ticks(&self) -> u64 {
        self.ticks
    }

    /// True once the first SYNC went out.
    pub fn started(&self) -> bool {
        self.phase != Phase::Start
    }

    /// Followers dropped for not answering: (node, tick).
    pub fn dropped(&self) -> &[(NodeId, u32)] {
        &self.dropped
    }

    /// `SIM_Sync` frames another time master put on the bus (a clean run has none).
    pub fn foreign_syncs(&self) -> u64 {
        self.foreign_syncs
    }

    fn sync(&mut self, tick: u32, end: bool, acks: u8, frames: [u8; 2], out: &mut Outbox) {
        let c = Clock {
            tick,
            flag: end,
            acks,
            frames,
        };
        if let Some(f) = c.encode(sync_message()) {
            out.push(sync_message().network, f);
        }
    }

    /// SYNC(tick), then the master's own poll at `tick`.
    fn begin(
        &mut self,
        tick: u32,
        acks: u8,
        prev_frames: [u8; 2],
        wall: Instant,
        out: &mut Outbox,
    ) {
        for m in &mut self.members {
            if m.present && !m.member {
                m.member = true;
                if tick > 0 {
                    tracing::info!(
                        node = "PLANT",
                        joined = m.node.name(),
                        tick,
                        "lockstep: a node joins"
                    );
                }
            }
        }
        self.sync(tick, false, acks, prev_frames, out);
        let t = tick_time(0, tick);
        crate::logtime::set(t);
        self.own = poll_counted(&mut self.node, t, out);
        self.ticks += 1;
        let ending = (self.done)(&self.node);
        self.phase = Phase::Collect {
            tick,
            since: wall,
            ending,
        };
    }
}

impl<N: Node> Lockstep for Master<N> {
    fn name(&self) -> &'static str {
        "PLANT"
    }

    fn networks(&self) -> &'static [Network] {
        self.node.networks()
    }

    fn handle_frame(&mut self, network: Network, frame: &Frame) {
        match self.inbox.take(network, frame) {
            Incoming::Ack(from, c) => {
                let Some(m) = self.members.iter_mut().find(|m| m.node == from) else {
                    return;
                };
                if !m.present {
                    m.present = true;
                    tracing::info!(node = "PLANT", heard = from.name(), "lockstep: node ready");
                }
                if c.flag {
                    // Counted even before it is a member: it may have joined on an earlier SYNC.
                    if m.member {
                        m.last_done = Some(m.last_done.map_or(c.tick, |t| t.max(c.tick)));
                    }
                    self.inbox.announce(from, c.tick, c.frames);
                } else if !m.member {
                    self.inbox.forget(from);
                }
            }
            Incoming::Sync(_) => {
                self.foreign_syncs += 1;
                tracing::warn!(
                    node = "PLANT",
                    "another time master is on the bus (SIM_Sync received)"
                );
            }
            Incoming::Data => {}
        }
    }

    fn drive(&mut self, wall: Instant, out: &mut Outbox) -> Drive {
        loop {
            match self.phase {
                Phase::Ended => return Drive::Ended,
                Phase::Start => {
                    let all = self.members.iter().all(|m| m.present);
                    if !all && wall < Instant::ZERO + self.start_timeout {
                        return Drive::Waiting;
                    }
                    if all {
                        tracing::info!(node = "PLANT", "lockstep: every node ready, tick 0");
                    } else {
                        let missing: Vec<&str> = self
                            .members
                            .iter()
                            .filter(|m| !m.present)
                            .map(|m| m.node.name())
                            .collect();
                        tracing::warn!(node = "PLANT", missing = ?missing, "lockstep: start timeout, tick 0 without them");
                    }
                    self.inbox.reset();
                    self.begin(0, 0, [0; 2], wall, out);
                }
                Phase::Collect {
                    tick,
                    since,
                    ending,
                } => {
                    let missing = self
                        .members
                        .iter()
                        .filter(|m| m.member && m.last_done.is_none_or(|d| d < tick))
                        .count();
                    self.inbox.apply_through(tick);
                    if missing > 0 || !self.inbox.complete() {
                        if wall < since + self.answer_timeout {
                            return Drive::Waiting;
                        }
                        for m in self
                            .members
                            .iter_mut()
                            .filter(|m| m.member && m.last_done.is_none_or(|d| d < tick))
                        {
                            tracing::warn!(node = "PLANT", silent = m.node.name(), tick, timeout = %self.answer_timeout,
                                "lockstep: a node did not finish its tick in time; continuing without it");
                            m.member = false;
                            m.present = false;
                            m.last_done = None;
                            self.dropped.push((m.node, tick));
                        }
                        for &(node, t) in &self.dropped {
                            if t == tick {
                                self.inbox.forget(node);
                            }
                        }
                        for (party, net, n) in self.inbox.short() {
                            tracing::warn!(
                                node = "PLANT",
                                from = party.name(),
                                network = net.info().name,
                                missing = n,
                                tick,
                                "lockstep: announced frames did not come"
                            );
                        }
                    }
                    {
                        let t = tick_time(0, tick);
                        crate::logtime::set(t);
                        self.inbox.deliver(&mut self.node, t);
                    }
                    let acks = self.members.iter().filter(|m| m.member).count() as u8;
                    let own = self.own;
                    if ending {
                        self.sync(tick + 1, true, acks, own, out);
                        self.phase = Phase::Ended;
                        tracing::info!(
                            node = "PLANT",
                            ticks = self.ticks,
                            "lockstep: the run is over"
                        );
                        return Drive::Ended;
                    }
                    self.begin(tick + 1, acks, own, wall, out);
                }
            }
        }
    }

    fn wake_at(&self) -> Option<Instant> {
        match self.phase {
            Phase::Start => Some(Instant::ZERO + self.start_timeout),
            Phase::Collect { since, .. } => Some(since + self.answer_timeout),
            Phase::Ended => None,
        }
    }

    fn wakes_on(&self, network: Network) -> Vec<(u32, bool)> {
        ids_on(
            network,
            self.members.iter().filter_map(|m| ack_message(m.node)),
        )
    }

    fn waits_for_frames(&self) -> bool {
        // Every acknowledgement of the tick is in, and yet it is not complete.
        match self.phase {
            Phase::Collect { tick, .. } => self
                .members
                .iter()
                .all(|m| !m.member || m.last_done.is_some_and(|d| d >= tick)),
            Phase::Start | Phase::Ended => false,
        }
    }
}
