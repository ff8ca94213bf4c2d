//! High-speed switch valve: PWM driver, coil, spool and seat (paper eqs. 3–5, 8).
//!
//! The armature moves from its rest position (`x = 0`, spring side) towards
//! the pole (`x = stroke`) when the coil pulls. A normally closed valve opens
//! as it moves (lift `x`); a normally open valve closes (lift `stroke − x`).
//!
//! - Coil, eq. 4 without saturation: L(x) = N² μ0 A_p / (g0 − x + g_r),
//!   di/dt = (U − R i − ∂L/∂x · i v) / L. Over a sub-step L and the back-EMF
//!   factor are frozen and the linear ODE is solved exactly (exponential), so
//!   the coil is never the step limit. With the drive off, the driver's clamp
//!   holds −U_clamp across the coil until the current reaches zero.
//! - Force F_m = ½ i² ∂L/∂x (co-energy of a linear magnetic circuit).
//! - Spool, eq. 3: m dv/dt = F_m − k (x + x_pre) ± Δp A_seat − b v, with
//!   inelastic end stops; semi-implicit Euler on sub-steps of `valve_substep_s`.
//!   Friction and the flow (impact) force of eqs. 6–7 are left out: both are
//!   small against the 7 N preload at these seat sizes.
//! - PWM: the driver latches duty and frequency at the start of each period
//!   (as a hardware PWM does); edges fall exactly at `start + duty · period`,
//!   never rounded to a step.
//!
//! A valve whose drive is steady, whose current has settled and whose spool
//! rests on a stop with the force holding it there is not integrated at all.

use super::orifice::seat_perimeter;
use super::params::{SeatParams, SolenoidParams};

const MU0: f64 = 4.0e-7 * core::f64::consts::PI;

/// How the valve sits when its coil is not driven.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// Open at rest (inlet valves, mode valves 2 and 3).
    NormallyOpen,
    /// Closed at rest (outlet valves, mode valve 1).
    NormallyClosed,
}

/// PWM driver state.
#[derive(Clone, Copy, Debug)]
struct Pwm {
    period_s: f64,
    duty: f64,
    period_start_s: f64,
    pending: Option<(f64, f64)>,
}

impl Pwm {
    fn roll(&mut self, t: f64) {
        while t >= self.period_start_s + self.period_s {
            self.period_start_s += self.period_s;
            if let Some((duty, period)) = self.pending.take() {
                self.duty = duty;
                self.period_s = period;
            }
        }
    }

    fn on_at(&self, t: f64) -> bool {
        if self.duty >= 1.0 {
            true
        } else if self.duty <= 0.0 {
            false
        } else {
            t < self.period_start_s + self.duty * self.period_s
        }
    }

    /// The next time after `t` at which the drive may change.
    fn next_event(&self, t: f64) -> f64 {
        let boundary = self.period_start_s + self.period_s;
        if self.duty > 0.0 && self.duty < 1.0 {
            let off = self.period_start_s + self.duty * self.period_s;
            if off > t {
                return off.min(boundary);
            }
        }
        boundary
    }
}

/// One solenoid valve.
#[derive(Clone, Copy, Debug)]
pub struct Valve {
    kind: Kind,
    sol: SolenoidParams,
    seat: SeatParams,
    current_a: f64,
    x_m: f64,
    v_mps: f64,
    pwm: Pwm,
    /// Valve drivers powered; when false the coil is de-energised at once.
    enabled: bool,
    /// At rest under drive `on` (checked at pressure difference `dp`), with this area.
    rest: Option<(bool, f64, f64)>,
    /// Constants derived from the parameters once: N² μ0 A_p, the seat hole
    /// area, eq. 8's area per lift, the seat perimeter; 1/(N² μ0 A_p) and 1/m.
    l_const: f64,
    inv_l_const: f64,
    inv_mass: f64,
    hole_m2: f64,
    area_per_lift_m: f64,
    perimeter: f64,
}

/// e^(−x) for the small x of a sub-step (x = h/τ ≈ 0.01), by its series to x⁴
/// (relative error below x⁵/120 ≈ 1e-12 for x < 0.05); `exp` otherwise.
#[inline]
fn exp_neg(x: f64) -> f64 {
    if x < 0.05 {
        1.0 - x * (1.0 - x * 0.5 * (1.0 - x * (1.0 / 3.0) * (1.0 - x * 0.25)))
    } else {
        (-x).exp()
    }
}

/// A valve checked to be at rest stays so while the pressure difference it
/// was checked at moves by less than this, Pa. The margin is large: 0.5 MPa
/// on the largest seat (1.5 mm) is 0.9 N against the 7 N preload.
const REST_DP_MARGIN_PA: f64 = 0.5e6;

impl Valve {
    /// A valve at rest, de-energised.
    pub fn new(kind: Kind, sol: SolenoidParams, seat: SeatParams) -> Valve {
        let d = seat.seat_diameter_m;
        let r = seat.ball_radius_m;
        Valve {
            l_const: sol.coil_turns * sol.coil_turns * MU0 * sol.pole_area_m2,
            inv_l_const: 1.0 / (sol.coil_turns * sol.coil_turns * MU0 * sol.pole_area_m2),
            inv_mass: 1.0 / sol.armature_mass_kg,
            hole_m2: core::f64::consts::PI * d * d / 4.0,
            area_per_lift_m: core::f64::consts::PI * d / r * (r * r - d * d / 4.0).max(0.0).sqrt(),
            perimeter: seat_perimeter(&seat),
            kind,
            sol,
            seat,
            current_a: 0.0,
            x_m: 0.0,
            v_mps: 0.0,
            pwm: Pwm {
                period_s: 1.0 / 90.0,
                duty: 0.0,
                period_start_s: 0.0,
                pending: None,
            },
            enabled: true,
            rest: None,
        }
    }

    /// Command a PWM duty (energised fraction, 0..=1) at `freq_hz`, taking
    /// effect at the start of the next PWM period.
    pub fn command(&mut self, duty: f64, freq_hz: f64) {
        let duty = if duty.is_finite() {
            duty.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let period = if freq_hz.is_finite() && freq_hz > 0.0 {
            1.0 / freq_hz
        } else {
            self.pwm.period_s
        };
        if self.pwm.duty == duty && self.pwm.period_s == period && self.pwm.pending.is_none() {
            return;
        }
        self.pwm.pending = Some((duty, period));
    }

    /// Switch fully on or off at once (mode valves, which are not PWM-driven).
    pub fn set(&mut self, on: bool, now_s: f64) {
        self.pwm.duty = if on { 1.0 } else { 0.0 };
        self.pwm.pending = None;
        self.pwm.period_start_s = now_s;
    }

    /// Power or unpower the driver; unpowered, the coil is de-energised at once.
    pub fn set_enabled(&mut self, enabled: bool) {
        self.enabled = enabled;
    }

    /// The valve's kind.
    pub fn kind(&self) -> Kind {
        self.kind
    }

    /// Coil current, A.
    pub fn current_a(&self) -> f64 {
        self.current_a
    }

    /// Armature position from rest towards the pole, m.
    pub fn position_m(&self) -> f64 {
        self.x_m
    }

    /// Lift of the ball from its seat, m.
    pub fn lift_m(&self) -> f64 {
        match self.kind {
            Kind::NormallyClosed => self.x_m,
            Kind::NormallyOpen => self.sol.stroke_m - self.x_m,
        }
    }

    /// Opening area now, m².
    #[inline]
    pub fn area_m2(&self) -> f64 {
        // eq. 8, as in `orifice::seat_area`, with its constants precomputed.
        let lift = self.lift_m();
        if lift <= 0.0 {
            0.0
        } else {
            (self.area_per_lift_m * lift).min(self.hole_m2)
        }
    }

    /// Wetted perimeter of the opening, m.
    pub fn perimeter_m(&self) -> f64 {
        self.perimeter
    }

    /// Maximum flow coefficient.
    pub fn cq(&self) -> f64 {
        self.seat.max_flow_coefficient
    }

    /// True when every number of the state is finite.
    pub fn is_finite(&self) -> bool {
        self.current_a.is_finite() && self.x_m.is_finite() && self.v_mps.is_finite()
    }

    fn gap(&self, x: f64) -> f64 {
        (self.sol.air_gap_m - x + self.sol.residual_gap_m).max(1e-9)
    }

    /// N² μ0 A_p: L(x) = c / gap(x).
    #[inline]
    fn inductance_constant(&self) -> f64 {
        self.l_const
    }

    /// Net force on the armature towards the pole, N.
    fn force(&self, i: f64, x: f64, v: f64, dp: f64) -> f64 {
        let g = self.gap(x);
        let fm = 0.5 * i * i * self.inductance_constant() / (g * g);
        let spring = self.sol.spring_preload_n + self.sol.spring_stiffness_n_per_m * x;
        let seat = self.hole_m2;
        // Pressure across the seat pushes the ball off it: towards opening.
        let hydraulic = match self.kind {
            Kind::NormallyClosed => dp.max(0.0) * seat,
            Kind::NormallyOpen => -dp.max(0.0) * seat,
        };
        fm - spring + hydraulic - self.sol.damping_ns_per_m * v
    }

    /// With the armature resting on a stop and held there by the net force:
    /// how long it stays held under this drive (∞ if for good), found from the
    /// coil's exact exponential. `None` when it is moving or not held.
    fn hold_time(&self, on: bool, dp: f64) -> Option<f64> {
        if self.v_mps != 0.0 {
            return None;
        }
        let at_rest_side = self.x_m <= 0.0;
        let at_pole_side = self.x_m >= self.sol.stroke_m;
        if !(at_rest_side || at_pole_side) {
            return None;
        }
        let f = self.force(self.current_a, self.x_m, 0.0, dp);
        let fm = 0.5 * self.current_a * self.current_a * self.inductance_constant()
            / self.gap(self.x_m).powi(2);
        // The pull that balances spring and pressure at this stop.
        let threshold = fm - f;
        let g = self.gap(self.x_m);
        let i_star = if threshold > 0.0 {
            g * (2.0 * threshold / self.inductance_constant()).sqrt()
        } else {
            0.0
        };
        let r = self.sol.coil_resistance_ohm;
        let tau = self.inductance_constant() / g / r;
        let i_inf = if on {
            self.sol.supply_voltage_v / r
        } else {
            -self.sol.clamp_voltage_v / r
        };
        let i0 = self.current_a;
        let time_to = |target: f64| {
            let ratio = (target - i_inf) / (i0 - i_inf);
            if ratio > 0.0 && ratio < 1.0 {
                -tau * ratio.ln()
            } else {
                0.0
            }
        };
        if at_rest_side && f <= 0.0 {
            // Pulled in once the rising current reaches i*; never if it falls or cannot reach it.
            if on && i_inf > i_star && i0 < i_star {
                Some(time_to(i_star))
            } else if on && i0 >= i_star {
                Some(0.0)
            } else {
                Some(f64::INFINITY)
            }
        } else if at_pole_side && f >= 0.0 {
            // Released once the falling current drops below i*; never while driven.
            if on || i_star <= 0.0 {
                Some(f64::INFINITY)
            } else if i0 <= i_star {
                Some(0.0)
            } else if i_inf >= i_star {
                Some(f64::INFINITY)
            } else {
                Some(time_to(i_star))
            }
        } else {
            None
        }
    }

    /// The coil current over `dt` with the armature at rest (exact: constant L).
    fn coil_at_rest(&mut self, dt: f64, on: bool) {
        let r = self.sol.coil_resistance_ohm;
        let tau = self.inductance_constant() / self.gap(self.x_m) / r;
        let decay = (-dt / tau).exp();
        if on {
            let i_ss = self.sol.supply_voltage_v / r;
            self.current_a = i_ss + (self.current_a - i_ss) * decay;
        } else if self.current_a > 0.0 {
            let i_inf = -self.sol.clamp_voltage_v / r;
            self.current_a = (i_inf + (self.current_a - i_inf) * decay).max(0.0);
        }
    }

    /// Integrate from `t0` to `t1` (s) with the pressure difference `dp` (Pa)
    /// across the seat held constant, and return the mean opening area (m²).
    /// `substep` is the spool sub-step while it moves.
    #[inline]
    pub fn advance(&mut self, t0: f64, t1: f64, dp: f64, substep: f64) -> f64 {
        // At rest, with no drive edge in the span: what the general loop below computes, in
        // a few instructions (the loop's frame alone is ~200; most calls are these).
        if let Some((r_on, r_dp, area)) = self.rest {
            let p = &self.pwm;
            let quiet = t1 > t0
                && t0 < p.period_start_s + p.period_s
                && p.next_event(t0) >= t1
                && (self.enabled && p.on_at(t0)) == r_on
                && (dp - r_dp).abs() < REST_DP_MARGIN_PA;
            if quiet {
                let span = t1 - t0;
                return area * span / span;
            }
        }
        self.advance_general(t0, t1, dp, substep)
    }

    #[inline(never)]
    fn advance_general(&mut self, t0: f64, t1: f64, dp: f64, substep: f64) -> f64 {
        let mut t = t0;
        let mut area_time = 0.0;
        while t < t1 {
            self.pwm.roll(t);
            let on = self.enabled && self.pwm.on_at(t);
            let t_end = self.pwm.next_event(t).min(t1);
            let t_end = if t_end <= t { t1 } else { t_end };
            area_time += self.integrate(t_end - t, on, dp, substep);
            t = t_end;
        }
        let span = t1 - t0;
        if span > 0.0 {
            area_time / span
        } else {
            self.area_m2()
        }
    }

    /// Integrate `dt` with constant drive; returns ∫ area dt.
    ///
    /// While the armature rests on a stop and the force holds it there, only
    /// the coil current changes, exactly, up to the moment the force lets go
    /// (or to the end of `dt`); sub-steps are taken only while it moves.
    fn integrate(&mut self, dt: f64, on: bool, dp: f64, substep: f64) -> f64 {
        if let Some((r_on, r_dp, area)) = self.rest {
            if r_on == on && (dp - r_dp).abs() < REST_DP_MARGIN_PA {
                return area * dt;
            }
        }
        self.rest = None;
        let mut remaining = dt;
        let mut acc = 0.0;
        let mut must_move = false;
        let mut area_here: Option<f64> = None;
        while remaining > 0.0 {
            if !must_move {
                if let Some(hold) = self.hold_time(on, dp) {
                    area_here = None;
                    let area = self.area_m2();
                    let adv = hold.min(remaining);
                    self.coil_at_rest(adv, on);
                    acc += area * adv;
                    remaining -= adv;
                    if hold.is_infinite() {
                        let i_ss = if on {
                            self.sol.supply_voltage_v / self.sol.coil_resistance_ohm
                        } else {
                            0.0
                        };
                        if (self.current_a - i_ss).abs() <= 1e-9 * (1.0 + i_ss) {
                            self.current_a = i_ss;
                            self.rest = Some((on, dp, area));
                        }
                    }
                    // The force lets go now: the next sub-step moves the armature.
                    must_move = true;
                    continue;
                }
            }
            must_move = false;
            let h = substep.min(remaining);
            // The area where the last sub-step left the armature, unless a hold came between.
            let a0 = match area_here {
                Some(a) => a,
                None => self.area_m2(),
            };
            self.step(h, on, dp);
            let a1 = self.area_m2();
            area_here = Some(a1);
            acc += 0.5 * (a0 + a1) * h;
            remaining -= h;
        }
        acc
    }

    /// One spool sub-step of `h` seconds. Two divisions (1/gap and the current's asymptote);
    /// every other quotient uses the reciprocals fixed at construction.
    fn step(&mut self, h: f64, on: bool, dp: f64) {
        let r = self.sol.coil_resistance_ohm;
        let g = self.gap(self.x_m);
        let inv_g = 1.0 / g;
        let c = self.inductance_constant();
        // L = c/g, ∂L/∂x = c/g².
        let dl_dx = c * inv_g * inv_g;
        // Back-EMF ∂L/∂x · v · i acts as an extra resistance while the armature moves.
        let r_eff = (r + dl_dx * self.v_mps).max(0.1 * r);
        // h/τ with τ = L / R_eff = c / (g R_eff).
        let h_over_tau = h * r_eff * g * self.inv_l_const;
        let i0 = self.current_a;
        if on {
            let i_inf = self.sol.supply_voltage_v / r_eff;
            self.current_a = i_inf + (i0 - i_inf) * exp_neg(h_over_tau);
        } else if i0 > 0.0 {
            // Clamped: the coil discharges into −U_clamp until the current is zero.
            let i_inf = -self.sol.clamp_voltage_v / r_eff;
            let i1 = i_inf + (i0 - i_inf) * exp_neg(h_over_tau);
            self.current_a = i1.max(0.0);
        } else {
            self.current_a = 0.0;
        }
        // Net force towards the pole (as `force`, with ∂L/∂x from above): F_m = ½ i² ∂L/∂x.
        let i = self.current_a;
        let fm = 0.5 * i * i * dl_dx;
        let spring = self.sol.spring_preload_n + self.sol.spring_stiffness_n_per_m * self.x_m;
        let hydraulic = match self.kind {
            Kind::NormallyClosed => dp.max(0.0) * self.hole_m2,
            Kind::NormallyOpen => -dp.max(0.0) * self.hole_m2,
        };
        let f = fm - spring + hydraulic - self.sol.damping_ns_per_m * self.v_mps;
        self.v_mps += h * f * self.inv_mass;
        self.x_m += h * self.v_mps;
        if self.x_m <= 0.0 {
            self.x_m = 0.0;
            if self.v_mps < 0.0 {
                self.v_mps = 0.0;
            }
        }
        if self.x_m >= self.sol.stroke_m {
            self.x_m = self.sol.stroke_m;
            if self.v_mps > 0.0 {
                self.v_mps = 0.0;
            }
        }
    }
}

/// One drive pulse of `t_pulse` seconds from the state that holds a wheel's pressure (an
/// inlet energised, an outlet not), with `dp` across the seat, advanced in 0.5 ms steps split
/// exactly at the edges with spool sub-step `substep`: the pulse's equivalent fully-open
/// time, ∫ area dt / seat-hole area, s. For studies (plant/examples/pulse_map.rs) and tests.
pub fn pulse_open_time(kind: Kind, seat: SeatParams, dp: f64, t_pulse: f64, substep: f64) -> f64 {
    let mut v = Valve::new(kind, SolenoidParams::default(), seat);
    let rest_on = kind == Kind::NormallyOpen;
    v.set(rest_on, 0.0);
    let step = 5e-4;
    // Settle the coil (50 ms, several time constants).
    let mut t = 0.0;
    while t < 0.05 {
        v.advance(t, t + step, dp, substep);
        t += step;
    }
    let (t_off, end) = (t + t_pulse, t + 0.02);
    v.set(!rest_on, t);
    let (mut acc, mut switched) = (0.0, false);
    while t < end {
        let mut next = (t + step).min(end);
        if !switched && next >= t_off {
            next = t_off;
        }
        acc += v.advance(t, next, dp, substep) * (next - t);
        t = next;
        if !switched && t >= t_off {
            v.set(rest_on, t);
            switched = true;
        }
    }
    acc / v.hole_m2
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run_until<F: Fn(&Valve) -> bool>(
        v: &mut Valve,
        dp: f64,
        limit_s: f64,
        cond: F,
    ) -> Option<f64> {
        let h = 1e-6;
        let mut t = 0.0;
        while t < limit_s {
            v.advance(t, t + h, dp, 1e-6);
            t += h;
            if cond(v) {
                return Some(t);
            }
        }
        None
    }

    #[test]
    fn default_substep_keeps_pulse_open_times_within_0_03_ms() {
        // The default sub-step's stated accuracy (params.rs, valve_substep_s: 0.025 ms against
        // a 1 µs sub-step, plant/examples/pulse_map.rs), with 0.005 ms of margin. 100 µs
        // misses it (0.06 ms on the outlet at 8 MPa).
        let sub = crate::hydraulics::params::HydraulicNumerics::default().valve_substep_s;
        let mut worst: f64 = 0.0;
        for (kind, seat) in [
            (Kind::NormallyOpen, SeatParams::inlet()),
            (Kind::NormallyClosed, SeatParams::outlet()),
        ] {
            for dp in [2e6, 8e6] {
                for tp in [1.0e-3, 1.25e-3, 1.5e-3, 2.0e-3, 3.0e-3] {
                    let fine = pulse_open_time(kind, seat, dp, tp, 1e-6);
                    let ours = pulse_open_time(kind, seat, dp, tp, sub);
                    assert!(fine > 0.0);
                    worst = worst.max((ours - fine).abs());
                }
            }
        }
        assert!(worst < 0.03e-3, "worst {:.4} ms", worst * 1e3);
        let coarse = pulse_open_time(Kind::NormallyClosed, SeatParams::outlet(), 8e6, 3e-3, 1e-4);
        let fine = pulse_open_time(Kind::NormallyClosed, SeatParams::outlet(), 8e6, 3e-3, 1e-6);
        assert!(
            (coarse - fine).abs() > 0.03e-3,
            "the check can fail: 100 µs is off by more"
        );
    }

    #[test]
    fn inductance_range_matches_the_notes() {
        // model-notes.md: L(x) = 9–20 mH over the stroke, τ = L/R = 2–4 ms.
        let v = Valve::new(
            Kind::NormallyClosed,
            SolenoidParams::default(),
            SeatParams::outlet(),
        );
        let c = v.inductance_constant();
        let l0 = c / v.gap(0.0);
        let l1 = c / v.gap(v.sol.stroke_m);
        assert!((8.5e-3..10e-3).contains(&l0), "{l0}");
        assert!((19e-3..21e-3).contains(&l1), "{l1}");
    }

    #[test]
    fn opens_within_1_to_2_ms_of_switch_on() {
        // The valve's required switching time. Outlet (NC) valve with 10 MPa across it, and without.
        for dp in [0.0, 10e6] {
            let mut v = Valve::new(
                Kind::NormallyClosed,
                SolenoidParams::default(),
                SeatParams::outlet(),
            );
            v.set(true, 0.0);
            let open =
                run_until(&mut v, dp, 0.01, |v| v.position_m() >= v.sol.stroke_m).expect("opens");
            assert!(
                (1e-3..=2e-3).contains(&open),
                "dp {dp}: fully open after {:.3} ms",
                open * 1e3
            );
        }
    }

    #[test]
    fn releases_within_1_5_ms_with_the_clamp_and_slowly_without() {
        // "Release": the armature leaves the pole once the coil current has fallen so far that
        // the magnet no longer holds it against the spring. model-notes.md: without a clamp that
        // takes ~7.6 ms (L/R = 4 ms at the pole), too slow for 90 Hz PWM; with −48 V, well under
        // 1.5 ms (the requirement). The ball is back on its seat about one spring-return time later.
        let mut sol = SolenoidParams::default();
        for (clamp, lo, hi) in [(48.0, 0.0, 1.5e-3), (0.0, 6.5e-3, 8.5e-3)] {
            sol.clamp_voltage_v = clamp;
            let mut v = Valve::new(Kind::NormallyClosed, sol, SeatParams::outlet());
            v.set(true, 0.0);
            run_until(&mut v, 0.0, 0.03, |_| false);
            v.set(false, 0.03);
            let (mut t, h) = (0.03, 1e-6);
            let mut left = None;
            while v.position_m() > 0.0 && t < 0.06 {
                v.advance(t, t + h, 0.0, 1e-6);
                t += h;
                if left.is_none() && v.position_m() < v.sol.stroke_m {
                    left = Some(t - 0.03);
                }
            }
            let left = left.expect("leaves the pole");
            let closed = t - 0.03;
            assert!(
                (lo..=hi).contains(&left),
                "clamp {clamp} V: released after {:.3} ms",
                left * 1e3
            );
            assert!(
                closed > left,
                "clamp {clamp} V: closed after {:.3} ms",
                closed * 1e3
            );
            if clamp > 0.0 {
                // Spring return of 0.22 mm against 7 N on 15 g: about 1 ms.
                assert!(
                    closed < left + 1.5e-3,
                    "clamp {clamp} V: closed after {:.3} ms",
                    closed * 1e3
                );
            }
        }
    }

    #[test]
    fn pwm_edges_are_exact_and_latched_per_period() {
        let mut v = Valve::new(
            Kind::NormallyOpen,
            SolenoidParams::default(),
            SeatParams::inlet(),
        );
        v.command(0.25, 100.0);
        // The command latches at the first period boundary after 0 (at 10 ms).
        let mut on_times = Vec::new();
        let mut t: f64 = 0.0;
        let h = 0.37e-3; // a step that is no divisor of anything
        let mut last_on = false;
        while t < 0.05 {
            v.pwm.roll(t);
            let on = v.pwm.on_at(t);
            if on != last_on {
                on_times.push((t, on));
                last_on = on;
            }
            let next = v.pwm.next_event(t).min(t + h);
            v.advance(t, next, 0.0, 1e-5);
            t = next;
        }
        // The valve starts with a 90 Hz period at t = 0; the command latches at its end
        // (1/90 s), then edges fall every 10 ms at 0 and 2.5 ms into each period, exactly.
        let b0 = 1.0 / 90.0;
        let want: Vec<f64> = (0..4)
            .flat_map(|k| [b0 + 0.01 * k as f64, b0 + 0.01 * k as f64 + 0.0025])
            .collect();
        assert_eq!(on_times.len(), want.len(), "{on_times:?}");
        for ((t, _), w) in on_times.iter().zip(want) {
            assert!((t - w).abs() < 1e-12, "edge at {t}, want {w}");
        }
    }

    #[test]
    fn mean_area_of_a_held_open_valve_is_its_area() {
        let mut v = Valve::new(
            Kind::NormallyOpen,
            SolenoidParams::default(),
            SeatParams::inlet(),
        );
        let a = v.advance(0.0, 0.01, 1e6, 1e-5);
        let want = crate::hydraulics::orifice::seat_area(
            &SeatParams::inlet(),
            SolenoidParams::default().stroke_m,
        );
        assert!((a - want).abs() <= 1e-12 * want, "{a} vs {want}");
    }
}
