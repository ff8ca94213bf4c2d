//! Scripted fault injection, sans-IO: a [`Faulty`] node wraps an ECU and
//! changes what it sends, as a scenario's `[[fault]]` entries say.
//!
//! The same wrapper runs in process (on the memory bus) and in the ECU's own
//! process over vcan (`--faults FILE`), so a fault is the same fault
//! everywhere; on the lockstep clock the run is the in-process run, bit for
//! bit. Randomness (a fault's `probability`) comes from a seeded generator per
//! node, so a run is reproducible.
//!
//! Every time a fault acts on is a poll of the node, so faults begin and end
//! on the node's own schedule (whole 5 ms ticks); delays and babble bursts are
//! whole ticks too, which keeps in-process and lockstep runs identical.
//!
//! The `[[fault]]` entries of a scenario file are read by [`parse`] (`reader.rs`).

use std::collections::VecDeque;

use dbc::{E2eRole, Frame, MessageInfo, Network, NodeId, SignalInfo};

mod reader;

pub use reader::{from_doc, parse, FaultFileError, FaultPlan};

use crate::lockstep::tick_period;
use crate::node::{Node, Outbox};
use crate::time::{Duration, Instant};

/// What a fault does to the frames of its message (or of every message of its node).
#[derive(Clone, Copy, Debug)]
pub enum Action {
    /// Not sent.
    Drop,
    /// Sent this much later (whole ticks).
    Delay(Duration),
    /// The E2E CRC byte inverted.
    CorruptCrc,
    /// The E2E counter stays at the value it had when the fault began; the CRC is
    /// recomputed, so each frame looks valid but repeated.
    FreezeCounter,
    /// One signal held at a raw value; the CRC is recomputed (a valid frame that lies).
    Stuck {
        /// The signal.
        signal: &'static SignalInfo,
        /// Its raw value.
        raw: i64,
    },
    /// The message's ID flooded: this many copies of its last frame per tick.
    Babble {
        /// Copies per tick.
        per_tick: u32,
    },
    /// The node stops: it sends nothing and hears nothing. Over vcan the process is
    /// killed with SIGKILL.
    Crash {
        /// A fresh node starts this long after the crash, if given.
        restart_after: Option<Duration>,
    },
    /// The node does not hear the message (one it receives; none: any): its frames on
    /// the bus do not reach it, as with its input wire cut. The others still hear them.
    Unheard,
}

impl PartialEq for Action {
    fn eq(&self, other: &Action) -> bool {
        use Action::*;
        match (self, other) {
            (Drop, Drop)
            | (CorruptCrc, CorruptCrc)
            | (FreezeCounter, FreezeCounter)
            | (Unheard, Unheard) => true,
            (Delay(a), Delay(b)) => a == b,
            (Stuck { signal: a, raw: x }, Stuck { signal: b, raw: y }) => {
                a.name == b.name && x == y
            }
            (Babble { per_tick: a }, Babble { per_tick: b }) => a == b,
            (Crash { restart_after: a }, Crash { restart_after: b }) => a == b,
            _ => false,
        }
    }
}

impl PartialEq for Fault {
    fn eq(&self, o: &Fault) -> bool {
        self.node == o.node
            && self.message.map(|m| (m.network, m.id)) == o.message.map(|m| (m.network, m.id))
            && self.action == o.action
            && self.from == o.from
            && self.until == o.until
            && self.probability.to_bits() == o.probability.to_bits()
    }
}

impl Action {
    /// The scenario-file name of the action.
    pub fn name(&self) -> &'static str {
        match self {
            Action::Drop => "drop",
            Action::Delay(_) => "delay",
            Action::CorruptCrc => "corrupt_crc",
            Action::FreezeCounter => "freeze_counter",
            Action::Stuck { .. } => "stuck",
            Action::Babble { .. } => "babble",
            Action::Crash { .. } => "crash",
            Action::Unheard => "unheard",
        }
    }
}

/// One scripted fault.
#[derive(Clone, Copy, Debug)]
pub struct Fault {
    /// The node whose output it changes (or, unheard, whose input).
    pub node: NodeId,
    /// The message it acts on; `None`: every message of the node (crash: the node).
    pub message: Option<&'static MessageInfo>,
    /// What it does.
    pub action: Action,
    /// From when (scenario time).
    pub from: Instant,
    /// Until when; `None`: to the end.
    pub until: Option<Instant>,
    /// Chance that it acts on a given frame (drop, corrupt_crc, unheard), 0..1; 1 otherwise.
    pub probability: f64,
}

impl Fault {
    fn active(&self, now: Instant) -> bool {
        now >= self.from && self.until.is_none_or(|u| now < u)
    }

    fn matches(&self, m: Option<&'static MessageInfo>) -> bool {
        match (self.message, m) {
            (None, _) => true,
            (Some(a), Some(b)) => core::ptr::eq(a, b) || (a.network == b.network && a.id == b.id),
            (Some(_), None) => false,
        }
    }

    /// One line describing it, for logs and tables.
    pub fn describe(&self) -> String {
        let what = self.message.map_or(self.node.name(), |m| m.name);
        let until = self.until.map_or(String::new(), |u| {
            format!(" until {:.3} s", u.as_secs_f64())
        });
        let extra = match self.action {
            Action::Delay(d) => format!(" by {} ms", d.as_micros() / 1000),
            Action::Stuck { signal, raw } => {
                format!(" {} = {}", signal.name, signal.to_physical(raw))
            }
            Action::Babble { per_tick } => format!(" {per_tick} frames per tick"),
            Action::Crash {
                restart_after: Some(d),
            } => format!(", restart after {} ms", d.as_micros() / 1000),
            _ => String::new(),
        };
        let p = if self.probability < 1.0 {
            format!(" (p = {})", self.probability)
        } else {
            String::new()
        };
        format!(
            "{} {what}{extra} from {:.3} s{until}{p}",
            self.action.name(),
            self.from.as_secs_f64()
        )
    }
}

/// Makes a fresh node (a restarted process) whose clock starts at the given instant.
pub type Factory = Box<dyn FnMut(Instant) -> Box<dyn Node>>;

/// What the faults did, counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FaultStats {
    /// Frames not sent.
    pub dropped: u64,
    /// Frames on the bus the node did not hear.
    pub unheard: u64,
    /// Frames sent late.
    pub delayed: u64,
    /// Frames changed (CRC, counter, signal).
    pub altered: u64,
    /// Extra frames sent (babble).
    pub babbled: u64,
    /// Crashes and restarts.
    pub crashes: u32,
    /// Restarts.
    pub restarts: u32,
}

/// An ECU with scripted faults.
pub struct Faulty {
    inner: Box<dyn Node>,
    id: NodeId,
    networks: &'static [Network],
    make: Option<Factory>,
    faults: Vec<Fault>,
    /// Per fault: applied (crash), or the frozen counter (freeze_counter).
    state: Vec<Option<u8>>,
    rng: u64,
    scratch: Outbox,
    delayed: VecDeque<(Instant, Network, Frame)>,
    /// The last frame sent per message (for babble).
    last: Vec<(&'static MessageInfo, Frame)>,
    dead: bool,
    restart_at: Option<Instant>,
    next_babble: Option<Instant>,
    stats: FaultStats,
}

impl core::fmt::Debug for Faulty {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Faulty")
            .field("node", &self.id)
            .field("faults", &self.faults)
            .field("dead", &self.dead)
            .field("stats", &self.stats)
            .finish()
    }
}

fn mix(seed: u64, node: NodeId) -> u64 {
    // splitmix64 of the seed and the node's name: one independent stream per node.
    let mut x = seed
        ^ node
            .name()
            .bytes()
            .fold(0u64, |h, b| h.wrapping_mul(31).wrapping_add(u64::from(b)));
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    (x ^ (x >> 31)) | 1
}

fn signal_of(m: &'static MessageInfo, role: E2eRole) -> Option<&'static SignalInfo> {
    m.signals.iter().find(|s| s.e2e_role == Some(role))
}

/// Recompute a frame's E2E CRC with `counter` (or its own) after a change.
fn reprotect(m: &'static MessageInfo, data: &mut [u8; 8], len: usize, counter: Option<u8>) {
    let Some(cfg) = m.e2e else { return };
    let c = counter
        .or_else(|| dbc::e2e::counter_of(&data[..len]))
        .unwrap_or(0);
    dbc::e2e::protect(&cfg, &mut data[..len], c);
}

impl Faulty {
    /// Wrap `inner` (whose DBC node the faults name); `make` builds a fresh node for a
    /// restart. Faults of other nodes are ignored.
    pub fn new(inner: Box<dyn Node>, make: Option<Factory>, faults: &[Fault], seed: u64) -> Faulty {
        let id = inner.id();
        let networks = inner.networks();
        let faults: Vec<Fault> = faults.iter().copied().filter(|f| f.node == id).collect();
        Faulty {
            state: vec![None; faults.len()],
            inner,
            id,
            networks,
            make,
            faults,
            rng: mix(seed, id),
            scratch: Outbox::new(),
            delayed: VecDeque::new(),
            last: Vec::new(),
            dead: false,
            restart_at: None,
            next_babble: None,
            stats: FaultStats::default(),
        }
    }

    /// What the faults did so far.
    pub fn stats(&self) -> FaultStats {
        self.stats
    }

    /// True while the node is crashed.
    pub fn crashed(&self) -> bool {
        self.dead
    }

    /// True when one of its faults restarts it after a crash.
    pub fn restarts(&self) -> bool {
        self.faults.iter().any(|f| {
            matches!(
                f.action,
                Action::Crash {
                    restart_after: Some(_)
                }
            )
        })
    }

    /// The faults this node carries.
    pub fn faults(&self) -> &[Fault] {
        &self.faults
    }

    fn chance(&mut self, p: f64) -> bool {
        if p >= 1.0 {
            return true;
        }
        self.rng ^= self.rng >> 12;
        self.rng ^= self.rng << 25;
        self.rng ^= self.rng >> 27;
        let x = self.rng.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        (x as f64) * (1.0 / (1u64 << 53) as f64) < p
    }

    /// Crash (and restart) as the faults say, at `now`.
    fn lifecycle(&mut self, now: Instant) {
        for i in 0..self.faults.len() {
            let f = self.faults[i];
            if let Action::Crash { restart_after } = f.action {
                if self.state[i].is_none() && now >= f.from {
                    self.state[i] = Some(1);
                    self.dead = true;
                    self.stats.crashes += 1;
                    self.restart_at = restart_after.map(|d| f.from + d);
                    self.delayed.clear();
                    tracing::warn!(node = self.id.name(), fault = %f.describe(), "fault: the node crashes");
                }
            }
        }
        if self.dead {
            if let (Some(at), Some(make)) = (self.restart_at, self.make.as_mut()) {
                if now >= at {
                    self.inner = make(at);
                    self.dead = false;
                    self.restart_at = None;
                    self.stats.restarts += 1;
                    self.last.clear();
                    tracing::warn!(node = self.id.name(), "fault: the node restarts");
                }
            }
        }
    }

    fn transform(&mut self, now: Instant, net: Network, frame: Frame, out: &mut Outbox) {
        let info = dbc::lookup(net, frame.id());
        let mut data = [0u8; 8];
        let len = frame.len();
        data[..len].copy_from_slice(frame.data());
        let mut changed = false;
        let mut delay = Duration::ZERO;
        for i in 0..self.faults.len() {
            let f = self.faults[i];
            if !f.active(now) || !f.matches(info) {
                if matches!(f.action, Action::FreezeCounter) && !f.active(now) {
                    self.state[i] = None;
                }
                continue;
            }
            match f.action {
                Action::Drop => {
                    if self.chance(f.probability) {
                        self.stats.dropped += 1;
                        return;
                    }
                }
                Action::Delay(d) => delay = delay.max(d),
                Action::CorruptCrc => {
                    if let Some(s) = info.and_then(|m| signal_of(m, E2eRole::Crc)) {
                        if self.chance(f.probability) {
                            let raw = s.extract_raw(&data[..len]);
                            s.insert_raw(&mut data, raw ^ 0xFF);
                            changed = true;
                        }
                    }
                }
                Action::FreezeCounter => {
                    if let Some(m) = info.filter(|m| m.e2e.is_some()) {
                        let c = *self.state[i]
                            .get_or_insert_with(|| dbc::e2e::counter_of(&data[..len]).unwrap_or(0));
                        reprotect(m, &mut data, len, Some(c));
                        changed = true;
                    }
                }
                Action::Stuck { signal, raw } => {
                    if let Some(m) = info {
                        signal.insert_raw(&mut data, raw);
                        reprotect(m, &mut data, len, None);
                        changed = true;
                    }
                }
                Action::Babble { .. } | Action::Crash { .. } | Action::Unheard => {}
            }
        }
        let Some(frame) = Frame::new(frame.id(), &data[..len]) else {
            return;
        };
        if changed {
            self.stats.altered += 1;
        }
        if let Some(m) = info {
            match self.last.iter_mut().find(|(k, _)| core::ptr::eq(*k, m)) {
                Some(e) => e.1 = frame,
                None => self.last.push((m, frame)),
            }
        }
        if delay > Duration::ZERO {
            self.stats.delayed += 1;
            self.delayed.push_back((now + delay, net, frame));
        } else {
            out.push(net, frame);
        }
    }

    fn babble(&mut self, now: Instant, out: &mut Outbox) {
        let tick = tick_period();
        let mut any = false;
        for f in &self.faults {
            let Action::Babble { per_tick } = f.action else {
                continue;
            };
            if !f.active(now) {
                continue;
            }
            any = true;
            for (m, frame) in &self.last {
                if f.matches(Some(m)) {
                    for _ in 0..per_tick {
                        out.push(m.network, *frame);
                    }
                    self.stats.babbled += u64::from(per_tick);
                }
            }
        }
        self.next_babble = any.then(|| {
            Instant::from_micros((now.as_micros() / tick.as_micros() + 1) * tick.as_micros())
        });
    }
}

impl Node for Faulty {
    fn id(&self) -> NodeId {
        self.id
    }

    fn networks(&self) -> &'static [Network] {
        self.networks
    }

    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        if self.dead {
            return;
        }
        // Without an unheard fault a frame is handed on with no work of its own (the
        // real-time loop's invariant: no per-frame work beyond the node's).
        if !self
            .faults
            .iter()
            .any(|f| matches!(f.action, Action::Unheard))
        {
            self.inner.handle_frame(now, network, frame);
            return;
        }
        let info = dbc::lookup(network, frame.id());
        for i in 0..self.faults.len() {
            let f = self.faults[i];
            if matches!(f.action, Action::Unheard)
                && f.active(now)
                && f.matches(info)
                && self.chance(f.probability)
            {
                self.stats.unheard += 1;
                return;
            }
        }
        self.inner.handle_frame(now, network, frame);
    }

    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        self.lifecycle(now);
        while let Some(&(t, net, f)) = self.delayed.front() {
            if t > now {
                break;
            }
            self.delayed.pop_front();
            out.push(net, f);
        }
        if self.dead {
            return;
        }
        if self.inner.poll_at() <= now {
            let mut scratch = std::mem::take(&mut self.scratch);
            self.inner.poll(now, &mut scratch);
            for (net, f) in scratch.drain() {
                self.transform(now, net, f, out);
            }
            self.scratch = scratch;
        }
        self.babble(now, out);
    }

    fn poll_at(&self) -> Instant {
        let mut t = if self.dead {
            self.restart_at.unwrap_or(Instant::from_micros(u64::MAX))
        } else {
            self.inner.poll_at()
        };
        if let Some(&(d, _, _)) = self.delayed.front() {
            t = t.min(d);
        }
        if let Some(b) = self.next_babble {
            t = t.min(b);
        }
        // A crash must happen on time even if the node has nothing due then.
        for (f, s) in self.faults.iter().zip(&self.state) {
            if matches!(f.action, Action::Crash { .. }) && s.is_none() {
                t = t.min(f.from);
            }
        }
        t
    }

    fn transmits(&self, message: &MessageInfo) -> bool {
        self.inner.transmits(message)
    }

    fn receives(&self, message: &MessageInfo) -> bool {
        self.inner.receives(message)
    }

    fn input_counters(&mut self) -> Vec<(&'static str, crate::health::RxCounters)> {
        self.inner.input_counters()
    }

    fn account(&self, now: Instant, report: &mut crate::report::StopReport) {
        self.inner.account(now, report);
    }

    fn as_any(&self) -> Option<&dyn core::any::Any> {
        if self.dead {
            None
        } else {
            self.inner.as_any()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cyclic::Tx;
    use dbc::e2e::{Checker, E2eStatus};
    use dbc::vehicle::{vcu_brake_cmd, VcuBrakeCmd};

    /// A VCU that sends only `VCU_BrakeCmd`, at its 10 ms.
    #[derive(Debug)]
    struct Sender {
        tx: Tx<VcuBrakeCmd>,
    }

    impl Node for Sender {
        fn id(&self) -> NodeId {
            NodeId::Vcu
        }
        fn networks(&self) -> &'static [Network] {
            &[Network::Vehicle]
        }
        fn handle_frame(&mut self, _: Instant, _: Network, _: &Frame) {}
        fn poll(&mut self, now: Instant, out: &mut Outbox) {
            if self.tx.due(now) {
                let _ = self.tx.send(&VcuBrakeCmd::default(), out);
            }
        }
        fn poll_at(&self) -> Instant {
            self.tx.poll_at()
        }
    }

    fn ms(t: u64) -> Instant {
        Instant::from_millis(t)
    }

    fn fault(action: Action, probability: f64) -> Fault {
        Fault {
            node: NodeId::Vcu,
            message: Some(&vcu_brake_cmd::INFO),
            action,
            from: ms(100),
            until: Some(ms(200)),
            probability,
        }
    }

    /// What the wrapped sender puts on the bus until 300 ms, with the time of each frame.
    fn run(faults: &[Fault]) -> Vec<(Instant, Frame)> {
        let make: Factory = Box::new(|at| Box::new(Sender { tx: Tx::new(at) }) as Box<dyn Node>);
        let mut n = Faulty::new(
            Box::new(Sender {
                tx: Tx::new(Instant::ZERO),
            }),
            Some(make),
            faults,
            7,
        );
        let mut out = Outbox::new();
        let mut got = Vec::new();
        let mut t = Instant::ZERO;
        while t <= ms(300) {
            n.poll(t, &mut out);
            got.extend(out.drain().map(|(_, f)| (t, f)));
            t = n.poll_at().max(t + Duration::from_micros(1));
        }
        got
    }

    fn in_window(frames: &[(Instant, Frame)]) -> Vec<&(Instant, Frame)> {
        frames
            .iter()
            .filter(|(t, _)| *t >= ms(100) && *t < ms(200))
            .collect()
    }

    #[test]
    fn without_faults_the_sender_is_unchanged() {
        let clean = run(&[]);
        assert_eq!(clean.len(), 31, "0 to 300 ms at 10 ms");
        assert!(clean
            .windows(2)
            .all(|w| w[1].0 - w[0].0 == Duration::from_millis(10)));
    }

    #[test]
    fn drop_takes_the_frames_of_its_window_only() {
        let got = run(&[fault(Action::Drop, 1.0)]);
        assert!(in_window(&got).is_empty());
        assert_eq!(got.len(), 31 - 10);
        // With a probability, some: seeded, so the same ones every run.
        let half = run(&[fault(Action::Drop, 0.5)]);
        let kept = in_window(&half).len();
        assert!((1..10).contains(&kept), "{kept} of 10 kept");
        assert_eq!(half, run(&[fault(Action::Drop, 0.5)]));
    }

    #[test]
    fn corrupt_crc_inverts_the_crc_and_freeze_counter_repeats_a_valid_frame() {
        let cfg = vcu_brake_cmd::INFO.e2e.expect("protected");
        let clean = run(&[]);
        let bad = run(&[fault(Action::CorruptCrc, 1.0)]);
        for ((_, c), (_, b)) in in_window(&clean).iter().zip(in_window(&bad)) {
            assert_eq!(b.data()[0], !c.data()[0]);
            assert_eq!(b.data()[1..], c.data()[1..]);
        }
        let frozen = run(&[fault(Action::FreezeCounter, 1.0)]);
        let mut checker = Checker::default();
        let statuses: Vec<E2eStatus> = frozen
            .iter()
            .map(|(_, f)| checker.check(&cfg, f.data()))
            .collect();
        // Before: in sequence; in the window: repeated (the CRC recomputed, so not wrong).
        assert!(
            statuses[1..10].iter().all(|s| *s == E2eStatus::Ok),
            "{statuses:?}"
        );
        assert!(
            statuses[11..20].iter().all(|s| *s == E2eStatus::Repeated),
            "{statuses:?}"
        );
    }

    #[test]
    fn delay_sends_later_and_babble_floods() {
        let clean = run(&[]);
        let late = run(&[fault(Action::Delay(Duration::from_millis(20)), 1.0)]);
        let first_delayed = late
            .iter()
            .find(|(_, f)| f.data() == in_window(&clean)[0].1.data())
            .expect("the window's first frame");
        assert_eq!(first_delayed.0, ms(120));
        let flood = run(&[fault(Action::Babble { per_tick: 20 }, 1.0)]);
        let n = in_window(&flood).len();
        assert!(n >= 20 * 20, "{n} frames in 100 ms of 20 per 5 ms tick");
    }

    #[test]
    fn a_crash_silences_the_node_and_a_restart_starts_a_fresh_one() {
        let f = Fault {
            message: None,
            until: None,
            ..fault(
                Action::Crash {
                    restart_after: Some(Duration::from_millis(50)),
                },
                1.0,
            )
        };
        let got = run(&[f]);
        assert!(
            got.iter().all(|(t, _)| *t < ms(100) || *t >= ms(150)),
            "silent 100..150 ms"
        );
        let first_new = got.iter().find(|(t, _)| *t >= ms(150)).expect("restarted");
        assert_eq!(first_new.0, ms(150));
        // A fresh node: its E2E counter starts again.
        assert_eq!(first_new.1.data()[1] & 0x0F, 0);
    }

    /// An HCU that counts the frames it hears, by identifier.
    #[derive(Debug, Default)]
    struct Listener {
        heard: Vec<(Instant, dbc::Id)>,
    }

    impl Node for Listener {
        fn id(&self) -> NodeId {
            NodeId::Hcu
        }
        fn networks(&self) -> &'static [Network] {
            &[Network::Vehicle]
        }
        fn handle_frame(&mut self, now: Instant, _: Network, frame: &Frame) {
            self.heard.push((now, frame.id()));
        }
        fn poll(&mut self, _: Instant, _: &mut Outbox) {}
        fn poll_at(&self) -> Instant {
            Instant::from_micros(u64::MAX)
        }
        fn as_any(&self) -> Option<&dyn core::any::Any> {
            Some(self)
        }
    }

    #[test]
    fn unheard_keeps_its_message_from_the_node_in_its_window_only() {
        use dbc::vehicle::{SnsSpeed, VcuMotorCmd};
        use dbc::CanMessage as _;
        let unheard = Fault {
            node: NodeId::Hcu,
            message: Some(SnsSpeed::INFO),
            ..fault(Action::Unheard, 1.0)
        };
        let mut n = Faulty::new(Box::new(Listener::default()), None, &[unheard], 7);
        let (speed, cmd) = (
            Frame::new(SnsSpeed::INFO.can_id(), &[0; 8]).expect("frame"),
            Frame::new(VcuMotorCmd::INFO.can_id(), &[0; 8]).expect("frame"),
        );
        for t in (0..300).step_by(10) {
            n.handle_frame(ms(t), Network::Vehicle, &speed);
            n.handle_frame(ms(t), Network::Vehicle, &cmd);
        }
        let l = n
            .as_any()
            .and_then(|a| a.downcast_ref::<Listener>())
            .expect("the listener");
        let speed_at: Vec<Instant> = l
            .heard
            .iter()
            .filter(|(_, id)| *id == SnsSpeed::INFO.can_id())
            .map(|(t, _)| *t)
            .collect();
        assert!(
            speed_at.iter().all(|t| *t < ms(100) || *t >= ms(200)),
            "{speed_at:?}"
        );
        assert_eq!(speed_at.len(), 20, "heard before 100 ms and from 200 ms");
        assert_eq!(l.heard.len() - speed_at.len(), 30, "the others all heard");
        assert_eq!(n.stats().unheard, 10);
        // Its output is untouched; with probability 0.5 about half go unheard.
        let half = Fault {
            probability: 0.5,
            ..unheard
        };
        let mut n = Faulty::new(Box::new(Listener::default()), None, &[half], 7);
        for t in 0..1000 {
            n.handle_frame(ms(100 + t / 10), Network::Vehicle, &speed);
        }
        let gone = n.stats().unheard;
        assert!((400..600).contains(&gone), "{gone} of 1000");
    }
}
