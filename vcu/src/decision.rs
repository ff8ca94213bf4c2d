//! The VCU's decision, free of time and IO: from one step's valid inputs, the braking
//! mode, the split between the motors and the hydraulics (paper §2.2, eqs. 1–7), and the
//! commands; its safe outputs.

use crate::*;

/// CVT ratio the VCU asks for while it has never heard the TCU (the DBC's
/// start value of `TCU_Status.CvtRatioAct`, so the request changes nothing).
pub(crate) fn cvt_ratio_default() -> f64 {
    TcuStatus::default().cvt_ratio_act
}

/// Validated inputs of one control step. `None`: not valid now.
#[derive(Clone, Copy, Debug, Default)]
pub struct Inputs {
    /// Brake pedal.
    pub pedal: Option<SnsPedal>,
    /// The pedal sensor's clock for `pedal`: its cycles so far ([`runtime::Rx::sender_cycles`]).
    pub pedal_cycles: u64,
    /// Vehicle speed.
    pub speed: Option<SnsSpeed>,
    /// Battery.
    pub battery: Option<BcuStatus>,
    /// Transmission.
    pub transmission: Option<TcuStatus>,
    /// HCU state.
    pub hcu: Option<HcuStatus>,
    /// Wheel-cylinder pressures.
    pub pressures: Option<HcuWheelPressure>,
    /// Wheel speeds.
    pub wheel_speeds: Option<HcuWheelSpeed>,
    /// Motor state.
    pub mcu: Option<McuStatus>,
    /// Available regenerative torque.
    pub regen: Option<McuRegenAvail>,
}

/// What the VCU commands in one control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Outputs {
    /// To the HCU.
    pub brake: VcuBrakeCmd,
    /// To the MCU.
    pub motor: VcuMotorCmd,
    /// To the TCU.
    pub cvt: VcuCvtCmd,
}

/// The safe state: the master cylinder brakes the car, motors produce no torque.
pub fn safe_outputs(inputs: &Inputs) -> Outputs {
    Outputs {
        brake: VcuBrakeCmd {
            brake_mode: vcu_brake_cmd::BrakeMode::Conventional,
            mode_valve_cmd: vcu_brake_cmd::ModeValveCmd::MasterCylinder,
            pump_cmd: vcu_brake_cmd::PumpCmd::Off,
            front_hyd_force_tgt_n: 0.0,
            rear_hyd_force_tgt_n: 0.0,
            brake_strength_req: 0.0,
            clutch_cmd: vcu_brake_cmd::ClutchCmd::Disengaged,
            brake_mode_reason: vcu_brake_cmd::BrakeModeReason::InputInvalid,
        },
        motor: VcuMotorCmd {
            regen_enable: vcu_motor_cmd::RegenEnable::Disabled,
            front_motor_trq_tgt_nm: 0.0,
            rear_motor_trq_tgt_nm: 0.0,
        },
        cvt: VcuCvtCmd {
            cvt_ratio_tgt: inputs
                .transmission
                .map_or_else(cvt_ratio_default, |t| t.cvt_ratio_act),
        },
    }
}

/// What the strategy decided in its last step, for reports and tests.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Decision {
    /// Braking mode.
    pub mode: strategy::Mode,
    /// Braking strength read from the pedal.
    pub z: f64,
    /// Force split at the tyres, after the shortfall of the motors moved to the hydraulics.
    pub forces: strategy::Distribution,
    /// Fraction of each axle's regenerative force still allowed (front, rear): falls to 0
    /// once ABS acts on a wheel of that axle.
    pub regen_scale: [f64; 2],
    /// A handover from the regenerative mode is under way ([`strategy::Handover`]).
    pub handover: bool,
    /// Brake assist asks for full braking ([`strategy::BrakeAssist`]).
    pub assisted: bool,
}

/// The braking strategy with its state (mode, regeneration withdrawal).
#[derive(Clone, Debug)]
pub struct Strategy {
    pub(crate) params: strategy::VcuParams,
    pub(crate) mode: strategy::Mode,
    pub(crate) regen_scale: [f64; 2],
    /// Time since ABS last acted on each axle (front, rear), s.
    pub(crate) abs_quiet_s: [f64; 2],
    pub(crate) assist: strategy::BrakeAssist,
    pub(crate) handover: Option<strategy::Handover>,
    pub(crate) decoupled: bool,
    /// See [`strategy::ModeInputs::master_cylinder_application`]; true at start
    /// until the pedal is seen at rest.
    pub(crate) master_cylinder_application: bool,
    /// Does the HCU follow the command ([`plausibility`])?
    pub(crate) hcu_check: plausibility::HcuCheck,
    /// The braking command of the last step.
    pub(crate) sent: Option<VcuBrakeCmd>,
    pub(crate) last: Option<Decision>,
}

impl Strategy {
    /// In the conventional mode, regeneration allowed.
    pub fn new(params: strategy::VcuParams) -> Strategy {
        Strategy {
            params,
            mode: strategy::Mode::Conventional(strategy::ConventionalReason::Released),
            regen_scale: [1.0; 2],
            abs_quiet_s: [0.0; 2],
            assist: strategy::BrakeAssist::default(),
            handover: None,
            decoupled: false,
            master_cylinder_application: true,
            hcu_check: plausibility::HcuCheck::default(),
            sent: None,
            last: None,
        }
    }

    /// The calibration.
    pub fn params(&self) -> &strategy::VcuParams {
        &self.params
    }

    /// The last decision.
    pub fn last(&self) -> Option<Decision> {
        self.last
    }

    /// The check that the HCU follows the command.
    pub fn hcu_check(&self) -> &plausibility::HcuCheck {
        &self.hcu_check
    }

    /// One control step of `dt` seconds.
    pub fn step(&mut self, i: &Inputs, dt: f64) -> Outputs {
        let p = &self.params;
        let z = i
            .pedal
            .map_or(0.0, |m| strategy::pedal_to_z(p, m.pedal_travel_mm));
        // A panic stop (the pedal pressed fast) asks for full braking at once.
        let reading = i.pedal.map(|m| strategy::PedalSample {
            travel_mm: m.pedal_travel_mm,
            cycles: i.pedal_cycles,
            cycle_s: <SnsPedal as dbc::CanMessage>::INFO.cycle_time_us() as f64 * 1e-6,
        });
        let assisted = self.assist.step(p, reading, dt);
        if assisted && !self.last.is_some_and(|l| l.assisted) {
            tracing::info!(node = "VCU", z, "brake assist: a panic stop, full braking");
        }
        let z = if assisted { z.max(1.0) } else { z };
        let speed_mps = i.speed.map_or(0.0, |s| s.vehicle_speed_kmh / 3.6);
        let cvt_act = i.transmission.map(|t| t.cvt_ratio_act);
        let abs_axles = i.hcu.as_ref().map_or([false; 2], abs_axles);
        self.hcu_check.step(self.sent.as_ref(), i.hcu.as_ref(), dt);
        let mode_inputs = self.mode_inputs(i, z, speed_mps);
        let mode = self.next_mode(&mode_inputs, z, speed_mps);
        self.update_regen_scale(abs_axles, z, mode_inputs.brake_switch, dt);
        let (front_max, rear_max) = self.regen_limits(i, cvt_act, abs_axles);
        let p = &self.params;
        let mut d = strategy::distribute(
            p,
            mode,
            brakes_demand(p, z, cvt_act, speed_mps),
            front_max,
            rear_max,
        );
        let regenerative = mode == strategy::Mode::Regenerative;
        let decoupled = self.mode_valves(regenerative, &mode_inputs, z);
        // The handover blends the hydraulics the VCU commands into the motors' share; back on
        // the master cylinder the driver's pedal brakes the whole demand at once, and the
        // motors stop at once.
        if !decoupled {
            self.handover = None;
        }
        if let Some(h) = &mut self.handover {
            d = h.step(&self.params, &d, front_max, rear_max, dt);
            if h.done(&self.params) {
                self.handover = None;
            }
        }
        let outputs = commands(&self.params, mode, decoupled, &d, z, cvt_act, speed_mps);
        self.last = Some(Decision {
            mode,
            z,
            forces: d,
            regen_scale: self.regen_scale,
            handover: self.handover.is_some(),
            assisted,
        });
        self.sent = Some(outputs.brake);
        outputs
    }

    /// What the braking mode is decided on; ends a master-cylinder application once the
    /// pedal is at rest and the calipers are empty.
    fn mode_inputs(&mut self, i: &Inputs, z: f64, speed_mps: f64) -> strategy::ModeInputs {
        let p = &self.params;
        let brake_switch = i
            .pedal
            .is_some_and(|m| m.brake_switch == dbc::vehicle::sns_pedal::BrakeSwitch::Pressed);
        // The application has ended when the pedal is at rest and the calipers are empty.
        // The pedal alone does not say it: on the master cylinder, caliper pressure can
        // push the pedal back to its rest while the driver still brakes.
        // Unknown pressures (a restarted HCU before its sensors are valid) are not empty.
        let calipers_empty = i.pressures.is_some_and(|w| {
            w.pressure_per_wheel_mpa()
                .iter()
                .all(|&x| x <= p.caliper_rest_mpa)
        });
        if i.pedal.is_some() && z <= p.z_release && !brake_switch && calipers_empty {
            self.master_cylinder_application = false;
        }
        strategy::ModeInputs {
            z,
            speed_kmh: speed_mps * 3.6,
            soc: i.battery.map(|b| b.soc_pct / 100.0),
            charge_allowed: i.battery.is_some_and(|b| {
                b.charge_allowed == dbc::vehicle::bcu_status::ChargeAllowed::Allowed
            }),
            inputs_valid: i.pedal.is_some() && i.speed.is_some() && i.hcu.is_some(),
            hcu_follows: self.hcu_check.refused().is_none(),
            brake_switch,
            master_cylinder_application: self.master_cylinder_application,
        }
    }

    /// The braking mode after this step; leaving regeneration with the pedal held starts
    /// the handover of the motors' share.
    fn next_mode(
        &mut self,
        inputs: &strategy::ModeInputs,
        z: f64,
        speed_mps: f64,
    ) -> strategy::Mode {
        use strategy::{ConventionalReason, Handover, Mode};
        let mode = self.mode.next(inputs, &self.params);
        if mode != self.mode {
            tracing::info!(node = "VCU", from = ?self.mode, to = ?mode, z, speed_kmh = speed_mps * 3.6, "braking mode");
            // Leaving regeneration with the pedal held: hand the motors' share over.
            self.handover = match (self.mode, mode) {
                (Mode::Regenerative, Mode::Conventional(r))
                    if r != ConventionalReason::Released =>
                {
                    self.last.and_then(|l| Handover::start(&l.forces))
                }
                _ => None,
            };
            self.mode = mode;
        }
        mode
    }

    /// Regeneration is withdrawn from an axle once ABS acts on one of its wheels (the other
    /// axle's motor brakes on); it is allowed again after a release, or ramped back in once
    /// ABS has been quiet on that axle for `regen_resume_s` (a wheel that slipped once, on a
    /// patch or a jolt, does not cost the rest of the stop's recovery).
    fn update_regen_scale(&mut self, abs_axles: [bool; 2], z: f64, brake_switch: bool, dt: f64) {
        let p = &self.params;
        for (k, &abs) in abs_axles.iter().enumerate() {
            let scale = &mut self.regen_scale[k];
            if abs {
                self.abs_quiet_s[k] = 0.0;
                *scale = (*scale - dt / p.regen_withdraw_s.max(1e-3)).max(0.0);
            } else if z <= p.z_release && !brake_switch {
                *scale = 1.0;
            } else {
                self.abs_quiet_s[k] += dt;
                if self.abs_quiet_s[k] >= p.regen_resume_s {
                    *scale = (*scale + dt / p.handover_s.max(1e-3)).min(1.0);
                }
            }
        }
    }

    /// The regenerative force the motors can give at the tyres now (front, rear), N.
    fn regen_limits(&self, i: &Inputs, cvt_act: Option<f64>, abs_axles: [bool; 2]) -> (f64, f64) {
        let p = &self.params;
        let (front_max, rear_max) = match i.regen {
            Some(r) => (
                cvt_act.map_or(0.0, |c| r.front_regen_trq_max_nm * p.front_force_per_nm(c)),
                r.rear_regen_trq_max_nm * p.rear_force_per_nm(),
            ),
            None => (0.0, 0.0),
        };
        let (mut front_max, mut rear_max) = (
            front_max * self.regen_scale[0],
            rear_max * self.regen_scale[1],
        );
        // Withdrawn from the force in use, not from the limit: under ABS an axle's motor
        // share never grows (on ice a rising demand under a falling limit locked the wheels
        // on motor torque alone, which the HCU cannot release).
        let in_use = self.last.map_or((0.0, 0.0), |l| {
            (l.forces.front_motor_n, l.forces.rear_motor_n)
        });
        if abs_axles[0] {
            front_max = front_max.min(in_use.0);
        }
        if abs_axles[1] {
            rear_max = rear_max.min(in_use.1);
        }
        (front_max, rear_max)
    }

    /// The mode valves: decoupled in the regenerative mode, and kept decoupled until the
    /// brake is released once an application started decoupled, so that the pedal does not
    /// kick back when the calipers (pressurised by the pump) meet the master cylinder again.
    /// Invalid inputs and an HCU that does not follow always return to the master cylinder.
    /// True when decoupled.
    fn mode_valves(&mut self, regenerative: bool, inputs: &strategy::ModeInputs, z: f64) -> bool {
        let pressed = z > self.params.z_release || inputs.brake_switch;
        let decoupled = regenerative
            || (self.decoupled && inputs.inputs_valid && inputs.hcu_follows && pressed);
        self.decoupled = decoupled;
        if pressed && !decoupled {
            // Braking on the master cylinder: stay there until the pedal is released.
            self.master_cylinder_application = true;
        }
        decoupled
    }
}

/// The driver asks for a deceleration g z of the car, rotating parts and all; the road
/// already gives part of it, so the brakes supply (m + m_rot) g z minus the road load
/// (paper eq. 1 takes F_b,req = G z, with neither). As a braking strength of the brakes.
pub(crate) fn brakes_demand(
    p: &strategy::VcuParams,
    z: f64,
    cvt_act: Option<f64>,
    speed_mps: f64,
) -> f64 {
    if z > p.z_release {
        let inertia = 1.0 + p.rotating_mass_kg(cvt_act) / p.mass_kg;
        (z * inertia - p.road_load_n(speed_mps) / p.weight_n()).max(0.0)
    } else {
        0.0
    }
}

/// The three commands of a step's decision.
pub(crate) fn commands(
    p: &strategy::VcuParams,
    mode: strategy::Mode,
    decoupled: bool,
    d: &strategy::Distribution,
    z: f64,
    cvt_act: Option<f64>,
    speed_mps: f64,
) -> Outputs {
    let regenerative = mode == strategy::Mode::Regenerative;
    // The motors brake in the regenerative mode and while they hand their share over.
    let motors = regenerative || d.front_motor_n + d.rear_motor_n > 0.0;
    let front_trq = if motors {
        cvt_act.map_or(0.0, |c| -d.front_motor_n / p.front_force_per_nm(c))
    } else {
        0.0
    };
    let rear_trq = if motors {
        -d.rear_motor_n / p.rear_force_per_nm()
    } else {
        0.0
    };
    Outputs {
        brake: VcuBrakeCmd {
            brake_mode: if regenerative {
                vcu_brake_cmd::BrakeMode::Regenerative
            } else {
                vcu_brake_cmd::BrakeMode::Conventional
            },
            mode_valve_cmd: if decoupled {
                vcu_brake_cmd::ModeValveCmd::Decoupled
            } else {
                vcu_brake_cmd::ModeValveCmd::MasterCylinder
            },
            pump_cmd: if decoupled {
                vcu_brake_cmd::PumpCmd::On
            } else {
                vcu_brake_cmd::PumpCmd::Off
            },
            front_hyd_force_tgt_n: d.front_hydraulic_n,
            rear_hyd_force_tgt_n: d.rear_hydraulic_n,
            brake_strength_req: z,
            clutch_cmd: vcu_brake_cmd::ClutchCmd::Disengaged,
            brake_mode_reason: mode_reason(mode),
        }
        .saturating(),
        motor: VcuMotorCmd {
            regen_enable: if motors {
                vcu_motor_cmd::RegenEnable::Enabled
            } else {
                vcu_motor_cmd::RegenEnable::Disabled
            },
            front_motor_trq_tgt_nm: front_trq,
            rear_motor_trq_tgt_nm: rear_trq,
        }
        .saturating(),
        cvt: VcuCvtCmd {
            cvt_ratio_tgt: strategy::cvt_target(p, speed_mps)
                .or(cvt_act)
                .unwrap_or_else(cvt_ratio_default),
        }
        .saturating(),
    }
}

/// The axles ABS acts on (front, rear), from the HCU's per-wheel flags; an HCU that says
/// ABS acts without naming a wheel (a unit that fills only `AbsActive`) acts on both.
fn abs_axles(h: &HcuStatus) -> [bool; 2] {
    use dbc::vehicle::hcu_status::{AbsActive, AbsActiveFl};
    let w = h.abs_active_per_wheel().map(|a| a == AbsActiveFl::Active);
    let axles = [w[0] || w[1], w[2] || w[3]];
    if h.abs_active == AbsActive::Active && !axles[0] && !axles[1] {
        [true; 2]
    } else {
        axles
    }
}
