//! Cyclic transmission at the DBC's cycle time, without drift.

use core::marker::PhantomData;

use dbc::e2e::Protector;
use dbc::{CanMessage, EncodeError, Frame};

use crate::node::Outbox;
use crate::time::{Duration, Instant};

/// A deadline ticker: ticks at `start + k * period`, never drifting.
///
/// Like embassy-time's `Ticker`, the next deadline is `next += period`, not
/// `now + period`, so a late poll does not shift later ticks. When a poll is
/// so late that whole periods were missed, they are skipped (not sent in a
/// burst), counted, and logged.
#[derive(Clone, Copy, Debug)]
pub struct Ticker {
    next: Instant,
    period: Duration,
    overruns: u64,
}

impl Ticker {
    /// First tick at `start`, then every `period` (at least 1 µs).
    pub fn new(start: Instant, period: Duration) -> Ticker {
        let period = if period.as_micros() == 0 {
            Duration::from_micros(1)
        } else {
            period
        };
        Ticker {
            next: start,
            period,
            overruns: 0,
        }
    }

    /// The next deadline.
    pub fn next(&self) -> Instant {
        self.next
    }

    /// The period.
    pub fn period(&self) -> Duration {
        self.period
    }

    /// Ticks skipped because a poll came a whole period or more too late.
    pub fn overruns(&self) -> u64 {
        self.overruns
    }

    /// True when a tick is due at `now`; then the deadline advances.
    pub fn poll(&mut self, now: Instant) -> bool {
        if now < self.next {
            return false;
        }
        let late = now.saturating_since(self.next).as_micros();
        let missed = late / self.period.as_micros();
        if missed > 0 {
            self.overruns += missed;
            tracing::warn!(missed, late_us = late, period = %self.period, "cyclic task overran: ticks skipped");
        }
        self.next += self.period.times(missed + 1);
        true
    }
}

/// A message this node sends at its DBC cycle time, with its E2E counter.
#[derive(Clone, Debug)]
pub struct Tx<M: CanMessage> {
    ticker: Ticker,
    protector: Protector,
    sent: u64,
    encode_errors: u64,
    _m: PhantomData<M>,
}

impl<M: CanMessage> Tx<M> {
    /// First transmission at `start`, then every `GenMsgCycleTime`.
    pub fn new(start: Instant) -> Tx<M> {
        Tx {
            ticker: Ticker::new(start, Duration::from_micros(M::INFO.cycle_time_us())),
            protector: Protector::default(),
            sent: 0,
            encode_errors: 0,
            _m: PhantomData,
        }
    }

    /// When the next transmission is due.
    pub fn poll_at(&self) -> Instant {
        self.ticker.next()
    }

    /// True when a transmission is due at `now` (and the deadline advances).
    pub fn due(&mut self, now: Instant) -> bool {
        self.ticker.poll(now)
    }

    /// Encode `msg`, protect it, queue it on its network.
    ///
    /// A value the DBC cannot carry (out of range, NaN) is a bug in the
    /// sender: the frame is not sent, so receivers see a timeout and go to
    /// their safe state, rather than a wrong value. Counted and logged.
    pub fn send(&mut self, msg: &M, out: &mut Outbox) -> Result<(), EncodeError> {
        match self.frame(msg) {
            Ok(f) => {
                out.push(M::INFO.network, f);
                self.sent += 1;
                Ok(())
            }
            Err(e) => {
                self.encode_errors += 1;
                if self.encode_errors.is_power_of_two() {
                    tracing::error!(message = M::INFO.name, error = %e, count = self.encode_errors, "frame not sent");
                }
                Err(e)
            }
        }
    }

    fn frame(&mut self, msg: &M) -> Result<Frame, EncodeError> {
        let f = msg.to_frame(self.protector.counter())?;
        self.protector.take();
        Ok(f)
    }

    /// Frames sent.
    pub fn sent(&self) -> u64 {
        self.sent
    }

    /// Frames not sent because a value did not encode.
    pub fn encode_errors(&self) -> u64 {
        self.encode_errors
    }

    /// Ticks skipped by overruns.
    pub fn overruns(&self) -> u64 {
        self.ticker.overruns()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticker_does_not_drift() {
        let mut t = Ticker::new(Instant::ZERO, Duration::from_millis(10));
        let mut ticks = Vec::new();
        // Polled 3 ms late every time: the deadlines stay on the 10 ms grid.
        let mut now = Instant::ZERO;
        for _ in 0..100 {
            if t.poll(now + Duration::from_millis(3)) {
                ticks.push(t.next().as_micros());
            }
            now = t.next();
        }
        for (k, n) in ticks.iter().enumerate() {
            assert_eq!(*n, (k as u64 + 1) * 10_000);
        }
        assert_eq!(t.overruns(), 0);
    }

    #[test]
    fn ticker_skips_and_counts_missed_ticks() {
        let mut t = Ticker::new(Instant::ZERO, Duration::from_millis(10));
        assert!(t.poll(Instant::ZERO));
        assert!(!t.poll(Instant::from_millis(9)));
        // 35 ms late for the tick at 10 ms: ticks at 20, 30, 40 missed.
        assert!(t.poll(Instant::from_millis(45)));
        assert_eq!(t.overruns(), 3);
        assert_eq!(t.next(), Instant::from_millis(50));
    }
}
