//! Torque limits of the two motors (paper Table 1, model-notes.md).
//!
//! Regenerative (braking) torque is limited by the motor (constant torque
//! up to base speed, then constant power), by the battery (charge allowed,
//! charging power limit) and faded out at low vehicle speed. Control laws
//! only: values in, limits out.

/// Calibration of the MCU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct McuParams {
    /// Front motor peak torque, N·m. Proposed (130–135, model-notes.md).
    pub front_peak_torque_nm: f64,
    /// Front motor peak power, W. Table 1 (28 kW).
    pub front_peak_power_w: f64,
    /// Rear motor peak torque, N·m. Proposed.
    pub rear_peak_torque_nm: f64,
    /// Rear motor peak power, W. Table 1 (27 kW).
    pub rear_peak_power_w: f64,
    /// Vehicle speed below which no regeneration is offered, km/h. Proposed (5, model-notes.md).
    pub fade_end_kmh: f64,
    /// Vehicle speed below which regeneration fades linearly, km/h. Proposed (20, model-notes.md; paper §5.1).
    pub fade_start_kmh: f64,
    /// Electrical/mechanical efficiency assumed for the battery limit, generating, 1. Proposed (0.85–0.88).
    pub generating_efficiency: f64,
    /// Rate at which torque ramps to zero when the VCU's command is lost, N·m/s. Proposed.
    pub loss_ramp_nm_per_s: f64,
}

impl Default for McuParams {
    fn default() -> Self {
        McuParams {
            front_peak_torque_nm: 130.0,
            front_peak_power_w: 28_000.0,
            rear_peak_torque_nm: 135.0,
            rear_peak_power_w: 27_000.0,
            fade_end_kmh: 5.0,
            fade_start_kmh: 20.0,
            generating_efficiency: 0.87,
            loss_ramp_nm_per_s: 500.0,
        }
    }
}

use runtime::params::Range;

// `[params.mcu]` in a scenario file.
runtime::section! {
    McuParams {
        front_peak_torque_nm => front_peak_torque_nm: "N·m", "proposed (130)", Range::POSITIVE;
        front_peak_power_w => front_peak_power_w: "W", "Table 1 (28 kW)", Range::POSITIVE;
        rear_peak_torque_nm => rear_peak_torque_nm: "N·m", "proposed (135)", Range::POSITIVE;
        rear_peak_power_w => rear_peak_power_w: "W", "Table 1 (27 kW)", Range::POSITIVE;
        fade_end_kmh => fade_end_kmh: "km/h", "proposed (5)", Range::NON_NEGATIVE;
        fade_start_kmh => fade_start_kmh: "km/h", "proposed (20), §5.1", Range::NON_NEGATIVE;
        generating_efficiency => generating_efficiency: "1", "proposed (0.87)", Range::FRACTION;
        loss_ramp_nm_per_s => loss_ramp_nm_per_s: "N·m/s", "proposed (500)", Range::POSITIVE;
    }
}

impl McuParams {
    /// The MCU's calibration from a scenario file's `[params.mcu]`. Errors name
    /// the file, the line and the field.
    pub fn from_scenario(
        doc: &runtime::toml_read::Doc<'_>,
    ) -> Result<McuParams, runtime::params::ParamError> {
        runtime::params::scenario_calibration(doc, "mcu", McuParams::default(), &[], |p| p.check())
    }

    /// Checks across fields.
    pub fn check(&self) -> Result<(), String> {
        if self.fade_end_kmh > self.fade_start_kmh {
            return Err("fade_end_kmh must not be above fade_start_kmh".into());
        }
        Ok(())
    }
}

/// What limits the regenerative torque most (the DBC's `RegenLimitReason`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Limit {
    /// Nothing below the motor's peak torque.
    None,
    /// Peak torque.
    MotorTorque,
    /// Peak power above base speed.
    MotorPower,
    /// Battery: charge not allowed or charging power limit.
    Battery,
    /// Low vehicle speed (fade).
    LowSpeed,
}

/// Regenerative torque available now, magnitudes (front, rear), N·m.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Available {
    /// Front motor.
    pub front_nm: f64,
    /// Rear motor.
    pub rear_nm: f64,
    /// What limits them most.
    pub limit: Limit,
}

/// Fade factor k(v) = clamp((v − v_end) / (v_start − v_end), 0, 1).
pub fn fade(p: &McuParams, speed_kmh: f64) -> f64 {
    ((speed_kmh - p.fade_end_kmh) / (p.fade_start_kmh - p.fade_end_kmh).max(1e-6)).clamp(0.0, 1.0)
}

fn motor_limit(peak_nm: f64, peak_w: f64, omega: f64) -> (f64, Limit) {
    let by_power = if omega.abs() > 1e-3 {
        peak_w / omega.abs()
    } else {
        f64::INFINITY
    };
    if by_power < peak_nm {
        (by_power, Limit::MotorPower)
    } else {
        (peak_nm, Limit::MotorTorque)
    }
}

/// Available regenerative torque at motor speeds `omega` (rad/s), vehicle
/// speed `speed_kmh`, and the battery's `charge_limit_w` (None: charge not allowed).
pub fn available(
    p: &McuParams,
    omega: [f64; 2],
    speed_kmh: f64,
    charge_limit_w: Option<f64>,
) -> Available {
    let (f, lf) = motor_limit(p.front_peak_torque_nm, p.front_peak_power_w, omega[0]);
    let (r, lr) = motor_limit(p.rear_peak_torque_nm, p.rear_peak_power_w, omega[1]);
    let mut limit = if lf == Limit::MotorPower || lr == Limit::MotorPower {
        Limit::MotorPower
    } else {
        Limit::MotorTorque
    };
    let k = fade(p, speed_kmh);
    let (mut f, mut r) = (f * k, r * k);
    if k < 1.0 {
        limit = Limit::LowSpeed;
    }
    match charge_limit_w {
        None => {
            f = 0.0;
            r = 0.0;
            limit = Limit::Battery;
        }
        Some(lim) => {
            let power = (f * omega[0].abs() + r * omega[1].abs()) * p.generating_efficiency;
            if power > lim.max(0.0) {
                let s = if power > 0.0 {
                    lim.max(0.0) / power
                } else {
                    0.0
                };
                f *= s;
                r *= s;
                limit = Limit::Battery;
            }
        }
    }
    Available {
        front_nm: f,
        rear_nm: r,
        limit,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_fade_that_ends_above_its_start_is_refused() {
        let mut p = McuParams::default();
        assert!(p.check().is_ok());
        p.fade_end_kmh = p.fade_start_kmh;
        assert!(p.check().is_ok(), "a step at one speed holds together");
        p.fade_end_kmh = p.fade_start_kmh + 1.0;
        assert!(p.check().unwrap_err().contains("fade_end_kmh"));
    }

    #[test]
    fn constant_torque_then_constant_power() {
        let p = McuParams::default();
        let a = available(&p, [100.0, 100.0], 60.0, Some(1e9));
        assert_eq!((a.front_nm, a.rear_nm), (130.0, 135.0));
        let a = available(&p, [400.0, 400.0], 60.0, Some(1e9));
        assert!((a.front_nm - 70.0).abs() < 1e-9 && (a.rear_nm - 67.5).abs() < 1e-9);
        assert_eq!(a.limit, Limit::MotorPower);
    }

    #[test]
    fn fades_below_20_kmh_and_stops_at_5() {
        let p = McuParams::default();
        assert_eq!(fade(&p, 25.0), 1.0);
        assert!((fade(&p, 12.5) - 0.5).abs() < 1e-12);
        assert_eq!(fade(&p, 4.0), 0.0);
        assert_eq!(available(&p, [50.0, 50.0], 4.0, Some(1e9)).front_nm, 0.0);
    }

    #[test]
    fn battery_limits() {
        let p = McuParams::default();
        assert_eq!(available(&p, [300.0, 300.0], 60.0, None).rear_nm, 0.0);
        let a = available(&p, [300.0, 300.0], 60.0, Some(10_000.0));
        assert!(
            ((a.front_nm + a.rear_nm) * 300.0 * p.generating_efficiency - 10_000.0).abs() < 1e-6
        );
        assert_eq!(a.limit, Limit::Battery);
    }

    #[test]
    fn at_base_speed_the_torque_limit_holds_and_either_motor_on_power_says_power() {
        let p = McuParams {
            front_peak_torque_nm: 100.0,
            front_peak_power_w: 10_000.0,
            rear_peak_torque_nm: 100.0,
            rear_peak_power_w: 10_000.0,
            ..McuParams::default()
        };
        // 100 rad/s: power and torque limits meet (100 N·m); the torque limit it is.
        let a = available(&p, [100.0, 100.0], 60.0, Some(1e9));
        assert_eq!(
            (a.front_nm, a.rear_nm, a.limit),
            (100.0, 100.0, Limit::MotorTorque)
        );
        // One motor above base speed is enough for "motor power", front or rear.
        assert_eq!(
            available(&p, [200.0, 50.0], 60.0, Some(1e9)).limit,
            Limit::MotorPower
        );
        assert_eq!(
            available(&p, [50.0, 200.0], 60.0, Some(1e9)).limit,
            Limit::MotorPower
        );
    }

    #[test]
    fn the_fade_scales_both_motors_and_says_low_speed() {
        let p = McuParams::default();
        let a = available(&p, [50.0, 50.0], 12.5, Some(1e9));
        assert!(
            (a.front_nm - 65.0).abs() < 1e-9 && (a.rear_nm - 67.5).abs() < 1e-9,
            "{a:?}"
        );
        assert_eq!(a.limit, Limit::LowSpeed);
        assert_eq!(
            available(&p, [50.0, 50.0], 60.0, Some(1e9)).limit,
            Limit::MotorTorque
        );
    }

    #[test]
    fn exactly_at_the_battery_limit_the_battery_does_not_limit() {
        let p = McuParams {
            front_peak_torque_nm: 100.0,
            rear_peak_torque_nm: 100.0,
            generating_efficiency: 1.0,
            ..McuParams::default()
        };
        // (100 + 100) N·m × 100 rad/s = 20 kW generated, 20 kW allowed.
        let a = available(&p, [100.0, 100.0], 60.0, Some(20_000.0));
        assert_eq!(
            (a.front_nm, a.rear_nm, a.limit),
            (100.0, 100.0, Limit::MotorTorque)
        );
        let a = available(&p, [100.0, 100.0], 60.0, Some(10_000.0));
        assert_eq!(
            (a.front_nm, a.rear_nm, a.limit),
            (50.0, 50.0, Limit::Battery)
        );
        // A negative charge limit is no charge at all.
        let a = available(&p, [100.0, 100.0], 60.0, Some(-5.0));
        assert_eq!((a.front_nm, a.rear_nm, a.limit), (0.0, 0.0, Limit::Battery));
    }

    fn from_text(text: &str, file: &str) -> Result<McuParams, runtime::params::ParamError> {
        McuParams::from_scenario(&runtime::toml_read::Doc::parse(text, file)?)
    }

    #[test]
    fn the_calibration_from_a_scenario() {
        let p = from_text(
            "name = \"x\"\n[params.mcu]\nfront_peak_power_w = 20000\nfade_end_kmh = 20\n",
            "x.toml",
        )
        .expect("a fade that ends where it starts is a step");
        assert_eq!((p.front_peak_power_w, p.fade_end_kmh), (20_000.0, 20.0));
        let e = from_text("[params.mcu]\nfade_end_kmh = 21\n", "x.toml")
            .expect_err("fade ends above its start");
        assert_eq!(e.field, "params.mcu");
        assert_eq!(from_text("", "x.toml"), Ok(McuParams::default()));
    }
}
