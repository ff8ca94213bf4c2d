//! The HCU's valve and pump test (UDS RoutineControl 0x31, routine 0x0201), as a workshop
//! runs it at standstill: wheel by wheel, the pump and the wheel's inlet build pressure
//! towards [`BUILD_TARGET_MPA`] for [`BUILD_S`], then its outlet dumps it for [`DUMP_S`];
//! the wheel pressure sensor's reading at the end of each phase is the result. The plant's
//! hydraulics does the work: a stuck valve, a dead pump or a lost sensor shows in the
//! numbers.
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
        }
    }

    /// One step at `now` with the wheels' `measured` pressures: the command, or None once
    /// the test is over.
    pub fn step(&mut self, now: Instant, measured: [f64; 4]) -> Option<Command> {
        let secs = |since: Instant| now.saturating_since(since).as_micros() as f64 * 1e-6;
        loop {
            match self.phase {
                Phase::Build { wheel, since } if secs(since) >= BUILD_S => {
                    self.readings[wheel].0 = measured[wheel];
                    self.phase = Phase::Dump { wheel, since: now };
                }
                Phase::Dump { wheel, since } if secs(since) >= DUMP_S => {
                    self.readings[wheel].1 = measured[wheel];
                    if wheel == 3 {
                        return None;
                    }
                    self.phase = Phase::Build {
                        wheel: wheel + 1,
                        since: now,
                    };
                }
                Phase::Build { wheel, .. } => {
                    let mut targets_mpa = [0.0; 4];
                    targets_mpa[wheel] = BUILD_TARGET_MPA;
                    return Some(Command {
                        targets_mpa,
                        dump: None,
                        pump: true,
                    });
                }
                Phase::Dump { wheel, .. } => {
                    return Some(Command {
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
        while let Some(c) = t.step(now, [2.9, 0.1, 2.8, 3.0]) {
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
}
