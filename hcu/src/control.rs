//! One control step of the HCU: the drivers' targets, ABS, the valves' duties and
//! the valve drive frames.

use crate::*;

impl HcuApp {
    /// One control step: valve drive for the next period.
    pub(crate) fn control(&mut self, now: Instant) -> (HcuValveDriveFront, HcuValveDriveRear) {
        self.command_check
            .step(now, self.rx.pedal.get(), self.rx.vcu_cmd.get());
        self.refused
            .set(now, self.command_check.refused().is_some());
        let routine = self.routine_step(now);
        let mode = match routine {
            Some(_) => Mode::Coordinated,
            None => self.next_mode(),
        };
        self.enter(now, mode);
        let (mut front, mut rear) = Self::safe_valve_drive();
        self.pump_on = false;
        // The DBC's range and resolution (1 Hz) apply as the frames are made.
        front.pwm_freq_hz = self.control.pwm_hz;
        rear.pwm_freq_hz = self.control.pwm_hz;
        let dt = HcuValveDriveFront::INFO.cycle_time_us() as f64 * 1e-6;
        let Some(p) = self.rx.wheel_pressure.get().copied() else {
            // Fault: no valid pressure sensors, drivers off, ABS off.
            self.targets_mpa = [0.0; 4];
            self.setpoints_mpa = [0.0; 4];
            self.abs = [abs::WheelAbs::default(); 4];
            self.wheel_sample_at = None;
            return (front, rear);
        };
        let measured = p.pressure_per_wheel_mpa();
        if let Some(r) = routine {
            self.targets_mpa = r.targets_mpa;
            let mut actions = [abs::Action::Normal; 4];
            if let Some(w) = r.dump {
                actions[w] = abs::Action::Dump;
            }
            self.setpoints_mpa = core::array::from_fn(|k| match actions[k] {
                abs::Action::Dump => 0.0,
                _ => r.targets_mpa[k],
            });
            let duty = self.valve_duties(mode, &actions, measured, dt);
            self.drive(mode, &duty, r.pump, false, &mut front, &mut rear);
            return (front, rear);
        }
        let cmd = self.command().copied();
        self.targets_mpa = self.driver_targets(mode, cmd);
        let prefill = self.prefill_step(dt);
        if mode == Mode::Coordinated {
            for t in &mut self.targets_mpa {
                *t = t.max(prefill);
            }
        }
        let actions = self.wheel_actions(now, mode, measured, cmd, dt);
        let any_abs = self.abs.iter().any(abs::WheelAbs::active);
        let mut duty = self.valve_duties(mode, &actions, measured, dt);
        self.adjust(&mut duty);
        let pump_asked =
            cmd.is_some_and(|c| c.pump_cmd == dbc::vehicle::vcu_brake_cmd::PumpCmd::On);
        self.drive(mode, &duty, pump_asked, any_abs, &mut front, &mut rear);
        (front, rear)
    }

    /// The pre-fill of this step ([`prefill`]): the pressure every wheel's target is at
    /// least, MPa.
    fn prefill_step(&mut self, dt: f64) -> f64 {
        let reading = self.rx.pedal.get().map(|m| prefill::PedalReading {
            travel_mm: m.pedal_travel_mm,
            pressed: m.brake_switch == dbc::vehicle::sns_pedal::BrakeSwitch::Pressed,
            cycles: self.rx.pedal.sender_cycles(),
            cycle_s: SnsPedal::INFO.cycle_time_us() as f64 * 1e-6,
        });
        let was = self.prefill.active();
        let floor = self.prefill.step(&self.prefill_params, reading, dt);
        if self.prefill.active() && !was {
            tracing::info!(node = "HCU", mpa = floor, "pre-fill: the pedal moves fast");
        }
        floor
    }

    /// The valve and pump test, while it runs, drives the valves itself (coordinated): its
    /// command this step; it ends with its result, or aborts when the wheel pressures stay
    /// invalid ([`routine`]'s module documentation).
    fn routine_step(&mut self, now: Instant) -> Option<routine::Command> {
        let test = self.routine.as_mut()?;
        let measured = self
            .rx
            .wheel_pressure
            .get()
            .map(|p| p.pressure_per_wheel_mpa());
        match test.step(now, measured) {
            routine::Step::Drive(c) => return Some(c),
            routine::Step::Wait { began } => {
                if began {
                    tracing::warn!(
                        node = "HCU",
                        "valve and pump test: wheel pressures lost, the phase runs again once they are back"
                    );
                }
                return None;
            }
            routine::Step::Done => {
                self.routine_result = test.result().map(Ok);
                tracing::info!(node = "HCU", "valve and pump test done");
            }
            routine::Step::Aborted(why) => {
                self.routine_result = Some(Err(runtime::uds::nrc::GENERAL_REJECT));
                tracing::warn!(
                    node = "HCU",
                    ?why,
                    "valve and pump test aborted: no valid wheel pressures"
                );
            }
        }
        self.routine = None;
        None
    }

    /// The mode of this step: the safe-state monitor told, the controllers reset on a change.
    fn enter(&mut self, now: Instant, mode: Mode) {
        self.fault.set(now, mode == Mode::Fault);
        self.operational |= mode != Mode::Fault;
        if mode != self.mode {
            tracing::info!(node = "HCU", from = ?self.mode, to = ?mode, "mode change");
            for c in &mut self.controllers {
                c.reset();
            }
            self.mode = mode;
        }
    }

    /// Each wheel's action: ABS's, then split μ's limits on an axle's two wheels; the
    /// set-points they give, and the pressure plausibility of the wheels driven normally.
    fn wheel_actions(
        &mut self,
        now: Instant,
        mode: Mode,
        measured: [f64; 4],
        cmd: Option<VcuBrakeCmd>,
        dt: f64,
    ) -> [abs::Action; 4] {
        let mut actions = self.abs_actions(now, measured, cmd, dt);
        let setpoints = |actions: &[abs::Action; 4], targets: &[f64; 4]| {
            core::array::from_fn(|k| match actions[k] {
                abs::Action::Hold => measured[k],
                abs::Action::Dump => 0.0,
                abs::Action::Track(t) => t,
                abs::Action::Build | abs::Action::Normal => targets[k],
            })
        };
        // Split μ: an axle's wheels part only as far and as fast as the yaw allows.
        let active = self.abs.map(|a| a.active());
        self.split.step(
            &self.split_params,
            active,
            measured,
            setpoints(&actions, &self.targets_mpa),
            &mut actions,
            self.rx.inertial.get().map(|i| i.yaw_rate_radps),
            dt,
        );
        self.setpoints_mpa = setpoints(&actions, &self.targets_mpa);
        for k in 0..4 {
            let driven = mode == Mode::Coordinated && actions[k] == abs::Action::Normal;
            self.plausible
                .pressure(now, k, driven, measured[k], self.targets_mpa[k]);
        }
        actions
    }

    /// A tester's short-term valve adjustments (0x2F) in place of the duties, at standstill
    /// only: released when the car moves.
    fn adjust(&mut self, duty: &mut [pressure::ValveDuty; 4]) {
        if !self.io.iter().any(Option::is_some) {
            return;
        }
        if self.standing() {
            for (d, io) in duty.iter_mut().zip(self.io) {
                if let Some(io) = io {
                    *d = io;
                }
            }
        } else {
            tracing::warn!(node = "HCU", "valve adjustment released: the car moves");
            self.io = [None; 4];
        }
    }

    /// The driver's pressure per wheel, MPa: the VCU's target in the coordinated mode, the
    /// master cylinder's in the conventional mode.
    pub(crate) fn driver_targets(&self, mode: Mode, cmd: Option<VcuBrakeCmd>) -> [f64; 4] {
        match (mode, cmd) {
            (Mode::Coordinated, Some(c)) => {
                let gf = self.geometry.wheel_gain_n_per_pa(true) * 2.0 * 1e6;
                let gr = self.geometry.wheel_gain_n_per_pa(false) * 2.0 * 1e6;
                let (tf, tr) = (c.front_hyd_force_tgt_n / gf, c.rear_hyd_force_tgt_n / gr);
                [tf, tf, tr, tr]
            }
            _ => {
                [self.rx
                    .hu_status
                    .get()
                    .map_or(0.0, |h| h.master_cyl_pressure_mpa); 4]
            }
        }
    }

    /// Each wheel's ABS, on the HCU's own wheel-speed sensors, in either mode; the
    /// reference speed takes the over-ground sensor while it is valid and goes on from the
    /// wheels without it.
    pub(crate) fn abs_actions(
        &mut self,
        now: Instant,
        measured: [f64; 4],
        cmd: Option<VcuBrakeCmd>,
        dt: f64,
    ) -> [abs::Action; 4] {
        let mut actions = [abs::Action::Normal; 4];
        match self.rx.wheel_speed.get().copied() {
            Some(w) => {
                let omega = w.wheel_speed_per_wheel_radps();
                let ground = self.rx.speed.get().map(|v| reference::Ground {
                    speed_mps: v.vehicle_speed_kmh / 3.6,
                    accel_mps2: v.long_accel_mps2,
                    age_s: self
                        .rx
                        .speed
                        .accepted_at()
                        .map_or(0.0, |at| now.saturating_since(at).as_micros() as f64 * 1e-6),
                });
                let anchored = ground.is_some();
                let r = self.abs_params.wheel_radius_m;
                let all_in_abs = self.abs.iter().all(abs::WheelAbs::active);
                // The deceleration the calipers impose: Σ force per pascal × pressure over m.
                let (gf, gr) = (
                    self.geometry.wheel_gain_n_per_pa(true),
                    self.geometry.wheel_gain_n_per_pa(false),
                );
                let brakes_mps2 =
                    (gf * (measured[0] + measured[1]) + gr * (measured[2] + measured[3])) * 1e6
                        / self.abs_params.vehicle_mass_kg;
                let accel = self.rx.inertial.get().map(|i| i.long_accel_mps2);
                let v_ref = self.reference.step(
                    &self.abs_params,
                    ground,
                    accel,
                    omega.map(|o| o * r),
                    all_in_abs,
                    brakes_mps2,
                    dt,
                );
                // The wheel speeds' own spacing: 0 when no new sample came since the last step.
                let sample_at = self.rx.wheel_speed.accepted_at();
                let sample_dt = match (sample_at, self.wheel_sample_at) {
                    (Some(a), Some(b)) => a.saturating_since(b).as_micros() as f64 * 1e-6,
                    _ => dt,
                };
                self.wheel_sample_at = sample_at;
                // The driver brakes: the VCU asks for strength, or the master cylinder has pressure.
                let ap = &self.abs_params;
                let braking = cmd.is_some_and(|c| c.brake_strength_req > ap.braking_strength_min)
                    || self
                        .rx
                        .hu_status
                        .get()
                        .is_some_and(|h| h.master_cyl_pressure_mpa > ap.braking_master_min_mpa);
                let regenerating = cmd.is_some_and(|c| {
                    c.brake_mode == dbc::vehicle::vcu_brake_cmd::BrakeMode::Regenerative
                });
                for k in 0..4 {
                    self.plausible.speed(now, k, braking, omega[k] * r, v_ref);
                    let was = self.abs[k].active();
                    let input = abs::WheelInput {
                        omega: omega[k],
                        sample_dt,
                        v_ref,
                        pressure_mpa: measured[k],
                        target_mpa: self.targets_mpa[k],
                        braking,
                        regenerating,
                        anchored,
                    };
                    actions[k] = self.abs[k].step(&self.abs_params, input, dt);
                    if self.abs[k].active() != was {
                        tracing::debug!(node = "HCU", wheel = k, active = !was, "ABS");
                        self.controllers[k].reset();
                    }
                }
            }
            None => {
                self.abs = [abs::WheelAbs::default(); 4];
                self.reference = reference::Reference::default();
                self.wheel_sample_at = None;
            }
        }
        actions
    }

    /// The valves' duty per wheel: what ABS says, or the pressure controller towards the
    /// driver's target (coordinated) or the master cylinder through the open inlet
    /// (conventional).
    pub(crate) fn valve_duties(
        &mut self,
        mode: Mode,
        actions: &[abs::Action; 4],
        measured: [f64; 4],
        dt: f64,
    ) -> [pressure::ValveDuty; 4] {
        let mut duty = [pressure::ValveDuty::DEENERGISED; 4];
        for k in 0..4 {
            let (params, front) = (&self.control, k < 2);
            let tracking = matches!(actions[k], abs::Action::Track(_))
                || actions[k] == abs::Action::Normal && mode == Mode::Coordinated;
            if !tracking {
                // A controller that does not drive its wheel this step starts afresh when it
                // does again: its target's history and integrator belong to another phase.
                self.controllers[k].reset();
            }
            duty[k] = match actions[k] {
                abs::Action::Hold => pressure::ValveDuty::HOLD,
                abs::Action::Dump => pressure::ValveDuty {
                    inlet: 1.0,
                    outlet: 1.0,
                },
                abs::Action::Build => pressure::ValveDuty {
                    inlet: 0.0,
                    outlet: 0.0,
                },
                abs::Action::Track(t) => {
                    self.controllers[k].update(params, front, t, measured[k], dt)
                }
                abs::Action::Normal if mode == Mode::Coordinated => {
                    self.controllers[k].update(params, front, self.targets_mpa[k], measured[k], dt)
                }
                // Conventional: the master cylinder feeds the wheel through its open inlet.
                abs::Action::Normal => pressure::ValveDuty::DEENERGISED,
            };
        }
        duty
    }

    /// The valve-drive frames for `duty`, the mode valves and the reflux pump.
    pub(crate) fn drive(
        &mut self,
        mode: Mode,
        duty: &[pressure::ValveDuty; 4],
        pump_asked: bool,
        any_abs: bool,
        front: &mut HcuValveDriveFront,
        rear: &mut HcuValveDriveRear,
    ) {
        // A duty in percent; the DBC's 0.5 % resolution applies as the frame is encoded.
        let pct = |x: f64| x * 100.0;
        front.drive_enable = hcu_valve_drive_front::DriveEnable::Enabled;
        rear.drive_enable = hcu_valve_drive_rear::DriveEnable::Enabled;
        front.inlet_duty_fl_pct = pct(duty[0].inlet);
        front.outlet_duty_fl_pct = pct(duty[0].outlet);
        front.inlet_duty_fr_pct = pct(duty[1].inlet);
        front.outlet_duty_fr_pct = pct(duty[1].outlet);
        rear.inlet_duty_rl_pct = pct(duty[2].inlet);
        rear.outlet_duty_rl_pct = pct(duty[2].outlet);
        rear.inlet_duty_rr_pct = pct(duty[3].inlet);
        rear.outlet_duty_rr_pct = pct(duty[3].outlet);
        if mode == Mode::Coordinated {
            front.mode_valve2 = hcu_valve_drive_front::ModeValve2::Energised;
            rear.mode_valve1 = hcu_valve_drive_rear::ModeValve1::Energised;
            rear.mode_valve3 = hcu_valve_drive_rear::ModeValve3::Energised;
        }
        // The reflux pump returns what ABS dumps, in either mode.
        rear.pump_cmd = if (mode == Mode::Coordinated && pump_asked) || any_abs {
            hcu_valve_drive_rear::PumpCmd::On
        } else {
            hcu_valve_drive_rear::PumpCmd::Off
        };
        self.pump_on = rear.pump_cmd == hcu_valve_drive_rear::PumpCmd::On;
    }

    /// The valve drive of the safe state: drivers disabled, every valve de-energised, pump off.
    pub fn safe_valve_drive() -> (HcuValveDriveFront, HcuValveDriveRear) {
        (
            HcuValveDriveFront {
                drive_enable: hcu_valve_drive_front::DriveEnable::Disabled,
                mode_valve2: hcu_valve_drive_front::ModeValve2::Deenergised,
                inlet_duty_fl_pct: 0.0,
                outlet_duty_fl_pct: 0.0,
                inlet_duty_fr_pct: 0.0,
                outlet_duty_fr_pct: 0.0,
                ..HcuValveDriveFront::default()
            },
            HcuValveDriveRear {
                drive_enable: hcu_valve_drive_rear::DriveEnable::Disabled,
                mode_valve1: hcu_valve_drive_rear::ModeValve1::Deenergised,
                mode_valve3: hcu_valve_drive_rear::ModeValve3::Deenergised,
                pump_cmd: hcu_valve_drive_rear::PumpCmd::Off,
                inlet_duty_rl_pct: 0.0,
                outlet_duty_rl_pct: 0.0,
                inlet_duty_rr_pct: 0.0,
                outlet_duty_rr_pct: 0.0,
                ..HcuValveDriveRear::default()
            },
        )
    }
}
