//! Wheel cylinder and hose as one hydraulic node (eqs. 24, 28, 29–30).
//!
//! The pad clearance, seal deformation and caliper stretch that eqs. 29–30
//! describe with a piston, a return spring and its preload show up, at the
//! time scale of braking, as the caliper's pressure–volume characteristic:
//! the steep first part (0.3 cm³ by 0.2 MPa) is the clearance being filled.
//! The pad mass (grams) moves in microseconds against the fluid compliance,
//! so it is left out. The hose adds V_hose / β_eff (eq. 28, β_eff from fluid
//! and hose in series).
//!
//! The table is model-notes.md's front caliper (MPa : cm³), proposed; the
//! rear caliper is the same curve scaled (0.4). Between points it is a
//! monotone cubic (Fritsch–Carlson), so that V(p) is smooth and increasing
//! and the Newton solver of the circuit sees a continuous dV/dp.

use super::params::FluidParams;

/// model-notes.md, "Caliper p–V, front": pressure MPa, volume cm³ (proposed).
pub const FRONT_PV_MPA_CM3: [(f64, f64); 9] = [
    (0.0, 0.0),
    (0.2, 0.30),
    (0.5, 0.42),
    (1.0, 0.50),
    (2.0, 0.62),
    (4.0, 0.80),
    (6.0, 0.95),
    (8.0, 1.08),
    (10.0, 1.20),
];

/// A caliper's p–V curve plus hose compliance.
#[derive(Clone, Copy, Debug)]
pub struct PvCurve {
    p: [f64; 9],
    v: [f64; 9],
    m: [f64; 9],
    hose_compliance_m3_per_pa: f64,
}

impl PvCurve {
    /// The front table scaled by `scale`, with a hose of `hose_volume_m3`.
    pub fn new(
        scale: f64,
        hose_volume_m3: f64,
        fluid: &FluidParams,
        hose_bulk_modulus_pa: f64,
    ) -> PvCurve {
        let mut p = [0.0; 9];
        let mut v = [0.0; 9];
        for (k, (pp, vv)) in FRONT_PV_MPA_CM3.iter().enumerate() {
            p[k] = pp * 1e6;
            v[k] = vv * 1e-6 * scale;
        }
        // Fritsch–Carlson monotone slopes.
        let n = p.len();
        let mut d = [0.0; 9];
        for k in 0..n - 1 {
            d[k] = (v[k + 1] - v[k]) / (p[k + 1] - p[k]);
        }
        let mut m = [0.0; 9];
        m[0] = d[0];
        m[n - 1] = d[n - 2];
        for k in 1..n - 1 {
            // Weighted harmonic mean of the neighbouring secants (PCHIP, as scipy's): monotone.
            let (h0, h1) = (p[k] - p[k - 1], p[k + 1] - p[k]);
            let (w1, w2) = (2.0 * h1 + h0, h1 + 2.0 * h0);
            m[k] = if d[k - 1] * d[k] <= 0.0 {
                0.0
            } else {
                (w1 + w2) / (w1 / d[k - 1] + w2 / d[k])
            };
        }
        let beta_eff = 1.0 / (1.0 / fluid.bulk_modulus_pa + 1.0 / hose_bulk_modulus_pa);
        PvCurve {
            p,
            v,
            m,
            hose_compliance_m3_per_pa: hose_volume_m3 / beta_eff,
        }
    }

    /// Volume taken up at pressure `pa` (m³) and its slope dV/dp (m³/Pa).
    #[inline]
    pub fn volume(&self, pa: f64) -> (f64, f64) {
        let n = self.p.len();
        let (v, dv) = if pa <= self.p[0] {
            (self.v[0] + self.m[0] * (pa - self.p[0]), self.m[0])
        } else if pa >= self.p[n - 1] {
            (
                self.v[n - 1] + self.m[n - 1] * (pa - self.p[n - 1]),
                self.m[n - 1],
            )
        } else {
            let mut k = 0;
            while pa > self.p[k + 1] {
                k += 1;
            }
            let h = self.p[k + 1] - self.p[k];
            // Within a billionth of a segment of its knot (h ~ 0.1-1 MPa: below a
            // millipascal) the pressure is at the knot: as a released caliper decays toward
            // the knot, t would otherwise shrink through the subnormal floats (t³ below
            // 1e-308), which the FPU computes a hundred times slower. The volume error is
            // h m t < 1e-9 h m, far below the fluid's own.
            let t = (pa - self.p[k]) / h;
            let t = if t < 1e-9 { 0.0 } else { t };
            let (h00, h10, h01, h11) = (
                2.0 * t * t * t - 3.0 * t * t + 1.0,
                t * t * t - 2.0 * t * t + t,
                -2.0 * t * t * t + 3.0 * t * t,
                t * t * t - t * t,
            );
            let v = h00 * self.v[k]
                + h10 * h * self.m[k]
                + h01 * self.v[k + 1]
                + h11 * h * self.m[k + 1];
            let (d00, d10, d01, d11) = (
                6.0 * t * t - 6.0 * t,
                3.0 * t * t - 4.0 * t + 1.0,
                -6.0 * t * t + 6.0 * t,
                3.0 * t * t - 2.0 * t,
            );
            let dv =
                (d00 * self.v[k] + d01 * self.v[k + 1]) / h + d10 * self.m[k] + d11 * self.m[k + 1];
            (v, dv)
        };
        (
            v + self.hose_compliance_m3_per_pa * pa,
            dv + self.hose_compliance_m3_per_pa,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passes_through_the_table_and_is_monotone() {
        let f = FluidParams::default();
        let c = PvCurve::new(1.0, 0.0, &f, 0.2e9);
        for (p, v) in FRONT_PV_MPA_CM3 {
            let (got, _) = c.volume(p * 1e6);
            assert!((got - v * 1e-6).abs() < 1e-15, "{p} MPa");
        }
        let mut last = -1.0;
        let mut pa = -1e5;
        while pa < 12e6 {
            let (v, dv) = c.volume(pa);
            assert!(v > last && dv > 0.0, "at {pa} Pa");
            // Slope against a finite difference.
            let h = 1.0;
            let fd = (c.volume(pa + h).0 - c.volume(pa - h).0) / (2.0 * h);
            assert!((dv - fd).abs() <= 1e-3 * dv + 1e-20, "{pa}: {dv} vs {fd}");
            last = v;
            pa += 12_345.0;
        }
    }

    #[test]
    fn hose_adds_its_compliance() {
        let f = FluidParams::default();
        let c0 = PvCurve::new(1.0, 0.0, &f, 0.2e9);
        let c1 = PvCurve::new(1.0, 2e-6, &f, 0.2e9);
        let beta = 1.0 / (1.0 / 1.5e9 + 1.0 / 0.2e9);
        let extra = c1.volume(10e6).0 - c0.volume(10e6).0;
        assert!((extra - 2e-6 * 10e6 / beta).abs() < 1e-15);
    }
}
