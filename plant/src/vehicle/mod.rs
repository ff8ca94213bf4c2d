//! The car: a two-track body (longitudinal, lateral and yaw motion, with
//! front/rear and left/right load transfer as quasi-static load shifts), four
//! wheels on a combined-slip tyre, front-wheel steering, the two motors behind
//! the CVT and final drive (front) and the reducer (rear), and the battery
//! (paper §2, §4.2; model-notes.md).
//!
//! Tyres: Burckhardt's curve (scaled to the road's μ) of the resultant slip
//! (Kiencke & Nielsen, *Automotive Control Systems*, 2nd ed. 2005, §7.2), the
//! lateral slip tan α weighted by C_α / C_x (C_x the curve's slope at zero slip)
//! so that the linear lateral force is C_α F_z tan α, and the force directed
//! against the contact patch's sliding velocity (proposed: a sliding tyre's
//! friction opposes its sliding, so the tyres only ever take energy). No tyre
//! force exceeds μ F_z (the friction circle); beyond slip 1 (a tyre sliding
//! faster than it rolls) the tyre slides at its locked-wheel friction. On a
//! split-μ road (left wheels' μ ≠ right wheels') the split runs along the line the
//! car starts on, and each wheel takes the μ of the half it is on; otherwise each
//! wheel keeps its own μ. Body axes: x forward, y left, yaw positive to the left.
//!
//! Numerics (model-notes.md, "Numerics"): the tyre's slip dynamics are stiff
//! at low speed (time constants of tens of µs at 1 m/s), so each wheel's speed
//! is found by backward Euler (a scalar equation, safeguarded Newton) with the
//! vehicle speed of the step's start; the body, motors, CVT and battery are
//! slow and step explicitly at the chassis step. Every work term of the
//! energy ledger is computed with the same step-mean speeds as the kinetic
//! energy changes, so the ledger closes to rounding except for the small
//! inertia the CVT ratio change shifts (reported as the closure error).

pub mod params;
mod step;
mod tyre;

use tyre::*;

use params::{BatteryParams, BodyParams, DrivelineParams, MotorParams, WheelParams};

use crate::hydraulics::params::BrakeParams;
use crate::hydraulics::NonFinite;

/// Everything the car is made of.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CarParams {
    /// `[body]`
    pub body: BodyParams,
    /// `[wheel]`
    pub wheel: WheelParams,
    /// `[front_motor]`
    pub front_motor: MotorParams,
    /// `[rear_motor]`
    pub rear_motor: MotorParams,
    /// `[driveline]`
    pub driveline: DrivelineParams,
    /// `[battery]`
    pub battery: BatteryParams,
}

impl Default for CarParams {
    fn default() -> Self {
        CarParams {
            body: BodyParams::default(),
            wheel: WheelParams::default(),
            front_motor: MotorParams::front(),
            rear_motor: MotorParams::rear(),
            driveline: DrivelineParams::default(),
            battery: BatteryParams::default(),
        }
    }
}

impl CarParams {
    /// The sections as TOML tables.
    pub fn sections(&mut self) -> [(&'static str, &mut dyn crate::params::Section); 6] {
        [
            ("body", &mut self.body),
            ("wheel", &mut self.wheel),
            ("front_motor", &mut self.front_motor),
            ("rear_motor", &mut self.rear_motor),
            ("driveline", &mut self.driveline),
            ("battery", &mut self.battery),
        ]
    }

    /// Checks across fields.
    pub fn check(&self) -> Result<(), String> {
        let b = &self.body;
        if b.cog_to_rear_axle_m >= b.wheelbase_m {
            return Err("body.cog_to_rear_axle_m must be shorter than body.wheelbase_m".into());
        }
        if self.driveline.cvt_ratio_min >= self.driveline.cvt_ratio_max {
            return Err("driveline.cvt_ratio_min must be below driveline.cvt_ratio_max".into());
        }
        if self.battery.ocv_at_empty_v >= self.battery.ocv_at_full_v {
            return Err("battery.ocv_at_empty_v must be below battery.ocv_at_full_v".into());
        }
        Ok(())
    }
}

/// Where the run starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Initial {
    /// Vehicle speed, m/s.
    pub speed_mps: f64,
    /// State of charge, 1.
    pub soc: f64,
    /// CVT ratio, 1.
    pub cvt_ratio: f64,
}

/// The road's adhesion, the tyre curve's peak μ (≤ 2).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Road {
    /// The same μ everywhere.
    Uniform(f64),
    /// A split-μ road: `left` on the left of the line the car starts on, `right` on the
    /// right (a wheel on the line: its own side's).
    Split {
        /// μ left of the start's line.
        left: f64,
        /// μ right of it.
        right: f64,
    },
    /// Each wheel (FL, FR, RL, RR) its own μ wherever it goes.
    PerWheel([f64; 4]),
}

impl Road {
    /// The same μ under every wheel.
    pub fn uniform(mu: f64) -> Road {
        Road::Uniform(mu)
    }

    /// The μ under wheel `k` (FL, FR, RL, RR) at lateral road position `y_m` (positive
    /// left of the start line).
    pub fn mu_at(&self, k: usize, y_m: f64) -> f64 {
        match *self {
            Road::Uniform(mu) => mu,
            Road::Split { left, right } => {
                if y_m > 0.0 || (y_m == 0.0 && matches!(k, 0 | 2)) {
                    left
                } else {
                    right
                }
            }
            Road::PerWheel(mu) => mu[k],
        }
    }

    /// The μ under each wheel at the start (on the start's line, each on its own side).
    pub fn start_mu(&self) -> [f64; 4] {
        [0, 1, 2, 3].map(|k| self.mu_at(k, 0.0))
    }

    /// The lowest μ anywhere on the road.
    pub fn min_mu(&self) -> f64 {
        self.start_mu().into_iter().fold(f64::INFINITY, f64::min)
    }
}

/// The energy ledger, J, from the start of the run.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Ledger {
    /// Kinetic energy at the start (body, wheels, motors).
    pub initial_kinetic_j: f64,
    /// Kinetic energy now.
    pub kinetic_j: f64,
    /// Friction work of each brake (FL, FR, RL, RR).
    pub friction_j: [f64; 4],
    /// Work lost in tyre slip.
    pub slip_j: f64,
    /// Rolling resistance.
    pub rolling_j: f64,
    /// Aerodynamic drag.
    pub aero_j: f64,
    /// Losses of CVT, final drive and reducer.
    pub driveline_loss_j: f64,
    /// Losses of the motors and inverters.
    pub motor_loss_j: f64,
    /// Mechanical work the motors took from the wheels (regenerative), at their shafts.
    pub regen_shaft_j: f64,
    /// Regenerative work at the wheels (what the axles gave the drivelines).
    pub regen_wheel_j: f64,
    /// Electrical energy into the battery's terminals (negative: drawn).
    pub battery_terminal_j: f64,
    /// Of that, lost in the internal resistance.
    pub battery_loss_j: f64,
}

impl Ledger {
    /// Energy not accounted for, as a fraction of the initial kinetic energy:
    /// (E_kin,0 − E_kin − friction − slip − rolling − aero − driveline − motor − battery terminal) / E_kin,0.
    pub fn closure_error(&self) -> f64 {
        let out = self.friction_j.iter().sum::<f64>()
            + self.slip_j
            + self.rolling_j
            + self.aero_j
            + self.driveline_loss_j
            + self.motor_loss_j
            + self.battery_terminal_j;
        if self.initial_kinetic_j > 0.0 {
            (self.initial_kinetic_j - self.kinetic_j - out) / self.initial_kinetic_j
        } else {
            0.0
        }
    }
}

/// Motor torque commands, N·m at the shaft (negative: generating).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MotorCommand {
    /// Inverters enabled.
    pub enabled: bool,
    /// Front.
    pub front_nm: f64,
    /// Rear.
    pub rear_nm: f64,
}

/// The car's state and outputs.
#[derive(Clone, Debug)]
pub struct Car {
    p: CarParams,
    brakes: BrakeParams,
    road: Road,
    /// Distance travelled, m.
    pub distance_m: f64,
    /// Vehicle speed, m/s.
    pub speed_mps: f64,
    /// Longitudinal acceleration of the last step, m/s².
    pub accel_mps2: f64,
    /// Wheel angular speeds (FL, FR, RL, RR), rad/s.
    pub omega_radps: [f64; 4],
    /// Tyre slip per wheel, 1.
    pub slip: [f64; 4],
    /// Tyre braking force per wheel (positive decelerates), N.
    pub tyre_force_n: [f64; 4],
    /// Brake torque per wheel, N·m.
    pub brake_torque_nm: [f64; 4],
    /// Actual motor torques (front, rear), N·m.
    pub motor_torque_nm: [f64; 2],
    /// Motor torques at the axles through the drivelines (front, rear), N·m.
    pub motor_axle_torque_nm: [f64; 2],
    /// Motor speeds (front, rear), rad/s.
    pub motor_speed_radps: [f64; 2],
    /// CVT ratio.
    pub cvt_ratio: f64,
    /// CVT target ratio.
    pub cvt_target: f64,
    /// State of charge.
    pub soc: f64,
    /// Battery terminal voltage, V.
    pub battery_voltage_v: f64,
    /// Battery current, A (positive: discharging).
    pub battery_current_a: f64,
    /// Lateral velocity of the centre of gravity in body axes (positive left), m/s.
    pub lateral_mps: f64,
    /// Yaw rate (positive turning left), rad/s.
    pub yaw_rate_radps: f64,
    /// Heading from the start's direction (positive left), rad.
    pub heading_rad: f64,
    /// Position of the centre of gravity on the road: along the start's direction, m.
    pub x_m: f64,
    /// Position across the start's direction (positive left), m.
    pub y_m: f64,
    /// Lateral acceleration of the last step in body axes (positive left), m/s².
    pub lateral_accel_mps2: f64,
    /// Road-wheel steering angle of the front wheels (positive left), rad.
    pub steer_rad: f64,
    /// Tyre lateral force per wheel in wheel axes (positive left), N.
    pub tyre_lateral_force_n: [f64; 4],
    /// Vertical load per wheel, N.
    pub wheel_load_n: [f64; 4],
    /// Load-transfer braking strength (filtered deceleration / g).
    z_load: f64,
    /// Load-transfer lateral acceleration (filtered), m/s².
    ay_load: f64,
    command: MotorCommand,
    /// Energy ledger.
    pub ledger: Ledger,
    time_s: f64,
}

/// The wheel-speed Newton stops at a correction below this, relative (1 + |ω| rad/s).
const WHEEL_TOL: f64 = 1e-7;

/// `(sin a, cos a)`; straight ahead costs no trigonometry (the paper's runs never steer).
fn sin_cos(a: f64) -> (f64, f64) {
    if a == 0.0 {
        (0.0, 1.0)
    } else {
        a.sin_cos()
    }
}

impl Car {
    /// A car at `init`, on `road`.
    pub fn new(p: CarParams, brakes: BrakeParams, init: Initial, road: Road) -> Car {
        let omega = init.speed_mps / p.wheel.radius_m;
        let mut car = Car {
            p,
            brakes,
            road,
            distance_m: 0.0,
            speed_mps: init.speed_mps,
            accel_mps2: 0.0,
            omega_radps: [omega; 4],
            slip: [0.0; 4],
            tyre_force_n: [0.0; 4],
            brake_torque_nm: [0.0; 4],
            motor_torque_nm: [0.0; 2],
            motor_axle_torque_nm: [0.0; 2],
            motor_speed_radps: [0.0; 2],
            cvt_ratio: init
                .cvt_ratio
                .clamp(p.driveline.cvt_ratio_min, p.driveline.cvt_ratio_max),
            cvt_target: init.cvt_ratio,
            soc: init.soc,
            battery_voltage_v: 0.0,
            battery_current_a: 0.0,
            lateral_mps: 0.0,
            yaw_rate_radps: 0.0,
            heading_rad: 0.0,
            x_m: 0.0,
            y_m: 0.0,
            lateral_accel_mps2: 0.0,
            steer_rad: 0.0,
            tyre_lateral_force_n: [0.0; 4],
            wheel_load_n: [0.0; 4],
            z_load: 0.0,
            ay_load: 0.0,
            command: MotorCommand::default(),
            ledger: Ledger::default(),
            time_s: 0.0,
        };
        car.update_motor_speeds();
        car.battery_voltage_v = car.ocv();
        car.ledger.initial_kinetic_j = car.kinetic_energy();
        car.ledger.kinetic_j = car.ledger.initial_kinetic_j;
        car
    }

    /// The parameters.
    pub fn params(&self) -> &CarParams {
        &self.p
    }

    /// The road.
    pub fn road(&self) -> &Road {
        &self.road
    }

    /// Set the motor torque commands (from the inverter command).
    pub fn set_motor_command(&mut self, c: MotorCommand) {
        self.command = c;
    }

    /// Set the CVT target ratio (from the TCU).
    pub fn set_cvt_target(&mut self, ratio: f64) {
        if ratio.is_finite() {
            self.cvt_target = ratio.clamp(
                self.p.driveline.cvt_ratio_min,
                self.p.driveline.cvt_ratio_max,
            );
        }
    }

    /// Set the front wheels' steering angle (positive left), rad; held within the
    /// steering's range.
    pub fn set_steer(&mut self, rad: f64) {
        if rad.is_finite() {
            let max = self.p.body.steer_max_deg.to_radians();
            self.steer_rad = rad.clamp(-max, max);
        }
    }

    /// Each wheel's position from the centre of gravity (x forward, y left), m.
    pub fn wheel_positions(&self) -> [(f64, f64); 4] {
        let b = &self.p.body;
        let a = b.wheelbase_m - b.cog_to_rear_axle_m;
        let (tf, tr) = (0.5 * b.track_front_m, 0.5 * b.track_rear_m);
        [
            (a, tf),
            (a, -tf),
            (-b.cog_to_rear_axle_m, tr),
            (-b.cog_to_rear_axle_m, -tr),
        ]
    }

    /// Open-circuit voltage now, V.
    pub fn ocv(&self) -> f64 {
        let b = &self.p.battery;
        b.ocv_at_empty_v + (b.ocv_at_full_v - b.ocv_at_empty_v) * self.soc.clamp(0.0, 1.0)
    }

    /// Total kinetic energy: body (translation and yaw), wheels, motor rotors, J.
    pub fn kinetic_energy(&self) -> f64 {
        let w = &self.p.wheel;
        0.5 * self.p.body.mass_kg * self.speed_mps * self.speed_mps
            + 0.5 * self.p.body.mass_kg * self.lateral_mps * self.lateral_mps
            + 0.5 * self.p.body.yaw_inertia_kgm2 * self.yaw_rate_radps * self.yaw_rate_radps
            + self
                .omega_radps
                .iter()
                .map(|o| 0.5 * w.inertia_kgm2 * o * o)
                .sum::<f64>()
            + 0.5 * self.p.front_motor.inertia_kgm2 * self.motor_speed_radps[0].powi(2)
            + 0.5 * self.p.rear_motor.inertia_kgm2 * self.motor_speed_radps[1].powi(2)
    }

    fn front_ratio(&self) -> f64 {
        self.cvt_ratio * self.p.driveline.front_final_drive_ratio
    }

    fn front_efficiency(&self) -> f64 {
        let d = &self.p.driveline;
        let e = d.cvt_efficiency_peak - d.cvt_efficiency_curvature * (self.cvt_ratio - 1.0).powi(2);
        e.clamp(d.cvt_efficiency_min, d.cvt_efficiency_peak) * d.front_final_drive_efficiency
    }

    fn update_motor_speeds(&mut self) {
        let o = &self.omega_radps;
        self.motor_speed_radps = [
            0.5 * (o[0] + o[1]) * self.front_ratio(),
            0.5 * (o[2] + o[3]) * self.p.driveline.rear_reducer_ratio,
        ];
    }

    /// Brake torque per wheel at the given wheel-cylinder pressures, N·m: T = p A μ r 2.
    pub fn brake_torques(&self, pressures_pa: &[f64; 4]) -> [f64; 4] {
        let b = &self.brakes;
        let gain = |d: f64, r: f64| core::f64::consts::PI * d * d / 4.0 * b.pad_friction * r * 2.0;
        let gf = gain(b.front_cylinder_diameter_m, b.front_disc_radius_m);
        let gr = gain(b.rear_cylinder_diameter_m, b.rear_disc_radius_m);
        [
            gf * pressures_pa[0].max(0.0),
            gf * pressures_pa[1].max(0.0),
            gr * pressures_pa[2].max(0.0),
            gr * pressures_pa[3].max(0.0),
        ]
    }

    /// True when the car has stopped: body and wheels at rest.
    pub fn stopped(&self) -> bool {
        self.speed_mps == 0.0
            && self.lateral_mps == 0.0
            && self.yaw_rate_radps == 0.0
            && self.omega_radps.iter().all(|&o| o <= 0.0)
    }

    /// Speed over the ground: of the centre of gravity, whichever way it moves, m/s.
    pub fn ground_speed_mps(&self) -> f64 {
        self.speed_mps.hypot(self.lateral_mps)
    }

    /// Advance by `h` seconds with the given wheel-cylinder pressures.
    pub fn step(&mut self, h: f64, pressures_pa: &[f64; 4]) -> Result<(), NonFinite> {
        let t_ratio_change = self.step_cvt(h);
        self.step_motors(h);
        let drive = self.drive(t_ratio_change);
        let fz = self.wheel_loads(h);
        let kin = self.kinematics();
        let tb = self.brake_torques(pressures_pa);
        let mut tyres = self.step_wheels(h, &fz, &tb, &drive, &kin);
        self.tyre_force_n = tyres.fx;
        self.tyre_lateral_force_n = tyres.fy;
        self.brake_torque_nm = tb;
        let body = self.step_body(h, &mut tyres, &kin);
        // Motors follow the wheels.
        let om0 = self.motor_speed_radps;
        self.update_motor_speeds();
        let om_avg = [
            0.5 * (om0[0] + self.motor_speed_radps[0]),
            0.5 * (om0[1] + self.motor_speed_radps[1]),
        ];
        let p_elec = self.book_energy(h, &tb, &tyres, &body, &drive, om_avg);
        self.step_battery(h, p_elec);
        self.ledger.kinetic_j = self.kinetic_energy();
        self.time_s += h;
        self.check()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn car(v: f64) -> Car {
        Car::new(
            CarParams::default(),
            BrakeParams::default(),
            Initial {
                speed_mps: v,
                soc: 0.7,
                cvt_ratio: 1.55,
            },
            Road::uniform(0.8),
        )
    }

    #[test]
    fn coasting_matches_the_analytic_deceleration() {
        // No brakes, no motor torque: dv/dt = -(f g + ρ Cd A v² / (2 M)) (the wheels' inertia aside).
        let mut c = car(20.0);
        let p = *c.params();
        let h = 1e-3;
        for _ in 0..1000 {
            c.step(h, &[0.0; 4]).expect("finite");
        }
        let b = &p.body;
        // Integrate the analytic ODE with an effective mass that includes the rotating inertias.
        let i_f = 1.55 * p.driveline.front_final_drive_ratio;
        let j_rot = 4.0 * p.wheel.inertia_kgm2
            + p.front_motor.inertia_kgm2 * i_f * i_f
            + p.rear_motor.inertia_kgm2 * p.driveline.rear_reducer_ratio.powi(2);
        let m_eff = b.mass_kg + j_rot / p.wheel.radius_m.powi(2);
        let mut v = 20.0;
        for _ in 0..100_000 {
            let f = b.rolling_resistance * b.mass_kg * b.gravity_mps2
                + 0.5 * b.air_density_kgm3 * b.drag_coefficient * b.frontal_area_m2 * v * v;
            v -= 1e-5 * f / m_eff;
        }
        assert!((c.speed_mps - v).abs() < 0.002, "{} vs {v}", c.speed_mps);
        assert!(c.ledger.closure_error().abs() < 1e-6);
    }

    #[test]
    fn hard_braking_locks_the_wheels_on_ice_and_not_on_dry() {
        let mut dry = car(20.0);
        let mut ice = Car::new(
            CarParams::default(),
            BrakeParams::default(),
            Initial {
                speed_mps: 20.0,
                soc: 0.7,
                cvt_ratio: 1.55,
            },
            Road::uniform(0.15),
        );
        // Rear wheel on ice: brake 449 N·m against at most 0.15 · 4 kN · 0.36 m = 216 N·m of tyre
        // torque, with 2.6 kg·m² (wheel + reflected rotor): locked within 0.7 s.
        for _ in 0..1000 {
            dry.step(1e-3, &[4e6; 4]).expect("finite");
            ice.step(1e-3, &[4e6; 4]).expect("finite");
        }
        assert!(
            ice.omega_radps.iter().all(|&o| o == 0.0),
            "locked on ice: {:?}",
            ice.omega_radps
        );
        assert!(dry.slip.iter().all(|&s| s < 0.15), "dry: {:?}", dry.slip);
        // Locked on ice, the car decelerates at about μ g (sliding friction of the tyre curve at s = 1).
        let w = &dry.params().wheel;
        let mu_slide = 0.15 / w.burckhardt_peak
            * (w.burckhardt_c1 * (1.0 - (-w.burckhardt_c2).exp()) - w.burckhardt_c3);
        let b = &ice.params().body;
        let v = ice.speed_mps;
        let road = b.rolling_resistance * b.gravity_mps2
            + 0.5 * b.air_density_kgm3 * b.drag_coefficient * b.frontal_area_m2 * v * v / b.mass_kg;
        let want = mu_slide * b.gravity_mps2 + road;
        assert!(
            (-ice.accel_mps2 - want).abs() < 0.01,
            "{} vs {want}",
            ice.accel_mps2
        );
        assert!(ice.ledger.closure_error().abs() < 1e-6);
    }

    #[test]
    fn braking_to_a_stop_balances_the_ledger() {
        let mut c = car(16.67);
        let mut t = 0.0;
        while !c.stopped() && t < 20.0 {
            c.step(1e-3, &[3e6, 3e6, 2e6, 2e6]).expect("finite");
            t += 1e-3;
        }
        assert!(c.stopped());
        let l = c.ledger;
        let friction: f64 = l.friction_j.iter().sum();
        assert!(
            friction > 0.9 * l.initial_kinetic_j,
            "friction {friction} of {}",
            l.initial_kinetic_j
        );
        assert!(l.closure_error().abs() < 1e-6, "{}", l.closure_error());
        assert!(l.kinetic_j.abs() < 1e-6);
    }

    #[test]
    fn regenerative_torque_charges_the_battery() {
        let mut c = car(16.67);
        let soc0 = c.soc;
        c.set_motor_command(MotorCommand {
            enabled: true,
            front_nm: -60.0,
            rear_nm: -100.0,
        });
        for _ in 0..100 {
            c.step(1e-3, &[0.0; 4]).expect("finite");
        }
        // Above base speed the rear motor is held to its peak power: T = 27 kW / ω.
        let limit = c.params().rear_motor.peak_power_w / c.motor_speed_radps[1];
        assert!(
            (c.motor_torque_nm[1] + limit).abs() < 0.02 * limit,
            "{:?} vs {limit}",
            c.motor_torque_nm
        );
        for _ in 0..1900 {
            c.step(1e-3, &[0.0; 4]).expect("finite");
        }
        assert!(c.soc > soc0);
        let l = c.ledger;
        assert!(
            l.battery_terminal_j > 0.0
                && l.regen_wheel_j > l.regen_shaft_j
                && l.regen_shaft_j > l.battery_terminal_j
        );
        // The CVT ratio change shifts the front rotor's inertia: the ledger still closes to 0.5 %.
        assert!(l.closure_error().abs() < 0.005, "{}", l.closure_error());
    }
}
