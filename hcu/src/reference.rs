//! The ABS's reference speed: how fast the car moves over the ground, m/s, the
//! speed every wheel's slip is measured against.
//!
//! - While the over-ground speed sensor is valid (`SNS_Speed`, 10 ms), its
//!   speed carried forward to now by its own longitudinal acceleration: a
//!   sample 20 ms old on a car decelerating at 8 m/s² reads 0.16 m/s fast, a
//!   slip of 1.6 % at 36 km/h that no wheel has.
//! - Never below the fastest wheel: a braked wheel does not turn faster than
//!   the car moves.
//! - Without the sensor (lost, timed out, never heard), from the wheels: the
//!   fastest wheel, but never falling faster than a tyre can decelerate a car
//!   (`reference_max_decel_mps2`), so that four wheels locking together do not
//!   pull it down with them. While ABS acts on all four wheels (none of them is
//!   a stable reference), it falls at the slope it had while it followed the
//!   wheels, plus a margin, and every wheel that spins back up re-anchors it.
//!
//! Control law only: samples and `dt` in, speed out.

use crate::abs::AbsParams;

/// A sample of the over-ground speed sensor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ground {
    /// Speed over ground, m/s.
    pub speed_mps: f64,
    /// Longitudinal acceleration, m/s² (negative braking).
    pub accel_mps2: f64,
    /// How old the sample is now, s.
    pub age_s: f64,
}

/// The reference speed's state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Reference {
    speed_mps: Option<f64>,
    /// The car's deceleration as last seen (the ground sensor's, or the reference's
    /// own while it followed the wheels), m/s² (positive braking).
    slope_mps2: f64,
}

/// Time constant of the slope the reference learns from the wheels, s. Proposed
/// (0.1 s: longer than a lock-up's deceleration spike, shorter than a driver's change).
const SLOPE_FILTER_S: f64 = 0.1;

impl Reference {
    /// The reference of the last step, m/s (none before the first).
    pub fn speed_mps(&self) -> Option<f64> {
        self.speed_mps
    }

    /// The deceleration the reference falls at while every wheel is in ABS without the
    /// ground sensor, before the margin, m/s².
    pub fn slope_mps2(&self) -> f64 {
        self.slope_mps2
    }

    /// One step of `dt` s: the ground sensor's sample if it is valid, the four wheels'
    /// circumferential speeds (ω R), m/s, and whether ABS acts on all four.
    pub fn step(
        &mut self,
        p: &AbsParams,
        ground: Option<Ground>,
        wheels_mps: [f64; 4],
        all_in_abs: bool,
        dt: f64,
    ) -> f64 {
        let fastest = wheels_mps
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0_f64, f64::max);
        let dt = dt.max(0.0);
        let v = match ground.filter(|g| g.speed_mps.is_finite() && g.accel_mps2.is_finite()) {
            Some(g) => {
                self.slope_mps2 = (-g.accel_mps2).clamp(0.0, p.reference_max_decel_mps2);
                (g.speed_mps + g.accel_mps2 * g.age_s.clamp(0.0, 0.1))
                    .max(0.0)
                    .max(fastest)
            }
            None => match self.speed_mps {
                None => fastest,
                Some(last) => {
                    let fall = if all_in_abs {
                        (self.slope_mps2 + p.reference_margin_mps2).min(p.reference_max_decel_mps2)
                    } else {
                        p.reference_max_decel_mps2
                    };
                    let v = fastest.max(last - fall * dt);
                    if v == fastest && !all_in_abs && dt > 0.0 {
                        // Following a wheel: learn the car's deceleration from it.
                        let seen = ((last - v) / dt).clamp(0.0, p.reference_max_decel_mps2);
                        self.slope_mps2 += (seen - self.slope_mps2) * dt / (dt + SLOPE_FILTER_S);
                    }
                    v
                }
            },
        };
        self.speed_mps = Some(v);
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.005;

    #[test]
    fn the_ground_sample_is_carried_forward_by_its_own_acceleration() {
        let p = AbsParams::default();
        let mut r = Reference::default();
        let g = Ground {
            speed_mps: 20.0,
            accel_mps2: -8.0,
            age_s: 0.02,
        };
        let v = r.step(&p, Some(g), [19.0; 4], false, DT);
        assert!((v - 19.84).abs() < 1e-12, "{v}");
        // Never below the fastest wheel.
        let v = r.step(&p, Some(g), [19.0, 19.95, 19.0, 19.0], false, DT);
        assert!((v - 19.95).abs() < 1e-12, "{v}");
    }

    #[test]
    fn four_wheels_locking_without_the_ground_sensor_do_not_pull_the_reference_down() {
        // The ground sensor is lost at 15 m/s with the car decelerating at 1 m/s² (ice);
        // then all four wheels lock within 0.25 s (60 m/s²), before ABS acts.
        let p = AbsParams::default();
        let mut r = Reference::default();
        let g = Ground {
            speed_mps: 15.0,
            accel_mps2: -1.0,
            age_s: 0.0,
        };
        r.step(&p, Some(g), [14.9; 4], false, DT);
        let mut wheel = 14.9;
        let mut v = 0.0;
        for _ in 0..20 {
            wheel = (wheel - 60.0 * DT).max(0.0);
            v = r.step(&p, None, [wheel; 4], false, DT);
        }
        // After 0.1 s the reference has fallen at most 11 m/s² × 0.1 s; the wheels 6 m/s.
        assert!((v - (15.0 - 1.1)).abs() < 1e-9, "{v}");
        assert!((v - wheel) / v > p.slip_dump, "ABS sees the lock-up");
        // With ABS on all four, it falls at the slope it learnt plus the margin.
        let slope = r.slope_mps2();
        let before = v;
        v = r.step(&p, None, [0.0; 4], true, DT);
        assert!((before - v - (slope + p.reference_margin_mps2).min(11.0) * DT).abs() < 1e-12);
        // A wheel spun back up re-anchors it.
        assert_eq!(r.step(&p, None, [13.95, 0.0, 0.0, 0.0], true, DT), 13.95);
    }

    #[test]
    fn following_the_wheels_it_learns_the_cars_deceleration() {
        let p = AbsParams::default();
        let mut r = Reference::default();
        let mut wheel = 20.0;
        for _ in 0..200 {
            wheel -= 5.0 * DT;
            r.step(
                &p,
                None,
                [wheel, wheel - 0.5, wheel - 0.2, wheel - 1.0],
                false,
                DT,
            );
        }
        assert!((r.slope_mps2() - 5.0).abs() < 0.01, "{}", r.slope_mps2());
        assert_eq!(r.speed_mps(), Some(wheel));
    }

    #[test]
    fn never_measured_the_reference_falls_at_the_most_a_tyre_gives() {
        let p = AbsParams::default();
        let mut r = Reference::default();
        assert_eq!(
            r.step(&p, None, [10.0, 9.0, 9.5, 8.0], false, DT),
            10.0,
            "the fastest wheel"
        );
        let v = r.step(&p, None, [0.0; 4], false, DT);
        assert!(
            (v - (10.0 - p.reference_max_decel_mps2 * DT)).abs() < 1e-12,
            "{v}"
        );
        // A wheel that spins up again lifts it.
        assert_eq!(r.step(&p, None, [9.99, 0.0, 0.0, 0.0], false, DT), 9.99);
        assert_eq!(r.speed_mps(), Some(9.99));
    }

    #[test]
    fn a_non_finite_sample_is_not_used() {
        let p = AbsParams::default();
        let mut r = Reference::default();
        let bad = Ground {
            speed_mps: f64::NAN,
            accel_mps2: 0.0,
            age_s: 0.0,
        };
        assert_eq!(
            r.step(&p, Some(bad), [5.0, f64::NAN, 4.0, 4.0], false, DT),
            5.0
        );
    }
}
