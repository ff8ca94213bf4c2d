//! The combined-slip tyre: Burckhardt's curve of the resultant slip, shared between
//! the longitudinal and lateral force.

use super::*;

/// Below this resultant slip the combined tyre is taken as linear (its limit at zero).
pub(super) const SLIP_LINEAR: f64 = 1e-9;

/// Burckhardt's curve of the resultant slip `q` ≥ 0 and its slope. The curve holds for
/// slips up to 1 (a locked wheel); beyond, as when a tyre slides sideways faster than it
/// rolls, the tyre slides at its locked-wheel friction μ(1).
pub(super) fn resultant(p: &WheelParams, mu_road: f64, q: f64) -> (f64, f64) {
    if q > 1.0 {
        (burckhardt(p, mu_road, 1.0).0, 0.0)
    } else {
        burckhardt(p, mu_road, q)
    }
}

/// The combined tyre's longitudinal force per unit load at longitudinal slip `s` with
/// lateral slip `t` = tan α and stiffness ratio `k` = C_α / C_x, and its derivative in `s`:
/// μ(q) s / |σ|, with q = √(s² + k² t²) the stiffness-normalised resultant slip and
/// |σ| = √(s² + t²) the sliding velocity's (over the rolling speed).
#[inline(never)]
pub(super) fn combined_x(p: &WheelParams, mu_road: f64, s: f64, t: f64, k: f64) -> (f64, f64) {
    let q = s.hypot(k * t);
    let n = s.hypot(t);
    let (mu, dmu) = resultant(p, mu_road, q);
    if q < SLIP_LINEAR || n < SLIP_LINEAR {
        return (dmu * s, dmu);
    }
    (mu * s / n, dmu * s * s / (q * n) + mu * t * t / (n * n * n))
}

/// The combined tyre's lateral force per unit load (along +t) at the same slips.
#[inline(never)]
pub(super) fn combined_y(p: &WheelParams, mu_road: f64, s: f64, t: f64, k: f64) -> f64 {
    let q = s.hypot(k * t);
    let n = s.hypot(t);
    let (mu, dmu) = resultant(p, mu_road, q);
    if q < SLIP_LINEAR || n < SLIP_LINEAR {
        return dmu * k * t;
    }
    mu * t / n
}

pub(super) fn burckhardt(p: &WheelParams, mu_road: f64, s: f64) -> (f64, f64) {
    let k = mu_road / p.burckhardt_peak;
    let a = s.abs();
    let e = (-p.burckhardt_c2 * a).exp();
    let mu = k * (p.burckhardt_c1 * (1.0 - e) - p.burckhardt_c3 * a);
    let dmu = k * (p.burckhardt_c1 * p.burckhardt_c2 * e - p.burckhardt_c3);
    (mu.copysign(s), dmu)
}
