//! The HCU's valve and pump test (UDS RoutineControl 0x31, routine 0x0201), as a workshop
//! runs it at standstill: wheel by wheel, the pump and the wheel's inlet build pressure
//! towards [`BUILD_TARGET_MPA`] for [`BUILD_S`], then its outlet dumps it for [`DUMP_S`];
//! the wheel pressure sensor's reading at the end of each phase is the result. The plant's
//! hydraulics does the work: a stuck valve, a dead pump or a lost sensor shows in the
//! numbers.
//!
//! Without valid wheel pressures the HCU's safe state takes the valves (drivers off: the
//! inlets open to the master cylinder, so what was built drains); the phase they
//! interrupted runs again from its start once they are back. The test aborts (0x10) when
//! they stay away for [`LOST_ABORT_S`], or after [`MAX_INTERRUPTIONS`] interruptions of one
//! phase: a sensor that comes and goes is a fault the workshop is told of, not a reading.
//!
//! Result record: per wheel (FL, FR, RL, RR) the pressure after the build and after the
//! dump (two bytes each, 0.01 MPa) and a verdict byte (0x00 passed, 0x01 no pressure built,
//! 0x02 not dumped), then the overall verdict (0x00 all passed).

use runtime::Instant;

/// The routine's identifier.
pub const ID: u16 = 0x0201;
/// The pressure each wheel is built towards, MPa (proposed: well above a caliper's rest
/// pressure, well below the unit's 20 MPa).
pub const BUILD_TARGET_MPA: f64 = 3.0;
/// How long a wheel's build lasts, s (proposed: the controller settles within it).
pub const BUILD_S: f64 = 0.4;
/// How long a wheel's dump lasts, s (proposed).
pub const DUMP_S: f64 = 0.3;
/// A build passes at this pressure or above, MPa (proposed: 2/3 of the target).
pub const BUILT_MIN_MPA: f64 = 2.0;
/// A dump passes at this pressure or below, MPa (proposed).
pub const DUMPED_MAX_MPA: f64 = 0.3;
/// Standstill: vehicle speed below this, km/h (proposed).
pub const STANDSTILL_KMH: f64 = 0.5;
/// The test aborts when the wheel pressures stay invalid this long, s (proposed: twenty of
/// the sensors' 5 ms periods, well past a scheduling stall of the emulated bus, well short
/// of the tester's patience).
pub const LOST_ABORT_S: f64 = 0.1;
/// The test aborts at this many interruptions of one phase by a loss of the wheel
/// pressures (proposed: a 0.4 s phase that five tries cannot finish).
pub const MAX_INTERRUPTIONS: u32 = 5;

/// Why a test ended without a result.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Abort {
    /// The wheel pressures stayed invalid for [`LOST_ABORT_S`].
    Lost,
    /// They were lost [`MAX_INTERRUPTIONS`] times in one phase.
    Intermittent,
}

/// What the test asks this step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step {
    /// Drive the valves and the pump so.
    Drive(Command),
    /// Wait for the wheel pressures, the valves left to the HCU's safe state; `began`: they
    /// were lost this step (the phase will run again).
    Wait { began: bool },
    /// The test is over: its result is ready.
    Done,
    /// The test ended without a result.
    Aborted(Abort),
}

/// What the routine asks of the valve drive this step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command {
    /// Each wheel's pressure target, MPa.
    pub targets_mpa: [f64; 4],
    /// The wheel whose outlet dumps (inlet closed, outlet open).
    pub dump: Option<usize>,
    /// The reflux pump runs.
    pub pump: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Phase {
    Build { wheel: usize, since: Instant },
    Dump { wheel: usize, since: Instant },
}

/// One run of the test.
#[derive(Clone, Debug, PartialEq)]
pub struct ValveTest {
    phase: Phase,
    /// (after the build, after the dump) per wheel, MPa.
    readings: [(f64, f64); 4],
    /// Since when the wheel pressures are invalid.
    lost_since: Option<Instant>,
    /// How often they were lost in this phase.
    interruptions: u32,
}

impl ValveTest {
    /// The test begins at `now` with the front-left wheel.
    pub fn new(now: Instant) -> ValveTest {
        ValveTest {
            phase: Phase::Build {
                wheel: 0,
                since: now,
            },
            readings: [(f64::NAN, f64::NAN); 4],
            lost_since: None,
            interruptions: 0,
        }
    }

    /// One step at `now` with the wheels' `measured` pressures, None while they are invalid.
    pub fn step(&mut self, now: Instant, measured: Option<[f64; 4]>) -> Step {
        let secs = |since: Instant| now.saturating_since(since).as_micros() as f64 * 1e-6;
        let Some(measured) = measured else {
            let since = *self.lost_since.get_or_insert_with(|| {
                self.interruptions += 1;
                now
            });
            return if self.interruptions >= MAX_INTERRUPTIONS {
                Step::Aborted(Abort::Intermittent)
            } else if secs(since) >= LOST_ABORT_S {
                Step::Aborted(Abort::Lost)
            } else {
                Step::Wait {
                    began: since == now,
                }
            };
        };
        if self.lost_since.take().is_some() {
            // The interrupted phase again, from its start.
            self.phase = match self.phase {
                Phase::Build { wheel, .. } => Phase::Build { wheel, since: now },
                Phase::Dump { wheel, .. } => Phase::Dump { wheel, since: now },
            };
        }
        loop {
            match self.phase {
                Phase::Build { wheel, since } if secs(since) >= BUILD_S => {
                    self.readings[wheel].0 = measured[wheel];
                    self.phase = Phase::Dump { wheel, since: now };
                    self.interruptions = 0;
                }
                Phase::Dump { wheel, since } if secs(since) >= DUMP_S => {
                    self.readings[wheel].1 = measured[wheel];
                    if wheel == 3 {
                        return Step::Done;
                    }
                    self.phase = Phase::Build {
                        wheel: wheel + 1,
                        since: now,
                    };
                    self.interruptions = 0;
                }
                Phase::Build { wheel, .. } => {
                    let mut targets_mpa = [0.0; 4];
                    targets_mpa[wheel] = BUILD_TARGET_MPA;
                    return Step::Drive(Command {
                        targets_mpa,
                        dump: None,
                        pump: true,
                    });
                }
                Phase::Dump { wheel, .. } => {
                    return Step::Drive(Command {
                        targets_mpa: [0.0; 4],
                        dump: Some(wheel),
                        pump: true,
                    });
                }
            }
        }
    }

    /// The result record (see the module's documentation); None before the test ended.
    pub fn result(&self) -> Option<Vec<u8>> {
        if self.readings.iter().any(|r| r.1.is_nan()) {
            return None;
        }
        let raw = |p: f64| ((p / 0.01).round().clamp(0.0, 65_534.0) as u16).to_be_bytes();
        let mut out = Vec::with_capacity(21);
        let mut all = 0u8;
        for &(built, dumped) in &self.readings {
            out.extend_from_slice(&raw(built));
            out.extend_from_slice(&raw(dumped));
            let verdict = if built < BUILT_MIN_MPA {
                0x01
            } else if dumped > DUMPED_MAX_MPA {
                0x02
            } else {
                0x00
            };
            all |= verdict;
            out.push(verdict);
        }
        out.push(u8::from(all != 0));
        Some(out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wheel_by_wheel_build_then_dump_then_a_verdict() {
        let mut t = ValveTest::new(Instant::ZERO);
        let mut now = Instant::ZERO;
        let mut builds = Vec::new();
        // A unit whose FR wheel never builds pressure.
        while let Step::Drive(c) = t.step(now, Some([2.9, 0.1, 2.8, 3.0])) {
            if let Some(w) = c.targets_mpa.iter().position(|&p| p > 0.0) {
                if builds.last() != Some(&w) {
                    builds.push(w);
                }
            }
            now += runtime::Duration::from_millis(5);
        }
        assert_eq!(builds, vec![0, 1, 2, 3]);
        // 4 × (0.4 + 0.3) s, one step late per phase at most.
        let secs = now.as_micros() as f64 * 1e-6;
        assert!((2.8..2.9).contains(&secs), "{secs}");
        let r = t.result().expect("done");
        assert_eq!(r.len(), 21);
        assert_eq!(
            &r[0..5],
            &[0x01, 0x22, 0x01, 0x22, 0x02],
            "FL: built 2.9, not dumped (2.9)"
        );
        assert_eq!(r[9], 0x01, "FR: no pressure built");
        assert_eq!(r[20], 0x01, "overall: failed");
    }

    /// Runs the test in 5 ms steps with the pressures invalid during `lost` (ms from the
    /// start, half-open): the step it ended on, at what time (s), the phases' starts.
    fn run_with_losses(lost: &[(u64, u64)]) -> (Step, f64) {
        let mut t = ValveTest::new(Instant::ZERO);
        let mut ms = 0;
        loop {
            let now = Instant::ZERO + runtime::Duration::from_millis(ms);
            let invalid = lost.iter().any(|&(a, b)| (a..b).contains(&ms));
            let s = t.step(now, (!invalid).then_some([3.0, 3.0, 3.0, 3.0]));
            if !matches!(s, Step::Drive(_) | Step::Wait { .. }) {
                return (s, ms as f64 * 1e-3);
            }
            assert_eq!(matches!(s, Step::Wait { .. }), invalid, "at {ms} ms");
            ms += 5;
        }
    }

    #[test]
    fn a_short_loss_runs_the_interrupted_phase_again() {
        let (clean, t_clean) = run_with_losses(&[]);
        assert_eq!(clean, Step::Done);
        // 30 ms lost 0.3 s into the FR wheel's build (it began at 0.7 s): that build again
        // from 1.03 s, so the test ends 0.3 + 0.03 s later.
        let (s, t) = run_with_losses(&[(1_000, 1_030)]);
        assert_eq!(s, Step::Done);
        assert!((t - t_clean - 0.33).abs() < 0.006, "{t} vs {t_clean}");
    }

    #[test]
    fn a_loss_that_lasts_or_repeats_aborts() {
        let (s, t) = run_with_losses(&[(1_000, 5_000)]);
        assert_eq!(s, Step::Aborted(Abort::Lost));
        assert!((t - 1.0 - LOST_ABORT_S).abs() < 0.006, "{t}");
        // Every 100 ms from 0.2 s: the FL build (0.4 s) never finishes.
        let short: Vec<_> = (0..MAX_INTERRUPTIONS as u64)
            .map(|k| (200 + 100 * k, 210 + 100 * k))
            .collect();
        let (s, t) = run_with_losses(&short);
        assert_eq!(s, Step::Aborted(Abort::Intermittent));
        assert!(
            (t - (0.2 + 0.1 * f64::from(MAX_INTERRUPTIONS - 1))).abs() < 0.006,
            "{t}"
        );
        let (s, _) = run_with_losses(&short[1..]);
        assert_eq!(s, Step::Done, "one interruption fewer");
        // As many, one in each of the first phases: each runs again once, no abort.
        let spread = [
            (300, 310),
            (1_000, 1_010),
            (1_600, 1_610),
            (2_400, 2_410),
            (3_000, 3_010),
        ];
        assert_eq!(run_with_losses(&spread).0, Step::Done, "one a phase");
    }
}
