//! The ABS's reference speed: how fast the car moves over the ground, m/s, the
//! speed every wheel's slip is measured against.
//!
//! - While the over-ground speed sensor is valid (`SNS_Speed`, 10 ms), its
//!   speed carried forward to now by its own longitudinal acceleration: a
//!   sample 20 ms old on a car decelerating at 8 m/s² reads 0.16 m/s fast, a
//!   slip of 1.6 % at 36 km/h that no wheel has.
//! - Never below the fastest wheel: a braked wheel does not turn faster than
//!   the car moves.
//! - Without the sensor (lost, timed out, never heard), with the inertial sensor's
//!   longitudinal accelerometer (`SNS_Inertial.LongAccel`) valid: the fastest wheel, but falling
//!   no faster than the car decelerates as the accelerometer reads it, plus a small
//!   margin for the sensor's error. The reference then follows the car with every
//!   wheel in ABS, however long none of them comes back to the car's speed.
//! - Without either, from the wheels and the
//!   brakes: the fastest wheel, but falling no faster than the car can be
//!   decelerating, plus a margin. The car's deceleration is the larger of the
//!   slope the reference had while it followed the wheels (which steepens only
//!   gradually) and the deceleration the brakes impose, Σ(force per pascal ×
//!   measured wheel pressure) over the vehicle mass: under ABS the tyres
//!   transmit on average what the calipers clamp, whatever the road. So four
//!   wheels pulled down together (motor torque on ice, a pressure step) read as
//!   slip, and with every wheel in ABS (none of them a reference) the reference
//!   still falls with the car.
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
    /// The car's deceleration as last seen (the ground sensor's, or the reference's own
    /// while it followed the wheels), m/s² (positive braking).
    slope_mps2: f64,
    /// The brakes' deceleration, filtered, m/s².
    brakes_mps2: f64,
}

/// Time constant of the slope the reference learns from the wheels, s. Proposed
/// (0.1 s: longer than a lock-up's deceleration spike, shorter than a driver's change).
const SLOPE_FILTER_S: f64 = 0.1;
/// The fastest the learnt slope steepens, m/s³. Proposed (40: a driver's step to full
/// braking takes the car from 0 to 9 m/s² in ~0.15 s, hydraulics included; a wheel
/// locking decelerates at 30-60 m/s² within 20 ms).
const SLOPE_RISE_MPS3: f64 = 40.0;
/// Time constant of the brakes' deceleration, s. Proposed (50 ms: averages the
/// pressure over a dump and its re-apply, ABS cycles of 0.1-0.3 s still show).
const BRAKES_FILTER_S: f64 = 0.05;

impl Reference {
    /// The reference of the last step, m/s (none before the first).
    pub fn speed_mps(&self) -> Option<f64> {
        self.speed_mps
    }

    /// The car's deceleration the reference assumes without the ground sensor, before
    /// the margin, m/s².
    pub fn decel_mps2(&self) -> f64 {
        self.slope_mps2.max(self.brakes_mps2)
    }

    /// One step of `dt` s: the ground sensor's sample if it is valid, the accelerometer's
    /// longitudinal acceleration if it is valid (m/s², negative braking), the four wheels'
    /// circumferential speeds (ω R), m/s, whether ABS acts on all four, and the
    /// deceleration the brakes impose (Σ wheel brake force over the vehicle mass), m/s².
    #[allow(clippy::too_many_arguments)]
    pub fn step(
        &mut self,
        p: &AbsParams,
        ground: Option<Ground>,
        accel_mps2: Option<f64>,
        wheels_mps: [f64; 4],
        all_in_abs: bool,
        brakes_mps2: f64,
        dt: f64,
    ) -> f64 {
        let fastest = wheels_mps
            .iter()
            .copied()
            .filter(|v| v.is_finite())
            .fold(0.0_f64, f64::max);
        let dt = dt.max(0.0);
        if brakes_mps2.is_finite() && dt > 0.0 {
            let b = brakes_mps2.clamp(0.0, p.reference_max_decel_mps2);
            self.brakes_mps2 += (b - self.brakes_mps2) * dt / (dt + BRAKES_FILTER_S);
        }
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
                    let fall = match accel_mps2.filter(|a| a.is_finite()) {
                        // The car's own deceleration, measured.
                        Some(a) => (-a).max(0.0) + p.reference_accel_margin_mps2,
                        None => self.decel_mps2() + p.reference_margin_mps2,
                    }
                    .min(p.reference_max_decel_mps2);
                    let v = fastest.max(last - fall * dt);
                    if !all_in_abs && dt > 0.0 {
                        // Following a wheel that is not in ABS: learn the car's
                        // deceleration from it, steepening gradually.
                        let seen = ((last - v) / dt).clamp(0.0, p.reference_max_decel_mps2);
                        self.slope_mps2 = if seen > self.slope_mps2 {
                            seen.min(self.slope_mps2 + SLOPE_RISE_MPS3 * dt)
                        } else {
                            self.slope_mps2 + (seen - self.slope_mps2) * dt / (dt + SLOPE_FILTER_S)
                        };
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
        let v = r.step(&p, Some(g), None, [19.0; 4], false, 0.0, DT);
        assert!((v - 19.84).abs() < 1e-12, "{v}");
        // Never below the fastest wheel.
        let v = r.step(&p, Some(g), None, [19.0, 19.95, 19.0, 19.0], false, 0.0, DT);
        assert!((v - 19.95).abs() < 1e-12, "{v}");
    }

    #[test]
    fn four_wheels_pulled_down_together_read_as_slip() {
        // The ground sensor is lost at 15 m/s with the car decelerating at 1 m/s² (ice);
        // then all four wheels fall at 60 m/s² (motor torque), the calipers still empty.
        let p = AbsParams::default();
        let mut r = Reference::default();
        let g = Ground {
            speed_mps: 15.0,
            accel_mps2: -1.0,
            age_s: 0.0,
        };
        r.step(&p, Some(g), None, [14.9; 4], false, 0.0, DT);
        let mut wheel = 14.9;
        let mut v = 0.0;
        for _ in 0..20 {
            wheel -= 60.0 * DT;
            v = r.step(&p, None, None, [wheel; 4], false, 0.0, DT);
        }
        // After 0.1 s the learnt slope has risen by at most 40 m/s³ × 0.1 s: the reference
        // fell by less than (1 + 4 + margin) × 0.1 s, the wheels by 6 m/s.
        assert!(
            15.0 - v < (1.0 + 4.0 + p.reference_margin_mps2) * 0.1,
            "{v}"
        );
        assert!((v - wheel) / v > p.slip_dump, "ABS sees the lock-up");
    }

    #[test]
    fn with_every_wheel_in_abs_it_falls_at_the_brakes_deceleration() {
        let p = AbsParams::default();
        let mut r = Reference::default();
        r.step(&p, None, None, [20.0; 4], false, 0.0, DT);
        // Calipers clamping for 6 m/s², the wheels deep in slip.
        let mut v = 20.0;
        for _ in 0..200 {
            v = r.step(&p, None, None, [10.0; 4], true, 6.0, DT);
        }
        assert!((r.decel_mps2() - 6.0).abs() < 1e-6, "{}", r.decel_mps2());
        let before = v;
        let v = r.step(&p, None, None, [10.0; 4], true, 6.0, DT);
        assert!((before - v - (6.0 + p.reference_margin_mps2) * DT).abs() < 1e-9);
        // A wheel spun back up re-anchors it.
        assert_eq!(
            r.step(&p, None, None, [v + 0.05, 0.0, 0.0, 0.0], true, 6.0, DT),
            v + 0.05
        );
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
                None,
                [wheel, wheel - 0.5, wheel - 0.2, wheel - 1.0],
                false,
                0.0,
                DT,
            );
        }
        assert!((r.decel_mps2() - 5.0).abs() < 0.01, "{}", r.decel_mps2());
        assert_eq!(r.speed_mps(), Some(wheel));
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
            r.step(
                &p,
                Some(bad),
                Some(f64::NAN),
                [5.0, f64::NAN, 4.0, 4.0],
                false,
                f64::NAN,
                DT
            ),
            5.0
        );
    }

    #[test]
    fn a_ground_sample_teaches_the_slope_and_a_half_sample_is_no_sample() {
        let p = AbsParams::default();
        let mut r = Reference::default();
        let g = Ground {
            speed_mps: 20.0,
            accel_mps2: -8.0,
            age_s: 0.0,
        };
        r.step(&p, Some(g), None, [19.0; 4], false, 0.0, DT);
        assert_eq!(r.decel_mps2(), 8.0, "braking at 8 m/s² is a slope of 8");
        // A sample whose acceleration is not a number is not used at all.
        let mut r = Reference::default();
        r.step(&p, None, None, [10.0; 4], false, 0.0, DT);
        let half = Ground {
            speed_mps: 20.0,
            accel_mps2: f64::NAN,
            age_s: 0.0,
        };
        let v = r.step(&p, Some(half), None, [9.9; 4], false, 0.0, DT);
        assert!(
            (v - (10.0 - p.reference_margin_mps2 * DT)).abs() < 1e-12,
            "{v}"
        );
    }

    #[test]
    fn a_brake_reading_that_is_not_a_number_is_skipped_and_a_step_of_no_time_changes_nothing() {
        let p = AbsParams::default();
        let mut r = Reference::default();
        r.step(&p, None, None, [20.0; 4], false, 0.0, DT);
        r.step(&p, None, None, [10.0; 4], true, f64::NAN, DT);
        for _ in 0..200 {
            r.step(&p, None, None, [10.0; 4], true, 6.0, DT);
        }
        assert!((r.decel_mps2() - 6.0).abs() < 1e-6, "{}", r.decel_mps2());
        let (v, d) = (r.speed_mps(), r.decel_mps2());
        r.step(&p, None, None, [0.0; 4], false, 0.0, 0.0);
        assert_eq!((r.speed_mps(), r.decel_mps2()), (v, d));
        // The same for the slope learnt from the wheels (the brakes idle).
        let mut r = Reference::default();
        let mut wheel = 20.0;
        for _ in 0..200 {
            wheel -= 5.0 * DT;
            r.step(&p, None, None, [wheel; 4], false, 0.0, DT);
        }
        let d = r.decel_mps2();
        assert!(d > 4.0, "{d}");
        r.step(&p, None, None, [wheel; 4], false, 0.0, 0.0);
        assert_eq!(r.decel_mps2(), d);
    }

    /// Without the ground sensor, every wheel in ABS far below the car (none of them a
    /// reference), the accelerometer reading 0.9 m/s² of braking (ice): the reference falls
    /// at that plus the margin, 1.1 m/s², not at what the brakes clamp (6 m/s², a wheel
    /// pressure that on ice the tyres do not transmit) nor at the learnt slope.
    #[test]
    fn with_the_accelerometer_it_falls_with_the_car_whatever_the_brakes_clamp() {
        let p = AbsParams::default();
        let mut r = Reference::default();
        r.step(&p, None, Some(0.0), [20.0; 4], false, 0.0, DT);
        let mut car = 20.0;
        for _ in 0..400 {
            car -= 0.9 * DT;
            r.step(&p, None, Some(-0.9), [car * 0.6; 4], true, 6.0, DT);
        }
        let v = r.speed_mps().expect("a reference");
        let want = 20.0 - 400.0 * DT * (0.9 + p.reference_accel_margin_mps2);
        assert!((v - want).abs() < 1e-9, "{v} vs {want}");
        // The same without it: the brakes' 6 m/s², the reference far below the car's
        // 18.2 m/s.
        let mut r = Reference::default();
        r.step(&p, None, None, [20.0; 4], false, 0.0, DT);
        for _ in 0..400 {
            r.step(&p, None, None, [7.0; 4], true, 6.0, DT);
        }
        assert!(r.speed_mps().expect("a reference") < 10.0);
        // An accelerometer reading acceleration (a bump, a sensor fault) never lifts the
        // reference above the last: it falls by the margin alone.
        let mut r = Reference::default();
        r.step(&p, None, Some(0.0), [20.0; 4], false, 0.0, DT);
        let v = r.step(&p, None, Some(3.0), [10.0; 4], true, 0.0, DT);
        assert!(
            (v - (20.0 - p.reference_accel_margin_mps2 * DT)).abs() < 1e-9,
            "{v}"
        );
    }
}
