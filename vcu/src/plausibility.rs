//! The VCU's check that the HCU does what it is commanded: the second line behind SecOC.
//!
//! While the VCU commands the decoupled mode, `HCU_Status` must report the HCU
//! coordinating on the VCU's command, and (ABS not acting) the hydraulic force it measures
//! must follow the force commanded. A disagreement that lasts [`FOR_S`] fails the test
//! (U0129-64); the VCU then brakes on the master cylinder for the rest of its run
//! (`Conventional(HcuImplausible)`, motors off), so that a forged command that reached the
//! HCU, a leaked key, or an HCU that has left the coordinated mode on its own is noticed
//! and no longer blended with regeneration.

use dbc::vehicle::{hcu_status, vcu_brake_cmd, HcuStatus, VcuBrakeCmd};
use dbc::NodeId;
use runtime::uds::{ftb, peer_code, Dtc};

/// The hydraulic force may be off the command by this much on the two axles together, N,
/// or by [`FORCE_ERROR_FRACTION`] of the command, whichever is larger (proposed: about the
/// HCU's own 1 MPa pressure bound, `hcu::plausibility::PRESSURE_ERROR_MPA`, over the
/// wheels).
pub const FORCE_ERROR_N: f64 = 1500.0;
/// See [`FORCE_ERROR_N`] (proposed: the HCU's own 30 %).
pub const FORCE_ERROR_FRACTION: f64 = 0.3;
/// How long a disagreement must last, s (proposed: the HCU's own pressure test's 0.5 s;
/// the HCU switches its mode within a cycle and settles a force step within 0.1 s).
pub const FOR_S: f64 = 0.5;

/// The DTC: the HCU's communication code with failure type 0x64, signal plausibility.
pub fn dtc() -> Dtc {
    Dtc::new('U', peer_code(NodeId::Hcu), ftb::IMPLAUSIBLE)
}

/// How the HCU's status disagrees with the command, if it does.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Disagreement {
    /// Commanded the decoupled mode, the HCU is not coordinating on the VCU's command.
    NotCoordinating,
    /// Coordinating, but its hydraulic force is off the command.
    ForceOff,
}

/// The HCU's `status` against the VCU's last command `cmd`: `None` when not judged (not
/// commanding the decoupled mode), `Some(None)` when they agree.
pub fn disagreement(cmd: &VcuBrakeCmd, status: &HcuStatus) -> Option<Option<Disagreement>> {
    if cmd.mode_valve_cmd != vcu_brake_cmd::ModeValveCmd::Decoupled {
        return None;
    }
    if status.hcu_mode != hcu_status::HcuMode::Coordinated
        || status.vcu_cmd_valid != hcu_status::VcuCmdValid::Valid
    {
        return Some(Some(Disagreement::NotCoordinating));
    }
    if status.abs_active == hcu_status::AbsActive::Active {
        // ABS lowers the pressures below the command: not judged on the force.
        return None;
    }
    let commanded = cmd.front_hyd_force_tgt_n + cmd.rear_hyd_force_tgt_n;
    let error = (status.front_hyd_force_act_n - cmd.front_hyd_force_tgt_n).abs()
        + (status.rear_hyd_force_act_n - cmd.rear_hyd_force_tgt_n).abs();
    let bound = FORCE_ERROR_N.max(FORCE_ERROR_FRACTION * commanded);
    Some((error > bound).then_some(Disagreement::ForceOff))
}

/// The check over time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HcuCheck {
    /// How long the disagreement has lasted, s.
    off_s: f64,
    /// The last verdict; `None`: not judged at the last step.
    failed: Option<bool>,
    /// The HCU found not to follow: the disagreement that lasted.
    refused: Option<Disagreement>,
}

impl HcuCheck {
    /// One step of `dt` s: the command sent before it and the status received since
    /// (each `None` when there is none or it is not valid: not judged).
    pub fn step(&mut self, cmd: Option<&VcuBrakeCmd>, status: Option<&HcuStatus>, dt: f64) {
        let judged = match (cmd, status) {
            (Some(c), Some(s)) => disagreement(c, s),
            _ => None,
        };
        match judged {
            None => {
                self.off_s = 0.0;
                self.failed = None;
            }
            Some(None) => {
                self.off_s = 0.0;
                self.failed = Some(false);
            }
            Some(Some(d)) => {
                self.off_s += dt;
                let failed = self.off_s >= FOR_S;
                self.failed = Some(failed);
                if failed && self.refused.is_none() {
                    self.refused = Some(d);
                    tracing::warn!(node = "VCU", disagreement = ?d, "the HCU does not follow the braking command: braking on the master cylinder");
                }
            }
        }
    }

    /// The HCU found not to follow the command (latched for the VCU's run).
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

    fn cmd(front: f64, rear: f64) -> VcuBrakeCmd {
        VcuBrakeCmd {
            mode_valve_cmd: vcu_brake_cmd::ModeValveCmd::Decoupled,
            front_hyd_force_tgt_n: front,
            rear_hyd_force_tgt_n: rear,
            ..VcuBrakeCmd::default()
        }
    }

    fn status(front: f64, rear: f64) -> HcuStatus {
        HcuStatus {
            hcu_mode: hcu_status::HcuMode::Coordinated,
            vcu_cmd_valid: hcu_status::VcuCmdValid::Valid,
            front_hyd_force_act_n: front,
            rear_hyd_force_act_n: rear,
            ..HcuStatus::default()
        }
    }

    #[test]
    fn what_disagrees_and_what_is_not_judged() {
        use Disagreement::*;
        // Following within 1.5 kN (a small command) or 30 % (a large one): agrees.
        assert_eq!(
            disagreement(&cmd(1000.0, 500.0), &status(0.0, 0.0)),
            Some(None)
        );
        assert_eq!(
            disagreement(&cmd(1000.0, 600.0), &status(0.0, 0.0)),
            Some(Some(ForceOff)),
            "1.6 kN off"
        );
        assert_eq!(
            disagreement(&cmd(8000.0, 2000.0), &status(6000.0, 1500.0)),
            Some(None)
        );
        assert_eq!(
            disagreement(&cmd(8000.0, 2000.0), &status(5500.0, 1400.0)),
            Some(Some(ForceOff)),
            "3.1 kN off 10 kN"
        );
        // More force than commanded disagrees as much as less.
        assert_eq!(
            disagreement(&cmd(0.0, 0.0), &status(1200.0, 400.0)),
            Some(Some(ForceOff))
        );
        // Not coordinating on the command.
        for s in [
            HcuStatus {
                hcu_mode: hcu_status::HcuMode::Conventional,
                ..status(0.0, 0.0)
            },
            HcuStatus {
                hcu_mode: hcu_status::HcuMode::Fault,
                ..status(0.0, 0.0)
            },
            HcuStatus {
                vcu_cmd_valid: hcu_status::VcuCmdValid::Invalid,
                ..status(0.0, 0.0)
            },
        ] {
            assert_eq!(
                disagreement(&cmd(0.0, 0.0), &s),
                Some(Some(NotCoordinating))
            );
        }
        // ABS acting: the force is not judged; the mode still is.
        let abs = HcuStatus {
            abs_active: hcu_status::AbsActive::Active,
            ..status(0.0, 0.0)
        };
        assert_eq!(disagreement(&cmd(9000.0, 0.0), &abs), None);
        // On the master cylinder: not judged.
        let mc = VcuBrakeCmd {
            mode_valve_cmd: vcu_brake_cmd::ModeValveCmd::MasterCylinder,
            ..cmd(9000.0, 0.0)
        };
        assert_eq!(disagreement(&mc, &status(0.0, 0.0)), None);
    }

    #[test]
    fn a_lasting_disagreement_is_latched_a_brief_one_is_not() {
        let mut c = HcuCheck::default();
        let dt = 0.01;
        let (on, off) = (status(3000.0, 1000.0), status(0.0, 0.0));
        let k = cmd(3000.0, 1000.0);
        // 0.4 s off, then following again: passed, not refused.
        for _ in 0..40 {
            c.step(Some(&k), Some(&off), dt);
        }
        assert_eq!(c.failed(), Some(false));
        c.step(Some(&k), Some(&on), dt);
        assert_eq!((c.failed(), c.refused()), (Some(false), None));
        // Not judged without a status: the time off starts again.
        for _ in 0..40 {
            c.step(Some(&k), Some(&off), dt);
        }
        c.step(Some(&k), None, dt);
        assert_eq!(c.failed(), None);
        for _ in 0..40 {
            c.step(Some(&k), Some(&off), dt);
        }
        assert_eq!(c.refused(), None, "0.4 s after a gap");
        // 0.5 s off: failed and refused, and refused when it follows again.
        for _ in 0..11 {
            c.step(Some(&k), Some(&off), dt);
        }
        assert_eq!(c.failed(), Some(true));
        assert_eq!(c.refused(), Some(Disagreement::ForceOff));
        c.step(Some(&k), Some(&on), dt);
        assert_eq!(c.failed(), Some(false));
        assert_eq!(c.refused(), Some(Disagreement::ForceOff));
    }
}
