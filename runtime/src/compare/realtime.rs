//! A replay against a unit on a real bus: the log played at its pace (`Player`), and
//! the comparison that pairs frames at the unit's own phase and holds timing to the
//! DBC's jitter bound.

use super::*;

/// The log's other nodes on a real bus, for a unit under test there (the emulated binary
/// or a real ECU): sends every frame of the log its node did not send, at the log's pace,
/// and keeps what that node sends. Sans-IO: `canio::rt` runs it.
///
/// **Phase-locked to the unit.** In the recording the unit stepped at an instant before
/// that instant's frames reached it (the memory bus's rounds: at an instant a node polls
/// first). On a real bus the unit steps at its own phase, so frames played at the log's
/// times would reach it a step sooner or later than they reached the recorded node, and a
/// stateful unit (the ABS's filters and phases, the reference speed's extrapolation over a
/// sample's age) then decides on other inputs than it did. So the player first listens
/// ([`LEAD_CYCLES`] of the unit's fastest cycle) for the unit's own frames, takes their
/// offset from the log's grid as the unit's phase, and plays each frame
/// [`SETTLE_FRACTION`] of a cycle after the unit's step of its instant; it follows the
/// phase as the unit's frames go on (a stall of the unit holds its clock and moves it).
/// A unit that sends nothing before its inputs is played at the log's times.
#[derive(Debug)]
pub struct Player {
    ecu: NodeId,
    inputs: Vec<Timed>,
    next: usize,
    end: Instant,
    got: Vec<Timed>,
    finished: bool,
    lock: PhaseLock,
    /// Each of the unit's messages and its first recorded frame's time.
    first_recorded: Vec<(&'static MessageInfo, Instant)>,
}

/// On a real bus a unit takes its inputs at its own phase: what it decides may come one
/// cycle of its inputs earlier or later than the recorded ECU did (µs: the 10 ms of the
/// commands and status messages, `GenMsgCycleTime`).
pub const INPUT_CYCLE_US: u64 = 10_000;

/// How long the player listens after the log's last frame.
pub(super) const TAIL: Duration = Duration::from_millis(50);

/// The listening before the first frame is played, in the unit's fastest cycles.
pub const LEAD_CYCLES: u64 = 4;

/// How long after the unit's step (as its frames show it) a frame of that instant is
/// played, as a fraction of the unit's fastest cycle: late enough that a step a little
/// later than the last (the machine's jitter) has still taken its inputs, early enough
/// that the sample's age at the next step stays within a millisecond of the recording's
/// (the HCU's 5 ms: 0.5 ms).
pub const SETTLE_FRACTION: f64 = 0.1;

/// The cycles a unit's phase is taken on, µs: the longest cycle of its cyclic messages
/// when every other divides it (the HCU's 5 and 10 ms: 10 ms, so its 10 ms messages fall
/// on the log's 10 ms grid and not between), else the fastest; and the fastest. Zero for a
/// unit that sends nothing cyclically.
pub fn lock_cycles_us(node: NodeId) -> (u64, u64) {
    let cycles: Vec<u64> = node
        .tx_messages()
        .filter(|m| m.is_cyclic())
        .map(|m| m.cycle_time_us())
        .collect();
    let fastest = cycles.iter().copied().min().unwrap_or(0);
    let longest = cycles.iter().copied().max().unwrap_or(0);
    if cycles.iter().all(|&c| longest % c == 0) {
        (longest, fastest)
    } else {
        (fastest, fastest)
    }
}

/// `x` modulo `cycle`, within (`centre` − cycle/2, `centre` + cycle/2], µs.
fn near(x: i64, centre: i64, cycle: i64) -> i64 {
    let y = centre + (x - centre).rem_euclid(cycle);
    if (y - centre) * 2 > cycle {
        y - cycle
    } else {
        y
    }
}

/// The unit's phase as its frames show it: the offset of each frame of a message on the
/// lock cycle ([`lock_cycles_us`]) from that message's recorded grid, taken within half a
/// cycle of the first one seen (the comparison pairs the unit's frames at one phase taken
/// the same way, so the phase that decides which inputs a step must have seen is that one).
#[derive(Debug, Clone, Copy)]
struct PhaseLock {
    /// The lock cycle, µs (0: the unit sends nothing cyclically, no lock).
    cycle_us: i64,
    /// How long after the unit's step a frame is played, µs.
    settle_us: i64,
    /// The listening before the first frame, µs (the player's time of the log's zero).
    lead_us: i64,
    /// The first phase seen, µs, in (−cycle/2, cycle/2].
    first_us: Option<i64>,
    /// The latest phase seen, µs, within half a cycle of the first.
    phase_us: i64,
}

impl PhaseLock {
    fn new(ecu: NodeId) -> PhaseLock {
        let (cycle, fastest) = lock_cycles_us(ecu);
        let cycle_us = cycle as i64;
        PhaseLock {
            cycle_us,
            settle_us: (fastest as f64 * SETTLE_FRACTION) as i64,
            lead_us: cycle_us * LEAD_CYCLES as i64,
            first_us: None,
            phase_us: 0,
        }
    }

    /// A frame of the unit at player time `now` whose message the log first carries at
    /// `recorded_first` (log time).
    fn saw(&mut self, now: Instant, recorded_first: Instant) {
        if self.cycle_us == 0 {
            return;
        }
        let x = now.as_micros() as i64 - self.lead_us - recorded_first.as_micros() as i64;
        let y = near(x, self.first_us.unwrap_or(0), self.cycle_us);
        if self.first_us.is_none() {
            self.first_us = Some(y);
        }
        self.phase_us = y;
    }

    /// The player's time of the log's time `t`.
    fn play_at(&self, t: Instant) -> Instant {
        let settle = match self.first_us {
            Some(_) => self.phase_us + self.settle_us,
            None => 0,
        };
        let at = t.as_micros() as i64 + self.lead_us + settle;
        Instant::from_micros(at.max(0) as u64)
    }
}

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
            lock: PhaseLock::new(ecu),
            first_recorded: log.iter().filter(|t| t.message.transmitter == ecu).fold(
                Vec::new(),
                |mut v: Vec<(&'static MessageInfo, Instant)>, t| {
                    if !v.iter().any(|(m, _)| std::ptr::eq(*m, t.message)) {
                        v.push((t.message, t.at));
                    }
                    v
                },
            ),
        }
    }

    /// Play `log` to the unit of `ecu` at the log's own times from the player's start,
    /// whatever the unit's phase (a unit stepping after the log's instants then takes each
    /// instant's frames a step sooner than the recorded node did).
    pub fn at_log_times(ecu: NodeId, log: &[Timed]) -> Player {
        let mut p = Player::new(ecu, log);
        p.lock.cycle_us = 0;
        p.lock.lead_us = 0;
        p
    }

    /// The log played out and its tail listened to.
    pub fn finished(&self) -> bool {
        self.finished
    }

    /// What the unit sent, on the player's clock less its listening before the log's zero
    /// (so on the log's time, give or take the unit's phase).
    pub fn received(&self) -> &[Timed] {
        &self.got
    }

    /// The unit's phase the player follows, µs after the log's instants (none before the
    /// unit's first frame, or for a unit that sends nothing cyclically).
    pub fn phase_us(&self) -> Option<i64> {
        self.lock.first_us.map(|_| self.lock.phase_us)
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
        let Some(m) = dbc::lookup(network, frame.id()) else {
            return;
        };
        if m.transmitter != self.ecu {
            return;
        }
        if let Some(&(_, first)) = self
            .first_recorded
            .iter()
            .find(|(r, _)| std::ptr::eq(*r, m) && r.cycle_time_us() as i64 == self.lock.cycle_us)
        {
            self.lock.saw(now, first);
        }
        let lead = Instant::ZERO + Duration::from_micros(self.lock.lead_us as u64);
        if now < lead {
            // Before the log's zero: the unit before the replay.
            return;
        }
        self.got.push(Timed {
            at: Instant::from_micros(now.saturating_since(lead).as_micros()),
            network,
            message: m,
            frame: *frame,
        });
    }
    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        while let Some(t) = self
            .inputs
            .get(self.next)
            .filter(|t| self.lock.play_at(t.at) <= now)
        {
            out.push(t.network, t.frame);
            self.next += 1;
        }
        if now >= self.lock.play_at(self.end) + TAIL {
            self.finished = true;
        }
    }
    fn poll_at(&self) -> Instant {
        match self.inputs.get(self.next) {
            Some(t) => self.lock.play_at(t.at),
            None if self.finished => Instant::from_micros(u64::MAX),
            None => self.lock.play_at(self.end) + TAIL,
        }
    }
    fn transmits(&self, m: &MessageInfo) -> bool {
        m.transmitter != self.ecu
    }
    fn receives(&self, m: &MessageInfo) -> bool {
        m.transmitter == self.ecu
    }
}

/// One phase for the whole unit when its cycles nest (the one its steps keep: a 5 ms
/// message's frame of a step pairs with the recorded frame of the same instant as the
/// step's 10 ms message's), taken on the lock cycle's messages and followed
/// ([`PhaseTrack`]); none when they do not nest (each message then takes its own).
/// `frames` gives a message's (recorded, replayed) frames.
pub(super) fn unit_phase<'a>(
    node: NodeId,
    frames: impl Fn(&'static MessageInfo) -> (Vec<&'a Timed>, Vec<&'a Timed>),
) -> Option<PhaseTrack> {
    let (lock, _) = lock_cycles_us(node);
    let nested = lock > 0
        && node
            .tx_messages()
            .filter(|m| m.is_cyclic())
            .all(|m| lock % m.cycle_time_us() == 0);
    nested.then(|| {
        let lock_messages: Vec<_> = node
            .tx_messages()
            .filter(|m| m.is_cyclic() && m.cycle_time_us() == lock)
            .collect();
        let jitter = lock_messages
            .iter()
            .map(|m| i64::from(m.jitter_p99_max_us))
            .max()
            .unwrap_or(0);
        let mut offsets: Vec<(i64, i64)> = lock_messages
            .iter()
            .flat_map(|&info| {
                let (rec, rep) = frames(info);
                nearest_offsets(&rec, &rep)
            })
            .collect();
        offsets.sort_unstable();
        PhaseTrack::follow(&offsets, lock as i64, jitter.max(1))
    })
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
    let frames = |info: &'static MessageInfo| {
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
        (rec, rep)
    };
    let track = unit_phase(node, frames);
    let mut messages = Vec::new();
    let mut bound = 0;
    for info in node.tx_messages() {
        let (rec, rep) = frames(info);
        if rec.is_empty() && rep.is_empty() {
            continue;
        }
        bound = bound.max(u64::from(info.jitter_p99_max_us));
        messages.push(compare_message_realtime(
            info,
            &rec,
            &rep,
            tolerances,
            track.as_ref(),
        ));
    }
    Report {
        node: node.name(),
        inputs,
        timing_bound_us: bound,
        messages,
        phase_moves: track.map_or(Vec::new(), |t| {
            t.steps
                .iter()
                .skip(1)
                .map(|&(at, us)| (at as f64 * 1e-6, us as f64))
                .collect()
        }),
    }
}

fn micros(t: &Timed) -> i64 {
    t.at.as_micros() as i64
}

/// Each replayed frame's time and offset from its nearest recorded one, µs.
fn nearest_offsets(rec: &[&Timed], rep: &[&Timed]) -> Vec<(i64, i64)> {
    let us = micros;
    let nearest = |t: i64| -> Option<usize> {
        let k = rec.partition_point(|r| us(r) < t);
        [k.checked_sub(1), Some(k).filter(|&k| k < rec.len())]
            .into_iter()
            .flatten()
            .min_by_key(|&j| (us(rec[j]) - t).abs())
    };
    rep.iter()
        .filter_map(|b| nearest(us(b)).map(|j| (us(b), us(b) - us(rec[j]))))
        .collect()
}

/// The unit's phase over the replay, as a step function: the median offset of its first
/// frames, then a step wherever the frames of three of the unit's steps running agree
/// (within the jitter bound) on another phase: a stall that held the unit's clock, or the
/// player's, moves it for good, where a late step alone is jitter. Offsets are taken modulo the lock cycle, each near
/// the phase in force.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct PhaseTrack {
    /// (from the replayed time, µs; the phase, µs), the first from the first frame.
    pub(super) steps: Vec<(i64, i64)>,
}

/// The unit's steps running (lock cycles) whose frames must agree on another phase for it
/// to count as moved.
const PHASE_MOVE_STEPS: i64 = 3;

impl PhaseTrack {
    /// The track of `offsets` ((replayed time, offset), in time order) on a lock cycle of
    /// `cycle` µs, a move being more than `jitter` µs.
    pub(super) fn follow(offsets: &[(i64, i64)], cycle: i64, jitter: i64) -> PhaseTrack {
        let near = |o: i64, c: i64| near(o, c, cycle);
        // A frame farther than half a cycle from its nearest recorded one is at the window's
        // edge (its partner outside it).
        let offsets: Vec<(i64, i64)> = offsets
            .iter()
            .copied()
            .filter(|&(_, o)| o.abs() * 2 <= cycle)
            .collect();
        let Some(&(t0, o0)) = offsets.first() else {
            return PhaseTrack {
                steps: vec![(0, 0)],
            };
        };
        let mut head: Vec<i64> = offsets.iter().take(9).map(|&(_, o)| near(o, o0)).collect();
        head.sort_unstable();
        // The nearest pairing's phase: within half a cycle of zero.
        let mut current = near(head[head.len() / 2], 0);
        let mut steps = vec![(t0, current)];
        let mut pending: Vec<(i64, i64)> = Vec::new();
        for &(t, o) in &offsets {
            let o = near(o, current);
            if (o - current).abs() <= jitter {
                pending.clear();
                continue;
            }
            if pending
                .first()
                .is_some_and(|&(_, p)| (near(o, p) - p).abs() > jitter)
            {
                pending.clear();
            }
            pending.push((t, o));
            let spans = pending.last().map_or(0, |&(t, _)| t) - pending[0].0;
            if spans * 2 >= (2 * PHASE_MOVE_STEPS - 3) * cycle {
                let mut v: Vec<i64> = pending
                    .iter()
                    .map(|&(_, p)| near(p, pending[0].1))
                    .collect();
                v.sort_unstable();
                // Within half a cycle of the first, as the player plays it.
                current = near(v[v.len() / 2], steps[0].1);
                steps.push((pending[0].0, current));
                pending.clear();
            }
        }
        PhaseTrack { steps }
    }

    /// The phase in force at replayed time `t`, µs.
    pub(super) fn at(&self, t: i64) -> i64 {
        let k = self.steps.partition_point(|&(from, _)| from <= t);
        self.steps[k.saturating_sub(1)].1
    }
}

/// The unit's phase against the log (the `track`'s, else the median offset of each
/// replayed frame from its nearest recorded one) at each recorded frame, the pairs
/// (recorded, replayed) within half a period of the recorded time plus the phase, and
/// which replayed frames are paired.
fn pair_at_phase(
    rec: &[&Timed],
    rep: &[&Timed],
    period: i64,
    track: Option<&PhaseTrack>,
) -> (Vec<i64>, Vec<(usize, usize)>, Vec<bool>) {
    let us = micros;
    let own = || {
        let mut offsets: Vec<i64> = nearest_offsets(rec, rep)
            .into_iter()
            .map(|(_, o)| o)
            .collect();
        offsets.sort_unstable();
        offsets.get(offsets.len() / 2).copied().unwrap_or(0)
    };
    let phases: Vec<i64> = match track {
        Some(t) => rec.iter().map(|r| t.at(us(r) + t.at(us(r)))).collect(),
        None => vec![own(); rec.len()],
    };
    let mut pairs: Vec<(usize, usize)> = Vec::new();
    let mut used = vec![false; rep.len()];
    for (k, a) in rec.iter().enumerate() {
        let want = us(a) + phases[k];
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
    (phases, pairs, used)
}

pub(super) fn compare_message_realtime(
    info: &'static MessageInfo,
    rec: &[&Timed],
    rep: &[&Timed],
    tolerances: &Tolerances,
    track: Option<&PhaseTrack>,
) -> MessageDiff {
    let us = |t: &Timed| t.at.as_micros() as i64;
    let period = (info.cycle_time_us() as i64).max(1);
    let (phases, pairs, used) = pair_at_phase(rec, rep, period, track);
    let off = |k: usize, j: usize| us(rep[j]) - us(rec[k]) - phases[k];
    let mut dev: Vec<u64> = pairs
        .iter()
        .map(|&(k, j)| off(k, j).unsigned_abs())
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
                .find(|&&(k, j)| off(k, j).unsigned_abs() > u64::from(info.jitter_p99_max_us))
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
        phase_mean_us: if pairs.is_empty() {
            phases.first().copied().unwrap_or(0) as f64
        } else {
            pairs.iter().map(|&(k, _)| phases[k] as f64).sum::<f64>() / pairs.len() as f64
        },
        phase_max_us: dev.last().copied().unwrap_or(0),
        first_late_s: first_late,
        signals,
    }
}

#[cfg(test)]
mod tests {
    use super::PhaseTrack;

    /// Frames of a 10 ms lock cycle, three per step, at `phase(t)` with ±400 µs of jitter:
    /// (time, offset from the nearest recorded frame).
    fn frames(phase: impl Fn(i64) -> i64) -> Vec<(i64, i64)> {
        (0..300i64)
            .flat_map(|k| {
                let t = k * 10_000;
                let p = phase(t) + [0, 400, -400, 150][(k % 4) as usize];
                // As the nearest recorded frame gives it: within half a cycle.
                (0..3).map(move |j| {
                    (
                        t + p + j * 40,
                        (p + j * 40 + 5_000).rem_euclid(10_000) - 5_000,
                    )
                })
            })
            .collect()
    }

    #[test]
    fn a_steady_unit_with_jitter_keeps_one_phase() {
        let t = PhaseTrack::follow(&frames(|_| 1_700), 10_000, 2_000);
        assert_eq!(t.steps.len(), 1, "{t:?}");
        assert!((t.steps[0].1 - 1_740).abs() <= 400, "{t:?}");
    }

    #[test]
    fn one_late_step_is_jitter_and_a_held_clock_moves_the_phase() {
        // One step 3 ms late at 1 s: jitter.
        let late = PhaseTrack::follow(
            &frames(|t| if t == 1_000_000 { 4_700 } else { 1_700 }),
            10_000,
            2_000,
        );
        assert_eq!(late.steps.len(), 1, "{late:?}");
        // A clock held 3.8 ms at 0.3 s, and 4.6 ms more at 2 s: past half the lock cycle
        // from the first phase (1.7 + 3.8 + 4.6 = 10.1 ms), so a cycle on: 0.1 ms.
        let moved = PhaseTrack::follow(
            &frames(|t| {
                1_700
                    + if t >= 300_000 { 3_800 } else { 0 }
                    + if t >= 2_000_000 { 4_600 } else { 0 }
            }),
            10_000,
            2_000,
        );
        assert_eq!(moved.steps.len(), 3, "{moved:?}");
        assert!((moved.at(200_000) - 1_740).abs() <= 400, "{moved:?}");
        assert!((moved.at(1_000_000) - 5_540).abs() <= 400, "{moved:?}");
        assert!((moved.at(2_500_000) - 140).abs() <= 400, "{moved:?}");
        assert!((moved.steps[1].0 - 305_500).abs() <= 1_000, "{moved:?}");
    }
}
