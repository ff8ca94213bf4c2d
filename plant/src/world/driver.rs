//! The driver: the braking-strength profile and the steering.

/// The driver: a braking-strength profile z(t), piecewise linear, and the steering.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Driver {
    /// (time s, braking strength z) points, time increasing.
    pub points: Vec<(f64, f64)>,
    /// How the driver steers.
    pub steer: Steering,
}

/// The largest braking strength z a driver's profile may ask for (the pedal map's
/// range: paper Fig. 5 reaches z = 1; proposed headroom to 1.5 for demands past the
/// road's adhesion).
pub const STRENGTH_MAX: f64 = 1.5;

/// Check a profile of (time s, value) points: times ≥ 0 and increasing, each value
/// `valid` (`rule` says how, e.g. " and z in [0, 1.5]"). On error: the index of the
/// first bad point and why.
pub fn check_profile(
    points: &[(f64, f64)],
    valid: impl Fn(f64) -> bool,
    rule: &str,
) -> Result<(), (usize, String)> {
    for (i, &(t, x)) in points.iter().enumerate() {
        if !(t.is_finite() && t >= 0.0 && valid(x)) {
            return Err((i, format!("[{t}, {x}]: time must be ≥ 0{rule}")));
        }
        if i > 0 && t <= points[i - 1].0 {
            return Err((
                i,
                format!("times must increase ({t} after {})", points[i - 1].0),
            ));
        }
    }
    Ok(())
}

impl Driver {
    /// Check a braking-strength profile: [`check_profile`] with z in [0, [`STRENGTH_MAX`]].
    pub fn check_strength(points: &[(f64, f64)]) -> Result<(), (usize, String)> {
        check_profile(
            points,
            |z| (0.0..=STRENGTH_MAX).contains(&z),
            " and z in [0, 1.5]",
        )
    }
}

/// How the driver steers the front wheels.
#[derive(Clone, Debug, PartialEq)]
pub enum Steering {
    /// Road-wheel angle (time s, angle rad, positive left) points, linear between them,
    /// constant outside; none: straight ahead.
    Points(Vec<(f64, f64)>),
    /// Hold the lane the car started in: steer towards a point on the lane's centre line
    /// `preview_s` ahead (pure pursuit), at most `rate_radps` of road-wheel angle a second.
    HoldLane {
        /// Look-ahead time, s.
        preview_s: f64,
        /// Fastest road-wheel angle change, rad/s.
        rate_radps: f64,
    },
}

impl Default for Steering {
    fn default() -> Self {
        Steering::Points(Vec::new())
    }
}

/// The shortest look-ahead of the lane-holding driver, m. Proposed.
pub const PREVIEW_MIN_M: f64 = 5.0;

impl Steering {
    /// The road-wheel angle at `t` for a car at `pose` (x, y, heading) moving at
    /// `speed_mps`, from the angle `last` one step `h` ago, rad.
    pub fn angle(
        &self,
        t: f64,
        pose: (f64, f64, f64),
        speed_mps: f64,
        wheelbase_m: f64,
        last: f64,
        h: f64,
    ) -> f64 {
        match self {
            Steering::Points(p) if p.is_empty() => 0.0,
            Steering::Points(p) => interpolate(p, t),
            &Steering::HoldLane {
                preview_s,
                rate_radps,
            } => {
                let (_, y, psi) = pose;
                let ld = (speed_mps * preview_s).max(PREVIEW_MIN_M);
                // The lane's centre line ld ahead, in body axes.
                let (dx, dy) = (ld, -y);
                let (xb, yb) = (
                    dx * psi.cos() + dy * psi.sin(),
                    -dx * psi.sin() + dy * psi.cos(),
                );
                let alpha = yb.atan2(xb);
                let want = (2.0 * wheelbase_m * alpha.sin() / ld).atan();
                let step = rate_radps * h;
                last + (want - last).clamp(-step, step)
            }
        }
    }
}

/// Linear between points, constant outside.
pub(crate) fn interpolate(p: &[(f64, f64)], t: f64) -> f64 {
    match p.iter().position(|&(tp, _)| tp > t) {
        None => p.last().map_or(0.0, |&(_, z)| z),
        Some(0) => p[0].1,
        Some(k) => {
            let (t0, z0) = p[k - 1];
            let (t1, z1) = p[k];
            z0 + (z1 - z0) * (t - t0) / (t1 - t0)
        }
    }
}

impl Driver {
    /// Braking strength at `t`: linear between points, constant outside.
    pub fn z_at(&self, t: f64) -> f64 {
        interpolate(&self.points, t)
    }
}
