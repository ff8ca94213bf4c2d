//! Orifice flow with the laminar/turbulent transition (paper eq. 9) and the
//! ball-seat opening area (eq. 8).

use super::params::{FluidParams, SeatParams};

/// Flow through an orifice of `area` (m²) and wetted perimeter `perimeter` (m)
/// under the pressure difference `dp` (Pa, upstream minus downstream), eq. 9:
///
/// Q = C_q,max · A · √(2|Δp|/ρ) · tanh(8 A / (χ ν λ_c) · √(2|Δp|/ρ)) · sign(Δp)
///
/// The tanh term makes the flow laminar (linear in Δp) near Δp = 0 and
/// turbulent (∝ √Δp) above λ_c, so Q is smooth through zero. Returns the flow
/// (m³/s) and its derivative dQ/dΔp (m³/(s·Pa), never negative).
#[inline]
pub fn flow(area: f64, perimeter: f64, cq: f64, dp: f64, fluid: &FluidParams) -> (f64, f64) {
    if area <= 0.0 || perimeter <= 0.0 {
        return (0.0, 0.0);
    }
    let rho = fluid.density_kgm3;
    let k = 8.0 * area / (perimeter * fluid.kinematic_viscosity_m2ps * fluid.critical_reynolds);
    let a = dp.abs();
    let v = (2.0 * a / rho).sqrt();
    let kv = k * v;
    let th = tanh_nonneg(kv);
    let q = cq * area * v * th;
    // dQ/da = cq A (1/(ρ v)) [tanh(kv) + kv sech²(kv)]; as v -> 0 that tends to 2 cq A k / ρ.
    let dq = if kv < 1e-6 {
        2.0 * cq * area * k / rho
    } else {
        let sech2 = 1.0 - th * th;
        cq * area / (rho * v) * (th + kv * sech2)
    };
    (q.copysign(dp), dq)
}

/// tanh for x ≥ 0, with one `exp` where libm's tanh takes an `expm1` and more:
/// 1 − 2/(e^{2x} + 1) from x = 0.5 on (within two units in the last place there, as
/// the result stays above 0.46), exactly 1 beyond 19.1 (where tanh rounds to 1),
/// libm's tanh below 0.5 (where the difference would cancel).
#[inline]
fn tanh_nonneg(x: f64) -> f64 {
    if x > 19.1 {
        1.0
    } else if x >= 0.5 {
        1.0 - 2.0 / ((2.0 * x).exp() + 1.0)
    } else {
        x.tanh()
    }
}

/// Opening area of a ball seat at `lift` (m), eq. 8, capped at the seat hole's area.
#[inline]
pub fn seat_area(seat: &SeatParams, lift: f64) -> f64 {
    if lift <= 0.0 {
        return 0.0;
    }
    let d = seat.seat_diameter_m;
    let r = seat.ball_radius_m;
    let a = core::f64::consts::PI * d * lift / r * (r * r - d * d / 4.0).max(0.0).sqrt();
    a.min(core::f64::consts::PI * d * d / 4.0)
}

/// Wetted perimeter of the seat opening (χ in eq. 9): the seat circumference.
#[inline]
pub fn seat_perimeter(seat: &SeatParams) -> f64 {
    core::f64::consts::PI * seat.seat_diameter_m
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tanh_nonneg_is_tanh() {
        let mut x = 0.0;
        while x < 25.0 {
            let (a, b) = (tanh_nonneg(x), x.tanh());
            assert!((a - b).abs() <= 2.0 * f64::EPSILON * b, "{x}: {a} vs {b}");
            x += 0.001_37;
        }
    }

    #[test]
    fn turbulent_limit_is_bernoulli() {
        // Far above the transition, tanh -> 1 and Q = Cq A sqrt(2 dp / rho) (eq. 9's limit).
        let f = FluidParams::default();
        let seat = SeatParams::inlet();
        let a = seat_area(&seat, 1.0);
        let (q, _) = flow(a, seat_perimeter(&seat), 0.7, 10e6, &f);
        let bernoulli = 0.7 * a * (2.0 * 10e6 / f.density_kgm3).sqrt();
        assert!((q / bernoulli - 1.0).abs() < 1e-9, "{q} vs {bernoulli}");
        // A hand calculation: 0.7 mm seat, 10 MPa: A = 3.85e-7 m², v = 138 m/s, Q = 37.2 cm³/s.
        assert!((q * 1e6 - 37.2).abs() < 0.1, "{} cm³/s", q * 1e6);
    }

    #[test]
    fn laminar_near_zero_and_smooth_through_zero() {
        let f = FluidParams::default();
        let seat = SeatParams::outlet();
        let a = seat_area(&seat, 1.0);
        let chi = seat_perimeter(&seat);
        let (q1, d1) = flow(a, chi, 0.7, 1.0, &f);
        let (q2, _) = flow(a, chi, 0.7, 2.0, &f);
        // Linear in dp: doubling dp doubles Q. At 1–2 Pa, k·v ≈ 0.015–0.02, so tanh(kv) ≈ kv to
        // (kv)²/3 ≈ 1e-4 relative: that is the tolerance.
        assert!((q2 / q1 - 2.0).abs() < 2.0 * 2e-4);
        let (qm, dm) = flow(a, chi, 0.7, -1.0, &f);
        assert_eq!(qm, -q1);
        assert!((d1 - dm).abs() < 1e-18 && d1 > 0.0);
        let (q0, d0) = flow(a, chi, 0.7, 0.0, &f);
        assert_eq!(q0, 0.0);
        assert!(
            (d0 - d1).abs() / d1 < 1e-3,
            "laminar slope at 0 and at 1 Pa agree to (kv)²"
        );
    }

    #[test]
    fn derivative_matches_finite_difference() {
        let f = FluidParams::default();
        let seat = SeatParams::inlet();
        let a = seat_area(&seat, 0.1e-3);
        let chi = seat_perimeter(&seat);
        for dp in [10.0, 1e3, 5e4, 1e6, 8e6] {
            let (_, d) = flow(a, chi, 0.7, dp, &f);
            let h = dp * 1e-6;
            let fd =
                (flow(a, chi, 0.7, dp + h, &f).0 - flow(a, chi, 0.7, dp - h, &f).0) / (2.0 * h);
            assert!((d - fd).abs() / fd < 1e-5, "dp {dp}: {d} vs {fd}");
        }
    }

    #[test]
    fn seat_area_grows_with_lift_and_saturates() {
        let s = SeatParams::outlet();
        assert_eq!(seat_area(&s, 0.0), 0.0);
        let small = seat_area(&s, 0.01e-3);
        let big = seat_area(&s, 0.22e-3);
        assert!(small > 0.0 && big > small);
        let hole = core::f64::consts::PI * 0.5e-3 * 0.5e-3 / 4.0;
        assert!(big <= hole);
        assert_eq!(
            seat_area(&s, 1.0),
            hole,
            "a large lift opens the whole seat hole"
        );
    }
}
