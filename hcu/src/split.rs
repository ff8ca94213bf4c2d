//! ABS on split μ: the rear axle's select-low and the front axle's yaw-moment
//! build-up delay (Bosch, *Automotive Handbook*, "Antilock braking system": yaw
//! moment build-up delay, GMA; select-low on the rear axle).
//!
//! Each wheel's ABS decides on its own ([`crate::abs::WheelAbs`]); this pass, after
//! them, limits how far the pressures of an axle's two wheels may part while ABS acts
//! on the axle, so that the braking-force difference, and with it the yaw moment,
//! builds slowly enough for the driver to counter-steer:
//!
//! - rear: the higher wheel may be at most `rear_split_max_mpa` above the lower one
//!   (select-low: both near the pressure of the wheel on the lower μ);
//! - front: the allowed difference starts at 0 when ABS starts acting on the axle and
//!   grows at `front_split_rate_mpa_per_s` while it acts, but not while the inertial
//!   sensor (`SNS_Inertial`) says the car already yaws, faster than
//!   `yaw_rate_hold_radps`, the way the front's difference turns it.
//!
//! A wheel above its cap dumps; one at the cap holds; one below it goes on as its
//! own ABS says, its set-point capped. Control law only: actions, pressures and `dt`
//! in, actions out.

use crate::abs::Action;

/// How far an axle's wheels may part (model-notes.md: proposed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SplitParams {
    /// The most the rear wheels' pressures may differ while ABS acts on the rear axle,
    /// MPa. Proposed (1: select-low, with room for the two rear ABS cycles on one road to
    /// run out of phase; model-notes.md, "Calibration studies").
    pub rear_split_max_mpa: f64,
    /// How fast the front wheels' allowed pressure difference grows while ABS acts on
    /// the front axle, MPa/s. Proposed (1: on μ 0.8/0.2 from 80 km/h the car holds its
    /// line within a few degrees where per-wheel control spins it; model-notes.md,
    /// "Calibration studies").
    pub front_split_rate_mpa_per_s: f64,
    /// Yaw rate, towards the higher-pressure front wheel's side, above which the front's
    /// allowed difference stops growing, rad/s. Proposed (0.05 ≈ 3 °/s, a driver's
    /// correction threshold).
    pub yaw_rate_hold_radps: f64,
}

impl Default for SplitParams {
    fn default() -> Self {
        SplitParams {
            rear_split_max_mpa: 1.0,
            front_split_rate_mpa_per_s: 1.0,
            yaw_rate_hold_radps: 0.05,
        }
    }
}

/// A wheel this far above its cap, MPa, is dumped to it: the sensors' noise band
/// (proposed, as the pressure controller's error band).
const ABOVE_CAP_MPA: f64 = 0.05;

/// The front axle's allowed difference, grown while ABS acts on it.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Split {
    front_allowed_mpa: f64,
}

impl Split {
    /// The front wheels' allowed pressure difference now, MPa.
    pub fn front_allowed_mpa(&self) -> f64 {
        self.front_allowed_mpa
    }

    /// Limit the actions of both axles: `active` per wheel (FL, FR, RL, RR) says where
    /// ABS acts, `measured` are the wheels' pressures and `set` their set-points, MPa;
    /// `yaw_radps` is the inertial sensor's yaw rate (positive left), if valid.
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        p: &SplitParams,
        active: [bool; 4],
        measured: [f64; 4],
        set: [f64; 4],
        actions: &mut [Action; 4],
        yaw_radps: Option<f64>,
        dt: f64,
    ) {
        if active[0] || active[1] {
            // FL above FR turns the car left (positive yaw), and the reverse; level, neither.
            let d = measured[0] - measured[1];
            let towards = if d > 0.0 {
                1.0
            } else if d < 0.0 {
                -1.0
            } else {
                0.0
            };
            let yawing = yaw_radps.is_some_and(|r| r * towards > p.yaw_rate_hold_radps);
            if !yawing {
                self.front_allowed_mpa += p.front_split_rate_mpa_per_s * dt;
            }
            limit_axle(0, self.front_allowed_mpa, measured, set, actions);
        } else {
            self.front_allowed_mpa = 0.0;
        }
        if active[2] || active[3] {
            limit_axle(2, p.rear_split_max_mpa, measured, set, actions);
        }
    }
}

/// Where a wheel's action takes its pressure: down from its present pressure when it
/// dumps or holds, to its set-point when it builds or tracks, MPa.
fn intent(action: Action, measured: f64, set: f64) -> f64 {
    match action {
        Action::Dump | Action::Hold => measured,
        Action::Build | Action::Track(_) | Action::Normal => set,
    }
}

/// Keep the wheels `first` and `first + 1` within `allowed` MPa of each other: each is
/// capped at where the other is going plus `allowed`.
fn limit_axle(
    first: usize,
    allowed: f64,
    measured: [f64; 4],
    set: [f64; 4],
    actions: &mut [Action; 4],
) {
    let before = *actions;
    for (k, other) in [(first, first + 1), (first + 1, first)] {
        let cap = intent(before[other], measured[other], set[other]) + allowed;
        let action = before[k];
        if action == Action::Dump {
            continue;
        }
        actions[k] = if measured[k] > cap + ABOVE_CAP_MPA {
            Action::Dump
        } else if set[k] > cap {
            // Its own ABS or the driver would build past the cap: no higher than the cap.
            if measured[k] >= cap {
                Action::Hold
            } else {
                Action::Track(cap)
            }
        } else {
            action
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P: SplitParams = SplitParams {
        rear_split_max_mpa: 0.0,
        front_split_rate_mpa_per_s: 4.0,
        yaw_rate_hold_radps: 0.05,
    };

    #[test]
    fn the_rear_follows_the_lower_wheel() {
        let mut s = Split::default();
        // RL on high μ builds, RR on low μ dumps: RL is above RR + 0 and dumps too.
        let mut a = [
            Action::Normal,
            Action::Normal,
            Action::Track(5.0),
            Action::Dump,
        ];
        s.step(
            &P,
            [false, false, false, true],
            [3.0, 3.0, 4.0, 2.0],
            [3.0, 3.0, 5.0, 0.0],
            &mut a,
            None,
            0.005,
        );
        assert_eq!(
            a,
            [Action::Normal, Action::Normal, Action::Dump, Action::Dump]
        );
        // Level with the lower wheel (within the noise band): holds rather than builds.
        let mut a = [Action::Normal, Action::Normal, Action::Build, Action::Hold];
        s.step(
            &P,
            [false, false, false, true],
            [3.0, 3.0, 2.04, 2.0],
            [3.0, 3.0, 5.0, 2.0],
            &mut a,
            None,
            0.005,
        );
        assert_eq!(a[2], Action::Hold);
        // Below the lower wheel: tracks towards it, no higher.
        let mut a = [Action::Normal, Action::Normal, Action::Build, Action::Hold];
        s.step(
            &P,
            [false, false, false, true],
            [3.0, 3.0, 1.0, 2.0],
            [3.0, 3.0, 5.0, 2.0],
            &mut a,
            None,
            0.005,
        );
        assert_eq!(a[2], Action::Track(2.0));
        // A set-point under the cap is left alone.
        let mut a = [
            Action::Normal,
            Action::Normal,
            Action::Track(1.5),
            Action::Hold,
        ];
        s.step(
            &P,
            [false, false, true, true],
            [3.0, 3.0, 1.0, 2.0],
            [3.0, 3.0, 1.5, 2.0],
            &mut a,
            None,
            0.005,
        );
        assert_eq!(a[2], Action::Track(1.5));
    }

    #[test]
    fn the_front_difference_grows_at_its_rate_and_restarts_after_abs() {
        let mut s = Split::default();
        // FL on the low μ holds at 1 MPa in its ABS cycle; FR would follow the driver.
        let idle = [Action::Hold, Action::Normal, Action::Normal, Action::Normal];
        for _ in 0..100 {
            let mut a = idle;
            s.step(
                &P,
                [true, false, false, false],
                [1.0, 6.0, 0.0, 0.0],
                [0.0, 8.0, 0.0, 0.0],
                &mut a,
                None,
                0.005,
            );
        }
        // 100 steps of 5 ms at 4 MPa/s.
        assert!((s.front_allowed_mpa() - 2.0).abs() < 1e-9);
        // FR at 6 MPa is above FL + 2: it dumps.
        let mut a = idle;
        s.step(
            &P,
            [true, false, false, false],
            [1.0, 6.0, 0.0, 0.0],
            [0.0, 8.0, 0.0, 0.0],
            &mut a,
            None,
            0.005,
        );
        assert_eq!(a[1], Action::Dump);
        // Below FL + allowed, it tracks the cap instead of the driver's 8 MPa.
        let mut a = idle;
        s.step(
            &P,
            [true, false, false, false],
            [1.0, 2.0, 0.0, 0.0],
            [0.0, 8.0, 0.0, 0.0],
            &mut a,
            None,
            0.005,
        );
        let cap = 1.0 + s.front_allowed_mpa();
        assert!(
            matches!(a[1], Action::Track(c) if (c - cap).abs() < 1e-9),
            "{a:?}"
        );
        // No ABS on the front: the allowance starts again from zero.
        let mut a = idle;
        s.step(&P, [false; 4], [1.0; 4], [1.0; 4], &mut a, None, 0.005);
        assert_eq!(s.front_allowed_mpa(), 0.0);
        assert_eq!(a, idle);
    }

    #[test]
    fn the_front_difference_waits_while_the_car_yaws_its_way() {
        let idle = [Action::Hold, Action::Normal, Action::Normal, Action::Normal];
        let run = |yaw: Option<f64>| {
            let mut s = Split::default();
            for _ in 0..10 {
                let mut a = idle;
                // FR (higher) would turn the car right: a yaw to the right holds the growth.
                s.step(
                    &P,
                    [true, false, false, false],
                    [1.0, 2.0, 0.0, 0.0],
                    [1.0, 8.0, 0.0, 0.0],
                    &mut a,
                    yaw,
                    0.005,
                );
            }
            s.front_allowed_mpa()
        };
        assert!((run(None) - 0.2).abs() < 1e-12);
        assert!((run(Some(0.04)) - 0.2).abs() < 1e-12);
        assert_eq!(run(Some(-0.06)), 0.0);
        // A yaw the other way (the driver counter-steering past straight) does not hold it.
        assert!((run(Some(0.06)) - 0.2).abs() < 1e-12);
        // Exactly at the threshold it still grows.
        assert!((run(Some(-0.05)) - 0.2).abs() < 1e-12);
        // Level front pressures turn the car neither way: any yaw is not theirs.
        for yaw in [1.0, -1.0] {
            let mut s = Split::default();
            let mut a = idle;
            s.step(
                &P,
                [true, false, false, false],
                [2.0, 2.0, 0.0, 0.0],
                [2.0, 8.0, 0.0, 0.0],
                &mut a,
                Some(yaw),
                0.005,
            );
            assert!(s.front_allowed_mpa() > 0.0, "yaw {yaw}");
        }
    }

    #[test]
    fn the_caps_edges() {
        let mut s = Split::default();
        // RL exactly the noise band above RR holding at 2 MPa: held, not dumped.
        let edge = 2.0 + ABOVE_CAP_MPA;
        let mut a = [Action::Normal, Action::Normal, Action::Build, Action::Hold];
        s.step(
            &P,
            [false, false, false, true],
            [0.0, 0.0, edge, 2.0],
            [0.0, 0.0, 5.0, 2.0],
            &mut a,
            None,
            0.005,
        );
        assert_eq!(a[2], Action::Hold);
        // A set-point exactly at the cap is left as its ABS says.
        let mut a = [
            Action::Normal,
            Action::Normal,
            Action::Track(2.0),
            Action::Hold,
        ];
        s.step(
            &P,
            [false, false, true, true],
            [0.0, 0.0, 2.02, 2.0],
            [0.0, 0.0, 2.0, 2.0],
            &mut a,
            None,
            0.005,
        );
        assert_eq!(a[2], Action::Track(2.0));
    }

    #[test]
    fn wheels_building_together_are_left_alone() {
        // Uniform μ: both rear wheels re-apply to the same set-point; neither holds the
        // other back.
        let mut s = Split::default();
        let mut a = [
            Action::Track(3.0),
            Action::Track(3.0),
            Action::Track(4.0),
            Action::Track(4.0),
        ];
        let before = a;
        s.step(
            &P,
            [true; 4],
            [2.0, 2.0, 3.0, 3.0],
            [3.0, 3.0, 4.0, 4.0],
            &mut a,
            None,
            0.005,
        );
        assert_eq!(a, before);
        // One rear wheel holds at 3 MPa: the other may not build past it.
        let mut a = [
            Action::Normal,
            Action::Normal,
            Action::Hold,
            Action::Track(4.0),
        ];
        s.step(
            &P,
            [false, false, true, true],
            [0.0, 0.0, 3.0, 2.5],
            [0.0, 0.0, 3.0, 4.0],
            &mut a,
            None,
            0.005,
        );
        assert_eq!(a[3], Action::Track(3.0));
    }

    #[test]
    fn a_large_allowance_is_per_wheel_control() {
        let p = SplitParams {
            rear_split_max_mpa: 100.0,
            front_split_rate_mpa_per_s: 1e9,
            yaw_rate_hold_radps: 0.05,
        };
        let mut s = Split::default();
        let mut a = [
            Action::Dump,
            Action::Track(8.0),
            Action::Dump,
            Action::Build,
        ];
        let before = a;
        s.step(
            &p,
            [true; 4],
            [1.0, 6.0, 1.0, 6.0],
            [0.0, 8.0, 0.0, 8.0],
            &mut a,
            None,
            0.005,
        );
        assert_eq!(a, before);
    }
}
