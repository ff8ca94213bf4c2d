//! `conformance`: check a `candump -L` log against the DBCs.
//!
//!     conformance BUS.LOG [--map IFACE=NETWORK]... [--tolerance 0.05] [-q]
//!     candump -L vcan0 vcan1 | conformance -
//!     conformance --diff A.LOG B.LOG [--map IFACE=NETWORK]...
//!
//! With `--diff`, two recordings (each from its first frame) compared per message and
//! signal instead (`runtime::compare::diff_logs`): frames, median periods, p99 jitter, each
//! signal's range, and each signal's first difference beyond one step of its resolution,
//! frames paired at B's phase (a value may match A's a frame before or after). Exit 0 when
//! they agree, 1 when not, 2 bad usage or a log that cannot be read (one line).
//!
//! Per network and message: frames, median period against `GenMsgCycleTime`,
//! p50 and p99 of the period's deviation (jitter), E2E counter and CRC errors, DLC
//! and value errors; frames with IDs the network's DBC does not define
//! (foreign); messages of the DBC never seen (missing); the measured bus load.
//! Interfaces map to networks by the DBCs' default interfaces (vcan0, vcan1)
//! unless `--map` says otherwise (e.g. `--map can0=vehicle`).
//!
//! A log of a lockstep run (it holds `SIM_Sync` frames) is read on virtual
//! time: each frame is timed by the tick of the last `SIM_Sync` at or before its
//! timestamp (the kernel's receive time); frames before the first SYNC (Ready
//! beacons) are not timed; bus load has no meaning there and is not given. In a
//! real-time log, the lockstep-only messages are not expected.
//!
//! The frames are taken in time order over the interfaces: a recorder of several
//! interfaces (candump, canlog) keeps each one's order but not the order between them, so
//! a frame is held until every interface has reached its timestamp (at most 65,536 held).
//!
//! The log streams through: it is read line by line, each line bounded (256
//! characters), and only each message's timestamps are kept (8 bytes a frame, for
//! the period's median and percentiles). CAN FD, remote and error frames, overlong
//! and unreadable lines are counted and reported as problems, not refused.
//!
//! Exit codes: 0 no problem, 1 problems found (listed), 2 bad usage or a log
//! that cannot be opened.

use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use dbc::e2e::{Checker, E2eStatus};
use dbc::{Frame, MessageInfo, Network};
use runtime::candump;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Check a candump -L log against dbc/*.dbc: periods, jitter, E2E counters and CRCs, \
             foreign and missing messages, bus load.",
    after_help = "Examples:\n  conformance runs/integrated/bus.log\n  candump -L vcan0 vcan1 | conformance -\n  \
                  conformance can.log --map can0=vehicle --map can1=io\n  \
                  conformance --diff runs/real-hcu/bus.log runs/emulated/bus.log   two runs, message by message\n\n\
                  Exit codes: 0 no problem, 1 problems found, 2 bad usage or a log that cannot be read."
)]
struct Args {
    /// The log (`candump -L` format); `-` reads standard input.
    #[arg(required_unless_present = "diff")]
    log: Option<PathBuf>,
    /// Compare two logs per message and signal instead (periods, jitter, value ranges, first
    /// difference); exit 0 when they agree, 1 when not.
    #[arg(long, num_args = 2, value_names = ["A", "B"], conflicts_with = "log")]
    diff: Option<Vec<PathBuf>>,
    /// Which network an interface carries, e.g. can0=vehicle [default: the DBCs' interfaces,
    /// vcan0=vehicle vcan1=io].
    #[arg(long, value_name = "IFACE=NETWORK", value_parser = parse_map)]
    map: Vec<(String, Network)>,
    /// How far a median period may be from the DBC's cycle time, as a fraction.
    #[arg(long, default_value_t = 0.05, value_parser = parse_tolerance)]
    tolerance: f64,
    /// Print only the problems and the count.
    #[arg(short, long)]
    quiet: bool,
    /// Also write the problems and each interface's first and last frame as JSON to FILE
    /// (what `verdict` reads).
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

fn parse_map(s: &str) -> Result<(String, Network), String> {
    let (iface, net) = s
        .split_once('=')
        .ok_or("takes IFACE=NETWORK, e.g. can0=vehicle")?;
    let n = Network::from_name(net).ok_or_else(|| {
        format!(
            "no network {net:?}; the networks are {}",
            Network::ALL
                .iter()
                .map(|n| n.info().name)
                .collect::<Vec<_>>()
                .join(", ")
        )
    })?;
    Ok((iface.to_string(), n))
}

fn parse_tolerance(s: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .ok()
        .filter(|t| *t > 0.0 && *t < 1.0)
        .ok_or_else(|| "takes a fraction between 0 and 1".to_string())
}

/// Periods of one message, as a histogram (memory independent of the log's length): bins
/// of a ten-thousandth of the cycle time up to [`MAX_CYCLES`] cycles, longer ones counted
/// apart (their longest kept exactly). Percentiles are exact to one bin (0.5 µs for a
/// 5 ms message, 0.1 ms for a 1 s one).
struct Periods {
    cycle_us: u64,
    bins: Vec<u32>,
    over: u64,
    n: u64,
    max_us: u64,
    /// The previous frame's time (µs), for the next period.
    last: Option<u64>,
}

/// Histogram bins per cycle time.
const BINS_PER_CYCLE: u64 = 10_000;
/// Periods up to this many cycle times are binned.
const MAX_CYCLES: u64 = 4;

impl Periods {
    fn new(cycle_us: u64) -> Periods {
        Periods {
            cycle_us: cycle_us.max(1),
            bins: Vec::new(),
            over: 0,
            n: 0,
            max_us: 0,
            last: None,
        }
    }

    /// A frame at `t_us`: one more period unless it is the first or earlier than the last.
    fn at(&mut self, t_us: u64) {
        let Some(last) = self.last else {
            self.last = Some(t_us);
            return;
        };
        let Some(p) = t_us.checked_sub(last) else {
            return;
        };
        self.last = Some(t_us);
        if self.bins.is_empty() {
            self.bins = vec![0; (BINS_PER_CYCLE * MAX_CYCLES) as usize];
        }
        let k = p.saturating_mul(BINS_PER_CYCLE) / self.cycle_us;
        match self.bins.get_mut(k as usize) {
            Some(b) => *b = b.saturating_add(1),
            None => self.over += 1,
        }
        self.n += 1;
        self.max_us = self.max_us.max(p);
    }

    /// A bin's period, ms.
    fn bin_ms(&self, k: u64) -> f64 {
        (k * self.cycle_us) as f64 / BINS_PER_CYCLE as f64 * 1e-3
    }

    /// The rank a percentile `q` takes, as `v[round((n - 1) q)]` of the sorted values.
    fn rank(&self, q: f64) -> u64 {
        ((self.n.saturating_sub(1)) as f64 * q).round() as u64
    }

    /// The `q` percentile of the periods, ms (NaN without one).
    fn period_ms(&self, q: f64) -> f64 {
        if self.n == 0 {
            return f64::NAN;
        }
        let rank = self.rank(q);
        let mut seen = 0u64;
        for (k, &c) in self.bins.iter().enumerate() {
            seen += u64::from(c);
            if seen > rank {
                return self.bin_ms(k as u64);
            }
        }
        self.max_us as f64 * 1e-3
    }

    /// The `q` percentile of the periods' deviation from the cycle time, ms.
    fn jitter_ms(&self, q: f64) -> f64 {
        if self.n == 0 {
            return f64::NAN;
        }
        let rank = self.rank(q);
        let b = BINS_PER_CYCLE as usize;
        let count = |k: Option<usize>| {
            k.and_then(|k| self.bins.get(k))
                .map_or(0, |&c| u64::from(c))
        };
        let mut seen = 0u64;
        for d in 0..self.bins.len() {
            seen += count(Some(b + d));
            if d > 0 {
                seen += count(b.checked_sub(d));
            }
            if seen > rank {
                return self.bin_ms(d as u64);
            }
        }
        self.max_us.saturating_sub(self.cycle_us) as f64 * 1e-3
    }
}

/// What one message did in the log.
struct Stats {
    frames: u64,
    /// Periods on the timestamps (a real-time log) and on the lockstep ticks.
    wall: Periods,
    ticks: Periods,
    checker: Checker,
    counter_errors: u64,
    crc_errors: u64,
    dlc_errors: u64,
    value_errors: u64,
}

impl Stats {
    fn new(m: &MessageInfo) -> Stats {
        let cycle = u64::from(m.cycle_time_ms) * 1000;
        Stats {
            frames: 0,
            wall: Periods::new(cycle),
            ticks: Periods::new(cycle),
            checker: Checker::default(),
            counter_errors: 0,
            crc_errors: 0,
            dlc_errors: 0,
            value_errors: 0,
        }
    }
}

/// Lines of the log that are not classic CAN data frames, by kind.
#[derive(Default)]
struct Odd {
    fd: u64,
    remote: u64,
    error: u64,
    overlong: u64,
    unreadable: u64,
    first_unreadable: Option<(u64, String)>,
}

/// The longest line read, bytes; longer ones are skipped (a log of `/dev/zero` is one
/// endless line). candump -L writes at most about 160 for a 64-byte CAN FD frame.
const MAX_LINE: usize = 256;
/// A line that runs this long without a newline ends the reading (`/dev/zero`).
const GIVE_UP: usize = 1 << 20;
/// Interfaces and foreign identifiers tracked one by one; beyond, they are counted
/// together, so that memory is bounded whatever the log.
const MAX_IFACES: usize = 16;
const MAX_FOREIGN: usize = 64;
/// The latest `SIM_Sync` frames kept to time the frames after them.
const RECENT_SYNCS: usize = 16;

/// One interface's frames.
#[derive(Clone, Copy, Default)]
struct Iface {
    frames: u64,
    first_us: u64,
    last_us: u64,
    /// Frames stamped earlier than the frame before them, and the first one's line.
    out_of_order: u64,
    first_out_of_order: Option<(u64, u64, u64)>,
}

/// Everything the report needs, gathered frame by frame.
struct Tally {
    map: BTreeMap<String, Network>,
    stats: BTreeMap<(Network, &'static str), Stats>,
    /// Frames of diagnostic messages (ISO-TP, sent when a tester asks): counted, not judged.
    diag: BTreeMap<(Network, &'static str), u64>,
    foreign: BTreeMap<(String, String), u64>,
    /// Foreign frames past [`MAX_FOREIGN`] kinds.
    foreign_more: u64,
    ifaces: BTreeMap<String, Iface>,
    /// Frames on interfaces past [`MAX_IFACES`].
    ifaces_more: u64,
    bits: BTreeMap<Network, u64>,
    /// The latest `SIM_Sync` frames: (timestamp, tick).
    syncs: std::collections::VecDeque<(u64, u64)>,
    sync_count: u64,
    /// Consecutive SYNC frames whose tick did not follow the one before.
    sync_out_of_sequence: u64,
    last_tick: Option<u64>,
    max_tick: u64,
    frames: u64,
    span: Option<(u64, u64)>,
    line: u64,
    odd: Odd,
}

impl Tally {
    fn new(map: BTreeMap<String, Network>) -> Tally {
        Tally {
            map,
            stats: BTreeMap::new(),
            diag: BTreeMap::new(),
            foreign: BTreeMap::new(),
            foreign_more: 0,
            ifaces: BTreeMap::new(),
            ifaces_more: 0,
            bits: BTreeMap::new(),
            syncs: std::collections::VecDeque::with_capacity(RECENT_SYNCS),
            sync_count: 0,
            sync_out_of_sequence: 0,
            last_tick: None,
            max_tick: 0,
            frames: 0,
            span: None,
            line: 0,
            odd: Odd::default(),
        }
    }

    fn foreign(&mut self, iface: &str, what: String) {
        let key = (iface.to_string(), what);
        if let Some(n) = self.foreign.get_mut(&key) {
            *n += 1;
        } else if self.foreign.len() < MAX_FOREIGN {
            self.foreign.insert(key, 1);
        } else {
            self.foreign_more += 1;
        }
    }

    /// The interface's account; false when the frame is out of time order on it.
    fn iface(&mut self, iface: &str, time_us: u64) -> bool {
        let line = self.line;
        if !self.ifaces.contains_key(iface) {
            if self.ifaces.len() >= MAX_IFACES {
                self.ifaces_more += 1;
                return true;
            }
            self.ifaces.insert(
                iface.to_string(),
                Iface {
                    first_us: time_us,
                    last_us: time_us,
                    ..Iface::default()
                },
            );
        }
        let Some(i) = self.ifaces.get_mut(iface) else {
            return true;
        };
        i.frames += 1;
        if time_us < i.last_us {
            i.out_of_order += 1;
            i.first_out_of_order
                .get_or_insert((line, time_us, i.last_us));
            return false;
        }
        i.last_us = time_us;
        true
    }

    /// The tick of the latest SYNC at or before `time_us`.
    fn tick_at(&self, time_us: u64) -> Option<u64> {
        self.syncs
            .iter()
            .rev()
            .find(|s| s.0 <= time_us)
            .map(|s| s.1)
    }

    /// One classic data frame as it stands in the log: its interface's account; false
    /// when it is out of time order there.
    fn arrive(&mut self, time_us: u64, iface: &str) -> bool {
        self.frames += 1;
        self.span = Some(match self.span {
            None => (time_us, time_us),
            Some((a, b)) => (a.min(time_us), b.max(time_us)),
        });
        self.iface(iface, time_us)
    }

    /// One classic data frame, in time order over every interface ([`Merge`]).
    fn frame(&mut self, time_us: u64, iface: &str, frame: &Frame, in_order: bool) {
        let Some(net) = self.map.get(iface).copied() else {
            self.foreign(iface, "interface of no network (use --map)".into());
            return;
        };
        *self.bits.entry(net).or_default() += u64::from(dbc::load::frame_bits_worst_case(
            frame.is_extended(),
            frame.len() as u8,
        ));
        let Some(m) = dbc::lookup(net, frame.id()) else {
            let id = format!("{frame:?}");
            let id = id.split('#').next().unwrap_or("").to_string();
            self.foreign(iface, id);
            return;
        };
        if m.diag.is_some() {
            *self.diag.entry((net, m.name)).or_default() += 1;
            return;
        }
        let sync = runtime::lockstep::sync_message();
        if m.id == sync.id && net == sync.network {
            if let Some(c) = runtime::lockstep::Clock::decode(sync, frame) {
                let tick = u64::from(c.tick);
                self.sync_count += 1;
                if self
                    .last_tick
                    .is_some_and(|t| t.checked_add(1) != Some(tick))
                {
                    self.sync_out_of_sequence += 1;
                }
                self.last_tick = Some(tick);
                self.max_tick = self.max_tick.max(tick);
                if self.syncs.len() == RECENT_SYNCS {
                    self.syncs.pop_front();
                }
                self.syncs.push_back((time_us, tick));
            }
        }
        let tick_us = runtime::lockstep::tick_period().as_micros();
        let tick = self.tick_at(time_us);
        let s = self
            .stats
            .entry((net, m.name))
            .or_insert_with(|| Stats::new(m));
        s.frames += 1;
        if in_order {
            s.wall.at(time_us);
        }
        if let Some(k) = tick {
            s.ticks.at(k.saturating_mul(tick_us));
        }
        let data = frame.data();
        if data.len() != usize::from(m.dlc) {
            s.dlc_errors += 1;
            return;
        }
        if let Some(cfg) = m.e2e {
            match s.checker.check(&cfg, data) {
                E2eStatus::WrongCrc => s.crc_errors += 1,
                E2eStatus::Repeated | E2eStatus::WrongSequence | E2eStatus::OkSomeLost => {
                    s.counter_errors += 1
                }
                E2eStatus::Ok | E2eStatus::Initial => {}
            }
        }
        if m.signals
            .iter()
            .any(|sig| !sig.raw_is_valid(sig.extract_raw(data)))
        {
            s.value_errors += 1;
        }
    }

    /// One line that is not a classic data frame: what kind it is.
    fn odd_line(&mut self, number: u64, line: &str, reason: &'static str) {
        let body = line.split_whitespace().nth(2).unwrap_or("");
        let odd = &mut self.odd;
        if body.contains("##") {
            odd.fd += 1;
        } else if body
            .split_once('#')
            .is_some_and(|(_, d)| d.starts_with('R'))
        {
            odd.remote += 1;
        } else if body.split_once('#').is_some_and(|(id, _)| {
            id.len() == 8 && u32::from_str_radix(id, 16).is_ok_and(|v| v & 0x2000_0000 != 0)
        }) {
            odd.error += 1;
        } else {
            odd.unreadable += 1;
            if odd.first_unreadable.is_none() {
                odd.first_unreadable = Some((number, reason.to_string()));
            }
        }
    }

    /// A lockstep log: the time master's SYNC frames, at least two, most of them each
    /// following the one before (one stray frame with SIM_Sync's ID is not a clock).
    fn lockstep(&self) -> bool {
        self.sync_count >= 2 && self.sync_out_of_sequence * 2 < self.sync_count
    }

    /// A message's periods: on virtual time in a lockstep log, on the timestamps otherwise.
    fn periods<'a>(&self, s: &'a Stats) -> &'a Periods {
        if self.lockstep() {
            &s.ticks
        } else {
            &s.wall
        }
    }
}

/// Read a `candump -L` log line by line, each line bounded, into `tally`.
fn read_log(r: impl BufRead, tally: &mut Tally) -> std::io::Result<()> {
    let mut merge = Merge::default();
    let res = read_lines(r, tally, &mut merge);
    merge.finish(tally);
    res
}

fn read_lines(mut r: impl BufRead, tally: &mut Tally, merge: &mut Merge) -> std::io::Result<()> {
    let mut buf = Vec::with_capacity(MAX_LINE);
    let mut number = 0u64;
    loop {
        // One line, keeping at most MAX_LINE bytes of it.
        buf.clear();
        let mut len = 0usize;
        let mut ended = false;
        loop {
            let chunk = r.fill_buf()?;
            if chunk.is_empty() {
                break;
            }
            let (take, newline) = match chunk.iter().position(|&b| b == b'\n') {
                Some(k) => (k + 1, true),
                None => (chunk.len(), false),
            };
            let room = MAX_LINE.saturating_sub(buf.len()).min(take);
            buf.extend_from_slice(&chunk[..room]);
            len += take;
            r.consume(take);
            if len > GIVE_UP {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!(
                        "line {} runs past 1 MiB without an end: not a candump -L log",
                        number + 1
                    ),
                ));
            }
            if newline {
                ended = true;
                break;
            }
        }
        if len == 0 {
            return Ok(());
        }
        number += 1;
        tally.line = number;
        if len > MAX_LINE + 1 || (!ended && len > MAX_LINE) {
            tally.odd.overlong += 1;
            continue;
        }
        let text = String::from_utf8_lossy(&buf);
        let line = text.trim();
        if line.is_empty() {
            continue;
        }
        match candump::parse_line(line) {
            Ok(l) => {
                let in_order = tally.arrive(l.time_us, &l.iface);
                merge.push(l, in_order, tally);
            }
            Err(e) => tally.odd_line(number, line, e.reason),
        }
    }
}

/// Frames the merge holds at most; past it the earliest goes on unmerged.
const MAX_HELD: usize = 1 << 16;

/// A frame held by [`Merge`], ordered by timestamp and then by its place in the log.
struct Held {
    seq: u64,
    line: candump::LogLine,
    in_order: bool,
}

impl Held {
    fn key(&self) -> (u64, u64) {
        (self.line.time_us, self.seq)
    }
}

impl PartialEq for Held {
    fn eq(&self, other: &Held) -> bool {
        self.key() == other.key()
    }
}

impl Eq for Held {}

impl PartialOrd for Held {
    fn partial_cmp(&self, other: &Held) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

impl Ord for Held {
    fn cmp(&self, other: &Held) -> std::cmp::Ordering {
        self.key().cmp(&other.key())
    }
}

/// The log's frames in time order over all interfaces. `candump` with several
/// interfaces reads one socket after the other, so its lines keep each interface's order
/// but not the order between them: when it falls behind, one interface's lines can run
/// ahead of the other's by many frames. A frame is passed on once every interface seen
/// so far has reached its timestamp (each interface's own lines are in order), so that
/// a lockstep log times each frame by the SYNC that really came before it.
#[derive(Default)]
struct Merge {
    held: std::collections::BinaryHeap<std::cmp::Reverse<Held>>,
    /// Each interface's latest timestamp (at most [`MAX_IFACES`] of them).
    reached: BTreeMap<String, u64>,
    seq: u64,
}

impl Merge {
    fn push(&mut self, line: candump::LogLine, in_order: bool, tally: &mut Tally) {
        let t = line.time_us;
        let room = self.reached.len() < MAX_IFACES;
        match self.reached.get_mut(&line.iface) {
            Some(r) => *r = (*r).max(t),
            None if room => {
                self.reached.insert(line.iface.clone(), t);
            }
            None => {}
        }
        self.seq += 1;
        self.held.push(std::cmp::Reverse(Held {
            seq: self.seq,
            line,
            in_order,
        }));
        let upto = self.reached.values().copied().min().unwrap_or(u64::MAX);
        while let Some(std::cmp::Reverse(h)) = self.held.peek() {
            if h.line.time_us > upto && self.held.len() <= MAX_HELD {
                break;
            }
            self.pop(tally);
        }
    }

    fn pop(&mut self, tally: &mut Tally) {
        if let Some(std::cmp::Reverse(h)) = self.held.pop() {
            tally.frame(h.line.time_us, &h.line.iface, &h.line.frame, h.in_order);
        }
    }

    /// The end of the log: pass on everything held.
    fn finish(&mut self, tally: &mut Tally) {
        while !self.held.is_empty() {
            self.pop(tally);
        }
    }
}

/// The report's text and its problems.
struct Report {
    text: String,
    problems: Vec<String>,
    quiet: bool,
}

impl Report {
    /// A line every reader gets.
    fn line(&mut self, s: String) {
        if !self.quiet {
            self.text.push_str(&s);
            self.text.push('\n');
        }
    }
    /// A line that names a problem (printed also with --quiet).
    fn problem(&mut self, s: String) {
        self.text.push_str(&s);
        self.text.push('\n');
        self.problems.push(s);
    }
}

fn report_network(r: &mut Report, t: &Tally, net: Network, tolerance: f64) {
    let lockstep = t.lockstep();
    let info = net.info();
    let span_s = t.span.map_or(0, |(a, b)| b.saturating_sub(a)) as f64 * 1e-6;
    if lockstep {
        r.line(format!(
            "\nnetwork {} (bus load: none on virtual time)",
            info.name
        ));
    } else {
        let load = t.bits.get(&net).map_or(0.0, |b| {
            *b as f64 / span_s.max(1e-9) / f64::from(info.bitrate)
        });
        r.line(format!(
            "\nnetwork {} (measured worst-case load {:.1} % of {} bit/s)",
            info.name,
            load * 100.0,
            info.bitrate
        ));
    }
    r.line(format!(
        "  {:<22} {:>6} {:>7} {:>9} {:>10} {:>10} {:>5} {:>5} {:>5}  verdict",
        "message", "frames", "cycle", "median", "p50 jitter", "p99 jitter", "ctr", "crc", "dlc"
    ));
    for m in info.messages {
        let m: &MessageInfo = m;
        if m.diag.is_some() {
            if let Some(n) = t.diag.get(&(net, m.name)) {
                r.line(format!(
                    "  {:<22} {:>6} {:>7}  diagnostic (ISO-TP, sent when asked): counted, not judged",
                    m.name, n, "-"
                ));
            }
            continue;
        }
        if m.lockstep_only && !lockstep {
            if let Some(s) = t.stats.get(&(net, m.name)) {
                r.problem(format!(
                    "  {:<22} {:>6}  UNEXPECTED: a lockstep-only message in a real-time log (not a time master's clock: {} SIM_Sync in sequence of {})",
                    m.name,
                    s.frames,
                    t.sync_count.saturating_sub(t.sync_out_of_sequence),
                    t.sync_count
                ));
            }
            continue;
        }
        let Some(s) = t.stats.get(&(net, m.name)) else {
            r.problem(format!(
                "  {:<22} {:>6} {:>5}ms {:>9} {:>10} {:>10} {:>5} {:>5} {:>5}  MISSING (from {})",
                m.name,
                0,
                m.cycle_time_ms,
                "-",
                "-",
                "-",
                "-",
                "-",
                "-",
                m.transmitter.name()
            ));
            continue;
        };
        let periods = t.periods(s);
        let median = periods.period_ms(0.5);
        let cycle = f64::from(m.cycle_time_ms);
        let p99 = periods.jitter_ms(0.99);
        let p50 = periods.jitter_ms(0.5);
        let bound_ms = f64::from(m.jitter_p99_max_us) * 1e-3;
        let period_ok = (median - cycle).abs() <= tolerance * cycle;
        // NaN (a single frame): no period to judge, and the median check already failed.
        // On virtual time a frame is on its tick: jitter there is only the mapping of
        // timestamps to ticks, not a sender's, and is not judged.
        let jitter_ok = lockstep || p99.is_nan() || p99 <= bound_ms;
        let e2e_ok =
            s.crc_errors == 0 && s.counter_errors == 0 && s.dlc_errors == 0 && s.value_errors == 0;
        let row = format!(
            "  {:<22} {:>6} {:>5}ms {:>7.2}ms {:>8.2}ms {:>8.2}ms {:>5} {:>5} {:>5}  {}",
            m.name,
            s.frames,
            m.cycle_time_ms,
            median,
            p50,
            p99,
            s.counter_errors,
            s.crc_errors,
            s.dlc_errors,
            if !period_ok {
                format!("PERIOD off by more than {:.0} %", tolerance * 100.0)
            } else if !e2e_ok {
                "E2E/DLC/value errors".to_string()
            } else if !jitter_ok {
                format!("JITTER p99 above its bound {bound_ms:.2}ms")
            } else {
                "ok".to_string()
            }
        );
        if period_ok && e2e_ok && jitter_ok {
            r.line(row);
        } else {
            r.problem(row);
        }
    }
}

fn report(t: &Tally, file: &str, tolerance: f64, quiet: bool) -> Report {
    let mut r = Report {
        text: String::new(),
        problems: Vec::new(),
        quiet,
    };
    if t.lockstep() {
        let tick_ms = runtime::lockstep::tick_period().as_micros() / 1000;
        r.line(format!(
            "conformance of {file}: {} frames over {} ticks of {tick_ms} ms (a lockstep log: periods on virtual time)",
            t.frames, t.max_tick
        ));
        if t.sync_out_of_sequence > 0 {
            r.problem(format!(
                "CLOCK: {} of {} SIM_Sync frames do not follow the tick before (a second time master, or frames lost)",
                t.sync_out_of_sequence, t.sync_count
            ));
        }
    } else {
        let span_s = t.span.map_or(0, |(a, b)| b.saturating_sub(a)) as f64 * 1e-6;
        r.line(format!(
            "conformance of {file}: {} frames over {span_s:.2} s",
            t.frames
        ));
    }
    for &net in Network::ALL {
        report_network(&mut r, t, net, tolerance);
    }
    for (iface, i) in &t.ifaces {
        if let Some((line, at, before)) = i.first_out_of_order {
            r.problem(format!(
                "OUT OF ORDER: {} frames on {iface} stamped earlier than the frame before them (the first: line {line}, {:.6} after {:.6})",
                i.out_of_order,
                at as f64 * 1e-6,
                before as f64 * 1e-6
            ));
        }
    }
    if t.ifaces_more > 0 {
        r.problem(format!(
            "FOREIGN: {} frames on more than {MAX_IFACES} interfaces (not tracked one by one)",
            t.ifaces_more
        ));
    }
    for ((iface, what), n) in &t.foreign {
        r.problem(format!("FOREIGN: {n} frames on {iface}: {what}"));
    }
    if t.foreign_more > 0 {
        r.problem(format!(
            "FOREIGN: and {} more frames of other foreign IDs or interfaces (past the {MAX_FOREIGN} tracked)",
            t.foreign_more
        ));
    }
    // Lines that are not classic CAN data frames: reported, not refused.
    let odd = &t.odd;
    for (n, what) in [
        (odd.fd, "CAN FD frames (the DBCs' networks are classic CAN)"),
        (
            odd.remote,
            "remote frames (no message of the DBCs is requested)",
        ),
        (odd.error, "error frames (the bus reported errors)"),
        (odd.overlong, "lines longer than 256 characters (skipped)"),
    ] {
        if n > 0 {
            r.problem(format!("NOT CLASSIC CAN DATA: {n} {what}"));
        }
    }
    if let Some((line, reason)) = &odd.first_unreadable {
        r.problem(format!(
            "UNREADABLE: {} lines that are not candump -L (the first, line {line}: {reason})",
            odd.unreadable
        ));
    }
    r
}

/// What `verdict` reads of this report (`--json`).
fn account(t: &Tally, r: &Report) -> runtime::verdict::LogAccount {
    runtime::verdict::LogAccount {
        problems: r.problems.clone(),
        interfaces: t
            .ifaces
            .iter()
            .map(|(iface, i)| runtime::verdict::LogSpan {
                iface: iface.clone(),
                frames: i.frames,
                first_us: i.first_us,
                last_us: i.last_us,
            })
            .collect(),
        lockstep: t.lockstep(),
    }
}

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let mut map: BTreeMap<String, Network> = Network::ALL
        .iter()
        .map(|&n| (n.info().default_interface.to_string(), n))
        .collect();
    map.extend(args.map.iter().cloned());
    if let Some(pair) = &args.diff {
        return diff(pair, &map);
    }
    let Some(log) = &args.log else {
        eprintln!("error: a log to check, or --diff A B");
        return ExitCode::from(2);
    };
    let mut tally = Tally::new(map);
    let file = log.display().to_string();
    let read = if file == "-" {
        read_log(std::io::stdin().lock(), &mut tally)
    } else {
        std::fs::File::open(log)
            .and_then(|f| read_log(std::io::BufReader::with_capacity(1 << 16, f), &mut tally))
    };
    if let Err(e) = read {
        eprintln!("error: cannot read {file}: {e}");
        return ExitCode::from(2);
    }
    let r = report(&tally, &file, args.tolerance, args.quiet);
    print!("{}", r.text);
    println!("\nconformance: {} problems", r.problems.len());
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&account(&tally, &r)).unwrap_or_default();
        if let Err(e) = std::fs::write(path, text + "\n") {
            eprintln!("error: cannot write {}: {e}", path.display());
            return ExitCode::from(2);
        }
    }
    if !r.problems.is_empty() {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

/// `--diff A B`: two recordings compared per message and signal.
fn diff(pair: &[PathBuf], map: &BTreeMap<String, Network>) -> ExitCode {
    let mut logs = Vec::new();
    for p in pair {
        let name = p.display().to_string();
        let text = match std::fs::read_to_string(p) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("error: cannot read {name}: {e}");
                return ExitCode::from(2);
            }
        };
        match runtime::compare::load(&text, map) {
            Ok(l) => logs.push(l),
            Err(e) => {
                eprintln!("error: {name}: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let d = runtime::compare::diff_logs(&logs[0], &logs[1], &runtime::compare::Tolerances::new());
    print!(
        "{}",
        runtime::compare::diff_text(
            &d,
            &pair[0].display().to_string(),
            &pair[1].display().to_string()
        )
    );
    if runtime::compare::logs_agree(&d) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
