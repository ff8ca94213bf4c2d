//! What a bus log holds, per interface and message, read line by line in bounded
//! memory: counts, periods, E2E verdicts, the lockstep's syncs; several logs merged in
//! time order.

use super::*;

/// Periods of one message, as a histogram (memory independent of the log's length): bins
/// of a ten-thousandth of the cycle time up to [`MAX_CYCLES`] cycles, longer ones counted
/// apart (their longest kept exactly). Percentiles are exact to one bin (0.5 µs for a
/// 5 ms message, 0.1 ms for a 1 s one).
pub(super) struct Periods {
    pub(super) cycle_us: u64,
    pub(super) bins: Vec<u32>,
    pub(super) over: u64,
    pub(super) n: u64,
    pub(super) max_us: u64,
    /// The previous frame's time (µs), for the next period.
    pub(super) last: Option<u64>,
}

/// Histogram bins per cycle time.
pub(super) const BINS_PER_CYCLE: u64 = 10_000;
/// Periods up to this many cycle times are binned.
pub(super) const MAX_CYCLES: u64 = 4;

impl Periods {
    pub(super) fn new(cycle_us: u64) -> Periods {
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
    pub(super) fn at(&mut self, t_us: u64) {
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
    pub(super) fn bin_ms(&self, k: u64) -> f64 {
        (k * self.cycle_us) as f64 / BINS_PER_CYCLE as f64 * 1e-3
    }

    /// The rank a percentile `q` takes, as `v[round((n - 1) q)]` of the sorted values.
    pub(super) fn rank(&self, q: f64) -> u64 {
        ((self.n.saturating_sub(1)) as f64 * q).round() as u64
    }

    /// The `q` percentile of the periods, ms (NaN without one).
    pub(super) fn period_ms(&self, q: f64) -> f64 {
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
    pub(super) fn jitter_ms(&self, q: f64) -> f64 {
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
pub(super) struct Stats {
    pub(super) frames: u64,
    /// Periods on the timestamps (a real-time log) and on the lockstep ticks.
    pub(super) wall: Periods,
    pub(super) ticks: Periods,
    pub(super) checker: Checker,
    pub(super) counter_errors: u64,
    pub(super) crc_errors: u64,
    pub(super) dlc_errors: u64,
    pub(super) value_errors: u64,
}

impl Stats {
    pub(super) fn new(m: &MessageInfo) -> Stats {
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
pub(super) struct Odd {
    pub(super) fd: u64,
    pub(super) remote: u64,
    pub(super) error: u64,
    pub(super) overlong: u64,
    pub(super) unreadable: u64,
    pub(super) first_unreadable: Option<(u64, String)>,
}

/// The longest line read, bytes; longer ones are skipped (a log of `/dev/zero` is one
/// endless line). candump -L writes at most about 160 for a 64-byte CAN FD frame.
pub(super) const MAX_LINE: usize = 256;
/// A line that runs this long without a newline ends the reading (`/dev/zero`).
pub(super) const GIVE_UP: usize = 1 << 20;
/// Interfaces and foreign identifiers tracked one by one; beyond, they are counted
/// together, so that memory is bounded whatever the log.
pub(super) const MAX_IFACES: usize = 16;
pub(super) const MAX_FOREIGN: usize = 64;
/// The latest `SIM_Sync` frames kept to time the frames after them.
pub(super) const RECENT_SYNCS: usize = 16;

/// One interface's frames.
#[derive(Clone, Copy, Default)]
pub(super) struct Iface {
    pub(super) frames: u64,
    pub(super) first_us: u64,
    pub(super) last_us: u64,
    /// Frames stamped earlier than the frame before them, and the first one's line.
    pub(super) out_of_order: u64,
    pub(super) first_out_of_order: Option<(u64, u64, u64)>,
}

/// Everything the report needs, gathered frame by frame.
pub(super) struct Tally {
    pub(super) map: BTreeMap<String, Network>,
    pub(super) stats: BTreeMap<(Network, &'static str), Stats>,
    /// Frames of diagnostic messages (ISO-TP, sent when a tester asks): counted, not judged.
    pub(super) diag: BTreeMap<(Network, &'static str), u64>,
    pub(super) foreign: BTreeMap<(String, String), u64>,
    /// Foreign frames past [`MAX_FOREIGN`] kinds.
    pub(super) foreign_more: u64,
    pub(super) ifaces: BTreeMap<String, Iface>,
    /// Frames on interfaces past [`MAX_IFACES`].
    pub(super) ifaces_more: u64,
    pub(super) bits: BTreeMap<Network, u64>,
    /// The latest `SIM_Sync` frames: (timestamp, tick).
    pub(super) syncs: std::collections::VecDeque<(u64, u64)>,
    pub(super) sync_count: u64,
    /// Consecutive SYNC frames whose tick did not follow the one before.
    pub(super) sync_out_of_sequence: u64,
    pub(super) last_tick: Option<u64>,
    pub(super) max_tick: u64,
    pub(super) frames: u64,
    pub(super) span: Option<(u64, u64)>,
    pub(super) line: u64,
    pub(super) odd: Odd,
}

impl Tally {
    pub(super) fn new(map: BTreeMap<String, Network>) -> Tally {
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

    pub(super) fn foreign(&mut self, iface: &str, what: String) {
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
    pub(super) fn iface(&mut self, iface: &str, time_us: u64) -> bool {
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
    pub(super) fn tick_at(&self, time_us: u64) -> Option<u64> {
        self.syncs
            .iter()
            .rev()
            .find(|s| s.0 <= time_us)
            .map(|s| s.1)
    }

    /// One classic data frame as it stands in the log: its interface's account; false
    /// when it is out of time order there.
    pub(super) fn arrive(&mut self, time_us: u64, iface: &str) -> bool {
        self.frames += 1;
        self.span = Some(match self.span {
            None => (time_us, time_us),
            Some((a, b)) => (a.min(time_us), b.max(time_us)),
        });
        self.iface(iface, time_us)
    }

    /// One classic data frame, in time order over every interface ([`Merge`]).
    pub(super) fn frame(&mut self, time_us: u64, iface: &str, frame: &Frame, in_order: bool) {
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
    pub(super) fn odd_line(&mut self, number: u64, line: &str, reason: &'static str) {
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
    pub(super) fn lockstep(&self) -> bool {
        self.sync_count >= 2 && self.sync_out_of_sequence * 2 < self.sync_count
    }

    /// A message's periods: on virtual time in a lockstep log, on the timestamps otherwise.
    pub(super) fn periods<'a>(&self, s: &'a Stats) -> &'a Periods {
        if self.lockstep() {
            &s.ticks
        } else {
            &s.wall
        }
    }
}

/// Read a `candump -L` log line by line, each line bounded, into `tally`.
pub(super) fn read_log(r: impl BufRead, tally: &mut Tally) -> std::io::Result<()> {
    let mut merge = Merge::default();
    let res = read_lines(r, tally, &mut merge);
    merge.finish(tally);
    res
}

pub(super) fn read_lines(
    mut r: impl BufRead,
    tally: &mut Tally,
    merge: &mut Merge,
) -> std::io::Result<()> {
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
pub(super) const MAX_HELD: usize = 1 << 16;

/// A frame held by [`Merge`], ordered by timestamp and then by its place in the log.
pub(super) struct Held {
    pub(super) seq: u64,
    pub(super) line: candump::LogLine,
    pub(super) in_order: bool,
}

impl Held {
    pub(super) fn key(&self) -> (u64, u64) {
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
pub(super) struct Merge {
    pub(super) held: std::collections::BinaryHeap<std::cmp::Reverse<Held>>,
    /// Each interface's latest timestamp (at most [`MAX_IFACES`] of them).
    pub(super) reached: BTreeMap<String, u64>,
    pub(super) seq: u64,
}

impl Merge {
    pub(super) fn push(&mut self, line: candump::LogLine, in_order: bool, tally: &mut Tally) {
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

    pub(super) fn pop(&mut self, tally: &mut Tally) {
        if let Some(std::cmp::Reverse(h)) = self.held.pop() {
            tally.frame(h.line.time_us, &h.line.iface, &h.line.frame, h.in_order);
        }
    }

    /// The end of the log: pass on everything held.
    pub(super) fn finish(&mut self, tally: &mut Tally) {
        while !self.held.is_empty() {
            self.pop(tally);
        }
    }
}
