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

/// The drivelines' torques at the wheels and the inertia each wheel carries, one step.
struct Drive {
    /// Torque at each wheel (FL, FR, RL, RR), N·m.
    at_wheel: [f64; 4],
    /// Each wheel's inertia with its share of the reflected rotor, kg·m².
    inertia: [f64; 4],
    /// The motors' torques at the axles (front, rear), N·m.
    axle: [f64; 2],
}

/// Where the wheels are and where they point, one step.
struct Kinematics {
    /// Positions from the centre of gravity (x forward, y left), m.
    pos: [(f64, f64); 4],
    /// Sine and cosine of each wheel's steer angle.
    sin_d: [f64; 4],
    cos_d: [f64; 4],
    /// Sine and cosine of the heading.
    sin_h: f64,
    cos_h: f64,
}

impl Kinematics {
    /// Wheel `k`'s contact-point velocity in its own axes (along, across), for a body at
    /// `u` along, `lat` across and `yaw`, m/s.
    fn contact(&self, k: usize, u: f64, lat: f64, yaw: f64) -> (f64, f64) {
        let (x, y) = self.pos[k];
        let (vx, vy) = (u - yaw * y, lat + yaw * x);
        (
            vx * self.cos_d[k] + vy * self.sin_d[k],
            -vx * self.sin_d[k] + vy * self.cos_d[k],
        )
    }
}

/// The tyres' forces of one step and the wheels' step-mean speeds.
struct Tyres {
    /// Longitudinal force per wheel (positive decelerates), N.
    fx: [f64; 4],
    /// Lateral force per wheel in wheel axes (positive left), N.
    fy: [f64; 4],
    /// Each wheel's step-mean angular speed, rad/s.
    omega_avg: [f64; 4],
    /// Each contact point's velocity along and across its wheel: at the step's start from
    /// the wheels' step, its step mean after the body's, m/s.
    v_long: [f64; 4],
    v_lat: [f64; 4],
}

/// The body's step, for the energy ledger.
struct BodyStep {
    f_roll: f64,
    f_aero: f64,
    v_avg: f64,
}

/// One wheel's backward-Euler equation for its new speed o over a step:
/// J (o − o0)/h = drive − T_brake + R F(o), F the tyre's longitudinal force.
struct WheelEquation<'a> {
    w: &'a WheelParams,
    mu: f64,
    fz: f64,
    r: f64,
    vref: f64,
    v0: f64,
    s_y: f64,
    ratio: f64,
    j: f64,
    o0: f64,
    h: f64,
    drive: f64,
    tb: f64,
}

impl WheelEquation<'_> {
    /// The residual, its derivative in o, and the tyre force at o.
    #[inline(always)]
    fn at(&self, o: f64) -> (f64, f64, f64) {
        let s = (self.v0 - o * self.r) / self.vref;
        let (m, dm) = if self.s_y == 0.0 {
            burckhardt(self.w, self.mu, s)
        } else {
            combined_x(self.w, self.mu, s, self.s_y, self.ratio)
        };
        let f = m * self.fz;
        let df_do = dm * self.fz * (-self.r / self.vref);
        (
            self.j * (o - self.o0) / self.h - self.drive + self.tb - self.r * f,
            self.j / self.h - self.r * df_do,
            f,
        )
    }
}

/// Sideways speed and yaw rate below which a car whose longitudinal speed passes zero
/// is at rest, m/s and rad/s. Proposed (walking pace; the tyres stop the rest in a step).
const REST_LATERAL_MPS: f64 = 0.1;
const REST_YAW_RADPS: f64 = 0.1;
/// Speed over the ground below which a turning or sliding car is at rest, m/s. Proposed.
const REST_CREEP_MPS: f64 = 0.01;

/// Below this resultant slip the combined tyre is taken as linear (its limit at zero).
const SLIP_LINEAR: f64 = 1e-9;

/// Burckhardt's curve of the resultant slip `q` ≥ 0 and its slope. The curve holds for
/// slips up to 1 (a locked wheel); beyond, as when a tyre slides sideways faster than it
/// rolls, the tyre slides at its locked-wheel friction μ(1).
fn resultant(p: &WheelParams, mu_road: f64, q: f64) -> (f64, f64) {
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
fn combined_x(p: &WheelParams, mu_road: f64, s: f64, t: f64, k: f64) -> (f64, f64) {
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
fn combined_y(p: &WheelParams, mu_road: f64, s: f64, t: f64, k: f64) -> f64 {
    let q = s.hypot(k * t);
    let n = s.hypot(t);
    let (mu, dmu) = resultant(p, mu_road, q);
    if q < SLIP_LINEAR || n < SLIP_LINEAR {
        return dmu * k * t;
    }
    mu * t / n
}

fn burckhardt(p: &WheelParams, mu_road: f64, s: f64) -> (f64, f64) {
    let k = mu_road / p.burckhardt_peak;
    let a = s.abs();
    let e = (-p.burckhardt_c2 * a).exp();
    let mu = k * (p.burckhardt_c1 * (1.0 - e) - p.burckhardt_c3 * a);
    let dmu = k * (p.burckhardt_c1 * p.burckhardt_c2 * e - p.burckhardt_c3);
    (mu.copysign(s), dmu)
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

    /// The CVT ratio, rate-limited towards its target. Returns the torque the ratio's change
    /// takes from the front wheels: it changes the front rotor's speed at the same wheel
    /// speed, and the power for that, J_m i ω_w² di/dt, is a torque J_m i ω_w di/dt.
    fn step_cvt(&mut self, h: f64) -> f64 {
        let (p, dl) = (&self.p, &self.p.driveline);
        let max_step = dl.cvt_rate_per_s * h;
        let cvt0 = self.cvt_ratio;
        self.cvt_ratio += (self.cvt_target - self.cvt_ratio).clamp(-max_step, max_step);
        let fd = dl.front_final_drive_ratio;
        let (i0, i1) = (cvt0 * fd, self.cvt_ratio * fd);
        let omega_front = 0.5 * (self.omega_radps[0] + self.omega_radps[1]);
        p.front_motor.inertia_kgm2 * 0.5 * (i0 + i1) * omega_front * (i1 - i0) / h
    }

    /// The motors: a first-order torque response towards the limited command.
    fn step_motors(&mut self, h: f64) {
        let limits = |m: &MotorParams, omega: f64| {
            let by_power = if omega.abs() > 1e-3 {
                m.peak_power_w / omega.abs()
            } else {
                f64::INFINITY
            };
            let over_speed = omega.abs() > m.max_speed_rpm * core::f64::consts::PI / 30.0;
            if over_speed {
                0.0
            } else {
                m.peak_torque_nm.min(by_power)
            }
        };
        let cmds = if self.command.enabled {
            [self.command.front_nm, self.command.rear_nm]
        } else {
            [0.0, 0.0]
        };
        let motors = [self.p.front_motor, self.p.rear_motor];
        for k in 0..2 {
            let lim = limits(&motors[k], self.motor_speed_radps[k]);
            let target = if cmds[k].is_finite() {
                cmds[k].clamp(-lim, lim)
            } else {
                0.0
            };
            let a = 1.0 - (-h / motors[k].torque_lag_s).exp();
            self.motor_torque_nm[k] += (target - self.motor_torque_nm[k]) * a;
        }
    }

    /// The motors' torques at the wheels through the drivelines (power flowing from the
    /// wheels loses on the way to the motor), less the CVT's `t_ratio_change`, and each
    /// wheel's inertia with its share of the reflected rotor.
    fn drive(&mut self, t_ratio_change: f64) -> Drive {
        let p = &self.p;
        let dl = &p.driveline;
        let i_f = self.front_ratio();
        let i_r = dl.rear_reducer_ratio;
        let eta_f = self.front_efficiency();
        let eta_r = dl.rear_reducer_efficiency;
        let axle = |t_m: f64, i: f64, eta: f64, omega_m: f64| {
            if t_m * omega_m >= 0.0 {
                t_m * i * eta
            } else {
                t_m * i / eta
            }
        };
        let t_front_axle = axle(
            self.motor_torque_nm[0],
            i_f,
            eta_f,
            self.motor_speed_radps[0],
        );
        let t_rear_axle = axle(
            self.motor_torque_nm[1],
            i_r,
            eta_r,
            self.motor_speed_radps[1],
        );
        let t_front = t_front_axle - t_ratio_change;
        let w = &p.wheel;
        let drive = Drive {
            at_wheel: [
                0.5 * t_front,
                0.5 * t_front,
                0.5 * t_rear_axle,
                0.5 * t_rear_axle,
            ],
            inertia: [
                w.inertia_kgm2 + 0.5 * p.front_motor.inertia_kgm2 * i_f * i_f,
                w.inertia_kgm2 + 0.5 * p.front_motor.inertia_kgm2 * i_f * i_f,
                w.inertia_kgm2 + 0.5 * p.rear_motor.inertia_kgm2 * i_r * i_r,
                w.inertia_kgm2 + 0.5 * p.rear_motor.inertia_kgm2 * i_r * i_r,
            ],
            axle: [t_front_axle, t_rear_axle],
        };
        self.motor_axle_torque_nm = drive.axle;
        drive
    }

    /// Each wheel's load: front/rear transfer from the deceleration (pitch), left/right
    /// from the lateral acceleration (roll), each quasi-static behind its own lag.
    fn wheel_loads(&mut self, h: f64) -> [f64; 4] {
        let body = &self.p.body;
        let g = body.mass_kg * body.gravity_mps2;
        let z_now = -self.accel_mps2 / body.gravity_mps2;
        let a_lt = if body.pitch_lag_s > 0.0 {
            1.0 - (-h / body.pitch_lag_s).exp()
        } else {
            1.0
        };
        self.z_load += (z_now - self.z_load) * a_lt;
        let a_roll = if body.roll_lag_s > 0.0 {
            1.0 - (-h / body.roll_lag_s).exp()
        } else {
            1.0
        };
        self.ay_load += (self.lateral_accel_mps2 - self.ay_load) * a_roll;
        let a_front = body.wheelbase_m - body.cog_to_rear_axle_m;
        let fzf = (g * (body.cog_to_rear_axle_m + self.z_load * body.cog_height_m)
            / body.wheelbase_m)
            .max(0.0)
            / 2.0;
        let fzr =
            (g * (a_front - self.z_load * body.cog_height_m) / body.wheelbase_m).max(0.0) / 2.0;
        // Turning left (a_y > 0) loads the right wheels.
        let roll = body.mass_kg * self.ay_load * body.cog_height_m;
        let dfz_f = roll * body.roll_front_share / body.track_front_m;
        let dfz_r = roll * (1.0 - body.roll_front_share) / body.track_rear_m;
        let fz = [
            (fzf - dfz_f).max(0.0),
            (fzf + dfz_f).max(0.0),
            (fzr - dfz_r).max(0.0),
            (fzr + dfz_r).max(0.0),
        ];
        self.wheel_load_n = fz;
        fz
    }

    /// Where the wheels are and where they point this step.
    fn kinematics(&self) -> Kinematics {
        let (sf, cf) = sin_cos(self.steer_rad);
        let (sin_h, cos_h) = sin_cos(self.heading_rad);
        Kinematics {
            pos: self.wheel_positions(),
            sin_d: [sf, sf, 0.0, 0.0],
            cos_d: [cf, cf, 1.0, 1.0],
            sin_h,
            cos_h,
        }
    }

    /// Each wheel's speed by backward Euler (a safeguarded Newton on its equation), its
    /// tyre's longitudinal and lateral forces within the friction circle.
    fn step_wheels(
        &mut self,
        h: f64,
        fz: &[f64; 4],
        tb: &[f64; 4],
        drive: &Drive,
        kin: &Kinematics,
    ) -> Tyres {
        let w = &self.p.wheel;
        let r = w.radius_m;
        let (u0, lat0, yaw0) = (self.speed_mps, self.lateral_mps, self.yaw_rate_radps);
        // Cornering stiffness over the longitudinal curve's slope at zero slip.
        let c_x = w.burckhardt_c1 * w.burckhardt_c2 - w.burckhardt_c3;
        let stiffness_ratio = [
            w.front_cornering_stiffness_per_load / c_x,
            w.front_cornering_stiffness_per_load / c_x,
            w.rear_cornering_stiffness_per_load / c_x,
            w.rear_cornering_stiffness_per_load / c_x,
        ];
        let mut t = Tyres {
            fx: [0.0; 4],
            fy: [0.0; 4],
            omega_avg: [0.0; 4],
            v_long: [0.0; 4],
            v_lat: [0.0; 4],
        };
        let j = &drive.inertia;
        for k in 0..4 {
            let (v0, vy0) = kin.contact(k, u0, lat0, yaw0);
            t.v_long[k] = v0;
            t.v_lat[k] = vy0;
            let vref = v0.max(w.slip_speed_floor_mps);
            // tan α over the same rolling speed as the longitudinal slip.
            let s_y = if vy0 == 0.0 { 0.0 } else { vy0 / vref };
            let ratio = stiffness_ratio[k];
            let o0 = self.omega_radps[k];
            // The wheel's place across the road: a spinning car's wheels cross a split.
            let (x, y) = kin.pos[k];
            let mu = self.road.mu_at(k, self.y_m + x * kin.sin_h + y * kin.cos_h);
            let eq = WheelEquation {
                w,
                mu,
                fz: fz[k],
                r,
                vref,
                v0,
                s_y,
                ratio,
                j: j[k],
                o0,
                h,
                drive: drive.at_wheel[k],
                tb: tb[k],
            };
            let resid = |o: f64| eq.at(o);
            // The brake is friction: it stops the wheel but never turns it backwards.
            let (g0, _, f0) = resid(0.0);
            let o_new = if g0 >= 0.0 {
                t.fx[k] = f0;
                0.0
            } else {
                let mut lo = 0.0;
                let mut hi = (o0 + h / j[k] * (drive.at_wheel[k].max(0.0) + r * fz[k] * 2.0) + 1.0)
                    .max(v0 / r * 1.5 + 1.0);
                let mut o = o0.clamp(lo, hi);
                let mut force = None;
                for _ in 0..50 {
                    let (gv, dg, fv) = resid(o);
                    if gv > 0.0 {
                        hi = o;
                    } else {
                        lo = o;
                    }
                    let mut next = if dg > 0.0 {
                        o - gv / dg
                    } else {
                        0.5 * (lo + hi)
                    };
                    if !(next > lo && next < hi) {
                        next = 0.5 * (lo + hi);
                    }
                    // Newton converges quadratically here (the residual is smooth in o): a
                    // correction below 1e-7 relative leaves an error of order its square.
                    if (next - o).abs() < WHEEL_TOL * (1.0 + o.abs()) {
                        // The tyre force at the converged speed, to first order in this last
                        // correction: dg/do = j/h − r df/do.
                        force = Some(fv + (j[k] / h - dg) / r * (next - o));
                        o = next;
                        break;
                    }
                    o = next;
                }
                t.fx[k] = force.unwrap_or_else(|| resid(o).2);
                o
            };
            t.omega_avg[k] = 0.5 * (o0 + o_new);
            self.omega_radps[k] = o_new;
            let s_x = (v0 - o_new * r) / vref;
            self.slip[k] = s_x;
            // The lateral force of the same resultant slip: within the friction circle.
            if s_y != 0.0 {
                t.fy[k] = -combined_y(w, mu, s_x, s_y, ratio) * fz[k];
                // The wheel's force came from a first-order correction of its last Newton
                // step: held to the curve's peak, μ F_z, so the friction circle holds.
                let limit = mu * fz[k];
                let f = t.fx[k].hypot(t.fy[k]);
                if f > limit {
                    t.fx[k] *= limit / f;
                    t.fy[k] *= limit / f;
                }
            }
        }
        t
    }

    /// The body under the tyre forces (fx decelerates, fy pushes left in wheel axes), the
    /// rolling resistance and the drag; leaves the contact points' step-mean velocities in
    /// `tyres`, for their slip work.
    fn step_body(&mut self, h: f64, tyres: &mut Tyres, kin: &Kinematics) -> BodyStep {
        let body = &self.p.body;
        let g = body.mass_kg * body.gravity_mps2;
        let (v0, lat0, yaw0) = (self.speed_mps, self.lateral_mps, self.yaw_rate_radps);
        let (fx, fy) = (&tyres.fx, &tyres.fy);
        let (sin_d, cos_d, pos) = (&kin.sin_d, &kin.cos_d, &kin.pos);
        // Rolling resistance and drag oppose the longitudinal motion (a spinning car can
        // slide backwards).
        let f_roll = if v0 > 0.0 {
            body.rolling_resistance * g
        } else if v0 < 0.0 {
            -body.rolling_resistance * g
        } else {
            0.0
        };
        let f_aero = 0.5
            * body.air_density_kgm3
            * body.drag_coefficient
            * body.frontal_area_m2
            * v0
            * v0.abs();
        let decel: [f64; 4] = core::array::from_fn(|k| fx[k] * cos_d[k] + fy[k] * sin_d[k]);
        let side: [f64; 4] = core::array::from_fn(|k| -fx[k] * sin_d[k] + fy[k] * cos_d[k]);
        let f_total: f64 = decel.iter().sum::<f64>() + f_roll + f_aero;
        let f_side: f64 = side.iter().sum();
        // Yaw moment about the centre of gravity: x F_y − y F_x, with F_x = −decel forward.
        let m_yaw: f64 = (0..4)
            .map(|k| pos[k].0 * side[k] + pos[k].1 * decel[k])
            .sum();
        // The forces' impulse, then the body axes' turn over the step (an exact rotation of
        // the velocity: the axes turning under it changes its components, not its size).
        let ux = v0 - h * f_total / body.mass_kg;
        let vy = lat0 + h * f_side / body.mass_kg;
        let (sin_t, cos_t) = sin_cos(yaw0 * h);
        let mut v1 = ux * cos_t + vy * sin_t;
        let mut lat1 = -ux * sin_t + vy * cos_t;
        let mut yaw1 = yaw0 + h * m_yaw / body.yaw_inertia_kgm2;
        // The car comes to rest when its longitudinal speed passes zero with little
        // sideways motion left, or (turning or sliding) creeps below walking pace: brakes
        // and tyres hold it there, it does not reverse.
        let crosses = (v0 >= 0.0 && v1 < 0.0) || (v0 < 0.0 && v1 >= 0.0);
        let settled = lat1.abs() < REST_LATERAL_MPS && yaw1.abs() < REST_YAW_RADPS;
        let creeping = (lat1 != 0.0 || yaw1 != 0.0)
            && v1.hypot(lat1) < REST_CREEP_MPS
            && yaw1.abs() < REST_YAW_RADPS;
        if (crosses && settled) || creeping {
            v1 = 0.0;
            lat1 = 0.0;
            yaw1 = 0.0;
        }
        let v_avg = 0.5 * (v0 + v1);
        let lat_avg = 0.5 * (lat0 + lat1);
        let yaw_avg = 0.5 * (yaw0 + yaw1);
        self.accel_mps2 = (v1 - v0) / h;
        self.lateral_accel_mps2 = (lat1 - lat0) / h + v_avg * yaw_avg;
        self.speed_mps = v1;
        self.lateral_mps = lat1;
        self.yaw_rate_radps = yaw1;
        // The path's length.
        let path = if lat_avg == 0.0 {
            v_avg.abs()
        } else {
            v_avg.hypot(lat_avg)
        };
        self.distance_m += path * h;
        let (sin_p, cos_p) = sin_cos(self.heading_rad + 0.5 * h * yaw_avg);
        self.x_m += (v_avg * cos_p - lat_avg * sin_p) * h;
        self.y_m += (v_avg * sin_p + lat_avg * cos_p) * h;
        self.heading_rad += yaw_avg * h;
        for k in 0..4 {
            let (v1k, vy1k) = kin.contact(k, v1, lat1, yaw1);
            tyres.v_long[k] = 0.5 * (tyres.v_long[k] + v1k);
            tyres.v_lat[k] = 0.5 * (tyres.v_lat[k] + vy1k);
        }
        BodyStep {
            f_roll,
            f_aero,
            v_avg,
        }
    }

    /// The energy ledger, with the step-mean speeds the kinetic energy changes were made
    /// with. Returns the motors' electrical power (shaft power and losses), W.
    fn book_energy(
        &mut self,
        h: f64,
        tb: &[f64; 4],
        tyres: &Tyres,
        body: &BodyStep,
        drive: &Drive,
        om_avg: [f64; 2],
    ) -> f64 {
        let r = self.p.wheel.radius_m;
        let motors = [self.p.front_motor, self.p.rear_motor];
        let (fx, fy, omega_avg) = (&tyres.fx, &tyres.fy, &tyres.omega_avg);
        let l = &mut self.ledger;
        for k in 0..4 {
            l.friction_j[k] += tb[k] * omega_avg[k] * h;
            l.slip_j += fx[k] * (tyres.v_long[k] - r * omega_avg[k]) * h;
            if fy[k] != 0.0 {
                l.slip_j -= fy[k] * tyres.v_lat[k] * h;
            }
        }
        l.rolling_j += body.f_roll * body.v_avg * h;
        l.aero_j += body.f_aero * body.v_avg * h;
        let axle_avg = [
            0.5 * (omega_avg[0] + omega_avg[1]),
            0.5 * (omega_avg[2] + omega_avg[3]),
        ];
        let mut p_elec = 0.0;
        for k in 0..2 {
            let shaft = self.motor_torque_nm[k] * om_avg[k];
            let wheel = drive.axle[k] * axle_avg[k];
            // Motoring: shaft -> wheel loses; generating: wheel -> shaft loses.
            l.driveline_loss_j += (shaft - wheel).abs() * h;
            if shaft < 0.0 {
                l.regen_shaft_j += -shaft * h;
                l.regen_wheel_j += -wheel * h;
            }
            let m = &motors[k];
            // Without torque the inverter idles: its switching and the motor's iron losses are
            // counted only while it delivers torque (at zero torque a PMSM's drag is small).
            let active = self.motor_torque_nm[k].abs() > 0.5;
            let loss = m.copper_loss_w_per_nm2 * self.motor_torque_nm[k].powi(2)
                + if active {
                    m.iron_loss_w_per_radps * om_avg[k].abs() + m.standby_loss_w
                } else {
                    0.0
                };
            l.motor_loss_j += loss * h;
            p_elec += shaft + loss;
        }
        p_elec
    }

    /// The battery, Rint: P = (OCV − I R) I.
    fn step_battery(&mut self, h: f64, p_elec: f64) {
        let ocv = self.ocv();
        let b = &self.p.battery;
        let disc = (ocv * ocv - 4.0 * b.resistance_ohm * p_elec).max(0.0);
        let i = (ocv - disc.sqrt()) / (2.0 * b.resistance_ohm);
        self.battery_current_a = i;
        self.battery_voltage_v = ocv - i * b.resistance_ohm;
        self.soc -= i * h / (3600.0 * b.capacity_ah);
        self.ledger.battery_terminal_j += -self.battery_voltage_v * i * h;
        self.ledger.battery_loss_j += i * i * b.resistance_ohm * h;
    }

    fn check(&self) -> Result<(), NonFinite> {
        let at_us = (self.time_s * 1e6) as u64;
        let bad = |component| Err(NonFinite { component, at_us });
        if !(self.speed_mps.is_finite()
            && self.distance_m.is_finite()
            && self.accel_mps2.is_finite())
        {
            return bad("vehicle body");
        }
        if !self.omega_radps.iter().all(|o| o.is_finite()) {
            return bad("wheels and tyres");
        }
        if !(self.motor_torque_nm.iter().all(|t| t.is_finite()) && self.cvt_ratio.is_finite()) {
            return bad("motors and driveline");
        }
        if !(self.soc.is_finite() && self.battery_current_a.is_finite()) {
            return bad("battery");
        }
        Ok(())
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
