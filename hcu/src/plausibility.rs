//! The HCU's plausibility monitors for its fault memory: each wheel's pressure against
//! the pressure it is driven to, each wheel-speed sensor against the reference speed, and
//! the VCU's command against the driver's pedal. A test fails when the disagreement lasts;
//! it is judged only where it means something (a wheel the pressure controller drives; a
//! car rolling without braking; a valid pedal and command).
//!
//! The command check is the second line behind SecOC: a command that brakes while the
//! driver's foot is off the pedal, or asks for nothing while the driver brakes, is refused
//! once the disagreement has lasted [`COMMAND_FOR_S`], for the rest of the HCU's run (until
//! it restarts): the HCU brakes on the master cylinder, the driver's own pedal, as when the
//! command is lost. A forgery that passes the MAC (a leaked key) is still noticed.

use dbc::vehicle::{sns_pedal, SnsPedal, VcuBrakeCmd};
use dbc::NodeId;
use runtime::uds::{ftb, peer_code, Dtc, DtcInfo};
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

/// The pedal at rest, for the command check: the brake-light switch released and the
/// travel below this, mm (proposed: the switch closes at 0.2 mm; 2 mm is below the least
/// travel the VCU's pedal map gives any strength, 8 mm, with room for the sensor).
pub const PEDAL_REST_MM: f64 = 2.0;
/// The driver brakes for certain past this travel, mm (proposed: 14.31 mm is z 0.10 on
/// the VCU's default pedal map, `VcuParams::pedal_map`; on a car twice as heavy still 0.05).
pub const PEDAL_BRAKING_MM: f64 = 14.0;
/// A command brakes when it asks for more than this strength, 1 (proposed: z 0.05 is 11.8
/// mm of pedal) ...
pub const COMMAND_BRAKING_Z: f64 = 0.05;
/// ... or more than this hydraulic force on the two axles, N (proposed: 0.06 g of the
/// 1800 kg car, Table 1).
pub const COMMAND_BRAKING_N: f64 = 1000.0;
/// A command asks for nothing below this strength, 1 (proposed: z 0.02 is the VCU's
/// strength at 8 mm, the end of the pedal's free travel).
pub const COMMAND_NONE_Z: f64 = 0.02;
/// How long the command must disagree with the pedal before it is refused, s (proposed:
/// 20 of the command's 10 ms cycles; the VCU follows a pedal step within two).
pub const COMMAND_FOR_S: f64 = 0.2;

/// The DTC of a command that disagrees with the pedal: the VCU's communication code with
/// failure type 0x64, signal plausibility (U0293-64).
pub fn command_dtc() -> Dtc {
    Dtc::new('U', peer_code(NodeId::Vcu), ftb::IMPLAUSIBLE)
}

/// How the VCU's command disagrees with the driver's pedal, if it does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Disagreement {
    /// It brakes while the pedal is at rest.
    BrakesWithoutDriver,
    /// It asks for no braking while the driver brakes.
    IgnoresDriver,
}

/// The VCU's command `cmd` against the pedal: how they disagree, if they do.
pub fn disagreement(pedal: &SnsPedal, cmd: &VcuBrakeCmd) -> Option<Disagreement> {
    let at_rest = pedal.brake_switch == sns_pedal::BrakeSwitch::Released
        && pedal.pedal_travel_mm < PEDAL_REST_MM;
    let brakes = cmd.brake_strength_req > COMMAND_BRAKING_Z
        || cmd.front_hyd_force_tgt_n + cmd.rear_hyd_force_tgt_n > COMMAND_BRAKING_N;
    if at_rest && brakes {
        return Some(Disagreement::BrakesWithoutDriver);
    }
    let braking = pedal.pedal_travel_mm > PEDAL_BRAKING_MM;
    (braking && cmd.brake_strength_req < COMMAND_NONE_Z).then_some(Disagreement::IgnoresDriver)
}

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
    v.push(DtcInfo {
        dtc: command_dtc(),
        what: "HCU: the VCU's braking command disagrees with the pedal for 0.2 s (brakes with the pedal at rest, or asks for nothing past 14 mm): refused, the master cylinder brakes".into(),
    });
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
    command: Lasting,
    /// The command refused: it disagreed with the pedal for [`COMMAND_FOR_S`].
    refused: Option<Disagreement>,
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

    /// The VCU's command against the pedal (each `None` when not valid: not judged). Once
    /// they have disagreed for [`COMMAND_FOR_S`] the command is refused from then on.
    pub fn command(&mut self, now: Instant, pedal: Option<&SnsPedal>, cmd: Option<&VcuBrakeCmd>) {
        let off = match (pedal, cmd) {
            (Some(p), Some(c)) => Some(disagreement(p, c)),
            _ => None,
        };
        self.command
            .judge(now, off.is_some(), off.flatten().is_some(), COMMAND_FOR_S);
        if self.refused.is_none() && self.command.failed == Some(true) {
            self.refused = off.flatten();
            tracing::warn!(node = "HCU", disagreement = ?self.refused, "the VCU's braking command disagrees with the pedal: refused, braking on the master cylinder");
        }
    }

    /// Why the VCU's command is refused, if it is.
    pub fn command_refused(&self) -> Option<Disagreement> {
        self.refused
    }

    /// Each test judged at the last step, with its DTC and verdict.
    pub fn report(&self, report: &mut dyn FnMut(Dtc, bool)) {
        if let Some(f) = self.command.failed {
            report(command_dtc(), f);
        }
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
    use dbc::vehicle::sns_pedal::BrakeSwitch;
    use runtime::Duration;

    fn pedal(travel_mm: f64, pressed: bool) -> SnsPedal {
        SnsPedal {
            pedal_travel_mm: travel_mm,
            brake_switch: if pressed {
                BrakeSwitch::Pressed
            } else {
                BrakeSwitch::Released
            },
        }
    }

    fn cmd(z: f64, front_n: f64, rear_n: f64) -> VcuBrakeCmd {
        VcuBrakeCmd {
            brake_strength_req: z,
            front_hyd_force_tgt_n: front_n,
            rear_hyd_force_tgt_n: rear_n,
            ..VcuBrakeCmd::default()
        }
    }

    #[test]
    fn a_command_disagrees_with_the_pedal_only_clearly() {
        use Disagreement::*;
        let rest = pedal(0.0, false);
        // At rest: no braking asked for agrees; a strength past 0.05 or 1 kN does not.
        assert_eq!(disagreement(&rest, &cmd(0.05, 600.0, 400.0)), None);
        assert_eq!(
            disagreement(&rest, &cmd(0.051, 0.0, 0.0)),
            Some(BrakesWithoutDriver)
        );
        assert_eq!(
            disagreement(&rest, &cmd(0.0, 700.0, 301.0)),
            Some(BrakesWithoutDriver)
        );
        // Not at rest (switch pressed, or travel from 2 mm): a command that brakes agrees.
        assert_eq!(
            disagreement(&pedal(0.5, true), &cmd(1.0, 9000.0, 0.0)),
            None
        );
        assert_eq!(
            disagreement(&pedal(2.0, false), &cmd(1.0, 9000.0, 0.0)),
            None
        );
        assert_eq!(
            disagreement(&pedal(1.9, false), &cmd(1.0, 0.0, 0.0)),
            Some(BrakesWithoutDriver)
        );
        // Past 14 mm the driver brakes: a command below z 0.02 ignores them; 0.02 does not
        // (the hydraulic force may be nothing: the motors may brake it all).
        assert_eq!(
            disagreement(&pedal(14.1, true), &cmd(0.019, 0.0, 0.0)),
            Some(IgnoresDriver)
        );
        assert_eq!(disagreement(&pedal(14.1, true), &cmd(0.02, 0.0, 0.0)), None);
        assert_eq!(disagreement(&pedal(14.0, true), &cmd(0.0, 0.0, 0.0)), None);
    }

    #[test]
    fn a_command_that_disagrees_for_long_is_refused_for_good() {
        let mut m = Monitors::default();
        let mut t = Instant::ZERO;
        let step = Duration::from_millis(5);
        let (foot_off, brakes) = (pedal(0.0, false), cmd(0.5, 5000.0, 2000.0));
        let verdict = |m: &Monitors| {
            let mut got = None;
            m.report(&mut |d, f| {
                if d == command_dtc() {
                    got = Some(f);
                }
            });
            got
        };
        // 0.195 s: not yet; then the pedal pressed: agreed.
        for _ in 0..40 {
            m.command(t, Some(&foot_off), Some(&brakes));
            t += step;
        }
        assert_eq!((verdict(&m), m.command_refused()), (Some(false), None));
        m.command(t, Some(&pedal(30.0, true)), Some(&brakes));
        // Without a valid pedal or command: not judged.
        m.command(t, None, Some(&brakes));
        assert_eq!(verdict(&m), None);
        m.command(t, Some(&foot_off), None);
        assert_eq!(verdict(&m), None);
        // 0.205 s: failed and refused; agreeing again later, still refused.
        for _ in 0..=41 {
            m.command(t, Some(&foot_off), Some(&brakes));
            t += step;
        }
        assert_eq!(verdict(&m), Some(true));
        assert_eq!(m.command_refused(), Some(Disagreement::BrakesWithoutDriver));
        m.command(t, Some(&foot_off), Some(&cmd(0.0, 0.0, 0.0)));
        assert_eq!(verdict(&m), Some(false));
        assert_eq!(m.command_refused(), Some(Disagreement::BrakesWithoutDriver));
        assert_eq!(command_dtc().text(), "U0293-64");
    }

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
