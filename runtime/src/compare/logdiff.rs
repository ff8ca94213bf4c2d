//! Two recordings of one bus against each other (`conformance --diff A B`): per
//! message, its count, period, jitter and each signal's range.

use super::*;

/// One signal's range in each of two logs.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SignalRange {
    /// Signal name.
    pub signal: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// Least and greatest value in the first log (none without frames).
    pub a: Option<(f64, f64)>,
    /// The same in the second.
    pub b: Option<(f64, f64)>,
}

/// One message in two logs.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct MessageLogDiff {
    /// Its network.
    pub network: &'static str,
    /// Median period in each, ms.
    pub period_ms: (Option<f64>, Option<f64>),
    /// 99th percentile of the periods' deviation from the DBC's cycle time in each, µs.
    pub jitter_p99_us: (Option<u64>, Option<u64>),
    /// The frames paired at the second's phase and compared signal by signal (as a unit on
    /// a real bus against a recording: a value may match the other's a frame before or
    /// after).
    pub compared: MessageDiff,
    /// Each compared signal's range in each log.
    pub ranges: Vec<SignalRange>,
}

pub(super) fn median_period_ms(frames: &[&Timed]) -> Option<f64> {
    let mut d: Vec<u64> = frames
        .windows(2)
        .map(|w| w[1].at.saturating_since(w[0].at).as_micros())
        .collect();
    d.sort_unstable();
    d.get(d.len() / 2).map(|&x| x as f64 / 1e3)
}

pub(super) fn jitter_p99_us(info: &MessageInfo, frames: &[&Timed]) -> Option<u64> {
    if !info.is_cyclic() {
        return None;
    }
    let cycle = info.cycle_time_us() as i64;
    let mut d: Vec<u64> = frames
        .windows(2)
        .map(|w| (w[1].at.saturating_since(w[0].at).as_micros() as i64 - cycle).unsigned_abs())
        .collect();
    d.sort_unstable();
    d.get((d.len() * 99 / 100).min(d.len().saturating_sub(1)))
        .copied()
}

pub(super) fn range(s: &dbc::SignalInfo, frames: &[&Timed]) -> Option<(f64, f64)> {
    frames
        .iter()
        .map(|t| value(s, &t.frame))
        .fold(None, |r, v| match r {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// Two recordings (`a`, `b`, each from its first frame) compared per message: frames,
/// periods, jitter, each signal's range, and each signal's first difference.
pub fn diff_logs<'a>(
    a: &'a [Timed],
    b: &'a [Timed],
    tolerances: &Tolerances,
) -> Vec<MessageLogDiff> {
    let mut out = Vec::new();
    let of = |log: &'a [Timed], info: &'static MessageInfo| -> Vec<&'a Timed> {
        log.iter()
            .filter(|t| std::ptr::eq(t.message, info))
            .collect()
    };
    // Each sender's phase, one for all its messages where its cycles nest (as a replay
    // pairs a unit's), B's against A's.
    let mut tracks: Vec<(NodeId, Option<super::realtime::PhaseTrack>)> = Vec::new();
    for &net in Network::ALL {
        for &info in net.info().messages {
            let fa = of(a, info);
            let fb = of(b, info);
            if fa.is_empty() && fb.is_empty() {
                continue;
            }
            let node = info.transmitter;
            if !tracks.iter().any(|(n, _)| *n == node) {
                let t = super::realtime::unit_phase(node, |m| (of(a, m), of(b, m)));
                tracks.push((node, t));
            }
            let track = tracks
                .iter()
                .find(|(n, _)| *n == node)
                .and_then(|(_, t)| t.as_ref());
            let ranges = info
                .signals
                .iter()
                .filter(|s| !protection(info, s))
                .map(|s| SignalRange {
                    signal: s.name,
                    unit: s.unit,
                    a: range(s, &fa),
                    b: range(s, &fb),
                })
                .collect();
            out.push(MessageLogDiff {
                network: net.info().name,
                period_ms: (median_period_ms(&fa), median_period_ms(&fb)),
                jitter_p99_us: (jitter_p99_us(info, &fa), jitter_p99_us(info, &fb)),
                compared: compare_message_realtime(info, &fa, &fb, tolerances, track),
                ranges,
            });
        }
    }
    out
}

/// True when the two logs agree: every message in both, paired frame for frame, no
/// signal differing.
pub fn logs_agree(d: &[MessageLogDiff]) -> bool {
    d.iter().all(|m| m.compared.within())
}

/// The comparison of two logs as text: a line per message, one per differing signal.
pub fn diff_text(d: &[MessageLogDiff], a: &str, b: &str) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(s, "A = {a}\nB = {b}");
    let ms = |p: Option<f64>| p.map_or("-".to_string(), |p| format!("{p:.3}"));
    let us = |p: Option<u64>| p.map_or("-".to_string(), |p| p.to_string());
    for m in d {
        let c = &m.compared;
        let _ = writeln!(
            s,
            "{} {:<8} {:<22} frames {} / {}  period {} / {} ms  jitter p99 {} / {} µs  phase {:.0} µs",
            if c.within() { "same" } else { "DIFF" },
            m.network,
            c.message,
            c.recorded,
            c.replayed,
            ms(m.period_ms.0),
            ms(m.period_ms.1),
            us(m.jitter_p99_us.0),
            us(m.jitter_p99_us.1),
            c.phase_mean_us
        );
        for d in &c.signals {
            let r = m.ranges.iter().find(|r| r.signal == d.signal);
            let rng =
                |x: Option<(f64, f64)>| x.map_or("-".to_string(), |(lo, hi)| format!("{lo}..{hi}"));
            let _ = writeln!(
                s,
                "     {}: {} frames differ beyond {} {}, first at {:.3} s (A {}, B {}); range A {}, B {}",
                d.signal,
                d.frames,
                d.tolerance,
                d.unit,
                d.first_s,
                d.first.0,
                d.first.1,
                rng(r.and_then(|r| r.a)),
                rng(r.and_then(|r| r.b))
            );
        }
    }
    let _ = writeln!(
        s,
        "{}",
        if logs_agree(d) {
            "the logs agree"
        } else {
            "the logs differ"
        }
    );
    s
}
