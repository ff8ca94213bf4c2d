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

use std::collections::VecDeque;

use crate::toml_read::Doc;
use dbc::{E2eRole, Frame, MessageInfo, Network, NodeId, SignalInfo};
use serde::de::IgnoredAny;
use serde::Deserialize;
use toml::Spanned;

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
}

impl PartialEq for Action {
    fn eq(&self, other: &Action) -> bool {
        use Action::*;
        match (self, other) {
            (Drop, Drop) | (CorruptCrc, CorruptCrc) | (FreezeCounter, FreezeCounter) => true,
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
        }
    }
}

/// One scripted fault.
#[derive(Clone, Copy, Debug)]
pub struct Fault {
    /// The node whose output it changes.
    pub node: NodeId,
    /// The message it acts on; `None`: every message of the node (crash: the node).
    pub message: Option<&'static MessageInfo>,
    /// What it does.
    pub action: Action,
    /// From when (scenario time).
    pub from: Instant,
    /// Until when; `None`: to the end.
    pub until: Option<Instant>,
    /// Chance that it acts on a given frame (drop, corrupt_crc), 0..1; 1 otherwise.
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
                Action::Babble { .. } | Action::Crash { .. } => {}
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
        if !self.dead {
            self.inner.handle_frame(now, network, frame);
        }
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
}

/// A bad `[[fault]]` entry: where and why.
pub type FaultFileError = crate::toml_read::FileError;

/// The faults of a scenario file and the seed of their random choices.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FaultPlan {
    /// The `[[fault]]` entries.
    pub faults: Vec<Fault>,
    /// `run.seed` (0 when absent).
    pub seed: u64,
}

/// The view of a scenario file the fault reader takes: `[[fault]]` and `run`
/// (the rest of the file is the plant's to check).
#[derive(Debug, Deserialize)]
struct FaultFile {
    fault: Option<Spanned<Vec<Spanned<Entry>>>>,
    faults: Option<Spanned<IgnoredAny>>,
    run: Option<RunView>,
}

/// `[run]` as the fault reader needs it.
#[derive(Debug, Deserialize)]
struct RunView {
    max_time_s: Option<Spanned<f64>>,
    seed: Option<Spanned<f64>>,
}

/// One `[[fault]]` entry as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Entry {
    node: Option<Spanned<String>>,
    message: Option<Spanned<String>>,
    action: Option<Spanned<String>>,
    at_s: Option<Spanned<f64>>,
    until_s: Option<Spanned<f64>>,
    probability: Option<Spanned<f64>>,
    delay_ms: Option<Spanned<f64>>,
    signal: Option<Spanned<String>>,
    value: Option<Spanned<f64>>,
    per_tick: Option<Spanned<f64>>,
    restart_after_s: Option<Spanned<f64>>,
}

impl Entry {
    /// The options only some actions take, by name, where given.
    fn action_fields(&self) -> [(&'static str, Option<usize>); 6] {
        let at = |v: &Option<Spanned<f64>>| v.as_ref().map(|v| v.span().start);
        [
            ("probability", at(&self.probability)),
            ("delay_ms", at(&self.delay_ms)),
            ("signal", self.signal.as_ref().map(|v| v.span().start)),
            ("value", at(&self.value)),
            ("per_tick", at(&self.per_tick)),
            ("restart_after_s", at(&self.restart_after_s)),
        ]
    }
}

/// Read the `[[fault]]` entries and `run.seed` of a scenario file (the rest of the
/// file is the plant's to check): what an ECU binary's `--faults FILE` takes.
pub fn parse(text: &str, file: &str) -> Result<FaultPlan, FaultFileError> {
    from_doc(&Doc::parse(text, file)?)
}

/// [`parse`] of an already parsed file.
pub fn from_doc(doc: &Doc<'_>) -> Result<FaultPlan, FaultFileError> {
    let f: FaultFile = doc.read()?;
    if let Some(v) = &f.faults {
        return Err(doc.err_at(
            v,
            "faults",
            "unknown table: the faults are [[fault]] entries",
        ));
    }
    let run = f.run.as_ref();
    // The run's end, to refuse a fault that would never act (the plant's default: 60 s).
    let end_s = run
        .and_then(|r| r.max_time_s.as_ref())
        .map(|v| *v.get_ref())
        .filter(|x| x.is_finite())
        .unwrap_or(60.0);
    let mut plan = FaultPlan::default();
    if let Some(entries) = &f.fault {
        for (i, e) in entries.get_ref().iter().enumerate() {
            plan.faults.push(entry(doc, i, e, end_s)?);
        }
    }
    plan.seed = doc.in_range(
        run.and_then(|r| r.seed.as_ref()),
        "run.seed",
        0.0,
        9.007_199_254_740_991e15,
        0.0,
    )? as u64;
    Ok(plan)
}

/// Seconds as a whole number of lockstep ticks (5 ms), or why not.
fn on_tick_grid(x: f64) -> Option<Instant> {
    let tick = tick_period().as_micros();
    let us = (x * 1e6).round();
    ((0.0..1e15).contains(&us) && (us - x * 1e6).abs() < 1e-3 && (us as u64).is_multiple_of(tick))
        .then(|| Instant::from_micros(us as u64))
}

/// One `[[fault]]` entry being read: where it is, for errors.
struct EntryReader<'a, 'i> {
    doc: &'a Doc<'i>,
    /// The entry's index in the file.
    i: usize,
    /// The entry's header, for errors about what it lacks.
    off: usize,
    t: &'a Entry,
}

impl EntryReader<'_, '_> {
    fn path(&self, key: &str) -> String {
        format!("fault[{}].{key}", self.i)
    }

    fn err(
        &self,
        at: Option<&Spanned<impl Sized>>,
        key: &str,
        why: impl Into<String>,
    ) -> FaultFileError {
        self.doc.err(
            at.map_or(self.off, |v| v.span().start),
            &self.path(key),
            why,
        )
    }

    /// A time in seconds on the lockstep tick grid, if given (an error if `need`ed).
    fn tick_time(
        &self,
        key: &str,
        v: &Option<Spanned<f64>>,
        need: bool,
    ) -> Result<Option<Instant>, FaultFileError> {
        match self.doc.finite(v.as_ref(), &self.path(key))? {
            None if need => Err(self.err(None::<&Spanned<f64>>, key, "missing")),
            None => Ok(None),
            Some(x) => on_tick_grid(x).map(Some).ok_or_else(|| {
                self.err(
                    v.as_ref(),
                    key,
                    format!("{x} s: give a time ≥ 0 on the 5 ms tick grid"),
                )
            }),
        }
    }

    /// A number the action needs, with where it stands.
    fn needed(&self, key: &str, v: &Option<Spanned<f64>>) -> Result<(f64, usize), FaultFileError> {
        let x = self
            .doc
            .finite(v.as_ref(), &self.path(key))?
            .ok_or_else(|| self.err(None::<&Spanned<f64>>, key, "missing"))?;
        Ok((x, v.as_ref().map_or(self.off, |v| v.span().start)))
    }

    /// Refuse the action options not in `keys`.
    fn only(&self, action: &str, keys: &[&str]) -> Result<(), FaultFileError> {
        for (k, at) in self.t.action_fields() {
            if let (false, Some(o)) = (keys.contains(&k), at) {
                return Err(self
                    .doc
                    .err(o, &self.path(k), format!("does not apply to {action}")));
            }
        }
        Ok(())
    }

    /// The node the entry names: one of the ECUs.
    fn node(&self) -> Result<NodeId, FaultFileError> {
        let ecus = [NodeId::Vcu, NodeId::Hcu, NodeId::Mcu];
        let name =
            self.t.node.as_ref().ok_or_else(|| {
                self.err(None::<&Spanned<f64>>, "node", "missing: VCU, HCU or MCU")
            })?;
        NodeId::from_name(name.get_ref())
            .filter(|n| ecus.contains(n))
            .ok_or_else(|| {
                self.err(
                    Some(name),
                    "node",
                    format!("{:?} is not an ECU: VCU, HCU or MCU", name.get_ref()),
                )
            })
    }

    /// The message the entry names, if any: one `node` sends.
    fn message(&self, node: NodeId) -> Result<Option<&'static MessageInfo>, FaultFileError> {
        let Some(m) = &self.t.message else {
            return Ok(None);
        };
        node.tx_messages()
            .find(|x| x.name == m.get_ref())
            .map(Some)
            .ok_or_else(|| {
                self.err(
                    Some(m),
                    "message",
                    format!(
                        "{} sends no message {:?}; it sends {}",
                        node.name(),
                        m.get_ref(),
                        node.tx_messages()
                            .map(|x| x.name)
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })
    }

    /// The action and its options.
    fn action(
        &self,
        name: &str,
        message: Option<&'static MessageInfo>,
    ) -> Result<Action, FaultFileError> {
        let t = self.t;
        let none = None::<&Spanned<f64>>;
        let e2e_only = |what: &str| -> Result<(), FaultFileError> {
            match message {
                Some(m) if m.e2e.is_none() => Err(self.err(
                    none,
                    "message",
                    format!("{} carries no E2E counter and CRC to {what}", m.name),
                )),
                _ => Ok(()),
            }
        };
        Ok(match name {
            "drop" => {
                self.only(name, &["probability"])?;
                Action::Drop
            }
            "delay" => {
                self.only(name, &["delay_ms"])?;
                let (ms, o) = self.needed("delay_ms", &t.delay_ms)?;
                let d = on_tick_grid(ms / 1000.0)
                    .filter(|d| *d > Instant::ZERO && d.as_micros() <= 10_000_000)
                    .ok_or_else(|| self.doc.err(o, &self.path("delay_ms"), format!("{ms} ms: give 5..10000 ms in whole ticks of 5 ms")))?;
                Action::Delay(Duration::from_micros(d.as_micros()))
            }
            "corrupt_crc" => {
                self.only(name, &["probability"])?;
                e2e_only("corrupt")?;
                Action::CorruptCrc
            }
            "freeze_counter" => {
                self.only(name, &[])?;
                e2e_only("freeze")?;
                Action::FreezeCounter
            }
            "stuck" => {
                self.only(name, &["signal", "value"])?;
                let m = message.ok_or_else(|| self.err(none, "message", "stuck needs the message"))?;
                let sname = t
                    .signal
                    .as_ref()
                    .ok_or_else(|| self.err(none, "signal", "missing"))?;
                let sig = m
                    .signal(sname.get_ref())
                    .filter(|s| s.e2e_role.is_none())
                    .ok_or_else(|| self.err(Some(sname), "signal", format!("{} has no signal {:?}", m.name, sname.get_ref())))?;
                let (x, o) = self.needed("value", &t.value)?;
                let raw = dbc::phys_to_raw(x, sig.factor, sig.offset, sig.min, sig.max, m.name, sig.name)
                    .map_err(|e| self.doc.err(o, &self.path("value"), e.to_string()))?;
                Action::Stuck { signal: sig, raw }
            }
            "babble" => {
                self.only(name, &["per_tick"])?;
                let n = self.doc.in_range(t.per_tick.as_ref(), &self.path("per_tick"), 1.0, 100.0, 20.0)?;
                Action::Babble { per_tick: n as u32 }
            }
            "crash" => {
                self.only(name, &["restart_after_s"])?;
                if message.is_some() {
                    return Err(self.err(none, "message", "a crash stops the whole node: no message"));
                }
                let restart_after = self
                    .tick_time("restart_after_s", &t.restart_after_s, false)?
                    .filter(|d| *d > Instant::ZERO)
                    .map(|d| Duration::from_micros(d.as_micros()));
                Action::Crash { restart_after }
            }
            other => {
                return Err(self.err(
                    t.action.as_ref(),
                    "action",
                    format!("unknown action {other:?}: drop, delay, corrupt_crc, freeze_counter, stuck, babble or crash"),
                ))
            }
        })
    }
}

/// Fault entry `i`: node, message, when, action and its options, with file/line/field errors.
fn entry(doc: &Doc<'_>, i: usize, e: &Spanned<Entry>, end_s: f64) -> Result<Fault, FaultFileError> {
    let r = EntryReader {
        doc,
        i,
        off: e.span().start,
        t: e.get_ref(),
    };
    let t = r.t;
    let node = r.node()?;
    let message = r.message(node)?;
    let from = r.tick_time("at_s", &t.at_s, true)?.unwrap_or(Instant::ZERO);
    if from.as_micros() as f64 * 1e-6 >= end_s {
        return Err(r.err(
            t.at_s.as_ref(),
            "at_s",
            format!(
                "{} s is not before the run's end (run.max_time_s {end_s} s): it would never act",
                from.as_micros() as f64 * 1e-6
            ),
        ));
    }
    let until = r.tick_time("until_s", &t.until_s, false)?;
    if until.is_some_and(|u| u <= from) {
        return Err(r.err(t.until_s.as_ref(), "until_s", "must be later than at_s"));
    }
    let name = t
        .action
        .as_ref()
        .map(|a| a.get_ref().as_str())
        .ok_or_else(|| r.err(None::<&Spanned<f64>>, "action", "missing"))?;
    let action = r.action(name, message)?;
    let probability = doc.in_range(
        t.probability.as_ref(),
        &r.path("probability"),
        0.0,
        1.0,
        1.0,
    )?;
    Ok(Fault {
        node,
        message,
        action,
        from,
        until,
        probability,
    })
}
