//! Health of each received message: E2E check, timeout, validity.
//!
//! As opendbc's CAN parser keeps per message its expected period, timeout and
//! counter and checksum failures, an [`Rx`] keeps them for one message and
//! rolls them into a [`Validity`]. A consumer only gets a value together with
//! its validity ([`Rx::get`] is `None` unless valid).
//!
//! Rules (the same for every message and node):
//! - A frame is rejected, and counted, when its length is not the DBC's DLC,
//!   its CRC is wrong, its counter did not advance (repeated: replay or frozen
//!   sender) or jumped too far (wrong sequence), or a signal is out of range.
//!   A rejected frame changes no value and does not refresh the timeout.
//! - The message becomes valid after [`VALID_AFTER`] consecutive accepted
//!   frames (the first one's counter cannot be judged alone).
//! - It becomes invalid when no frame was accepted for [`TIMEOUT_PERIODS`]
//!   cycle times (also from start: a message never heard is "missing").

use core::marker::PhantomData;

use dbc::e2e::{Checker, E2eStatus, COUNTER_MAX};
use dbc::{CanMessage, DecodeError, Frame, MessageInfo};

use crate::time::{Duration, Instant};

/// Consecutive accepted frames before a message counts as valid.
pub const VALID_AFTER: u32 = 2;
/// Cycle times without an accepted frame before a message times out.
pub const TIMEOUT_PERIODS: u64 = 3;

/// Why a message is not valid.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Validity {
    /// Accepted frames arrive in time.
    Valid,
    /// Not (or no longer) enough accepted frames: waiting to become valid.
    Pending,
    /// No accepted frame for [`TIMEOUT_PERIODS`] cycle times.
    Timeout,
}

/// A change of validity, reported once by [`Rx::update`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RxEvent {
    /// The message is valid again (or for the first time).
    BecameValid,
    /// The message timed out.
    TimedOut {
        /// True when no frame was ever accepted.
        never_received: bool,
    },
}

/// Why one frame was rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Reject {
    /// E2E check failed with this status.
    E2e(E2eStatus),
    /// The payload did not decode.
    Decode(DecodeError),
}

/// Counts per received message.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RxCounters {
    /// Frames accepted.
    pub accepted: u64,
    /// Accepted frames whose counter says that frames before them were lost.
    pub after_gap: u64,
    /// Frames with an unchanged counter (replayed or frozen sender).
    pub repeated: u64,
    /// Frames whose counter jumped too far.
    pub wrong_sequence: u64,
    /// Frames with a bad CRC.
    pub wrong_crc: u64,
    /// Frames with the wrong length.
    pub wrong_dlc: u64,
    /// Frames with a value outside the DBC's range or value table.
    pub bad_value: u64,
    /// Frames that failed SecOC authentication (counted by `runtime::secoc`, never handed on).
    pub unauthentic: u64,
    /// Times the message timed out (also at start-up, before its first frame).
    pub timeouts: u64,
    /// Timeouts after a frame had been accepted (the message went stale).
    pub stale: u64,
    /// The first and the latest stale timeout.
    pub first_stale_at: Option<Instant>,
    /// The latest stale timeout.
    pub last_stale_at: Option<Instant>,
    /// The first and the latest rejected frame.
    pub first_reject_at: Option<Instant>,
    /// The latest rejected frame.
    pub last_reject_at: Option<Instant>,
}

impl RxCounters {
    /// Frames rejected for any reason.
    pub fn rejected(&self) -> u64 {
        self.repeated
            + self.wrong_sequence
            + self.wrong_crc
            + self.wrong_dlc
            + self.bad_value
            + self.unauthentic
    }

    /// Frames received: accepted or rejected.
    pub fn received(&self) -> u64 {
        self.accepted + self.rejected()
    }

    /// The same counts with their times moved `by` later (a node whose inputs run on a
    /// clock of their own, like the plant's world on the scenario clock).
    pub fn shifted(self, by: Duration) -> RxCounters {
        let s = |t: Option<Instant>| t.map(|t| t + by);
        RxCounters {
            first_stale_at: s(self.first_stale_at),
            last_stale_at: s(self.last_stale_at),
            first_reject_at: s(self.first_reject_at),
            last_reject_at: s(self.last_reject_at),
            ..self
        }
    }
}

/// Re-evaluate every input of `node` at `now`, logging each change of validity
/// once, in the same words for every node ("input valid", "input missing: never
/// received", "input stale: timed out").
///
/// Each line carries `frames`, the frames of that message received (accepted or
/// rejected): at a timeout, so far; at "input valid", up to the one that made it
/// valid ([`Health::received_at_streak`]). The difference between a timeout's line
/// and the next "input valid" is how many frames of a restarted sender the
/// receiver needed, whatever the scheduler did to the time between them.
pub fn update_all<'a>(
    node: &'static str,
    inputs: impl IntoIterator<Item = &'a mut dyn Health>,
    now: Instant,
) {
    update_each(inputs, now, |h, e| match e {
        RxEvent::TimedOut { never_received } => tracing::warn!(
        node,
        input = h.info().name,
        from = ?h.info().transmitter,
        frames = h.counters().received(),
            "input {}",
            if never_received {
                "missing: never received"
            } else {
                "stale: timed out"
            }
        ),
        RxEvent::BecameValid => tracing::info!(
            node,
            input = h.info().name,
            frames = h.received_at_streak(),
            "input valid"
        ),
    });
}

/// Update each input at `now` and hand every change of validity to `on_change`
/// (for nodes whose log lines say what the change means, like the plant's fail-safes).
pub fn update_each<'a>(
    inputs: impl IntoIterator<Item = &'a mut dyn Health>,
    now: Instant,
    mut on_change: impl FnMut(&dyn Health, RxEvent),
) {
    for h in inputs {
        if let Some(e) = h.update(now) {
            on_change(h, e);
        }
    }
}

/// Health of a received message, seen without its type.
pub trait Health {
    /// The message.
    fn info(&self) -> &'static MessageInfo;
    /// Re-evaluate at `now`; a change of validity is reported once.
    fn update(&mut self, now: Instant) -> Option<RxEvent>;
    /// Validity as of the last `update`.
    fn validity(&self) -> Validity;
    /// Counts.
    fn counters(&self) -> &RxCounters;
    /// Frames received (accepted or rejected) up to and including the one that
    /// completed the last run of [`VALID_AFTER`] accepted frames: what a
    /// "became valid" took, however late the receiver's next update came.
    fn received_at_streak(&self) -> u64;
    /// Offer a frame; false when it is not this message.
    fn offer(&mut self, now: Instant, frame: &Frame) -> bool;
    /// A frame of this message failed SecOC authentication before it was offered
    /// (`crate::secoc`): counted as rejected; it changes no value and refreshes nothing.
    fn reject_unauthentic(&mut self, now: Instant);
}

/// One received message: its last accepted value and its health.
#[derive(Clone, Debug)]
pub struct Rx<M: CanMessage> {
    value: Option<M>,
    checker: Checker,
    counters: RxCounters,
    streak: u32,
    /// Frames received (accepted or rejected) when the last streak reached [`VALID_AFTER`].
    received_at_streak: u64,
    last_accepted: Option<Instant>,
    /// The sender's cycles the accepted frames span ([`Rx::sender_cycles`]).
    sender_cycles: u64,
    since: Instant,
    timeout: Duration,
    validity: Validity,
    _m: PhantomData<M>,
}

impl<M: CanMessage> Rx<M> {
    /// Expecting the message from `start` on (the timeout runs from there).
    pub fn new(start: Instant) -> Rx<M> {
        Rx {
            value: None,
            checker: Checker::default(),
            counters: RxCounters::default(),
            streak: 0,
            received_at_streak: 0,
            last_accepted: None,
            sender_cycles: 0,
            since: start,
            timeout: Duration::from_micros(M::INFO.cycle_time_us()).times(TIMEOUT_PERIODS),
            validity: Validity::Pending,
            _m: PhantomData,
        }
    }

    /// When the newest accepted frame arrived: the time of the sample [`Rx::get`] gives.
    pub fn accepted_at(&self) -> Option<Instant> {
        self.last_accepted
    }

    /// The sender's clock for the value [`Rx::get`] gives, in the message's cycles: each
    /// accepted frame counts the cycles its alive counter moved on since the one before
    /// (1, or more after lost frames; 1 for the first frame after a timeout and for a
    /// message without a counter). A rate taken over these cycles is free of the bus's and
    /// the receiver's jitter: a frame that arrives late and the next on time are still
    /// one cycle apart.
    pub fn sender_cycles(&self) -> u64 {
        self.sender_cycles
    }

    /// True when `frame` carries this message's ID (the network is the caller's to check).
    pub fn matches(frame: &Frame) -> bool {
        M::INFO.has_id(frame.id())
    }

    /// Check and take a frame of this message. A rejected frame is counted,
    /// and logged at the 1st, 2nd, 4th, 8th, ... rejection of this message, so
    /// that a flood of bad frames cannot flood the log.
    pub fn handle(&mut self, now: Instant, frame: &Frame) -> Result<(), Reject> {
        let r = self.check_frame(now, frame);
        if let Err(reason) = &r {
            self.counters.first_reject_at.get_or_insert(now);
            self.counters.last_reject_at = Some(now);
            let n = self.counters.rejected();
            if n.is_power_of_two() {
                tracing::warn!(message = M::INFO.name, reason = ?reason, rejected = n, "frame rejected");
            }
        }
        r
    }

    fn check_frame(&mut self, now: Instant, frame: &Frame) -> Result<(), Reject> {
        let data = frame.data();
        if data.len() != usize::from(M::INFO.dlc) {
            self.counters.wrong_dlc += 1;
            self.streak = 0;
            return Err(Reject::Decode(DecodeError::WrongLength {
                message: M::INFO.name,
                expected: M::INFO.dlc,
                got: data.len(),
            }));
        }
        if let Some(cfg) = M::INFO.e2e {
            // Check without committing the counter state until the payload also decodes.
            let mut probe = self.checker;
            let status = probe.check(&cfg, data);
            match status {
                E2eStatus::Ok | E2eStatus::Initial => {}
                E2eStatus::OkSomeLost => {}
                E2eStatus::Repeated => self.counters.repeated += 1,
                E2eStatus::WrongSequence => self.counters.wrong_sequence += 1,
                E2eStatus::WrongCrc => self.counters.wrong_crc += 1,
            }
            if !status.is_usable() {
                if status != E2eStatus::WrongCrc {
                    // Profile 11 follows the counter of every frame with a good CRC.
                    self.checker = probe;
                }
                self.streak = 0;
                return Err(Reject::E2e(status));
            }
            let decoded = M::decode(data);
            let moved = counter_moved(self.checker, probe);
            self.checker = probe;
            match decoded {
                Ok(v) => {
                    if status == E2eStatus::OkSomeLost {
                        self.counters.after_gap += 1;
                    }
                    self.accept(now, v, moved);
                    Ok(())
                }
                Err(e) => {
                    self.counters.bad_value += 1;
                    self.streak = 0;
                    Err(Reject::Decode(e))
                }
            }
        } else {
            match M::decode(data) {
                Ok(v) => {
                    self.accept(now, v, 1);
                    Ok(())
                }
                Err(e) => {
                    self.counters.bad_value += 1;
                    self.streak = 0;
                    Err(Reject::Decode(e))
                }
            }
        }
    }

    fn accept(&mut self, now: Instant, v: M, cycles: u64) {
        self.value = Some(v);
        self.sender_cycles += cycles;
        self.counters.accepted += 1;
        self.streak = self.streak.saturating_add(1);
        if self.streak == VALID_AFTER {
            self.received_at_streak = self.counters.received();
        }
        self.last_accepted = Some(now);
    }

    /// The value, when the message is valid.
    pub fn get(&self) -> Option<&M> {
        if self.validity == Validity::Valid {
            self.value.as_ref()
        } else {
            None
        }
    }

    /// The last accepted value, valid or not (for diagnostics).
    pub fn last(&self) -> Option<&M> {
        self.value.as_ref()
    }

    /// The timeout: [`TIMEOUT_PERIODS`] cycle times.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    /// When the message times out unless a frame is accepted before.
    pub fn deadline(&self) -> Instant {
        self.last_accepted.unwrap_or(self.since) + self.timeout
    }
}

/// The sender's cycles between the counters of two checker states: the alive counter's
/// step (mod its range), or 1 when there was no counter before.
fn counter_moved(before: Checker, after: Checker) -> u64 {
    match (before.last_counter(), after.last_counter()) {
        (Some(a), Some(b)) => u64::from((b + COUNTER_MAX + 1 - a) % (COUNTER_MAX + 1)),
        _ => 1,
    }
}

impl<M: CanMessage> Health for Rx<M> {
    fn info(&self) -> &'static MessageInfo {
        M::INFO
    }

    fn update(&mut self, now: Instant) -> Option<RxEvent> {
        let timed_out = now > self.deadline();
        let next = if timed_out {
            Validity::Timeout
        } else if self.streak >= VALID_AFTER {
            Validity::Valid
        } else if self.validity == Validity::Valid {
            // A rejected frame alone does not invalidate; only the timeout does.
            Validity::Valid
        } else {
            self.validity
        };
        let prev = self.validity;
        self.validity = next;
        match (prev, next) {
            (Validity::Timeout, Validity::Timeout) => None,
            (_, Validity::Timeout) => {
                self.counters.timeouts += 1;
                if self.last_accepted.is_some() {
                    self.counters.stale += 1;
                    self.counters.first_stale_at.get_or_insert(now);
                    self.counters.last_stale_at = Some(now);
                }
                self.streak = 0;
                self.checker.reset();
                Some(RxEvent::TimedOut {
                    never_received: self.last_accepted.is_none(),
                })
            }
            (Validity::Valid, Validity::Valid) => None,
            (_, Validity::Valid) => Some(RxEvent::BecameValid),
            _ => None,
        }
    }

    fn validity(&self) -> Validity {
        self.validity
    }

    fn counters(&self) -> &RxCounters {
        &self.counters
    }

    fn received_at_streak(&self) -> u64 {
        self.received_at_streak
    }

    fn reject_unauthentic(&mut self, now: Instant) {
        self.counters.unauthentic += 1;
        self.counters.first_reject_at.get_or_insert(now);
        self.counters.last_reject_at = Some(now);
    }

    fn offer(&mut self, now: Instant, frame: &Frame) -> bool {
        if Self::matches(frame) {
            let _ = self.handle(now, frame);
            true
        } else {
            false
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use dbc::vehicle::SnsPedal;

    fn frame(counter: u8, travel: f64) -> Frame {
        SnsPedal {
            pedal_travel_mm: travel,
            ..SnsPedal::default()
        }
        .to_frame(counter)
        .expect("encodes")
    }

    #[test]
    fn valid_after_two_frames_then_timeout_after_three_periods() {
        let mut rx = Rx::<SnsPedal>::new(Instant::ZERO);
        assert_eq!(rx.update(Instant::ZERO), None);
        rx.handle(Instant::from_millis(1), &frame(0, 10.0))
            .expect("accepted");
        assert_eq!(
            rx.update(Instant::from_millis(1)),
            None,
            "one frame is not enough"
        );
        assert!(rx.get().is_none());
        rx.handle(Instant::from_millis(11), &frame(1, 11.0))
            .expect("accepted");
        assert_eq!(
            rx.update(Instant::from_millis(11)),
            Some(RxEvent::BecameValid)
        );
        assert_eq!(rx.get().map(|m| m.pedal_travel_mm), Some(11.0));
        // Timeout: 3 × 10 ms after the last accepted frame.
        assert_eq!(rx.update(Instant::from_millis(41)), None);
        assert_eq!(
            rx.update(Instant::from_millis(42)),
            Some(RxEvent::TimedOut {
                never_received: false
            })
        );
        assert!(rx.get().is_none());
        assert_eq!(rx.update(Instant::from_millis(50)), None, "reported once");
        assert_eq!(rx.counters().timeouts, 1);
        assert_eq!(rx.counters().stale, 1, "it had been received: stale");
        assert_eq!(rx.counters().first_stale_at, Some(Instant::from_millis(42)));
    }

    #[test]
    fn rejections_and_stale_timeouts_keep_their_first_and_latest_times() {
        let mut rx = Rx::<SnsPedal>::new(Instant::ZERO);
        let bad = |c| {
            let f = frame(c, 1.0);
            let mut d = f.data().to_vec();
            d[0] ^= 0xFF;
            Frame::new(f.id(), &d).expect("frame")
        };
        assert!(rx.handle(Instant::from_millis(3), &bad(0)).is_err());
        assert!(rx.handle(Instant::from_millis(7), &bad(1)).is_err());
        let c = *rx.counters();
        assert_eq!(c.first_reject_at, Some(Instant::from_millis(3)));
        assert_eq!(c.last_reject_at, Some(Instant::from_millis(7)));
        for (k, at) in [(0, 10), (1, 20)] {
            rx.handle(Instant::from_millis(at), &frame(k, 1.0))
                .expect("accepted");
        }
        rx.update(Instant::from_millis(20));
        assert_eq!(
            rx.update(Instant::from_millis(51)),
            Some(RxEvent::TimedOut {
                never_received: false
            })
        );
        for (k, at) in [(2, 60), (3, 70)] {
            rx.handle(Instant::from_millis(at), &frame(k, 1.0))
                .expect("accepted");
        }
        rx.update(Instant::from_millis(70));
        rx.update(Instant::from_millis(101));
        let c = *rx.counters();
        assert_eq!(c.stale, 2);
        assert_eq!(c.first_stale_at, Some(Instant::from_millis(51)));
        assert_eq!(c.last_stale_at, Some(Instant::from_millis(101)));
        let s = c.shifted(Duration::from_millis(1000));
        assert_eq!(
            [
                s.first_stale_at,
                s.last_stale_at,
                s.first_reject_at,
                s.last_reject_at
            ],
            [1051, 1101, 1003, 1007].map(|ms| Some(Instant::from_millis(ms)))
        );
        assert_eq!((s.accepted, s.stale, s.wrong_crc), (c.accepted, 2, 2));
    }

    #[test]
    fn never_received_is_reported_as_missing() {
        let mut rx = Rx::<SnsPedal>::new(Instant::from_millis(100));
        assert_eq!(rx.update(Instant::from_millis(130)), None);
        assert_eq!(
            rx.update(Instant::from_millis(131)),
            Some(RxEvent::TimedOut {
                never_received: true
            })
        );
        assert_eq!((rx.counters().timeouts, rx.counters().stale), (1, 0));
    }

    #[test]
    fn the_senders_clock_counts_its_cycles_by_the_alive_counter() {
        let mut rx = Rx::<SnsPedal>::new(Instant::ZERO);
        let at = |rx: &mut Rx<SnsPedal>, ms: u64, c: u8| {
            let _ = rx.handle(Instant::from_millis(ms), &frame(c, 1.0));
            rx.sender_cycles()
        };
        assert_eq!(rx.sender_cycles(), 0);
        assert_eq!(at(&mut rx, 0, 13), 1, "the first frame: one cycle");
        assert_eq!(at(&mut rx, 10, 14), 2);
        assert_eq!(
            at(&mut rx, 27, 0),
            3,
            "late, and the counter wraps: one cycle on"
        );
        assert_eq!(at(&mut rx, 30, 2), 5, "one frame lost: two cycles on");
        assert_eq!(at(&mut rx, 31, 2), 5, "a repeated frame is no cycle");
        let good = frame(3, 1.0);
        let mut bad = [0u8; 4];
        bad.copy_from_slice(good.data());
        bad[3] ^= 0x01;
        let bad = Frame::new(good.id(), &bad).expect("frame");
        assert!(rx.handle(Instant::from_millis(40), &bad).is_err());
        assert_eq!(rx.sender_cycles(), 5, "a frame with a bad CRC is no cycle");
        assert_eq!(
            at(&mut rx, 50, 4),
            7,
            "the next good frame counts from the last good one"
        );
    }

    #[test]
    fn replayed_and_frozen_frames_do_not_keep_a_message_alive() {
        let mut rx = Rx::<SnsPedal>::new(Instant::ZERO);
        rx.handle(Instant::ZERO, &frame(0, 1.0)).expect("accepted");
        rx.handle(Instant::from_millis(10), &frame(1, 2.0))
            .expect("accepted");
        assert_eq!(
            rx.update(Instant::from_millis(10)),
            Some(RxEvent::BecameValid)
        );
        // The same frame again and again (replay, or a sender whose counter froze).
        let frozen = frame(1, 99.0);
        assert_eq!(
            rx.handle(Instant::from_millis(20), &frozen),
            Err(Reject::E2e(E2eStatus::Repeated))
        );
        assert_eq!(
            rx.last().map(|m| m.pedal_travel_mm),
            Some(2.0),
            "the rejected value was not taken"
        );
        for k in 3..200 {
            let _ = rx.handle(Instant::from_millis(10 * k), &frozen);
            rx.update(Instant::from_millis(10 * k));
        }
        // Timed out 30 ms after the last good frame; after the timeout the checker
        // re-synchronises once (one Initial frame), but a frozen counter never
        // gives the second good frame that validity needs.
        assert_eq!(rx.validity(), Validity::Timeout);
        assert!(rx.get().is_none());
        assert_eq!(rx.counters().timeouts, 1);
        assert!(rx.counters().repeated >= 190, "{:?}", rx.counters());
    }

    #[test]
    fn corrupt_and_short_frames_are_rejected_and_counted() {
        let mut rx = Rx::<SnsPedal>::new(Instant::ZERO);
        let good = frame(0, 5.0);
        let mut bad = [0u8; 4];
        bad.copy_from_slice(good.data());
        bad[3] ^= 0x01;
        let bad = Frame::new(good.id(), &bad).expect("frame");
        assert_eq!(
            rx.handle(Instant::ZERO, &bad),
            Err(Reject::E2e(E2eStatus::WrongCrc))
        );
        let short = Frame::new(good.id(), &good.data()[..2]).expect("frame");
        assert!(matches!(
            rx.handle(Instant::ZERO, &short),
            Err(Reject::Decode(DecodeError::WrongLength { .. }))
        ));
        assert_eq!(rx.counters().wrong_crc, 1);
        assert_eq!(rx.counters().wrong_dlc, 1);
        assert!(rx.last().is_none());
        // A good frame after them is still the first one (Initial).
        rx.handle(Instant::ZERO, &good).expect("accepted");
    }

    #[test]
    fn frames_to_valid_count_up_to_the_frame_that_completed_the_streak() {
        let mut rx = Rx::<SnsPedal>::new(Instant::ZERO);
        let good = frame(0, 5.0);
        let short = Frame::new(good.id(), &good.data()[..2]).expect("frame");
        assert!(rx.handle(Instant::ZERO, &short).is_err());
        rx.handle(Instant::from_millis(1), &good).expect("accepted");
        rx.handle(Instant::from_millis(11), &frame(1, 5.0))
            .expect("accepted");
        // A late update (the receiver was not scheduled): two more frames came first.
        rx.handle(Instant::from_millis(21), &frame(2, 5.0))
            .expect("accepted");
        rx.handle(Instant::from_millis(31), &frame(3, 5.0))
            .expect("accepted");
        assert_eq!(
            rx.update(Instant::from_millis(32)),
            Some(RxEvent::BecameValid)
        );
        assert_eq!(rx.counters().received(), 5);
        assert_eq!(rx.received_at_streak(), 3, "the reject and two good frames");
        // After a timeout the count goes on: a restarted sender's frames to valid are
        // the difference.
        assert!(matches!(
            rx.update(Instant::from_millis(100)),
            Some(RxEvent::TimedOut { .. })
        ));
        rx.handle(Instant::from_millis(500), &frame(0, 5.0))
            .expect("accepted");
        rx.handle(Instant::from_millis(510), &frame(1, 5.0))
            .expect("accepted");
        assert_eq!(
            rx.update(Instant::from_millis(510)),
            Some(RxEvent::BecameValid)
        );
        assert_eq!(rx.received_at_streak() - 5, 2);
    }

    /// A raw SNS_Pedal payload with the E2E protection of the DBC.
    fn raw_pedal(counter: u8, travel_raw: u16) -> Frame {
        let mut p = [
            0u8,
            0,
            (travel_raw & 0xFF) as u8,
            ((travel_raw >> 8) & 0x0F) as u8,
        ];
        let cfg = SnsPedal::INFO.e2e.expect("SNS_Pedal is protected");
        dbc::e2e::protect(&cfg, &mut p, counter);
        Frame::new(SnsPedal::INFO.can_id(), &p).expect("frame")
    }

    #[test]
    fn a_frame_that_failed_authentication_is_counted_and_changes_nothing() {
        let mut rx = Rx::<SnsPedal>::new(Instant::ZERO);
        rx.handle(Instant::ZERO, &frame(0, 1.0)).expect("accepted");
        rx.handle(Instant::from_millis(10), &frame(1, 1.0))
            .expect("accepted");
        rx.update(Instant::from_millis(10));
        let before = rx.validity();
        Health::reject_unauthentic(&mut rx, Instant::from_millis(15));
        Health::reject_unauthentic(&mut rx, Instant::from_millis(25));
        let c = *rx.counters();
        assert_eq!((c.unauthentic, c.rejected(), c.accepted), (2, 2, 2));
        assert_eq!(
            (c.first_reject_at, c.last_reject_at),
            (
                Some(Instant::from_millis(15)),
                Some(Instant::from_millis(25))
            )
        );
        // No timeout refreshed: three cycles after the last accepted frame it is stale.
        assert_eq!(before, Validity::Valid);
        rx.update(Instant::from_millis(41));
        assert_eq!(rx.validity(), Validity::Timeout);
    }

    #[test]
    fn every_kind_of_rejection_is_counted_once_per_frame() {
        let c = RxCounters {
            accepted: 32,
            after_gap: 64,
            repeated: 1,
            wrong_sequence: 2,
            wrong_crc: 4,
            wrong_dlc: 8,
            bad_value: 16,
            unauthentic: 256,
            timeouts: 128,
            ..RxCounters::default()
        };
        assert_eq!(c.rejected(), 287);
        assert_eq!(c.received(), 319);
        let mut rx = Rx::<SnsPedal>::new(Instant::ZERO);
        rx.handle(Instant::ZERO, &frame(0, 1.0)).expect("accepted");
        rx.handle(Instant::ZERO, &frame(1, 1.0)).expect("accepted");
        // Counters 1 -> 3 skip one frame (within E2E_MaxDeltaCounter 2): accepted, after a gap.
        rx.handle(Instant::ZERO, &frame(3, 1.0))
            .expect("accepted after a gap");
        rx.handle(Instant::ZERO, &frame(4, 1.0)).expect("accepted");
        // 4 -> 10 is too far: rejected, and the reference follows the good CRC to 10.
        assert_eq!(
            rx.handle(Instant::ZERO, &frame(10, 1.0)),
            Err(Reject::E2e(E2eStatus::WrongSequence))
        );
        rx.handle(Instant::ZERO, &frame(11, 1.0))
            .expect("the receiver followed the counter of the frame with a good CRC");
        assert_eq!(
            rx.handle(Instant::ZERO, &frame(3, 1.0)),
            Err(Reject::E2e(E2eStatus::WrongSequence))
        );
        // A good CRC and counter, but 200 mm of travel: outside the DBC's [0|150].
        assert!(matches!(
            rx.handle(Instant::ZERO, &raw_pedal(4, 4000)),
            Err(Reject::Decode(DecodeError::OutOfRange { .. }))
        ));
        assert!(matches!(
            rx.handle(Instant::ZERO, &raw_pedal(5, 4001)),
            Err(Reject::Decode(DecodeError::OutOfRange { .. }))
        ));
        let c = *rx.counters();
        assert_eq!(
            (
                c.accepted,
                c.after_gap,
                c.wrong_sequence,
                c.bad_value,
                c.repeated,
                c.wrong_crc
            ),
            (5, 1, 2, 2, 0, 0),
            "{c:?}"
        );
        assert_eq!(
            rx.last().map(|m| m.pedal_travel_mm),
            Some(1.0),
            "no rejected value was taken"
        );
    }

    #[test]
    fn a_bad_crc_moves_nothing_not_even_the_counter_reference() {
        let mut rx = Rx::<SnsPedal>::new(Instant::ZERO);
        rx.handle(Instant::ZERO, &frame(0, 1.0)).expect("accepted");
        let mut bad = [0u8; 4];
        bad.copy_from_slice(frame(9, 2.0).data());
        bad[0] ^= 0x01;
        let bad = Frame::new(SnsPedal::INFO.can_id(), &bad).expect("frame");
        assert_eq!(
            rx.handle(Instant::ZERO, &bad),
            Err(Reject::E2e(E2eStatus::WrongCrc))
        );
        rx.handle(Instant::ZERO, &frame(1, 3.0))
            .expect("the reference is still 0: 1 is the next");
        assert_eq!(rx.counters().wrong_crc, 1);
    }

    #[test]
    fn offer_takes_only_its_own_message() {
        let mut rx = Rx::<SnsPedal>::new(Instant::ZERO);
        let other = Frame::new(dbc::vehicle::SnsSpeed::INFO.can_id(), &[0; 6]).expect("frame");
        assert!(!Rx::<SnsPedal>::matches(&other));
        assert!(Rx::<SnsPedal>::matches(&frame(0, 1.0)));
        assert!(!rx.offer(Instant::ZERO, &other), "not this message");
        assert_eq!(rx.counters().received(), 0, "and not counted");
        assert!(rx.offer(Instant::from_millis(3), &frame(0, 1.0)));
        assert!(rx.offer(Instant::from_millis(7), &frame(1, 2.0)));
        assert_eq!(rx.counters().accepted, 2);
        assert_eq!(rx.last().map(|m| m.pedal_travel_mm), Some(2.0));
    }

    #[test]
    fn the_sample_time_is_when_the_newest_frame_was_accepted() {
        let mut rx = Rx::<SnsPedal>::new(Instant::ZERO);
        assert_eq!(rx.accepted_at(), None);
        rx.handle(Instant::from_millis(4), &frame(0, 1.0))
            .expect("accepted");
        assert_eq!(rx.accepted_at(), Some(Instant::from_millis(4)));
        let _ = rx.handle(Instant::from_millis(9), &frame(0, 1.0));
        assert_eq!(
            rx.accepted_at(),
            Some(Instant::from_millis(4)),
            "a rejected frame is no sample"
        );
        assert_eq!(
            rx.timeout(),
            Duration::from_millis(30),
            "3 × SNS_Pedal's 10 ms"
        );
        assert_eq!(rx.deadline(), Instant::from_millis(34));
    }

    #[test]
    fn update_all_and_update_each_update_every_input_and_report_each_change() {
        let mut a = Rx::<SnsPedal>::new(Instant::ZERO);
        let mut b = Rx::<SnsPedal>::new(Instant::ZERO);
        a.handle(Instant::ZERO, &frame(0, 1.0)).expect("accepted");
        a.handle(Instant::from_millis(10), &frame(1, 1.0))
            .expect("accepted");
        let mut seen = Vec::new();
        update_each(
            [&mut a as &mut dyn Health, &mut b],
            Instant::from_millis(20),
            |h, e| seen.push((h.counters().accepted, e)),
        );
        assert_eq!(seen, [(2, RxEvent::BecameValid)]);
        assert_eq!(a.validity(), Validity::Valid);
        update_all(
            "TEST",
            [&mut a as &mut dyn Health, &mut b],
            Instant::from_millis(45),
        );
        assert_eq!(a.validity(), Validity::Timeout);
        assert_eq!(b.validity(), Validity::Timeout);
        assert_eq!((a.counters().timeouts, b.counters().timeouts), (1, 1));
    }

    /// A message without E2E (as the lockstep frames are), whose one byte must be ≤ 100.
    #[derive(Clone, Copy, Debug, Default)]
    struct Plain(u8);

    static PLAIN: MessageInfo = MessageInfo {
        name: "Plain",
        id: 0x7A,
        extended: false,
        dlc: 1,
        cycle_time_ms: 10,
        jitter_p99_max_us: 2_000,
        lockstep_only: false,
        diag: None,
        secoc: None,
        network: dbc::Network::Vehicle,
        transmitter: dbc::NodeId::Sim,
        receivers: &[],
        e2e: None,
        comment: "",
        signals: &[],
    };

    impl CanMessage for Plain {
        const INFO: &'static MessageInfo = &PLAIN;
        fn decode(data: &[u8]) -> Result<Self, DecodeError> {
            match data[0] {
                v @ 0..=100 => Ok(Plain(v)),
                v => Err(DecodeError::OutOfRange {
                    message: "Plain",
                    signal: "Value",
                    raw: i64::from(v),
                }),
            }
        }
        fn encode(&self) -> Result<dbc::Payload, dbc::EncodeError> {
            Ok(dbc::Payload::new([self.0, 0, 0, 0, 0, 0, 0, 0], 1))
        }
    }

    #[test]
    fn a_message_without_e2e_is_checked_for_length_and_range() {
        let mut rx = Rx::<Plain>::new(Instant::ZERO);
        let f = |v: u8| Frame::new(PLAIN.can_id(), &[v]).expect("frame");
        rx.handle(Instant::ZERO, &f(7)).expect("accepted");
        rx.handle(Instant::ZERO, &f(7))
            .expect("no counter: the same frame again is accepted");
        assert!(rx.handle(Instant::ZERO, &f(200)).is_err());
        assert!(rx.handle(Instant::ZERO, &f(201)).is_err());
        assert!(rx
            .handle(
                Instant::ZERO,
                &Frame::new(PLAIN.can_id(), &[1, 2]).expect("frame")
            )
            .is_err());
        let c = *rx.counters();
        assert_eq!((c.accepted, c.bad_value, c.wrong_dlc), (2, 2, 1), "{c:?}");
        assert_eq!(rx.last().map(|m| m.0), Some(7));
    }
}
