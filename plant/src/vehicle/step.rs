//! One step of the car: CVT, motors, drive, wheel loads, wheels, body, energy, battery.

use super::*;

/// The drivelines' torques at the wheels and the inertia each wheel carries, one step.
pub(super) struct Drive {
    /// Torque at each wheel (FL, FR, RL, RR), N·m.
    at_wheel: [f64; 4],
    /// Each wheel's inertia with its share of the reflected rotor, kg·m².
    inertia: [f64; 4],
    /// The motors' torques at the axles (front, rear), N·m.
    axle: [f64; 2],
}

/// Where the wheels are and where they point, one step.
pub(super) struct Kinematics {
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
pub(super) struct Tyres {
    /// Longitudinal force per wheel (positive decelerates), N.
    pub(super) fx: [f64; 4],
    /// Lateral force per wheel in wheel axes (positive left), N.
    pub(super) fy: [f64; 4],
    /// Each wheel's step-mean angular speed, rad/s.
    omega_avg: [f64; 4],
    /// Each contact point's velocity along and across its wheel: at the step's start from
    /// the wheels' step, its step mean after the body's, m/s.
    v_long: [f64; 4],
    v_lat: [f64; 4],
}

/// The body's step, for the energy ledger.
pub(super) struct BodyStep {
    f_roll: f64,
    f_aero: f64,
    v_avg: f64,
}

/// One wheel's backward-Euler equation for its new speed o over a step:
/// J (o − o0)/h = drive − T_brake + R F(o), F the tyre's longitudinal force.
pub(super) struct WheelEquation<'a> {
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
    /// The wheel's speed at the step's end, rad/s, and its tyre's longitudinal force, N:
    /// a Newton on the residual, safeguarded by bisection within a bracket. The brake is
    /// friction: it stops the wheel but never turns it backwards.
    pub(super) fn solve(&self) -> (f64, f64) {
        let resid = |o: f64| self.at(o);
        let (g0, _, f0) = resid(0.0);
        if g0 >= 0.0 {
            return (0.0, f0);
        }
        let (j, h, r) = (self.j, self.h, self.r);
        let mut lo = 0.0;
        let mut hi = (self.o0 + h / j * (self.drive.max(0.0) + r * self.fz * 2.0) + 1.0)
            .max(self.v0 / r * 1.5 + 1.0);
        let mut o = self.o0.clamp(lo, hi);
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
                force = Some(fv + (j / h - dg) / r * (next - o));
                o = next;
                break;
            }
            o = next;
        }
        (o, force.unwrap_or_else(|| resid(o).2))
    }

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
pub(super) const REST_LATERAL_MPS: f64 = 0.1;
pub(super) const REST_YAW_RADPS: f64 = 0.1;
/// Speed over the ground below which a turning or sliding car is at rest, m/s. Proposed.
pub(super) const REST_CREEP_MPS: f64 = 0.01;

impl Car {
    /// The CVT ratio, rate-limited towards its target. Returns the torque the ratio's change
    /// takes from the front wheels: it changes the front rotor's speed at the same wheel
    /// speed, and the power for that, J_m i ω_w² di/dt, is a torque J_m i ω_w di/dt.
    pub(super) fn step_cvt(&mut self, h: f64) -> f64 {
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
    pub(super) fn step_motors(&mut self, h: f64) {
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
    pub(super) fn drive(&mut self, t_ratio_change: f64) -> Drive {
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
    pub(super) fn wheel_loads(&mut self, h: f64) -> [f64; 4] {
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
    pub(super) fn kinematics(&self) -> Kinematics {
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
    pub(super) fn step_wheels(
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
            let (o_new, fx) = eq.solve();
            t.fx[k] = fx;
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
    pub(super) fn step_body(&mut self, h: f64, tyres: &mut Tyres, kin: &Kinematics) -> BodyStep {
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
    pub(super) fn book_energy(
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
    pub(super) fn step_battery(&mut self, h: f64, p_elec: f64) {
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

    pub(super) fn check(&self) -> Result<(), NonFinite> {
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
