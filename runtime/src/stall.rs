//! A node's clock over a stall: when a whole cycle of the node's fastest task went by
//! before the driver could run it, the node's time resumes at the missed deadline.
//!
//! On a machine that stops every process at once (a virtual machine whose host takes its
//! CPU, User-Mode Linux's one CPU held by a host system call), a node woken 17 ms late
//! would otherwise see 17 ms of the world pass in one step: the plant integrates the
//! car open-loop over the gap with the valves as they were, and an ECU judges its inputs
//! stale before their senders, held as long, have had a chance to send. With the clock
//! held, the stall costs every node the same wall time and none of its own: the car does
//! not move while the ECUs cannot see it, no timeout counts time nobody ran in.
//!
//! It is not hidden: each stall is in the node's [`PollReport`] (when, how long), its poll
//! is still counted late by the whole stall, the verdict names it, and
//! [`StopReport::unix_us`](crate::report::StopReport::unix_us) lays node times on the
//! wall clock with the stalls added back. A node that is itself too slow (every poll a
//! cycle late) runs slower than real time and is named at every stall.

use crate::report::{PollReport, Stall, STALLS_LISTED};
use crate::time::Instant;

/// A node's time on the real-time clock, held over stalls.
#[derive(Clone, Copy, Debug)]
pub struct StallClock {
    /// A wake-up later than this after the node's deadline is a stall, µs.
    cycle_us: u64,
    /// Wall time the node's clock has been held so far, µs.
    held_us: u64,
}

impl StallClock {
    /// A clock for a node whose fastest task runs every `cycle_us` (µs; 0: never held).
    pub fn new(cycle_us: u64) -> StallClock {
        StallClock {
            cycle_us,
            held_us: 0,
        }
    }

    /// Wall time held so far, µs: the node's deadline `d` is at `origin + held + d`.
    pub fn held_us(&self) -> u64 {
        self.held_us
    }

    /// The node's time of a wake-up `elapsed_us` after the origin, its next deadline
    /// being `due`, and the wall time held at this wake-up (µs, 0 when none): a stall is
    /// held and accounted in `polls`.
    pub fn now(&mut self, elapsed_us: u64, due: Instant, polls: &mut PollReport) -> (Instant, u64) {
        let t = elapsed_us.saturating_sub(self.held_us);
        let late = t.saturating_sub(due.as_micros());
        if self.cycle_us == 0 || late <= self.cycle_us {
            return (Instant::from_micros(t), 0);
        }
        self.held_us += late;
        polls.stalls += 1;
        polls.stalled_us += late;
        if polls.stalled.len() < STALLS_LISTED {
            polls.stalled.push(Stall {
                at_us: due.as_micros(),
                for_us: late,
            });
        }
        (due, late)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wake_up_within_a_cycle_is_on_the_wall_clock() {
        let mut c = StallClock::new(5_000);
        let mut p = PollReport::default();
        let at = |(t, held): (Instant, u64)| (t.as_micros(), held);
        assert_eq!(
            at(c.now(104_900, Instant::from_micros(100_000), &mut p)),
            (104_900, 0)
        );
        // Early (a frame before the deadline): the wall clock.
        assert_eq!(
            at(c.now(99_000, Instant::from_micros(100_000), &mut p)),
            (99_000, 0)
        );
        assert_eq!((p.stalls, c.held_us()), (0, 0));
    }

    #[test]
    fn a_stall_resumes_at_the_missed_deadline_and_later_times_are_shifted() {
        let mut c = StallClock::new(5_000);
        let mut p = PollReport::default();
        let due = Instant::from_micros(100_000);
        let at = |(t, held): (Instant, u64)| (t.as_micros(), held);
        assert_eq!(c.now(117_000, due, &mut p), (due, 17_000));
        assert_eq!((p.stalls, p.stalled_us, c.held_us()), (1, 17_000, 17_000));
        assert_eq!(
            p.stalled,
            vec![Stall {
                at_us: 100_000,
                for_us: 17_000
            }]
        );
        // 3 ms of wall time later, the node is 3 ms on.
        assert_eq!(
            at(c.now(120_000, Instant::from_micros(105_000), &mut p)),
            (103_000, 0)
        );
        // A second stall adds up.
        assert_eq!(
            at(c.now(140_000, Instant::from_micros(110_000), &mut p)),
            (110_000, 13_000)
        );
        assert_eq!((p.stalls, c.held_us()), (2, 30_000));
    }

    #[test]
    fn no_cycle_no_hold_and_the_list_is_bounded() {
        let mut p = PollReport::default();
        let mut never = StallClock::new(0);
        assert_eq!(
            never.now(1_000_000, Instant::ZERO, &mut p).0.as_micros(),
            1_000_000
        );
        let mut c = StallClock::new(1);
        for k in 0..(STALLS_LISTED as u64 + 10) {
            let due = Instant::from_micros(k * 10);
            c.now(c.held_us() + k * 10 + 5, due, &mut p);
        }
        assert_eq!(p.stalls, STALLS_LISTED as u64 + 10);
        assert_eq!(p.stalled.len(), STALLS_LISTED);
        assert_eq!(p.stalled_us, 5 * p.stalls);
    }
}
