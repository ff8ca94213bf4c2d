//! Wheel-cylinder pressure control (paper §3.4, eqs. 31–32).
//!
//! Per wheel a PID on the pressure error e = p_target − p_measured (MPa)
//! gives a command u in [−1, 1]: u > 0 builds (the inlet valve opens for a
//! fraction of each PWM period), u < 0 dumps (the outlet valve opens), a small
//! |u| holds (inlet closed, outlet closed). The valve's switching delay t_d
//! (the time from a drive edge until the armature starts to move) is added
//! to every opening: the drive is switched for t_d + |u| (T − t_d) of the PWM
//! period T, so that the time the valve is actually open grows from zero in
//! proportion to |u| (valve-delay compensation; model-notes.md writes it as
//! D = D_min + (1 − D_min)|u| with D_min = t_d / T). The integrator
//! stops while the command is saturated in the direction of the error
//! (anti-windup), and the derivative acts on the filtered measurement.
//!
//! Control laws only: no bit-packing, no time source; `dt` is a parameter.

/// Gains and limits of the pressure controller (model-notes.md, "PID"; all proposed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PressureControlParams {
    /// Proportional gain, 1/MPa. Proposed (model-notes.md: ≈ 0.2).
    pub kp_per_mpa: f64,
    /// Integral gain, 1/(MPa·s). Proposed (≈ 1.5).
    pub ki_per_mpa_s: f64,
    /// Derivative gain, s/MPa. Proposed (0…0.004).
    pub kd_s_per_mpa: f64,
    /// Feedforward of the target's rate of change, s/MPa: the command that
    /// opens the inlet just enough to follow a ramp. Proposed: about the
    /// inverse of the front wheel's pressure-rise rate with the inlet fully
    /// open (≈ 400 MPa/s with 11 MPa supply).
    pub kff_s_per_mpa: f64,
    /// How far ahead the controller aims along the target's slope, s.
    /// Proposed: the latency of the loop over CAN (target every 10 ms,
    /// sensor every 5 ms, PWM latched per 11 ms period) is 10–20 ms; aiming
    /// that far ahead cancels the lag a ramp would otherwise show.
    pub target_lead_s: f64,
    /// Time constant of the derivative's filter, s. Proposed (2–5 ms).
    pub derivative_filter_s: f64,
    /// |u| below which the valves hold, 1. Proposed.
    pub hold_band: f64,
    /// |error| below which the valves hold and the integrator rests, MPa.
    /// Proposed: half of the smallest pressure step one valve pulse makes
    /// (≈ 0.1 MPa front), so that a held pressure does not start a limit cycle.
    pub error_band_mpa: f64,
    /// Switching delay of the valves, added to every opening, s. Proposed:
    /// the plant's valves start to move 0.7–0.8 ms after a drive edge (with
    /// the 48 V clamp), i.e. D_min = 0.07 at 90 Hz (model-notes.md: ≈ 0.2).
    pub valve_delay_s: f64,
    /// PWM frequency of the valve drivers, Hz. Table 2 (90 Hz).
    pub pwm_hz: f64,
    /// Target below which the wheel is dumped completely, MPa. Proposed.
    pub release_below_mpa: f64,
    /// Gains of the rear wheels relative to the front, 1. Proposed: the rear
    /// caliper takes 0.4 × the front's volume per MPa (model-notes.md), so the
    /// same valve opening moves its pressure 2.5 × as far.
    pub rear_gain_scale: f64,
}

impl PressureControlParams {
    /// The same controller with every gain scaled by `k`.
    pub fn scaled(&self, k: f64) -> PressureControlParams {
        PressureControlParams {
            kp_per_mpa: self.kp_per_mpa * k,
            ki_per_mpa_s: self.ki_per_mpa_s * k,
            kd_s_per_mpa: self.kd_s_per_mpa * k,
            kff_s_per_mpa: self.kff_s_per_mpa * k,
            ..*self
        }
    }
}

impl Default for PressureControlParams {
    fn default() -> Self {
        PressureControlParams {
            kp_per_mpa: 0.2,
            ki_per_mpa_s: 1.5,
            kd_s_per_mpa: 0.002,
            kff_s_per_mpa: 0.0025,
            target_lead_s: 0.01,
            derivative_filter_s: 0.003,
            hold_band: 0.03,
            error_band_mpa: 0.05,
            valve_delay_s: 0.75e-3,
            pwm_hz: 90.0,
            release_below_mpa: 0.05,
            rear_gain_scale: 0.4,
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

/// One wheel's PID.
#[derive(Clone, Copy, Debug, Default)]
pub struct PressureController {
    integral: f64,
    last_target: Option<f64>,
    filtered: Option<f64>,
    last_filtered: f64,
    last_u: f64,
}

impl PressureController {
    /// Forget the integrator and the derivative's history.
    pub fn reset(&mut self) {
        *self = PressureController::default();
    }

    /// The last command u in [−1, 1].
    pub fn command(&self) -> f64 {
        self.last_u
    }

    /// One control step of `dt` seconds.
    pub fn update(
        &mut self,
        p: &PressureControlParams,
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
            self.last_u = -1.0;
            return ValveDuty {
                inlet: 1.0,
                outlet: 1.0,
            };
        }
        let target_rate = self.last_target.map_or(0.0, |t| (target_mpa - t) / dt);
        self.last_target = Some(target_mpa);
        let e = target_mpa + target_rate * p.target_lead_s - measured_mpa;
        let a = if p.derivative_filter_s > 0.0 {
            dt / (dt + p.derivative_filter_s)
        } else {
            1.0
        };
        let f = match self.filtered {
            None => measured_mpa,
            Some(prev) => prev + a * (measured_mpa - prev),
        };
        let d_meas = if self.filtered.is_some() {
            (f - self.last_filtered) / dt
        } else {
            0.0
        };
        self.filtered = Some(f);
        self.last_filtered = f;
        let ff = p.kff_s_per_mpa * target_rate;
        if e.abs() < p.error_band_mpa && target_rate.abs() * p.target_lead_s < p.error_band_mpa {
            self.last_u = 0.0;
            return ValveDuty::HOLD;
        }
        let unsat =
            ff + p.kp_per_mpa * e + p.ki_per_mpa_s * self.integral - p.kd_s_per_mpa * d_meas;
        // Anti-windup: integrate only when that does not push a saturated command further.
        let saturated_same_way = (unsat >= 1.0 && e > 0.0) || (unsat <= -1.0 && e < 0.0);
        if !saturated_same_way {
            self.integral += e * dt;
        }
        let u = (ff + p.kp_per_mpa * e + p.ki_per_mpa_s * self.integral - p.kd_s_per_mpa * d_meas)
            .clamp(-1.0, 1.0);
        self.last_u = u;
        duty_for(p, u)
    }
}

/// Valve duties for a command u.
pub fn duty_for(p: &PressureControlParams, u: f64) -> ValveDuty {
    if u.abs() <= p.hold_band {
        return ValveDuty::HOLD;
    }
    let period = 1.0 / p.pwm_hz.max(1.0);
    let d_min = (p.valve_delay_s / period).clamp(0.0, 1.0);
    let open = (d_min + (1.0 - d_min) * u.abs()).min(1.0);
    if u > 0.0 {
        ValveDuty {
            inlet: 1.0 - open,
            outlet: 0.0,
        }
    } else {
        ValveDuty {
            inlet: 1.0,
            outlet: open,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn signs_and_hold() {
        let p = PressureControlParams::default();
        let mut c = PressureController::default();
        let build = c.update(&p, 5.0, 0.0, 0.005);
        assert!(build.inlet < 1.0 && build.outlet == 0.0, "{build:?}");
        let mut c = PressureController::default();
        let dump = c.update(&p, 1.0, 5.0, 0.005);
        assert!(dump.inlet == 1.0 && dump.outlet > 0.0, "{dump:?}");
        let mut c = PressureController::default();
        assert_eq!(c.update(&p, 3.0, 3.0, 0.005), ValveDuty::HOLD);
        assert_eq!(
            c.update(&p, 0.0, 3.0, 0.005),
            ValveDuty {
                inlet: 1.0,
                outlet: 1.0
            },
            "zero target: release"
        );
    }

    #[test]
    fn small_commands_still_open_longer_than_the_valve_delay() {
        let p = PressureControlParams::default();
        let d = duty_for(&p, 0.05);
        // The drive is switched for at least the valve delay.
        assert!((1.0 - d.inlet) / p.pwm_hz >= p.valve_delay_s);
    }

    #[test]
    fn integrator_does_not_wind_up_while_saturated() {
        let p = PressureControlParams::default();
        let mut c = PressureController::default();
        // 10 s of a large, unreachable error.
        for _ in 0..2000 {
            c.update(&p, 10.0, 0.0, 0.005);
        }
        // Once the error reverses, the command follows within a few steps.
        let mut steps = 0;
        while c.update(&p, 1.0, 3.0, 0.005).outlet == 0.0 {
            steps += 1;
            assert!(steps < 40, "wound up");
        }
    }

    #[test]
    fn non_finite_inputs_hold() {
        let p = PressureControlParams::default();
        let mut c = PressureController::default();
        assert_eq!(c.update(&p, f64::NAN, 1.0, 0.005), ValveDuty::HOLD);
        assert_eq!(c.update(&p, 1.0, f64::INFINITY, 0.005), ValveDuty::HOLD);
    }
}
