//! Two recordings of a bus, or a recording and what a unit under test answered, compared
//! message by message and signal by signal (`plant replay`, `conformance --diff`).
//!
//! A value difference is a signal whose values differ by more than one step of its
//! resolution (or a tolerance given per signal); the protection signals (E2E's CRC and
//! counter, SecOC's freshness and MAC) are not compared, a replay starting its own
//! counters. On virtual time frames pair in order and must come at the recorded instants
//! (within a bound); on a real bus a unit keeps its own cycle, so frames pair at its phase
//! and a value may match the recorded one a frame before or after.

use std::collections::BTreeMap;

use dbc::{MessageInfo, Network, NodeId};

use crate::candump::LogLine;
use crate::node::{Node, Outbox};
use crate::time::{Duration, Instant};

mod logdiff;
mod realtime;
pub use logdiff::*;
pub use realtime::*;

/// Why a log cannot be read.
#[derive(Debug, Clone, PartialEq)]
pub enum LogError {
    /// The log has no frame.
    Empty,
    /// A line of the log does not parse (1-based line).
    Parse { line: usize, reason: String },
    /// A line's interface maps to no network.
    UnknownInterface { line: usize, iface: String },
    /// A line's frame is no message of its network's DBC.
    UnknownFrame { line: usize, iface: String, id: u32 },
    /// The log's times go backwards.
    OutOfOrder { line: usize },
}

impl std::fmt::Display for LogError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            LogError::Empty => write!(f, "the log has no frame"),
            LogError::Parse { line, reason } => write!(f, "line {line}: {reason}"),
            LogError::UnknownInterface { line, iface } => write!(
                f,
                "line {line}: interface {iface} is on no network (the DBCs' are vcan0 = vehicle, vcan1 = io; use --map IFACE=NETWORK)"
            ),
            LogError::UnknownFrame { line, iface, id } => write!(
                f,
                "line {line}: {iface} frame 0x{id:03X} is no message of that network's DBC"
            ),
            LogError::OutOfOrder { line } => {
                write!(f, "line {line}: stamped earlier than the line before it")
            }
        }
    }
}

/// One frame of the log on virtual time.
#[derive(Clone, Copy, Debug)]
pub struct Timed {
    /// Since the log's first frame.
    pub at: Instant,
    /// Its network.
    pub network: Network,
    /// Its message.
    pub message: &'static MessageInfo,
    /// The frame.
    pub frame: dbc::Frame,
}

/// `IFACE=NETWORK` (a command line's `--map can0=vehicle`): the interface and the network.
pub fn parse_map(s: &str) -> Result<(String, Network), String> {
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

/// The interfaces of the DBCs' default names (vcan0, vcan1) and `extra` (IFACE, NETWORK).
pub fn interface_map(extra: &[(String, Network)]) -> BTreeMap<String, Network> {
    let mut m: BTreeMap<String, Network> = Network::ALL
        .iter()
        .map(|&n| (n.info().default_interface.to_string(), n))
        .collect();
    m.extend(extra.iter().cloned());
    m
}

/// Read a log (`candump -L` lines) into frames on virtual time; every frame must be a
/// message of its network's DBC.
pub fn load(text: &str, map: &BTreeMap<String, Network>) -> Result<Vec<Timed>, LogError> {
    let mut out = Vec::new();
    let mut t0 = None;
    let mut last = 0;
    for (k, raw) in text.lines().enumerate() {
        let line = k + 1;
        if raw.trim().is_empty() {
            continue;
        }
        let l: LogLine = crate::candump::parse_line(raw).map_err(|e| LogError::Parse {
            line,
            reason: e.reason.to_string(),
        })?;
        let network = map
            .get(&l.iface)
            .copied()
            .ok_or_else(|| LogError::UnknownInterface {
                line,
                iface: l.iface.clone(),
            })?;
        let message = dbc::lookup(network, l.frame.id()).ok_or_else(|| LogError::UnknownFrame {
            line,
            iface: l.iface.clone(),
            id: l.frame.raw_id(),
        })?;
        if l.time_us < last {
            return Err(LogError::OutOfOrder { line });
        }
        last = l.time_us;
        let t0 = *t0.get_or_insert(l.time_us);
        out.push(Timed {
            at: Instant::from_micros(l.time_us - t0),
            network,
            message,
            frame: l.frame,
        });
    }
    if out.is_empty() {
        return Err(LogError::Empty);
    }
    Ok(out)
}

/// Per-signal tolerances, physical units, keyed `MESSAGE.SIGNAL`.
pub type Tolerances = BTreeMap<String, f64>;

/// Read a tolerance file: a `[tolerance]` table of `"MESSAGE.SIGNAL" = value` (physical
/// units); every key must name a signal of the DBCs.
pub fn parse_tolerances(text: &str, name: &str) -> Result<Tolerances, String> {
    let doc: toml::Table = text.parse().map_err(|e| format!("{name}: {e}"))?;
    let mut out = Tolerances::new();
    for (key, v) in &doc {
        if key != "tolerance" {
            return Err(format!(
                "{name}: unknown section [{key}] (only [tolerance])"
            ));
        }
        let t = v
            .as_table()
            .ok_or_else(|| format!("{name}: tolerance must be a table"))?;
        for (k, v) in t {
            let (m, s) = k
                .split_once('.')
                .ok_or_else(|| format!("{name}: {k}: takes MESSAGE.SIGNAL"))?;
            let known = Network::ALL
                .iter()
                .flat_map(|n| n.info().messages.iter())
                .any(|info| info.name == m && info.signal(s).is_some());
            if !known {
                return Err(format!("{name}: {k}: no such signal in the DBCs"));
            }
            let x = v
                .as_float()
                .or_else(|| v.as_integer().map(|i| i as f64))
                .filter(|x| x.is_finite() && *x >= 0.0)
                .ok_or_else(|| format!("{name}: {k}: takes a number ≥ 0"))?;
            out.insert(k.clone(), x);
        }
    }
    Ok(out)
}

/// How one signal differs.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SignalDiff {
    /// Signal name.
    pub signal: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// The bound a difference must pass, physical units.
    pub tolerance: f64,
    /// Frames whose values differ beyond it.
    pub frames: usize,
    /// The recorded time of the first, s.
    pub first_s: f64,
    /// Recorded and replayed value there.
    pub first: (f64, f64),
    /// The largest difference.
    pub max_abs: f64,
    /// (time s, recorded, replayed) of every paired frame, for the figure.
    #[serde(skip)]
    pub series: Vec<(f64, f64, f64)>,
}

/// How one message compares.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MessageDiff {
    /// Message name.
    pub message: &'static str,
    /// Frames in the log, and sent in the replay.
    pub recorded: usize,
    /// See `recorded`.
    pub replayed: usize,
    /// Mean period of each, ms (none with fewer than two frames).
    pub period_ms: (Option<f64>, Option<f64>),
    /// Replayed minus recorded time of paired frames: mean and largest magnitude, µs.
    pub phase_mean_us: f64,
    /// See `phase_mean_us`.
    pub phase_max_us: u64,
    /// The recorded time of the first paired frame off by more than the timing bound, s.
    pub first_late_s: Option<f64>,
    /// Signals that differ.
    pub signals: Vec<SignalDiff>,
}

impl MessageDiff {
    /// Within tolerance: as many frames, in time, no signal differing.
    pub fn within(&self) -> bool {
        self.recorded == self.replayed && self.first_late_s.is_none() && self.signals.is_empty()
    }
}

/// The comparison.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Report {
    /// The ECU under test.
    pub node: &'static str,
    /// Frames the ECU was given.
    pub inputs: usize,
    /// The timing bound, µs.
    pub timing_bound_us: u64,
    /// Every message the node sends, in the DBC's order.
    pub messages: Vec<MessageDiff>,
    /// Real time: where the unit's phase moved during the replay (a stall of the unit or of
    /// the player holds a clock): from when (s, the log's time) and to what (µs). Empty on
    /// virtual time and for a unit that kept its phase.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub phase_moves: Vec<(f64, f64)>,
}

impl Report {
    /// Every message within tolerance.
    pub fn within(&self) -> bool {
        self.messages.iter().all(MessageDiff::within)
    }
}

/// True for a signal a replay does not compare: E2E's CRC and counter, SecOC's freshness
/// and MAC.
fn protection(m: &MessageInfo, s: &dbc::SignalInfo) -> bool {
    (m.e2e.is_some() && (s.name == "CRC" || s.name == "Counter")) || m.secoc.is_some()
}

fn mean_period_ms(frames: &[&Timed]) -> Option<f64> {
    let (first, last) = (frames.first()?, frames.last()?);
    (frames.len() >= 2).then(|| {
        last.at.saturating_since(first.at).as_micros() as f64 / 1e3 / (frames.len() - 1) as f64
    })
}

/// Compare what `node` sent in the replay with the log's frames of it.
pub fn compare(
    node: NodeId,
    log: &[Timed],
    replayed: &[Timed],
    tolerances: &Tolerances,
    timing: Duration,
) -> Report {
    let inputs = log.iter().filter(|t| t.message.transmitter != node).count();
    let mut messages = Vec::new();
    for info in node.tx_messages() {
        let rec: Vec<&Timed> = log
            .iter()
            .filter(|t| std::ptr::eq(t.message, info))
            .collect();
        let rep: Vec<&Timed> = replayed
            .iter()
            .filter(|t| std::ptr::eq(t.message, info))
            .collect();
        if rec.is_empty() && rep.is_empty() {
            continue;
        }
        messages.push(compare_message(info, &rec, &rep, tolerances, timing));
    }
    Report {
        node: node.name(),
        inputs,
        timing_bound_us: timing.as_micros(),
        phase_moves: Vec::new(),
        messages,
    }
}

fn compare_message(
    info: &'static MessageInfo,
    rec: &[&Timed],
    rep: &[&Timed],
    tolerances: &Tolerances,
    timing: Duration,
) -> MessageDiff {
    let pairs = rec.len().min(rep.len());
    let mut phase_sum = 0i128;
    let mut phase_max = 0u64;
    let mut first_late = None;
    for (a, b) in rec.iter().zip(rep) {
        let d = b.at.as_micros() as i128 - a.at.as_micros() as i128;
        phase_sum += d;
        phase_max = phase_max.max(d.unsigned_abs() as u64);
        if d.unsigned_abs() > u128::from(timing.as_micros()) && first_late.is_none() {
            first_late = Some(a.at.as_micros() as f64 * 1e-6);
        }
    }
    let mut signals = Vec::new();
    for s in info.signals.iter().filter(|s| !protection(info, s)) {
        let key = format!("{}.{}", info.name, s.name);
        // One step of the resolution is no difference (rounding), unless a tolerance is given.
        let tolerance = tolerances.get(&key).copied().unwrap_or(s.factor.abs());
        let points = rec.iter().zip(rep).map(|(a, b)| {
            let (x, y) = (value(s, &a.frame), value(s, &b.frame));
            (a.at.as_micros() as f64 * 1e-6, x, y, (x - y).abs())
        });
        signals.extend(signal_diff(s, tolerance, points));
    }
    MessageDiff {
        message: info.name,
        recorded: rec.len(),
        replayed: rep.len(),
        period_ms: (mean_period_ms(rec), mean_period_ms(rep)),
        phase_mean_us: if pairs > 0 {
            phase_sum as f64 / pairs as f64
        } else {
            0.0
        },
        phase_max_us: phase_max,
        first_late_s: first_late,
        signals,
    }
}

/// How a signal differs over its paired frames, each (recorded time s, recorded value,
/// replayed value, how far off): none when no frame is off past `tolerance` (by more than
/// the rounding of physical values).
fn signal_diff(
    s: &'static dbc::SignalInfo,
    tolerance: f64,
    points: impl Iterator<Item = (f64, f64, f64, f64)>,
) -> Option<SignalDiff> {
    let mut d: Option<SignalDiff> = None;
    let mut series = Vec::new();
    for (t, x, y, off) in points {
        series.push((t, x, y));
        if off > tolerance * (1.0 + 1e-9) {
            let e = d.get_or_insert(SignalDiff {
                signal: s.name,
                unit: s.unit,
                tolerance,
                frames: 0,
                first_s: t,
                first: (x, y),
                max_abs: 0.0,
                series: Vec::new(),
            });
            e.frames += 1;
            e.max_abs = e.max_abs.max(off);
        }
    }
    d.map(|mut e| {
        e.series = series;
        e
    })
}

fn value(s: &dbc::SignalInfo, f: &dbc::Frame) -> f64 {
    let mut d = [0u8; 8];
    let n = f.len().min(8);
    d[..n].copy_from_slice(&f.data()[..n]);
    s.to_physical(s.extract_raw(&d))
}

/// The report as text: one line per message, and one per differing signal.
pub fn text(r: &Report) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{} replayed on {} frames of the log; timing bound {} µs",
        r.node, r.inputs, r.timing_bound_us
    );
    for m in &r.messages {
        let per = |p: Option<f64>| p.map_or("-".to_string(), |p| format!("{p:.3}"));
        let _ = writeln!(
            s,
            "{} {:<22} frames {} / {}  period {} / {} ms  phase mean {:.0} µs, max {} µs{}",
            if m.within() { "ok  " } else { "DIFF" },
            m.message,
            m.recorded,
            m.replayed,
            per(m.period_ms.0),
            per(m.period_ms.1),
            m.phase_mean_us,
            m.phase_max_us,
            m.first_late_s
                .map_or(String::new(), |t| format!("  late from {t:.3} s"))
        );
        for d in &m.signals {
            let _ = writeln!(
                s,
                "     {}.{}: {} frames beyond {} {}, first at {:.3} s ({} recorded, {} replayed), max {:.6}",
                m.message, d.signal, d.frames, d.tolerance, d.unit, d.first_s, d.first.0, d.first.1, d.max_abs
            );
        }
    }
    for (at, us) in &r.phase_moves {
        let _ = writeln!(
            s,
            "     the unit's phase moved at {at:.3} s to {us:.0} µs (a clock held by a stall)"
        );
    }
    let _ = writeln!(
        s,
        "{}",
        if r.within() {
            "within tolerance"
        } else {
            "NOT within tolerance"
        }
    );
    s
}
