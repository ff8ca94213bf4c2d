//! A replay against a unit on a real bus: the log played at its pace (`Player`), and
//! the comparison that pairs frames at the unit's own phase and holds timing to the
//! DBC's jitter bound.

use super::*;

/// The log's other nodes on a real bus, for a unit under test there (the emulated binary
/// or a real ECU): sends every frame of the log its node did not send, at the log's times
/// from its own start, and keeps what that node sends. Sans-IO: `canio::rt` runs it.
#[derive(Debug)]
pub struct Player {
    ecu: NodeId,
    inputs: Vec<Timed>,
    next: usize,
    end: Instant,
    got: Vec<Timed>,
    finished: bool,
}

/// On a real bus a unit takes its inputs at its own phase: what it decides may come one
/// cycle of its inputs earlier or later than the recorded ECU did (µs: the 10 ms of the
/// commands and status messages, `GenMsgCycleTime`).
pub const INPUT_CYCLE_US: u64 = 10_000;

/// How long the player listens after the log's last frame.
pub(super) const TAIL: Duration = Duration::from_millis(50);

impl Player {
    /// Play `log` to the unit of `ecu`.
    pub fn new(ecu: NodeId, log: &[Timed]) -> Player {
        Player {
            ecu,
            inputs: log
                .iter()
                .filter(|t| t.message.transmitter != ecu)
                .copied()
                .collect(),
            next: 0,
            end: log.last().map_or(Instant::ZERO, |t| t.at),
            got: Vec::new(),
            finished: false,
        }
    }

    /// The log played out and its tail listened to.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// What the unit sent, on the player's clock.
    pub fn received(&self) -> &[Timed] {
        &self.got
    }
}

impl Node for Player {
    fn id(&self) -> NodeId {
        NodeId::Sim
    }
    fn networks(&self) -> &'static [Network] {
        Network::ALL
    }
    fn handle_frame(&mut self, now: Instant, network: Network, frame: &dbc::Frame) {
        if let Some(m) = dbc::lookup(network, frame.id()) {
            if m.transmitter == self.ecu {
                self.got.push(Timed {
                    at: now,
                    network,
                    message: m,
                    frame: *frame,
                });
            }
        }
    }
    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        while let Some(t) = self.inputs.get(self.next).filter(|t| t.at <= now) {
            out.push(t.network, t.frame);
            self.next += 1;
        }
        if now >= self.end + TAIL {
            self.finished = true;
        }
    }
    fn poll_at(&self) -> Instant {
        match self.inputs.get(self.next) {
            Some(t) => t.at,
            None if self.finished => Instant::from_micros(u64::MAX),
            None => self.end + TAIL,
        }
    }
    fn transmits(&self, m: &MessageInfo) -> bool {
        m.transmitter != self.ecu
    }
    fn receives(&self, m: &MessageInfo) -> bool {
        m.transmitter == self.ecu
    }
}

/// Compare what a unit sent on a real bus (`replayed`, on the player's clock) with the log,
/// from `from` on (before it the unit, running before the replay began, takes the
/// replay's inputs in). A unit keeps its own cycle: per message the replayed frames are
/// paired with the recorded ones nearest after a constant phase (the median offset), and a
/// value matches when it lies within the recorded values of the frames up to one input
/// cycle ([`INPUT_CYCLE_US`]) either way (a sample taken between two recorded ones, a
/// decision on an input a cycle earlier or later), give or take the tolerance. Timing: the
/// 99th percentile of the offsets' deviation from the phase within the DBC's jitter bound
/// of the message (`EhbJitterP99MaxUs`, what conformance holds senders to).
pub fn compare_realtime(
    node: NodeId,
    log: &[Timed],
    replayed: &[Timed],
    tolerances: &Tolerances,
    from: Instant,
) -> Report {
    let inputs = log.iter().filter(|t| t.message.transmitter != node).count();
    let mut messages = Vec::new();
    let mut bound = 0;
    for info in node.tx_messages() {
        let rec: Vec<&Timed> = log
            .iter()
            .filter(|t| std::ptr::eq(t.message, info) && t.at >= from)
            .collect();
        // A partner of the first recorded frame may come up to a cycle before it.
        let rep: Vec<&Timed> = replayed
            .iter()
            .filter(|t| {
                std::ptr::eq(t.message, info)
                    && t.at.as_micros() + info.cycle_time_us() >= from.as_micros()
            })
            .collect();
        if rec.is_empty() && rep.is_empty() {
            continue;
        }
        bound = bound.max(u64::from(info.jitter_p99_max_us));
        messages.push(compare_message_realtime(info, &rec, &rep, tolerances));
    }
    Report {
        node: node.name(),
        inputs,
        timing_bound_us: bound,
        messages,
    }
}

fn micros(t: &Timed) -> i64 {
    t.at.as_micros() as i64
}

/// The unit's phase against the log (the median offset of each replayed frame from its
/// nearest recorded one), the pairs (recorded, replayed) within half a period of the
/// recorded time plus the phase, and which replayed frames are paired.
fn pair_at_phase(
    rec: &[&Timed],
    rep: &[&Timed],
    period: i64,
) -> (i64, Vec<(usize, usize)>, Vec<bool>) {
    let us = micros;
    let nearest = |t: i64| -> Option<usize> {
        let k = rec.partition_point(|r| us(r) < t);
        [k.checked_sub(1), Some(k).filter(|&k| k < rec.len())]
            .into_iter()
            .flatten()
            .min_by_key(|&j| (us(rec[j]) - t).abs())
    };
    let mut offsets: Vec<i64> = rep
        .iter()
        .filter_map(|b| nearest(us(b)).map(|j| us(b) - us(rec[j])))
        .collect();
    offsets.sort_unstable();
    let phase = offsets.get(offsets.len() / 2).copied().unwrap_or(0);
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    let mut used = vec![false; rep.len()];
    for (k, a) in rec.iter().enumerate() {
        let want = us(a) + phase;
        let j = rep.partition_point(|b| us(b) < want);
        let best = [j.checked_sub(1), Some(j).filter(|&j| j < rep.len())]
            .into_iter()
            .flatten()
            .filter(|&j| !used[j] && (us(rep[j]) - want).abs() * 2 < period)
            .min_by_key(|&j| (us(rep[j]) - want).abs());
        if let Some(j) = best {
            used[j] = true;
            pairs.push((k, j));
        }
    }
    (phase, pairs, used)
}

pub(super) fn compare_message_realtime(
    info: &'static MessageInfo,
    rec: &[&Timed],
    rep: &[&Timed],
    tolerances: &Tolerances,
) -> MessageDiff {
    let us = |t: &Timed| t.at.as_micros() as i64;
    let period = (info.cycle_time_us() as i64).max(1);
    let (phase, pairs, used) = pair_at_phase(rec, rep, period);
    let mut dev: Vec<u64> = pairs
        .iter()
        .map(|&(k, j)| (us(rep[j]) - us(rec[k]) - phase).unsigned_abs())
        .collect();
    dev.sort_unstable();
    let p99 = dev
        .get((dev.len() * 99 / 100).min(dev.len().saturating_sub(1)))
        .copied()
        .unwrap_or(0);
    let first_late = (p99 > u64::from(info.jitter_p99_max_us))
        .then(|| {
            pairs
                .iter()
                .find(|&&(k, j)| {
                    (us(rep[j]) - us(rec[k]) - phase).unsigned_abs()
                        > u64::from(info.jitter_p99_max_us)
                })
                .map(|&(k, _)| rec[k].at.as_micros() as f64 * 1e-6)
        })
        .flatten();
    // How many frames either way a value may come from: one input cycle (10 ms, the
    // commands' and the status messages') or one of its own, whichever is longer.
    let reach = (INPUT_CYCLE_US.max(period as u64) / period as u64) as usize;
    let mut signals = Vec::new();
    for s in info.signals.iter().filter(|s| !protection(info, s)) {
        let key = format!("{}.{}", info.name, s.name);
        let tolerance = tolerances.get(&key).copied().unwrap_or(s.factor.abs());
        let points = pairs.iter().map(|&(k, j)| {
            let y = value(s, &rep[j].frame);
            let x = value(s, &rec[k].frame);
            // Within the range of the recorded values around it: a sample taken between two
            // recorded ones, or a decision a cycle of the inputs earlier or later.
            let (lo, hi) = rec[k.saturating_sub(reach)..=(k + reach).min(rec.len() - 1)]
                .iter()
                .map(|r| value(s, &r.frame))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                    (lo.min(v), hi.max(v))
                });
            let t = rec[k].at.as_micros() as f64 * 1e-6;
            (t, x, y, (lo - y).max(y - hi).max(0.0))
        });
        signals.extend(signal_diff(s, tolerance, points));
    }
    // Extra: the unit's frames that pair with none of the log's, away from the window's
    // edges (where the phase puts a partner outside it).
    let (lo, hi) = match (rec.first(), rec.last()) {
        (Some(a), Some(b)) => (us(a) + period, us(b) - period),
        _ => (0, -1),
    };
    let extra = rep
        .iter()
        .enumerate()
        .filter(|&(j, b)| !used[j] && us(b) >= lo && us(b) <= hi)
        .count();
    MessageDiff {
        message: info.name,
        recorded: rec.len(),
        replayed: pairs.len() + extra,
        period_ms: (mean_period_ms(rec), mean_period_ms(rep)),
        phase_mean_us: phase as f64,
        phase_max_us: dev.last().copied().unwrap_or(0),
        first_late_s: first_late,
        signals,
    }
}
