//! A node's own account of a run, written when it stops: what `run.sh` (through
//! `verdict`) judges a distributed run by, instead of reading log lines.
//!
//! The node keeps the data sans-IO, on its own time ([`Episodes`] for each safe state or
//! fall-back, [`crate::RxCounters`] for each input); the driver that runs it (`canio`)
//! adds what only it sees (late polls, interfaces) and the node time's origin on the
//! wall clock, so that reports of separate processes can be laid on one time line
//! ([`StopReport::unix_us`]).

use serde::{Deserialize, Serialize};

use crate::health::RxCounters;
use crate::time::{Duration, Instant};

/// The report's format version (`StopReport::format`); a reader refuses another.
pub const FORMAT: u32 = 1;

/// How often, and when, a node was in one safe state or fall-back.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Episodes {
    /// Times it was entered.
    pub count: u64,
    /// The first and the latest entry, node time.
    pub first_at: Option<Instant>,
    /// The latest entry.
    pub last_at: Option<Instant>,
    /// Since when it holds, while it does.
    pub since: Option<Instant>,
    /// Time spent in it over the episodes that ended.
    pub total: Duration,
}

impl Episodes {
    /// The state holds (`active`) or not at `now`: an entry is counted once per episode.
    pub fn set(&mut self, now: Instant, active: bool) {
        match (self.since, active) {
            (None, true) => {
                self.count += 1;
                self.first_at.get_or_insert(now);
                self.last_at = Some(now);
                self.since = Some(now);
            }
            (Some(s), false) => {
                self.total = Duration::from_micros(
                    self.total.as_micros() + now.saturating_since(s).as_micros(),
                );
                self.since = None;
            }
            _ => {}
        }
    }

    /// True while the state holds.
    pub fn active(&self) -> bool {
        self.since.is_some()
    }
}

/// What a node reports at its stop.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StopReport {
    /// [`FORMAT`].
    pub format: u32,
    /// The DBC node (VCU, HCU, MCU, PLANT).
    pub node: String,
    /// realtime or lockstep.
    pub clock: String,
    /// Why it stopped: the signal's name, or "done".
    pub stopped_by: String,
    /// The node's time zero on the wall clock (CLOCK_REALTIME), µs since 1970.
    pub origin_unix_us: u64,
    /// When it stopped, node time, µs.
    pub stopped_at_us: u64,
    /// The scenario's run on the node's time, µs (the plant only): from the scenario
    /// clock's start to the end of the run (the car stands, or time is up).
    pub run: Option<Window>,
    /// Expected nodes the plant never heard before its start timeout (the plant only).
    pub not_heard: Vec<String>,
    /// Each received message.
    pub inputs: Vec<InputReport>,
    /// Each safe state or fall-back the node has.
    pub fallbacks: Vec<FallbackReport>,
    /// The driver's account of the node's polls.
    pub polls: PollReport,
    /// Each interface.
    pub interfaces: Vec<InterfaceReport>,
    /// The DTCs its fault memory stored (failed since the last clear), an ECU's only.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub dtcs: Vec<DtcReport>,
}

/// A DTC an ECU stored, as its stop report gives it.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DtcReport {
    /// As a workshop writes it (`U0129-87`).
    pub dtc: String,
    /// Its status byte (ISO 14229-1 D.2).
    pub status: u8,
    /// What failing it means.
    pub what: String,
}

/// A span of node time, µs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Window {
    /// Start, µs.
    pub start_us: u64,
    /// End, µs.
    pub end_us: u64,
}

/// One received message's counts, and when things went wrong (node time, µs).
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputReport {
    /// The message.
    pub message: String,
    /// Its transmitter in the DBC.
    pub from: String,
    /// Frames accepted.
    pub accepted: u64,
    /// Accepted frames after a counter gap (frames lost before them).
    pub after_gap: u64,
    /// Rejected: counter unchanged (a replay, a frozen sender, two senders).
    pub repeated: u64,
    /// Rejected: counter jumped too far.
    pub wrong_sequence: u64,
    /// Rejected: bad CRC.
    pub wrong_crc: u64,
    /// Rejected: wrong length.
    pub wrong_dlc: u64,
    /// Rejected: a value outside the DBC's range or table.
    pub bad_value: u64,
    /// Rejected before the E2E check: its SecOC authenticator missing, its MAC wrong or
    /// its freshness not newer than the last accepted (`runtime::secoc`).
    #[serde(default)]
    pub unauthentic: u64,
    /// The first and latest rejected frame.
    pub first_reject_us: Option<u64>,
    /// The latest rejected frame.
    pub last_reject_us: Option<u64>,
    /// Timeouts after it had been received (stale), and the first and latest of them.
    pub stale: u64,
    /// The first stale timeout.
    pub first_stale_us: Option<u64>,
    /// The latest stale timeout.
    pub last_stale_us: Option<u64>,
    /// No frame of it was ever accepted.
    pub never_received: bool,
}

impl InputReport {
    /// From a message's counters.
    pub fn new(message: &str, from: &str, c: &RxCounters) -> InputReport {
        let us = |t: Option<Instant>| t.map(Instant::as_micros);
        InputReport {
            message: message.to_string(),
            from: from.to_string(),
            accepted: c.accepted,
            after_gap: c.after_gap,
            repeated: c.repeated,
            wrong_sequence: c.wrong_sequence,
            wrong_crc: c.wrong_crc,
            wrong_dlc: c.wrong_dlc,
            bad_value: c.bad_value,
            unauthentic: c.unauthentic,
            first_reject_us: us(c.first_reject_at),
            last_reject_us: us(c.last_reject_at),
            stale: c.stale,
            first_stale_us: us(c.first_stale_at),
            last_stale_us: us(c.last_stale_at),
            never_received: c.accepted == 0,
        }
    }

    /// Frames rejected for any reason.
    pub fn rejected(&self) -> u64 {
        self.repeated
            + self.wrong_sequence
            + self.wrong_crc
            + self.wrong_dlc
            + self.bad_value
            + self.unauthentic
    }

    /// The rejections by reason, the non-zero ones, as `reason=count` words.
    pub fn reject_reasons(&self) -> String {
        [
            ("repeated counter", self.repeated),
            ("counter jump", self.wrong_sequence),
            ("bad CRC", self.wrong_crc),
            ("wrong length", self.wrong_dlc),
            ("bad value", self.bad_value),
            ("failed authentication", self.unauthentic),
        ]
        .iter()
        .filter(|(_, n)| *n > 0)
        .map(|(w, n)| format!("{n} {w}"))
        .collect::<Vec<_>>()
        .join(", ")
    }
}

/// One safe state or fall-back of a node.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FallbackReport {
    /// What it is, e.g. "Conventional(InputInvalid)" or "hardware fail-safe".
    pub what: String,
    /// Times entered.
    pub count: u64,
    /// The first entry, node time µs.
    pub first_us: Option<u64>,
    /// The latest entry.
    pub last_us: Option<u64>,
    /// Time spent in it, µs (up to the stop).
    pub total_us: u64,
}

impl FallbackReport {
    /// From a node's episodes of `what`, as of `now`.
    pub fn new(what: &str, e: &Episodes, now: Instant) -> FallbackReport {
        let open = e.since.map_or(0, |s| now.saturating_since(s).as_micros());
        FallbackReport {
            what: what.to_string(),
            count: e.count,
            first_us: e.first_at.map(Instant::as_micros),
            last_us: e.last_at.map(Instant::as_micros),
            total_us: e.total.as_micros() + open,
        }
    }
}

/// The driver's account of the polls: how late they came after the node's deadline.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PollReport {
    /// Polls.
    pub count: u64,
    /// Wake-ups of the loop.
    pub wakeups: u64,
    /// Polls more than 1 ms late.
    pub late_1ms: u64,
    /// Polls more than 5 ms late (a 5 ms task skipped a tick).
    pub late_5ms: u64,
    /// The latest poll, µs after its deadline.
    pub max_late_us: u64,
    /// Polls more than [`LATE_LISTED_US`] late: the first [`LATE_LISTED`] of them.
    pub late: Vec<LatePoll>,
    /// Stalls the node's clock was held over ([`crate::stall`]).
    #[serde(default)]
    pub stalls: u64,
    /// Wall time they took together, µs.
    #[serde(default)]
    pub stalled_us: u64,
    /// The first [`STALLS_LISTED`] of them.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stalled: Vec<Stall>,
}

/// A stall the node's clock was held over.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Stall {
    /// The deadline the node resumed at, node time µs.
    pub at_us: u64,
    /// Wall time it was held, µs.
    pub for_us: u64,
}

/// At most this many stalls are listed (the count and the total say how many there were).
pub const STALLS_LISTED: usize = 256;

/// A poll that came late, and by how much.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LatePoll {
    /// Its deadline, node time µs.
    pub due_us: u64,
    /// How late, µs.
    pub late_us: u64,
}

/// A poll later than this is listed, µs (a fifth of the shortest cycle, 5 ms).
pub const LATE_LISTED_US: u64 = 1_000;
/// At most this many late polls are listed (the count says how many there were).
pub const LATE_LISTED: usize = 64;

impl PollReport {
    /// Account one poll `late_us` after its deadline `due`.
    pub fn poll(&mut self, due: Instant, late_us: u64) {
        self.count += 1;
        self.late_1ms += u64::from(late_us > 1_000);
        self.late_5ms += u64::from(late_us > 5_000);
        self.max_late_us = self.max_late_us.max(late_us);
        if late_us > LATE_LISTED_US && self.late.len() < LATE_LISTED {
            self.late.push(LatePoll {
                due_us: due.as_micros(),
                late_us,
            });
        }
    }
}

/// One interface's counts.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InterfaceReport {
    /// Its name.
    pub iface: String,
    /// Times it went down.
    pub downs: u64,
    /// Frames the kernel dropped from the receive queue.
    pub rx_queue_overflow: u64,
}

impl StopReport {
    /// A node time on the wall clock, µs since 1970: the origin, the node time, and every
    /// stall its clock was held over up to then (past the listed ones, all the others are
    /// taken to lie before: exact up to the [`STALLS_LISTED`]th stall).
    pub fn unix_us(&self, node_us: u64) -> u64 {
        let p = &self.polls;
        let held: u64 = match p.stalled.last() {
            Some(last) if node_us > last.at_us && p.stalls > p.stalled.len() as u64 => p.stalled_us,
            _ => p
                .stalled
                .iter()
                .filter(|s| s.at_us <= node_us)
                .map(|s| s.for_us)
                .sum(),
        };
        self.origin_unix_us
            .saturating_add(node_us)
            .saturating_add(held)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn node_times_on_the_wall_clock_add_the_stalls_before_them() {
        let mut r = StopReport {
            origin_unix_us: 1_000_000,
            ..StopReport::default()
        };
        assert_eq!(r.unix_us(500), 1_000_500);
        r.polls.stalls = 2;
        r.polls.stalled_us = 30;
        r.polls.stalled = vec![
            Stall {
                at_us: 100,
                for_us: 10,
            },
            Stall {
                at_us: 200,
                for_us: 20,
            },
        ];
        assert_eq!(r.unix_us(99), 1_000_099);
        // At the resumed deadline the stall is behind.
        assert_eq!(r.unix_us(100), 1_000_110);
        assert_eq!(r.unix_us(250), 1_000_280);
        // Stalls past the list: taken to lie before any later time.
        r.polls.stalls = 3;
        r.polls.stalled_us = 70;
        assert_eq!(r.unix_us(150), 1_000_160);
        assert_eq!(r.unix_us(250), 1_000_320);
    }

    #[test]
    fn an_episode_is_counted_once_and_timed() {
        let mut e = Episodes::default();
        e.set(Instant::from_millis(1), false);
        assert_eq!(e.count, 0);
        e.set(Instant::from_millis(10), true);
        e.set(Instant::from_millis(15), true);
        assert!(e.active());
        e.set(Instant::from_millis(30), false);
        e.set(Instant::from_millis(50), true);
        assert_eq!(e.count, 2);
        assert_eq!(e.first_at, Some(Instant::from_millis(10)));
        assert_eq!(e.last_at, Some(Instant::from_millis(50)));
        assert_eq!(e.total, Duration::from_millis(20));
        let r = FallbackReport::new("x", &e, Instant::from_millis(55));
        assert_eq!(r.total_us, 25_000, "the open episode counts up to now");
    }

    #[test]
    fn late_polls_are_counted_and_the_first_listed() {
        let mut p = PollReport::default();
        for k in 0..100u64 {
            p.poll(
                Instant::from_millis(5 * k),
                if k % 2 == 0 { 6_000 } else { 500 },
            );
        }
        assert_eq!(
            (p.count, p.late_1ms, p.late_5ms, p.max_late_us),
            (100, 50, 50, 6_000)
        );
        assert_eq!(p.late.len(), 50);
        assert_eq!(p.late[1].due_us, 10_000);
        for _ in 0..100 {
            p.poll(Instant::ZERO, 2_000);
        }
        assert_eq!(p.late.len(), LATE_LISTED, "the list is bounded");
    }

    #[test]
    fn a_report_reads_back_and_refuses_unknown_fields() {
        let r = StopReport {
            format: FORMAT,
            node: "HCU".into(),
            inputs: vec![InputReport::new(
                "SNS_Speed",
                "SNS",
                &RxCounters {
                    accepted: 3,
                    wrong_crc: 2,
                    ..RxCounters::default()
                },
            )],
            ..StopReport::default()
        };
        let text = serde_json::to_string(&r).expect("writes");
        assert_eq!(serde_json::from_str::<StopReport>(&text).expect("reads"), r);
        assert_eq!(r.inputs[0].reject_reasons(), "2 bad CRC");
        let extra = text.replacen('{', "{\"surprise\":1,", 1);
        assert!(serde_json::from_str::<StopReport>(&extra).is_err());
    }
}
