//! The HCU's check of the VCU's command against the driver's pedal: the second line
//! behind SecOC.
//!
//! A command that brakes while the driver's foot is off the pedal, or asks for nothing
//! while the driver brakes, is refused once the disagreement has lasted [`COMMAND_FOR_S`],
//! for the rest of the HCU's run (until it restarts): the HCU brakes on the master
//! cylinder, the driver's own pedal, as when the command is lost, and stores U0293-64. A
//! forgery that passes the MAC (a leaked key) or a faulty VCU is still noticed.

use dbc::vehicle::{sns_pedal, SnsPedal, VcuBrakeCmd};
use dbc::NodeId;
use runtime::uds::{ftb, peer_code, Dtc, DtcInfo};
use runtime::Instant;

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

/// The DTC's entry in the fault memory.
pub fn dtc_info() -> DtcInfo {
    DtcInfo {
        dtc: command_dtc(),
        what: "HCU: the VCU's braking command disagrees with the pedal for 0.2 s (brakes with the pedal at rest, or asks for nothing past 14 mm): refused, the master cylinder brakes".into(),
    }
}

/// The check over time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CommandCheck {
    /// Since when the disagreement holds.
    since: Option<Instant>,
    /// The last verdict; `None`: not judged at the last step.
    failed: Option<bool>,
    /// The command refused: the disagreement that lasted [`COMMAND_FOR_S`].
    refused: Option<Disagreement>,
}

impl CommandCheck {
    /// The VCU's command against the pedal at `now` (each `None` when not valid: not
    /// judged). Once they have disagreed for [`COMMAND_FOR_S`] the command is refused from
    /// then on.
    pub fn step(&mut self, now: Instant, pedal: Option<&SnsPedal>, cmd: Option<&VcuBrakeCmd>) {
        let off = match (pedal, cmd) {
            (Some(p), Some(c)) => disagreement(p, c),
            _ => {
                self.since = None;
                self.failed = None;
                return;
            }
        };
        let Some(d) = off else {
            self.since = None;
            self.failed = Some(false);
            return;
        };
        let since = *self.since.get_or_insert(now);
        let lasted = now.saturating_since(since).as_micros() as f64 * 1e-6;
        let failed = lasted >= COMMAND_FOR_S;
        self.failed = Some(failed);
        if failed && self.refused.is_none() {
            self.refused = Some(d);
            tracing::warn!(node = "HCU", disagreement = ?d, "the VCU's braking command disagrees with the pedal: refused, braking on the master cylinder");
        }
    }

    /// Why the VCU's command is refused, if it is.
    pub fn refused(&self) -> Option<Disagreement> {
        self.refused
    }

    /// The test's verdict at the last step (`None`: not judged).
    pub fn failed(&self) -> Option<bool> {
        self.failed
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
        let mut m = CommandCheck::default();
        let mut t = Instant::ZERO;
        let step = Duration::from_millis(5);
        let (foot_off, brakes) = (pedal(0.0, false), cmd(0.5, 5000.0, 2000.0));
        let verdict = |m: &CommandCheck| m.failed();
        // 0.195 s: not yet; then the pedal pressed: agreed.
        for _ in 0..40 {
            m.step(t, Some(&foot_off), Some(&brakes));
            t += step;
        }
        assert_eq!((verdict(&m), m.refused()), (Some(false), None));
        m.step(t, Some(&pedal(30.0, true)), Some(&brakes));
        // Without a valid pedal or command: not judged.
        m.step(t, None, Some(&brakes));
        assert_eq!(verdict(&m), None);
        m.step(t, Some(&foot_off), None);
        assert_eq!(verdict(&m), None);
        // 0.205 s: failed and refused; agreeing again later, still refused.
        for _ in 0..=41 {
            m.step(t, Some(&foot_off), Some(&brakes));
            t += step;
        }
        assert_eq!(verdict(&m), Some(true));
        assert_eq!(m.refused(), Some(Disagreement::BrakesWithoutDriver));
        m.step(t, Some(&foot_off), Some(&cmd(0.0, 0.0, 0.0)));
        assert_eq!(verdict(&m), Some(false));
        assert_eq!(m.refused(), Some(Disagreement::BrakesWithoutDriver));
        assert_eq!(command_dtc().text(), "U0293-64");
    }
}
