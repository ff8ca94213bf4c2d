//! What the plant records: one sample every `trace_every_us`, and once at the end.

use super::*;

/// One recorded sample of the plant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WorldSample {
    /// Time, s.
    pub t_s: f64,
    /// Vehicle speed, m/s.
    pub speed_mps: f64,
    /// Distance, m.
    pub distance_m: f64,
    /// Acceleration, m/s².
    pub accel_mps2: f64,
    /// Driver's braking strength.
    pub z_demand: f64,
    /// Wheel-cylinder pressures, Pa.
    pub wheel_pa: [f64; 4],
    /// Wheel speeds, rad/s.
    pub omega_radps: [f64; 4],
    /// Slip per wheel.
    pub slip: [f64; 4],
    /// Motor torques (front, rear), N·m.
    pub motor_nm: [f64; 2],
    /// CVT ratio.
    pub cvt_ratio: f64,
    /// SOC.
    pub soc: f64,
    /// Hydraulic braking force at the tyres (front axle, rear axle), N.
    pub hydraulic_force_n: [f64; 2],
    /// Regenerative braking force at the tyres (front, rear), N.
    pub motor_force_n: [f64; 2],
    /// Energy into the battery's terminals so far, J.
    pub energy_recovered_j: f64,
    /// Tyre–road braking force per wheel (FL, FR, RL, RR; positive decelerates), N.
    pub tyre_force_n: [f64; 4],
    /// Motor speeds (front, rear), rad/s.
    pub motor_speed_radps: [f64; 2],
    /// Battery terminal voltage, V.
    pub battery_voltage_v: f64,
    /// Battery current (positive: discharging), A.
    pub battery_current_a: f64,
    /// Inlet valves' energised fraction per wheel (FL, FR, RL, RR; 1 = closed), with
    /// their driver powered, 0–1.
    pub inlet_duty: [f64; 4],
    /// Outlet valves' energised fraction per wheel (1 = open), 0–1.
    pub outlet_duty: [f64; 4],
    /// Reflux pump motor speed, r/min.
    pub pump_rpm: f64,
    /// Mode valves 1 (simulator, energised = open), 2 and 3 (front and rear isolation,
    /// energised = closed) energised, with their driver powered (paper Fig. 4).
    pub mode_valves: [bool; 3],
    /// Road-wheel steering angle (positive left), rad.
    pub steer_rad: f64,
    /// Yaw rate (positive left), rad/s.
    pub yaw_rate_radps: f64,
    /// Heading from the start's direction (positive left), rad.
    pub heading_rad: f64,
    /// Position along the start's direction, m.
    pub x_m: f64,
    /// Lateral offset from the start's line (positive left), m.
    pub y_m: f64,
    /// Lateral velocity in body axes (positive left), m/s.
    pub lateral_mps: f64,
    /// Lateral acceleration in body axes (positive left), m/s².
    pub lateral_accel_mps2: f64,
    /// Tyre lateral force per wheel in wheel axes (positive left), N.
    pub tyre_lateral_force_n: [f64; 4],
    /// Vertical load per wheel, N.
    pub wheel_load_n: [f64; 4],
}

impl World {
    pub(crate) fn sample(&self, z: f64) -> WorldSample {
        let c = &self.car;
        let r = c.params().wheel.radius_m;
        let tb = c.brake_torque_nm;
        let cmd = self.hu.commands();
        let powered = [
            cmd.front_enabled,
            cmd.front_enabled,
            cmd.rear_enabled,
            cmd.rear_enabled,
        ];
        WorldSample {
            // Divided, not multiplied by 1e-6: the nearest double to the grid time (1.34, not 1.3399999999999999).
            t_s: self.t_us as f64 / 1e6,
            speed_mps: c.speed_mps,
            distance_m: c.distance_m,
            accel_mps2: c.accel_mps2,
            z_demand: z,
            wheel_pa: match &self.external {
                Some((_, held)) => *held,
                None => self.hu.wheel_pressures_pa(),
            },
            omega_radps: c.omega_radps,
            slip: c.slip,
            motor_nm: c.motor_torque_nm,
            cvt_ratio: c.cvt_ratio,
            soc: c.soc,
            hydraulic_force_n: [(tb[0] + tb[1]) / r, (tb[2] + tb[3]) / r],
            motor_force_n: [
                -c.motor_axle_torque_nm[0] / r,
                -c.motor_axle_torque_nm[1] / r,
            ],
            energy_recovered_j: c.ledger.battery_terminal_j,
            tyre_force_n: c.tyre_force_n,
            motor_speed_radps: c.motor_speed_radps,
            battery_voltage_v: c.battery_voltage_v,
            battery_current_a: c.battery_current_a,
            inlet_duty: core::array::from_fn(|k| if powered[k] { cmd.inlet_duty[k] } else { 0.0 }),
            outlet_duty: core::array::from_fn(
                |k| {
                    if powered[k] {
                        cmd.outlet_duty[k]
                    } else {
                        0.0
                    }
                },
            ),
            pump_rpm: self.hu.pump_rpm(),
            mode_valves: [
                cmd.valve1 && cmd.rear_enabled,
                cmd.valve2 && cmd.front_enabled,
                cmd.valve3 && cmd.rear_enabled,
            ],
            steer_rad: c.steer_rad,
            yaw_rate_radps: c.yaw_rate_radps,
            heading_rad: c.heading_rad,
            x_m: c.x_m,
            y_m: c.y_m,
            lateral_mps: c.lateral_mps,
            lateral_accel_mps2: c.lateral_accel_mps2,
            tyre_lateral_force_n: c.tyre_lateral_force_n,
            wheel_load_n: c.wheel_load_n,
        }
    }

    /// Record a sample, within the reserved capacity (no allocation in the step loop;
    /// a streamed trace grows past it only when not drained in time).
    pub(crate) fn record(&mut self, z: f64) {
        if self.trace.len() < self.trace.capacity() || self.trace_streamed {
            let s = self.sample(z);
            self.trace.push(s);
        }
    }

    /// Record the state at the end of a run (once), so the trace ends where the run ends.
    pub fn record_final(&mut self) {
        let now = self.t_us as f64 / 1e6;
        if self.trace_every_us > 0 && self.trace.last().is_none_or(|s| s.t_s < now) {
            let z = self.driver.z_at(now).max(0.0);
            self.trace.reserve(1);
            let s = self.sample(z);
            self.trace.push(s);
        }
    }
}
