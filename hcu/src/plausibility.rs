//! The HCU's plausibility monitors for its fault memory: each wheel's pressure against
//! the pressure it is driven to, and each wheel-speed sensor against the reference speed.
//! A test fails when the disagreement lasts; it is judged only where it means something
//! (a wheel the pressure controller drives; a car rolling without braking). The check of
//! the VCU's command against the pedal, which acts, is [`crate::command`].

use runtime::uds::{ftb, Dtc, DtcInfo};
use runtime::Instant;

/// A wheel's pressure is implausible beyond this error, MPa, or this fraction of its
/// target, whichever is larger (proposed: the controller settles well within them).
pub const PRESSURE_ERROR_MPA: f64 = 1.0;
/// See [`PRESSURE_ERROR_MPA`].
pub const PRESSURE_ERROR_FRACTION: f64 = 0.3;
/// How long a pressure must stay off before the test fails, s (proposed: ten times the
/// controller's settling).
pub const PRESSURE_FOR_S: f64 = 0.5;
/// A wheel-speed sensor is implausible beyond this fraction of the reference speed
/// (proposed: a dead or stuck sensor, not a wheel's slip without braking).
pub const SPEED_ERROR_FRACTION: f64 = 0.5;
/// It is judged above this reference speed, m/s (proposed: 10 km/h).
pub const SPEED_MIN_MPS: f64 = 10.0 / 3.6;
/// How long a wheel speed must stay off before the test fails, s (proposed).
pub const SPEED_FOR_S: f64 = 1.0;

const WHEELS: [&str; 4] = ["FL", "FR", "RL", "RR"];

/// The pressure DTC of wheel `k` (FL, FR, RL, RR): C1011-64 .. C1014-64 (proposed,
/// manufacturer-specific chassis codes; failure type 0x64 signal plausibility).
pub fn pressure_dtc(k: usize) -> Dtc {
    Dtc::new('C', 0x1011 + k as u16, ftb::IMPLAUSIBLE)
}

/// The wheel-speed sensor DTC of wheel `k`: C1021-64 .. C1024-64 (proposed).
pub fn speed_dtc(k: usize) -> Dtc {
    Dtc::new('C', 0x1021 + k as u16, ftb::IMPLAUSIBLE)
}

/// The monitors' DTCs.
pub fn dtcs() -> Vec<DtcInfo> {
    let mut v = Vec::new();
    for (k, w) in WHEELS.iter().enumerate() {
        v.push(DtcInfo {
            dtc: pressure_dtc(k),
            what: format!("HCU: {w} wheel pressure off its target by more than 1 MPa and 30 % for 0.5 s while the controller drives it"),
        });
    }
    for (k, w) in WHEELS.iter().enumerate() {
        v.push(DtcInfo {
            dtc: speed_dtc(k),
            what: format!("HCU: {w} wheel-speed sensor off the reference speed by more than 50 % for 1 s, rolling above 10 km/h without braking"),
        });
    }
    v
}

/// One disagreement that must last: since when it holds, and the last verdict.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Lasting {
    since: Option<Instant>,
    /// None: not judged at the last step.
    failed: Option<bool>,
}

impl Lasting {
    fn judge(&mut self, now: Instant, judged: bool, off: bool, for_s: f64) {
        if !judged {
            self.since = None;
            self.failed = None;
            return;
        }
        if !off {
            self.since = None;
            self.failed = Some(false);
            return;
        }
        let since = *self.since.get_or_insert(now);
        let lasted = now.saturating_since(since).as_micros() as f64 * 1e-6;
        self.failed = Some(lasted >= for_s);
    }
}

/// The HCU's plausibility monitors.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Monitors {
    pressure: [Lasting; 4],
    speed: [Lasting; 4],
}

impl Monitors {
    /// Wheel `k`'s pressure `measured` against the `target` the controller drives it to
    /// (`driven`: the controller drives it this step).
    pub fn pressure(&mut self, now: Instant, k: usize, driven: bool, measured: f64, target: f64) {
        let bound = PRESSURE_ERROR_MPA.max(PRESSURE_ERROR_FRACTION * target.abs());
        self.pressure[k].judge(
            now,
            driven,
            (measured - target).abs() > bound,
            PRESSURE_FOR_S,
        );
    }

    /// Wheel `k`'s speed over ground `wheel_mps` against the reference `v_ref_mps`
    /// (`braking`: the driver brakes, so a wheel may slip).
    pub fn speed(&mut self, now: Instant, k: usize, braking: bool, wheel_mps: f64, v_ref_mps: f64) {
        let judged = !braking && v_ref_mps > SPEED_MIN_MPS;
        let off = (wheel_mps - v_ref_mps).abs() > SPEED_ERROR_FRACTION * v_ref_mps;
        self.speed[k].judge(now, judged, off, SPEED_FOR_S);
    }

    /// Each test judged at the last step, with its DTC and verdict.
    pub fn report(&self, report: &mut dyn FnMut(Dtc, bool)) {
        for k in 0..4 {
            if let Some(f) = self.pressure[k].failed {
                report(pressure_dtc(k), f);
            }
            if let Some(f) = self.speed[k].failed {
                report(speed_dtc(k), f);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use runtime::Duration;

    #[test]
    fn a_lasting_disagreement_fails_a_brief_one_does_not() {
        let mut m = Monitors::default();
        let mut t = Instant::ZERO;
        let step = Duration::from_millis(5);
        // 0.4 s off: not yet failed; back on: passed.
        for _ in 0..80 {
            m.pressure(t, 0, true, 0.5, 3.0);
            t += step;
        }
        let mut got = Vec::new();
        m.report(&mut |d, f| got.push((d, f)));
        assert_eq!(got, vec![(pressure_dtc(0), false)]);
        m.pressure(t, 0, true, 2.9, 3.0);
        // Off for 0.5 s: failed.
        for _ in 0..=100 {
            m.pressure(t, 0, true, 0.5, 3.0);
            t += step;
        }
        let mut got = Vec::new();
        m.report(&mut |d, f| got.push((d, f)));
        assert_eq!(got, vec![(pressure_dtc(0), true)]);
        // Not driven: not judged.
        m.pressure(t, 0, false, 0.5, 3.0);
        let mut got = Vec::new();
        m.report(&mut |d, f| got.push((d, f)));
        assert!(got.is_empty());
        // A dead sensor at 50 km/h, not braking: failed after 1 s; braking: not judged.
        for _ in 0..=200 {
            m.speed(t, 3, false, 0.0, 50.0 / 3.6);
            t += step;
        }
        let mut got = Vec::new();
        m.report(&mut |d, f| got.push((d, f)));
        assert_eq!(got, vec![(speed_dtc(3), true)]);
        m.speed(t, 3, true, 0.0, 50.0 / 3.6);
        let mut got = Vec::new();
        m.report(&mut |d, f| got.push((d, f)));
        assert!(got.is_empty());
    }
}
