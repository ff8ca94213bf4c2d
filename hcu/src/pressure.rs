//! Wheel-cylinder pressure control (paper §3.4, eqs. 31–32).
//!
//! Per wheel a PI on the pressure error e = p_aim − p_measured (MPa), with
//! the target's rate as feedforward, says how far the pressure should move
//! in the coming PWM period: Δp = ṗ_target T + k_p e + k_i ∫e dt. The valve
//! drive that moves it that far comes from the HCU's calibration of the
//! unit it drives ([`ValveModel`]): the caliper's pressure–volume curve turns
//! Δp into a volume, the orifice law at the present pressure difference
//! (supply − wheel to build, wheel − return to dump) into the time the valve
//! must be fully open, and the valve's pulse map (equivalent open time by
//! the length of the drive pulse, which holds the switching delays: an
//! inlet not driven for less than 0.75 ms does not open at all) into the
//! pulse. That inverse is the valve-delay compensation; it also schedules
//! the loop's gain over the operating range, where a fixed-gain PID on a
//! duty would see the caliper's
//! compliance change twentyfold between 0.1 and 8 MPa and the flow with
//! √Δp.
//!
//! The inlet's smallest reliable pulse is about 1.1 ms fully open (0.25–0.3
//! MPa in a front caliper, 0.5–0.6 in a rear one), more than a 1 Hz 0–5 MPa
//! sine asks for per 11.1 ms period. A build below it is made as that pulse,
//! once, when the whole error asks for enough of it, and the next such pulse
//! waits until the measurement can show the first: the pressure climbs in
//! steps of the valve's smallest opening instead of in runs of pulses that
//! overshoot. On a held target any error past the band gets the pulse and the
//! outlet, whose pulses can be far smaller, trims what it overshoots.
//!
//! The integrator stops while the pulse is saturated in the direction of
//! the error (anti-windup). Control laws only: no bit-packing, no time
//! source; `dt` is a parameter.

/// The HCU's calibration of the hydraulic unit it drives: what the
/// model-based valve-delay compensation inverts. Proposed: each value is the
/// bench measurement of the unit (here: the plant's model of it, checked
/// equal by `tests/tests/calibration.rs`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ValveModel {
    /// Front caliper and hose: pressure MPa → volume cm³ (model-notes.md, "Caliper p–V, front").
    pub front_pv_mpa_cm3: [(f64, f64); 9],
    /// Rear caliper volume relative to the front's, 1 (model-notes.md: 0.4).
    pub rear_pv_scale: f64,
    /// The hose's compliance, the same front and rear, cm³/MPa (eq. 28:
    /// V_hose / β_eff, 2 cm³ of hose with fluid 1.5 GPa and hose 0.2 GPa in
    /// series, model-notes.md; 17 % of a front caliper's at 8 MPa).
    pub hose_cm3_per_mpa: f64,
    /// Supply pressure behind the inlet valves while the pump runs, MPa
    /// (Table 2's regulating valve, 11 MPa).
    pub supply_mpa: f64,
    /// Pressure behind the outlet valves (low-pressure accumulator), MPa.
    /// Proposed: the accumulator's spring at about a third of its stroke.
    pub return_mpa: f64,
    /// Inlet flow fully open at 1 MPa across it, cm³/s (eq. 9 turbulent:
    /// C_q A √(2 Δp / ρ), C_q 0.7, 0.7 mm seat, ρ 1050 kg/m³).
    pub inlet_flow_cm3_s_at_1mpa: f64,
    /// Outlet flow fully open at 1 MPa across it, cm³/s (the same with its 0.5 mm seat).
    pub outlet_flow_cm3_s_at_1mpa: f64,
    /// Inlet pulse map: time not driven in one period, ms → equivalent
    /// fully-open time, ms, at 6 MPa across the valve (plant/examples/pulse_map.rs).
    /// Increasing in both; beyond the last point, open time grows with the pulse.
    pub inlet_pulse_ms: [(f64, f64); 7],
    /// Outlet pulse map: time driven in one period, ms → equivalent
    /// fully-open time, ms, at 1 MPa across the valve (the map's overshoot
    /// near 1.45 ms is left out so that it can be inverted).
    pub outlet_pulse_ms: [(f64, f64); 7],
}

impl Default for ValveModel {
    fn default() -> Self {
        ValveModel {
            front_pv_mpa_cm3: [
                (0.0, 0.0),
                (0.2, 0.30),
                (0.5, 0.42),
                (1.0, 0.50),
                (2.0, 0.62),
                (4.0, 0.80),
                (6.0, 0.95),
                (8.0, 1.08),
                (10.0, 1.20),
            ],
            rear_pv_scale: 0.4,
            hose_cm3_per_mpa: 0.01133,
            supply_mpa: 11.0,
            return_mpa: 0.1,
            inlet_flow_cm3_s_at_1mpa: 11.76,
            outlet_flow_cm3_s_at_1mpa: 6.0,
            inlet_pulse_ms: [
                (0.75, 0.0),
                (0.80, 0.13),
                (0.825, 0.55),
                (0.85, 1.11),
                (0.90, 1.37),
                (1.00, 1.43),
                (1.25, 1.62),
            ],
            outlet_pulse_ms: [
                (0.95, 0.0),
                (1.05, 0.05),
                (1.15, 0.17),
                (1.25, 0.44),
                (1.35, 0.98),
                (1.45, 1.37),
                (2.05, 1.65),
            ],
        }
    }
}

impl ValveModel {
    /// Caliper and hose volume at `p_mpa`, cm³ (the caliper linear between
    /// the table's points, the last slope beyond them; the plant's curve is a
    /// monotone cubic through the same points).
    pub fn volume_cm3(&self, front: bool, p_mpa: f64) -> f64 {
        let t = &self.front_pv_mpa_cm3;
        let p = p_mpa.max(0.0);
        let k = t
            .windows(2)
            .position(|w| p <= w[1].0)
            .unwrap_or(t.len() - 2);
        let (a, b) = (t[k], t[k + 1]);
        let v = a.1 + (b.1 - a.1) * (p - a.0) / (b.0 - a.0);
        let scale = if front { 1.0 } else { self.rear_pv_scale };
        v * scale + self.hose_cm3_per_mpa * p
    }

    /// The pulse (ms) that gives the equivalent open time `open_ms` on `map`.
    fn pulse_for(map: &[(f64, f64); 7], open_ms: f64) -> f64 {
        let last = map[map.len() - 1];
        if open_ms >= last.1 {
            return last.0 + (open_ms - last.1);
        }
        let k = map.windows(2).position(|w| open_ms <= w[1].1).unwrap_or(0);
        let (a, b) = (map[k], map[k + 1]);
        a.0 + (b.0 - a.0) * ((open_ms - a.1) / (b.1 - a.1)).clamp(0.0, 1.0)
    }

    /// Inlet: the time not driven (ms) for an equivalent open time (ms).
    pub fn inlet_pulse_for(&self, open_ms: f64) -> f64 {
        Self::pulse_for(&self.inlet_pulse_ms, open_ms)
    }

    /// Outlet: the time driven (ms) for an equivalent open time (ms).
    pub fn outlet_pulse_for(&self, open_ms: f64) -> f64 {
        Self::pulse_for(&self.outlet_pulse_ms, open_ms)
    }

    /// The inlet's smallest reliable opening: the open time at the map's
    /// first point past its steep rise (the fourth), ms.
    pub fn inlet_min_open_ms(&self) -> f64 {
        self.inlet_pulse_ms[3].1
    }
}

/// Gains and limits of the pressure controller (model-notes.md, "PID"; all proposed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PressureControlParams {
    /// Time constant with which the error is closed, s: each PWM period
    /// asks for e T / τ. Proposed: 28 ms, i.e. 0.4 of the error per period
    /// at 90 Hz. The loop over CAN sees a pulse one to two periods later
    /// (target every 10 ms, sensors every 5 ms, PWM latched per period), and
    /// x_{k+1} = x_k − k x_{k−2} is stable for k < 0.62; on the §3.6 bench
    /// 18 ms (0.62 per period) ends a 3 MPa hold in a 0.8 MPa limit cycle,
    /// 22 and 28 ms track the sine within 0.01 MPa of each other. The
    /// latency is mostly fixed in time, so the gain per period follows the
    /// period.
    pub error_time_constant_s: f64,
    /// Upper limit of the fraction of the error asked for per period, 1.
    /// Proposed: 0.8, at slow PWM (30 Hz) where the loop's latency is about
    /// one period (x_{k+1} = x_k − k x_{k−1} is stable for k < 1).
    pub max_error_fraction: f64,
    /// Integral gain, 1/s: pressure change per period per MPa·s of error.
    /// Proposed: 2/s, slow beside the proportional part (0.4 per period);
    /// on the bench it changes nothing measurable (rig/examples/gain_study.rs),
    /// it is there for a unit that differs from the calibration.
    pub ki_per_s: f64,
    /// How far ahead the controller aims along the target's slope, s.
    /// Proposed: the loop's latency, 10–20 ms (see `error_time_constant_s`).
    pub target_lead_s: f64,
    /// How long the target's last rate of change is assumed while the
    /// target does not change, s. Proposed: 1.5 × the period of the frame
    /// that carries the target (VCU_BrakeCmd, 10 ms), so that one frame
    /// without a change is not read as a stop and a target that stays put
    /// is read as one within two periods.
    pub target_rate_hold_s: f64,
    /// |error| below which the valves hold and the integrator rests, MPa.
    /// Proposed: a fifth of the smallest pressure step one inlet pulse
    /// makes (≈ 0.25 MPa front), so that a held pressure does not start a
    /// limit cycle.
    pub error_band_mpa: f64,
    /// A build below the inlet's smallest opening is made (as that smallest
    /// pulse) when the whole error asks for at least this fraction of it, 1.
    /// Proposed: 0.4, a little below rounding (0.5) because the target
    /// keeps moving while the pulse is on its way.
    pub min_build_fraction: f64,
    /// For how much of a PWM period a smallest inlet pulse is commanded, 1.
    /// Proposed: 0.9. The valve drive latches a new duty at each period's
    /// start, at a phase the HCU does not know; a command held for 0.9 of a
    /// period (two 5 ms steps at 90 Hz) is taken by one period start or, one
    /// time in ten, none, and never by two.
    pub small_pulse_hold_periods: f64,
    /// Time after starting a smallest pulse before the next may start, in
    /// PWM periods. Proposed: 1.5, the loop's latency (see
    /// `error_time_constant_s`), by when the measurement shows the pulse
    /// (bench: 2 periods track worse by 0.01–0.04 MPa).
    pub small_pulse_wait_periods: f64,
    /// The same wait's lower limit, s. Proposed: 15 ms, three 5 ms sensor
    /// frames: at fast PWM (150 Hz) 1.5 periods are over before the
    /// measurement can show the pulse.
    pub small_pulse_wait_min_s: f64,
    /// PWM frequency of the valve drivers, Hz. Table 2 (90 Hz).
    pub pwm_hz: f64,
    /// Target below which the wheel is dumped completely, MPa. Proposed.
    pub release_below_mpa: f64,
    /// The HCU's calibration of the unit.
    pub model: ValveModel,
}

impl PressureControlParams {
    /// The fraction of the error asked for per PWM period, 1.
    pub fn error_fraction(&self) -> f64 {
        let period = 1.0 / self.pwm_hz.max(1.0);
        (period / self.error_time_constant_s).min(self.max_error_fraction)
    }
}

impl Default for PressureControlParams {
    fn default() -> Self {
        PressureControlParams {
            error_time_constant_s: 0.028,
            max_error_fraction: 0.8,
            ki_per_s: 2.0,
            target_lead_s: 0.01,
            target_rate_hold_s: 0.015,
            error_band_mpa: 0.05,
            min_build_fraction: 0.4,
            small_pulse_hold_periods: 0.9,
            small_pulse_wait_periods: 1.5,
            small_pulse_wait_min_s: 0.015,
            pwm_hz: 90.0,
            release_below_mpa: 0.05,
            model: ValveModel::default(),
        }
    }
}

/// Energised fractions of a wheel's two valves for one PWM period.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ValveDuty {
    /// Inlet valve (normally open) energised fraction: 1 = closed all period.
    pub inlet: f64,
    /// Outlet valve (normally closed) energised fraction: 1 = open all period.
    pub outlet: f64,
}

impl ValveDuty {
    /// Neither valve driven: inlet open, outlet closed (the master cylinder's path).
    pub const DEENERGISED: ValveDuty = ValveDuty {
        inlet: 0.0,
        outlet: 0.0,
    };
    /// Both closed: the pressure is held.
    pub const HOLD: ValveDuty = ValveDuty {
        inlet: 1.0,
        outlet: 0.0,
    };
}

/// One wheel's controller.
#[derive(Clone, Copy, Debug, Default)]
pub struct PressureController {
    integral: f64,
    last_target: Option<f64>,
    /// Time since the target last changed, s.
    since_change_s: f64,
    /// The target's rate of change at its last change, MPa/s.
    target_rate: f64,
    /// Control steps for which the inlet's smallest pulse is still commanded.
    small_pulse_steps: u32,
    /// Time until the next smallest pulse may be started, s.
    small_pulse_wait_s: f64,
}

impl PressureController {
    /// Forget the integrator and the target's history.
    pub fn reset(&mut self) {
        *self = PressureController::default();
    }

    /// The target's rate of change, MPa/s. The target arrives in frames
    /// of its own period (VCU_BrakeCmd every 10 ms) while the controller
    /// steps every 5 ms: a difference per step would read a ramp as
    /// alternately twice its slope and flat (and the PWM, latched once per
    /// 11 ms period, would take the one or the other in runs of four
    /// periods). The rate is the change over the time since the target last
    /// changed, held between changes, and zero once the target has not
    /// changed for `target_rate_hold_s`.
    fn target_rate(&mut self, p: &PressureControlParams, target_mpa: f64, dt: f64) -> f64 {
        self.since_change_s += dt;
        match self.last_target {
            None => {
                self.last_target = Some(target_mpa);
                self.since_change_s = 0.0;
                self.target_rate = 0.0;
            }
            Some(t) if t != target_mpa => {
                self.target_rate = (target_mpa - t) / self.since_change_s;
                self.last_target = Some(target_mpa);
                self.since_change_s = 0.0;
            }
            Some(_) if self.since_change_s > p.target_rate_hold_s => self.target_rate = 0.0,
            Some(_) => {}
        }
        self.target_rate
    }

    /// One control step of `dt` seconds for a front (`front`) or rear wheel.
    pub fn update(
        &mut self,
        p: &PressureControlParams,
        front: bool,
        target_mpa: f64,
        measured_mpa: f64,
        dt: f64,
    ) -> ValveDuty {
        if !(target_mpa.is_finite() && measured_mpa.is_finite() && dt > 0.0) {
            self.reset();
            return ValveDuty::HOLD;
        }
        if target_mpa < p.release_below_mpa {
            self.reset();
            return ValveDuty {
                inlet: 1.0,
                outlet: 1.0,
            };
        }
        let rate = self.target_rate(p, target_mpa, dt);
        let e = target_mpa + rate * p.target_lead_s - measured_mpa;
        self.small_pulse_wait_s -= dt;
        if e.abs() < p.error_band_mpa && rate.abs() * p.target_lead_s < p.error_band_mpa {
            // There: a smallest pulse still being commanded is not needed any more.
            self.small_pulse_steps = 0;
            return ValveDuty::HOLD;
        }
        let period = 1.0 / p.pwm_hz.max(1.0);
        let dp = rate * period + p.error_fraction() * e + p.ki_per_s * self.integral * period;
        let (mut duty, saturated) = duty_for(p, front, measured_mpa, dp);
        if duty == ValveDuty::HOLD && dp > 0.0 {
            // A build below the inlet's smallest pulse: pulse once when the whole
            // error asks for at least `min_build_fraction` of it, then wait until the
            // measurement can show it.
            let m = &p.model;
            let small = m.inlet_min_open_ms();
            // On a held target any error past the band is worth the pulse: the outlet,
            // whose pulses can be far smaller, trims what it overshoots.
            let wanted = if rate == 0.0 {
                e >= p.error_band_mpa
            } else {
                open_ms_for(m, front, measured_mpa, e) >= p.min_build_fraction * small
            };
            let start = self.small_pulse_steps == 0 && self.small_pulse_wait_s <= 0.0 && wanted;
            if start {
                self.small_pulse_steps = ((p.small_pulse_hold_periods * period / dt) as u32).max(1);
                self.small_pulse_wait_s =
                    (p.small_pulse_wait_periods * period).max(p.small_pulse_wait_min_s);
            }
            if self.small_pulse_steps > 0 {
                self.small_pulse_steps -= 1;
                duty = ValveDuty {
                    inlet: 1.0 - m.inlet_pulse_for(small) * p.pwm_hz.max(1.0) * 1e-3,
                    outlet: 0.0,
                };
            }
        } else {
            self.small_pulse_steps = 0;
        }
        // Anti-windup: integrate only when that does not push a saturated pulse further.
        if !(saturated && dp * e > 0.0) {
            self.integral += e * dt;
        }
        duty
    }
}

/// The inlet's equivalent open time that builds a wheel at `measured_mpa` by `dp_mpa`, ms.
fn open_ms_for(m: &ValveModel, front: bool, measured_mpa: f64, dp_mpa: f64) -> f64 {
    let dv = m.volume_cm3(front, measured_mpa + dp_mpa) - m.volume_cm3(front, measured_mpa);
    let across = (m.supply_mpa - measured_mpa).max(0.1);
    1e3 * dv / (m.inlet_flow_cm3_s_at_1mpa * across.sqrt())
}

/// Valve duties that move a wheel at `measured_mpa` by `dp_mpa` in one PWM
/// period, and whether the pulse is at its limit (the whole period).
pub fn duty_for(
    p: &PressureControlParams,
    front: bool,
    measured_mpa: f64,
    dp_mpa: f64,
) -> (ValveDuty, bool) {
    let m = &p.model;
    let period_ms = 1e3 / p.pwm_hz.max(1.0);
    let dv = m.volume_cm3(front, measured_mpa + dp_mpa) - m.volume_cm3(front, measured_mpa);
    if dv > 0.0 {
        let open_ms = open_ms_for(m, front, measured_mpa, dp_mpa);
        if open_ms < m.inlet_min_open_ms() {
            return (ValveDuty::HOLD, false);
        }
        let pulse = m.inlet_pulse_for(open_ms);
        let saturated = pulse >= period_ms;
        (
            ValveDuty {
                inlet: 1.0 - (pulse / period_ms).min(1.0),
                outlet: 0.0,
            },
            saturated,
        )
    } else if dv < 0.0 {
        let across = (measured_mpa - m.return_mpa).max(0.05);
        let open_ms = 1e3 * -dv / (m.outlet_flow_cm3_s_at_1mpa * across.sqrt());
        let pulse = m.outlet_pulse_for(open_ms);
        let saturated = pulse >= period_ms;
        (
            ValveDuty {
                inlet: 1.0,
                outlet: (pulse / period_ms).min(1.0),
            },
            saturated,
        )
    } else {
        (ValveDuty::HOLD, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.005;

    #[test]
    fn signs_and_hold() {
        let p = PressureControlParams::default();
        let mut c = PressureController::default();
        let build = c.update(&p, true, 5.0, 0.0, DT);
        assert!(build.inlet < 1.0 && build.outlet == 0.0, "{build:?}");
        let mut c = PressureController::default();
        let dump = c.update(&p, true, 1.0, 5.0, DT);
        assert!(dump.inlet == 1.0 && dump.outlet > 0.0, "{dump:?}");
        let mut c = PressureController::default();
        assert_eq!(c.update(&p, true, 3.0, 3.0, DT), ValveDuty::HOLD);
        assert_eq!(
            c.update(&p, true, 0.0, 3.0, DT),
            ValveDuty {
                inlet: 1.0,
                outlet: 1.0
            },
            "zero target: release"
        );
    }

    #[test]
    fn the_pulse_maps_invert_their_tables() {
        let m = ValveModel::default();
        for w in m
            .inlet_pulse_ms
            .windows(2)
            .chain(m.outlet_pulse_ms.windows(2))
        {
            assert!(w[1].0 > w[0].0 && w[1].1 > w[0].1, "not increasing: {w:?}");
        }
        for &(pulse, open) in &m.inlet_pulse_ms[1..] {
            assert!((m.inlet_pulse_for(open) - pulse).abs() < 1e-12);
        }
        for &(pulse, open) in &m.outlet_pulse_ms[1..] {
            assert!((m.outlet_pulse_for(open) - pulse).abs() < 1e-12);
        }
        // Beyond the table the valve is open for the pulse plus its last offset.
        assert!((m.inlet_pulse_for(3.62) - 3.25).abs() < 1e-12);
    }

    #[test]
    fn a_build_is_at_least_the_inlets_smallest_opening() {
        let p = PressureControlParams::default();
        let period_ms = 1e3 / p.pwm_hz;
        for dp in [0.2, 0.5, 1.0] {
            let (d, _) = duty_for(&p, true, 2.0, dp);
            if d != ValveDuty::HOLD {
                // Not driven for longer than the steep part of the map (0.85 ms):
                // shorter pulses open the valve by chance.
                assert!((1.0 - d.inlet) * period_ms >= 0.85 - 1e-9, "dp {dp}: {d:?}");
            }
        }
        // A build of 0.02 MPa holds (it is far below the smallest opening).
        assert_eq!(duty_for(&p, true, 2.0, 0.02).0, ValveDuty::HOLD);
    }

    #[test]
    fn the_pulse_follows_the_operating_point() {
        let p = PressureControlParams::default();
        // The same dump at low pressure needs a longer outlet pulse: the caliper
        // is softer there and the flow smaller (√Δp).
        let low = duty_for(&p, true, 0.6, -0.2).0.outlet;
        let high = duty_for(&p, true, 6.0, -0.2).0.outlet;
        assert!(low > high, "{low} vs {high}");
        // The rear caliper takes 0.4 x the front's volume: a shorter inlet pulse.
        let front = 1.0 - duty_for(&p, true, 2.0, 1.5).0.inlet;
        let rear = 1.0 - duty_for(&p, false, 2.0, 1.5).0.inlet;
        assert!(rear < front, "{rear} vs {front}");
        // Close to the supply pressure the inlet must stay open longer.
        let near = 1.0 - duty_for(&p, true, 9.0, 0.8).0.inlet;
        let far = 1.0 - duty_for(&p, true, 4.0, 0.8).0.inlet;
        assert!(near > far, "{near} vs {far}");
    }

    #[test]
    fn a_ramp_in_10_ms_frames_gives_one_command_per_frame_not_two() {
        // The target steps every 10 ms (VCU_BrakeCmd) along a 10 MPa/s ramp, the
        // controller runs every 5 ms: both steps of one frame must ask for the same
        // rate (not alternately 20 MPa/s and flat).
        let p = PressureControlParams::default();
        let mut c = PressureController::default();
        for k in 0..40 {
            let target = 1.0 + 0.1 * (k / 2) as f64;
            c.update(&p, true, target, target - 0.5, DT);
            if k >= 4 {
                assert!(
                    (c.target_rate - 10.0).abs() < 1e-9,
                    "step {k}: {}",
                    c.target_rate
                );
            }
        }
        // A target that stays put is read as one once it has not changed for
        // `target_rate_hold_s` (15 ms: the change and four steps).
        for _ in 0..5 {
            c.update(&p, true, 5.0, 4.0, DT);
        }
        assert_eq!(c.target_rate, 0.0);
    }

    #[test]
    fn a_small_build_is_one_smallest_pulse_then_a_wait() {
        let p = PressureControlParams::default();
        let mut c = PressureController::default();
        // A held target 0.2 MPa above a front wheel at 3 MPa (the measurement does
        // not move): below the smallest opening per period, above 0.4 of it.
        let pulses: Vec<bool> = (0..12)
            .map(|_| c.update(&p, true, 3.2, 3.0, DT).inlet < 1.0)
            .collect();
        // 0.9 of the 11.1 ms period = two 5 ms steps, then 1.5 periods (16.7 ms) of
        // waiting: pulses in steps 0-1, 4-5, 8-9 (the wait counts from the start).
        let expect = [
            true, true, false, false, true, true, false, false, true, true, false, false,
        ];
        assert_eq!(pulses, expect);
    }

    #[test]
    fn a_smallest_pulse_ends_once_the_wheel_is_there_and_the_wait_still_counts() {
        let p = PressureControlParams::default();
        let mut c = PressureController::default();
        assert!(c.update(&p, true, 3.2, 3.0, DT).inlet < 1.0, "pulse starts");
        // The wheel is at its target: hold, and the pulse's second step is dropped.
        assert_eq!(c.update(&p, true, 3.2, 3.2, DT), ValveDuty::HOLD);
        // Short again before the wait (1.5 periods, 16.7 ms) is over: still no pulse.
        assert_eq!(c.update(&p, true, 3.2, 3.0, DT), ValveDuty::HOLD);
        assert_eq!(c.update(&p, true, 3.2, 3.0, DT), ValveDuty::HOLD);
        // 20 ms after the start: the next pulse.
        assert!(c.update(&p, true, 3.2, 3.0, DT).inlet < 1.0);
    }

    #[test]
    fn integrator_does_not_wind_up_while_saturated() {
        let p = PressureControlParams::default();
        let mut c = PressureController::default();
        // 10 s of a large, unreachable error.
        for _ in 0..2000 {
            c.update(&p, true, 10.0, 0.0, DT);
        }
        // Once the error reverses, the command follows within a few steps.
        let mut steps = 0;
        while c.update(&p, true, 1.0, 3.0, DT).outlet == 0.0 {
            steps += 1;
            assert!(steps < 40, "wound up");
        }
    }

    #[test]
    fn non_finite_inputs_hold() {
        let p = PressureControlParams::default();
        let mut c = PressureController::default();
        assert_eq!(c.update(&p, true, f64::NAN, 1.0, DT), ValveDuty::HOLD);
        assert_eq!(c.update(&p, true, 1.0, f64::INFINITY, DT), ValveDuty::HOLD);
    }
}
