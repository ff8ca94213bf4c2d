//! Anti-lock braking by logic thresholds on wheel deceleration and slip
//! (paper §5.4; Bosch-style cycle as read in model-notes.md).
//!
//! Per wheel, every control step (5 ms):
//! build → (R·dω/dt < −a) hold → (slip > λ1) dump (or dump at once when the
//! slip passes λ1 without the sharp deceleration) → (R·dω/dt > −a, or the pressure
//! down to `dump_floor_fraction` of the lock-up's) hold →
//! (R·dω/dt > +A) boost → (below +A) hold → (below +a) stepped build →
//! (R·dω/dt < −a or slip > λmax) dump again. Guards: a hold ends after
//! `hold_max_s`; a dump restarts if the slip stays above λ1 for
//! `slip_recheck_s` without the wheel reaching +a. Below `exit_speed_kmh` (walking
//! pace by default) the cycle ends: a wheel it acted on in this stop (its cycle still
//! running, or ended above the exit speed by building back to the target) holds the pressure it re-applies
//! after a lock-up (a fraction of the lock-up pressure, never more than the driver's)
//! until the car is down to `stop_hold_end_kmh`, so no wheel locks in the last metres,
//! then takes the driver's pressure to hold the car; with `stop_hold_end_kmh` at the
//! exit speed or above, the wheels take the driver's pressure at the exit speed and may
//! lock, as in the paper (§5.4, 10 km/h: the §5 scenario files set it). ABS also ends
//! when the driver's target falls below the pressure ABS holds.
//!
//! Control law only: wheel speed, reference speed, pressures and `dt` in,
//! phase and valve action out.

/// Thresholds of the ABS (model-notes.md, all proposed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AbsParams {
    /// −a: wheel deceleration that starts a hold, m/s² (positive number). Proposed (12).
    pub decel_threshold_mps2: f64,
    /// +a: wheel acceleration below which pressure is built in steps, m/s². Proposed (3).
    pub accel_threshold_mps2: f64,
    /// +A: wheel acceleration above which pressure is boosted, m/s². Proposed (15).
    pub boost_threshold_mps2: f64,
    /// λ1: slip that starts a dump, 1. Proposed (0.18: the plant's tyre, a Burckhardt
    /// curve scaled to the road's μ, peaks at slip ≈ 0.17 on every road; the comparison
    /// with model-notes.md's 0.12 is there, under "Calibration studies").
    pub slip_dump: f64,
    /// Slip without which a sharp deceleration (−a) starts no hold and no dump: the
    /// deceleration predicts a lock-up only on a wheel that already slips, 1. Proposed
    /// (λ1/2 = 0.09: a pressure step decelerates a wheel far past −a at slip 0.02).
    pub slip_predict: f64,
    /// After a dump, the pressure is first re-applied at once to this fraction of the
    /// pressure the wheel locked at, then built in steps, 1. Proposed (0.8).
    pub reapply_fraction: f64,
    /// λmax: slip that dumps again during the stepped build, 1. Proposed (0.28: λ1 + 0.1,
    /// as model-notes.md's 0.12 / 0.22).
    pub slip_max: f64,
    /// Pressure added per step of the stepped build, MPa. Proposed (0.08 MPa / 20 ms).
    pub step_mpa: f64,
    /// Pressure added per step while boosting, MPa. Proposed: a fast build that one
    /// valve pulse can follow (an open inlet would rise the rear caliper by ~5 MPa in 5 ms).
    pub boost_step_mpa: f64,
    /// Period of the stepped build, s. Proposed (20 ms).
    pub step_period_s: f64,
    /// During the stepped build, −a (on a wheel past `slip_predict`) dumps (true: Bosch's
    /// rule as model-notes.md writes it), or it only holds until the slip passes λ1, as in
    /// the first cycle (false). Proposed (false): dumping on −a kept the build from ever
    /// reaching the lock-up pressure (emergency stops 1.3-1.5 × the adhesion limit on
    /// μ 0.5-1.0, `rig/tests/emergency.rs`, against 1.15-1.26 × with false).
    pub step_build_decel_dumps: bool,
    /// Longest hold, s. Proposed (50–100 ms).
    pub hold_max_s: f64,
    /// Slip above λ1 this long without reaching +a dumps again, s. Proposed (20 ms).
    pub slip_recheck_s: f64,
    /// Vehicle speed below which ABS ends, km/h. Proposed (5 km/h, walking pace: the
    /// wheel-speed sensors' 0.02 rad/s resolve 0.03 km/h at the wheel, so slip is still
    /// read to 1 % there, and a wheel locked below it slides at most 0.2 m on μ 0.5;
    /// production ABS ends at 2–5 km/h). §5.4 ends at 10 km/h: the §5 scenario files set it.
    pub exit_speed_kmh: f64,
    /// Vehicle speed down to which a wheel ABS acted on holds its re-apply pressure after
    /// the cycle ended at `exit_speed_kmh`, km/h. Proposed (1 km/h: a wheel locked below
    /// it slides under 2 cm on μ 0.3; the sensors still read slip there to ~3 %). At
    /// `exit_speed_kmh` or above: no hold, the driver's pressure at the exit speed.
    pub stop_hold_end_kmh: f64,
    /// Time constant of the wheel-deceleration filter, s. Proposed (the 0.02 rad/s
    /// resolution of the wheel-speed sensors is 1.4 m/s² per 5 ms step unfiltered).
    pub accel_filter_s: f64,
    /// Wheel rolling radius, m. Table 1.
    pub wheel_radius_m: f64,
    /// Braking strength above which the VCU's request counts as the driver braking (ABS may
    /// act), 1. Proposed: the VCU's `z_release` (0.005).
    pub braking_strength_min: f64,
    /// Master-cylinder pressure above which the driver brakes without a VCU request (the
    /// conventional mode), MPa. Proposed: the VCU's `caliper_rest_mpa` (0.05).
    pub braking_master_min_mpa: f64,
    /// Without the over-ground speed sensor the reference speed falls at the car's
    /// deceleration as the HCU sees it plus this, m/s² (`reference.rs`). Proposed (0.5:
    /// a reference that leads the car is never corrected by a wheel, one that trails it
    /// is, by every wheel that spins back up; on ice 0.5 m/s² is half the car's own).
    pub reference_margin_mps2: f64,
    /// Without the over-ground speed sensor but with the accelerometer, the reference falls
    /// at the car's deceleration as the accelerometer reads it plus this, m/s². Proposed
    /// (0.2: a calibrated MEMS accelerometer's offset, ~0.05 m/s², and the signal's
    /// 0.01 m/s² steps, with room; the body's pitch under braking makes it read more
    /// deceleration, not less, so the reference trails the car and a wheel re-anchors it).
    pub reference_accel_margin_mps2: f64,
    /// The fastest the reference falls without the ground sensor, m/s². Proposed (11:
    /// μ 1.1, the most a tyre gives on dry asphalt).
    pub reference_max_decel_mps2: f64,
    /// Vehicle mass, kg, for the brakes' deceleration in the reference speed. Table 1
    /// (1800).
    pub vehicle_mass_kg: f64,
    /// A lock-up's first dump ends at this fraction of the pressure the wheel locked at,
    /// if the wheel's deceleration has not ended it before, 1. Proposed (0.75): the dump
    /// ends on the deceleration back above −a, but the valve's and the wheel's lag carry
    /// it on (μ 0.85 from 50 km/h: 8.9 to 3.2 MPa, where the tyre's peak needs about 6);
    /// on the emergency grid (`rig/tests/emergency.rs`) the lowest mean deceleration under
    /// ABS from 50 km/h up is 0.896, 0.896, 0.903, 0.903 μ g with 0.6, 0.7, 0.75, 0.8, the
    /// worst stop after the fill 1.184, 1.178, 1.201, 1.184 × the limit. A wheel that still slips dumps again without it, so a road
    /// whose grip falls is followed. 0: no floor. Only with the over-ground sensor's
    /// reference (`WheelInput::anchored`): without it a wheel must spin back up to the
    /// car's speed after a dump to re-anchor the reference (μ 0.1 with the floor: 21 % off).
    pub dump_floor_fraction: f64,
}

impl Default for AbsParams {
    fn default() -> Self {
        AbsParams {
            decel_threshold_mps2: 12.0,
            accel_threshold_mps2: 3.0,
            boost_threshold_mps2: 15.0,
            slip_dump: 0.18,
            slip_predict: 0.09,
            reapply_fraction: 0.8,
            slip_max: 0.28,
            step_mpa: 0.08,
            boost_step_mpa: 0.3,
            step_period_s: 0.02,
            step_build_decel_dumps: false,
            hold_max_s: 0.08,
            slip_recheck_s: 0.02,
            exit_speed_kmh: 5.0,
            stop_hold_end_kmh: 1.0,
            accel_filter_s: 0.01,
            wheel_radius_m: 0.36,
            braking_strength_min: 0.005,
            braking_master_min_mpa: 0.05,
            reference_margin_mps2: 0.5,
            reference_accel_margin_mps2: 0.2,
            reference_max_decel_mps2: 11.0,
            vehicle_mass_kg: 1800.0,
            dump_floor_fraction: 0.75,
        }
    }
}

/// Where a wheel is in the ABS cycle.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Phase {
    /// ABS not acting: the pressure controller follows its target.
    Off,
    /// Holding after the wheel decelerated past −a.
    HoldDecel,
    /// Dumping pressure.
    Dump,
    /// Holding while the wheel recovers.
    HoldRecover,
    /// Building fast: the wheel accelerates past +A.
    Boost,
    /// Building in small steps towards the driver's target.
    StepBuild,
    /// Below the exit speed: holding the re-apply pressure until the car is down to
    /// `stop_hold_end_kmh`.
    StopHold,
}

/// What ABS does with a wheel's valves this step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Action {
    /// Not acting: the normal pressure control applies.
    Normal,
    /// Inlet and outlet closed.
    Hold,
    /// Inlet closed, outlet open.
    Dump,
    /// Inlet open, outlet closed.
    Build,
    /// Follow this pressure, MPa, with the pressure controller.
    Track(f64),
}

/// What one wheel's ABS reads in a control step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelInput {
    /// Wheel speed, rad/s.
    pub omega: f64,
    /// Time since the sample of the last step, s: 0 when no new sample came (the
    /// wheel's acceleration is then kept, not read as zero).
    pub sample_dt: f64,
    /// Reference vehicle speed, m/s.
    pub v_ref: f64,
    /// The wheel's measured pressure, MPa.
    pub pressure_mpa: f64,
    /// Its hydraulic target, MPa.
    pub target_mpa: f64,
    /// The driver brakes at all (the target may be zero while the motors brake).
    pub braking: bool,
    /// The VCU brakes regeneratively (`VCU_BrakeCmd.BrakeMode`): the motors brake the
    /// wheels beside the hydraulics, and ABS's entry hands their share to the hydraulics.
    pub regenerating: bool,
    /// The reference speed is the over-ground sensor's (valid): a wheel recovering after
    /// a dump need not spin up to the car's speed for the reference to know it. Without
    /// it the wheels are the reference's only speed (the accelerometer's integral
    /// drifts by its error), so a recovering wheel is let spin up.
    pub anchored: bool,
}

/// A stepped pressure: its target and the time since its last step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Steps {
    /// The pressure followed, MPa.
    target_mpa: f64,
    /// Time since the last step, s.
    timer_s: f64,
}

impl Steps {
    /// From `target_mpa`, the next step a period away.
    fn from(target_mpa: f64) -> Steps {
        Steps {
            target_mpa,
            timer_s: 0.0,
        }
    }
}

/// Where a wheel is in the ABS cycle ([`Phase`]), with what that part of the cycle holds.
#[derive(Clone, Copy, Debug, PartialEq)]
enum State {
    Off,
    HoldDecel,
    /// Dumping, down to `floor_mpa` at most (`dump_floor_fraction` of the lock-up's; 0
    /// for a dump again). `reached_accel`: the wheel passed +a since the lock-up.
    Dump {
        floor_mpa: f64,
        reached_accel: bool,
    },
    /// Holding while the wheel recovers; `slip_timer_s`: how long it has slipped past λ1
    /// without reaching +a.
    HoldRecover {
        reached_accel: bool,
        slip_timer_s: f64,
    },
    Boost(Steps),
    StepBuild(Steps),
    /// Below the exit speed: the pressure held, stepped down if the wheel still locks.
    StopHold(Steps),
}

impl State {
    fn phase(self) -> Phase {
        match self {
            State::Off => Phase::Off,
            State::HoldDecel => Phase::HoldDecel,
            State::Dump { .. } => Phase::Dump,
            State::HoldRecover { .. } => Phase::HoldRecover,
            State::Boost(_) => Phase::Boost,
            State::StepBuild(_) => Phase::StepBuild,
            State::StopHold(_) => Phase::StopHold,
        }
    }

    /// The recovery hold after a dump.
    fn recovering(reached_accel: bool) -> State {
        State::HoldRecover {
            reached_accel,
            slip_timer_s: 0.0,
        }
    }
}

/// One wheel's ABS.
#[derive(Clone, Copy, Debug)]
pub struct WheelAbs {
    state: State,
    /// Time in the current phase, s.
    timer_s: f64,
    last_omega: Option<f64>,
    accel_mps2: f64,
    last_slip: f64,
    /// The pressure at the last dump's start (where the wheel locked), MPa.
    lock_mpa: f64,
    /// The driver's hydraulic target then, MPa, when the motors braked too (none: no
    /// lock-up in this cycle, or one on the hydraulics alone). What the target gained
    /// since is braking the wheel locked with that the hydraulics did not carry: the
    /// motors' share, handed to the hydraulics as regeneration is withdrawn.
    lock_target_mpa: Option<f64>,
}

impl Default for WheelAbs {
    fn default() -> Self {
        WheelAbs {
            state: State::Off,
            timer_s: 0.0,
            last_omega: None,
            accel_mps2: 0.0,
            last_slip: 0.0,
            lock_mpa: 0.0,
            lock_target_mpa: None,
        }
    }
}

impl WheelAbs {
    /// The phase after the last step.
    pub fn phase(&self) -> Phase {
        self.state.phase()
    }

    /// True while ABS acts on this wheel (its cycle, or the hold below the exit speed).
    pub fn active(&self) -> bool {
        self.state != State::Off
    }

    /// True while ABS cycles on this wheel (above the exit speed).
    pub fn cycling(&self) -> bool {
        !matches!(self.state, State::Off | State::StopHold(_))
    }

    /// Filtered wheel acceleration R·dω/dt, m/s².
    pub fn accel_mps2(&self) -> f64 {
        self.accel_mps2
    }

    /// Slip of the last step.
    pub fn slip(&self) -> f64 {
        self.last_slip
    }

    fn go(&mut self, state: State) {
        self.state = state;
        self.timer_s = 0.0;
    }

    /// Dump a wheel that is locking up at `pressure_mpa` with the driver's hydraulic
    /// target at `target_mpa`, the motors braking too when `regenerating` (remembered for
    /// the re-apply, and for the hold below the exit speed, until the stop ends), down to
    /// `floor` times that pressure at most.
    fn lock_up(
        &mut self,
        floor: f64,
        pressure_mpa: f64,
        target_mpa: f64,
        regenerating: bool,
    ) -> Action {
        self.go(State::Dump {
            floor_mpa: floor * pressure_mpa,
            reached_accel: false,
        });
        self.lock_mpa = pressure_mpa;
        self.lock_target_mpa = regenerating.then_some(target_mpa);
        Action::Dump
    }

    /// The re-apply pressure after a lock-up, MPa: a fraction of the braking the wheel
    /// locked with (the pressure then and what the target gained since), never more than
    /// the target. None before the cycle's first lock-up (or after one at no pressure and
    /// no motor braking: nothing to re-apply a fraction of).
    fn reapply_mpa(&self, p: &AbsParams, target_mpa: f64) -> Option<f64> {
        let handed = self
            .lock_target_mpa
            .map_or(0.0, |t| (target_mpa - t).max(0.0));
        (self.lock_mpa > 0.0 || self.lock_target_mpa.is_some())
            .then(|| (p.reapply_fraction * (self.lock_mpa + handed)).min(target_mpa))
    }

    /// Build again: at once to a fraction of the braking the wheel locked with (never
    /// below what it has), then in steps towards the driver's target. The braking it
    /// locked with is the pressure then and what the target gained since: a wheel that
    /// the motors locked, their torque handed to the hydraulics when ABS withdrew it,
    /// gets that torque back as pressure at once, not in steps from the little it had.
    fn rebuild(&mut self, p: &AbsParams, pressure_mpa: f64, target_mpa: f64) -> Action {
        let reapply = self.reapply_mpa(p, target_mpa).unwrap_or(0.0);
        let target = pressure_mpa.max(reapply);
        self.go(State::StepBuild(Steps::from(target)));
        Action::Track(target)
    }

    /// One control step of `dt` s on what the wheel reads (`w`).
    ///
    /// The acceleration is differenced over the samples' own spacing, so that a sample
    /// late on the bus (or two in one control step) does not read as a spike.
    pub fn step(&mut self, p: &AbsParams, w: WheelInput, dt: f64) -> Action {
        let WheelInput {
            omega,
            sample_dt,
            v_ref,
            pressure_mpa,
            target_mpa,
            braking,
            regenerating,
            anchored,
        } = w;
        if !(omega.is_finite() && v_ref.is_finite() && dt > 0.0) {
            *self = WheelAbs::default();
            return Action::Normal;
        }
        let (a, slip) = self.observe(p, omega, sample_dt, v_ref);
        self.timer_s += dt;
        let kmh = v_ref * 3.6;
        if !braking {
            // The stop is over: the next one starts with no lock-up to remember.
            self.lock_mpa = 0.0;
            self.lock_target_mpa = None;
        }
        if !braking
            || kmh < p.exit_speed_kmh
                && !self.stop_hold(p, kmh, (pressure_mpa, target_mpa), (a, slip), dt)
        {
            if self.state != State::Off {
                self.go(State::Off);
            }
            return Action::Normal;
        }
        if let State::StopHold(hold) = self.state {
            return Action::Track(hold.target_mpa);
        }
        // The dump's floor only while the ground sensor gives the reference: without it a
        // wheel must spin back up to the car's speed after a dump to re-anchor it.
        let floor = if anchored { p.dump_floor_fraction } else { 0.0 };
        match self.state {
            State::Off => {
                // ABS starts on slip: past λ1 it dumps at once; a sharp deceleration (−a)
                // on a wheel that already slips past `slip_predict` predicts the lock-up and
                // starts the cycle with a hold. Deceleration alone (a pressure step on a
                // gripping tyre) starts nothing.
                if slip > p.slip_dump {
                    return self.lock_up(floor, pressure_mpa, target_mpa, regenerating);
                }
                if a < -p.decel_threshold_mps2 && slip > p.slip_predict {
                    self.go(State::HoldDecel);
                    return Action::Hold;
                }
                Action::Normal
            }
            State::HoldDecel => {
                if slip > p.slip_dump {
                    self.lock_up(floor, pressure_mpa, target_mpa, regenerating)
                } else if self.timer_s > p.hold_max_s {
                    // The wheel did not slip: it was a false alarm, build on.
                    self.rebuild(p, pressure_mpa, target_mpa)
                } else {
                    Action::Hold
                }
            }
            State::Dump {
                floor_mpa,
                reached_accel,
            } => {
                if a > -p.decel_threshold_mps2 || pressure_mpa < floor_mpa {
                    self.go(State::recovering(reached_accel));
                    Action::Hold
                } else {
                    Action::Dump
                }
            }
            State::HoldRecover {
                reached_accel,
                slip_timer_s,
            } => self.hold_recover(
                p,
                (a, slip),
                (pressure_mpa, target_mpa),
                (reached_accel, slip_timer_s),
                anchored,
                dt,
            ),
            State::Boost(steps) => self.boost(p, a, target_mpa, steps, dt),
            State::StepBuild(steps) => {
                self.step_build(p, (a, slip), (pressure_mpa, target_mpa), steps, floor, dt)
            }
            State::StopHold(hold) => Action::Track(hold.target_mpa),
        }
    }

    /// Below the exit speed at `kmh`: true while a wheel ABS acted on holds its re-apply
    /// pressure (`step_target_mpa`), down to `stop_hold_end_kmh`; a wheel that slips past
    /// λ1 there and still decelerates (the hold too much for the road; not a wheel
    /// spinning back up from the cycle's last dump) steps its hold down to the re-apply
    /// fraction of what it has, once a step period.
    fn stop_hold(
        &mut self,
        p: &AbsParams,
        kmh: f64,
        (pressure_mpa, target_mpa): (f64, f64),
        (a, slip): (f64, f64),
        dt: f64,
    ) -> bool {
        if kmh < p.stop_hold_end_kmh {
            return false;
        }
        let State::StopHold(mut hold) = self.state else {
            // A wheel whose cycle ended above the exit speed (built back to the target)
            // holds too: the target may rise again below it, where no cycle catches a
            // lock-up.
            let reapply = self.reapply_mpa(p, target_mpa);
            if self.state == State::Off && reapply.is_none() {
                return false;
            }
            let hold = reapply.unwrap_or(pressure_mpa);
            self.go(State::StopHold(Steps::from(hold.min(target_mpa))));
            return true;
        };
        hold.timer_s += dt;
        if slip > p.slip_dump && a < 0.0 && hold.timer_s >= p.step_period_s {
            hold.timer_s = 0.0;
            hold.target_mpa = p.reapply_fraction * hold.target_mpa.min(pressure_mpa);
        }
        hold.target_mpa = hold.target_mpa.min(target_mpa);
        self.state = State::StopHold(hold);
        true
    }

    /// The wheel's acceleration at its circumference (from a new speed sample,
    /// filtered), m/s², and its slip against the reference speed.
    fn observe(&mut self, p: &AbsParams, omega: f64, sample_dt: f64, v_ref: f64) -> (f64, f64) {
        let r = p.wheel_radius_m;
        if sample_dt > 0.0 || self.last_omega.is_none() {
            let raw = match self.last_omega {
                Some(o) if sample_dt > 0.0 => r * (omega - o) / sample_dt,
                _ => 0.0,
            };
            self.last_omega = Some(omega);
            let k = if p.accel_filter_s > 0.0 {
                sample_dt / (sample_dt + p.accel_filter_s)
            } else {
                1.0
            };
            self.accel_mps2 += (raw - self.accel_mps2) * k;
        }
        let a = self.accel_mps2;
        let slip = if v_ref > 0.5 {
            ((v_ref - omega * r) / v_ref).clamp(-1.0, 1.0)
        } else {
            0.0
        };
        self.last_slip = slip;
        (a, slip)
    }

    /// Holding after a dump while the wheel recovers (whether it passed +a since the
    /// lock-up, how long it has slipped past λ1 without): boost on a strong spin-up,
    /// dump again if it keeps slipping, re-apply once it has recovered.
    fn hold_recover(
        &mut self,
        p: &AbsParams,
        (a, slip): (f64, f64),
        (pressure_mpa, target_mpa): (f64, f64),
        (mut reached_accel, mut slip_timer_s): (bool, f64),
        anchored: bool,
        dt: f64,
    ) -> Action {
        if a > p.accel_threshold_mps2 {
            reached_accel = true;
        }
        if slip > p.slip_dump && !reached_accel {
            slip_timer_s += dt;
        } else {
            slip_timer_s = 0.0;
        }
        self.state = State::HoldRecover {
            reached_accel,
            slip_timer_s,
        };
        if a > p.boost_threshold_mps2 {
            // A wheel that spins up this fast with its slip already back below λ1 has
            // recovered: boost from the re-apply level (as the build after a hold
            // does), not from the dump's bottom, so a light wheel that overshoots +A
            // after every dump is not left building from below the tyre's peak. Not
            // while the reference needs the wheel back at the car's speed.
            let from = if slip < p.slip_dump && anchored {
                self.reapply_mpa(p, target_mpa).unwrap_or(0.0)
            } else {
                0.0
            };
            let target = pressure_mpa.max(from);
            self.go(State::Boost(Steps::from(target)));
            Action::Track(target)
        } else if slip_timer_s > p.slip_recheck_s
            || a < -p.decel_threshold_mps2 && slip > p.slip_dump
        {
            self.go(State::Dump {
                floor_mpa: 0.0,
                reached_accel,
            });
            Action::Dump
        } else if (reached_accel && a < p.accel_threshold_mps2)
            || self.timer_s > p.hold_max_s && slip < p.slip_dump
        {
            self.rebuild(p, pressure_mpa, target_mpa)
        } else {
            Action::Hold
        }
    }

    /// A boosted re-apply while the wheel still spins up fast.
    fn boost(
        &mut self,
        p: &AbsParams,
        a: f64,
        target_mpa: f64,
        mut steps: Steps,
        dt: f64,
    ) -> Action {
        if a < p.boost_threshold_mps2 {
            self.go(State::recovering(true));
            Action::Hold
        } else {
            steps.timer_s += dt;
            if steps.timer_s >= p.step_period_s {
                steps.timer_s = 0.0;
                steps.target_mpa = (steps.target_mpa + p.boost_step_mpa).min(target_mpa);
            }
            self.state = State::Boost(steps);
            Action::Track(steps.target_mpa)
        }
    }

    /// The stepped build back towards the driver's pressure, watching for a new lock-up.
    fn step_build(
        &mut self,
        p: &AbsParams,
        (a, slip): (f64, f64),
        (pressure_mpa, target_mpa): (f64, f64),
        mut steps: Steps,
        floor: f64,
        dt: f64,
    ) -> Action {
        // −a counts only on a wheel that slips (as at the start of the cycle).
        let decel = a < -p.decel_threshold_mps2 && slip > p.slip_predict;
        if slip > p.slip_max || decel && (p.step_build_decel_dumps || slip > p.slip_dump) {
            // In the cycle's build the hydraulics carry the wheel's braking: ABS's entry
            // withdrew the motors', and the lock-up is the pressure's alone.
            return self.lock_up(floor, pressure_mpa, target_mpa, false);
        }
        if decel {
            // The variant: −a alone starts a new cycle with a hold, as the first does.
            self.go(State::HoldDecel);
            return Action::Hold;
        }
        steps.timer_s += dt;
        if steps.timer_s >= p.step_period_s {
            steps.timer_s = 0.0;
            steps.target_mpa += p.step_mpa;
        }
        if steps.target_mpa >= target_mpa {
            // Back at the driver's pressure without a new lock-up: ABS is done.
            self.go(State::Off);
            return Action::Normal;
        }
        self.state = State::StepBuild(steps);
        Action::Track(steps.target_mpa)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The state of `phase` as the cycle enters it with nothing to go on (no floor, no
    /// +a reached, steps from 0 MPa).
    fn in_phase(phase: Phase) -> State {
        match phase {
            Phase::Off => State::Off,
            Phase::HoldDecel => State::HoldDecel,
            Phase::Dump => State::Dump {
                floor_mpa: 0.0,
                reached_accel: false,
            },
            Phase::HoldRecover => State::recovering(false),
            Phase::Boost => State::Boost(Steps::default()),
            Phase::StepBuild => State::StepBuild(Steps::default()),
            Phase::StopHold => State::StopHold(Steps::default()),
        }
    }

    #[test]
    fn each_state_is_its_phase() {
        for phase in [
            Phase::Off,
            Phase::HoldDecel,
            Phase::Dump,
            Phase::HoldRecover,
            Phase::Boost,
            Phase::StepBuild,
            Phase::StopHold,
        ] {
            assert_eq!(at(phase).phase(), phase);
        }
        assert!(!at(Phase::Off).active() && !at(Phase::Off).cycling());
        assert!(at(Phase::StopHold).active() && !at(Phase::StopHold).cycling());
        assert!(at(Phase::Dump).active() && at(Phase::Dump).cycling());
    }

    /// What the wheel reads: speed, time since the last sample, reference speed,
    /// pressure and target, and whether the driver brakes.
    fn input(
        omega: f64,
        sample_dt: f64,
        v_ref: f64,
        pressure_mpa: f64,
        target_mpa: f64,
        braking: bool,
    ) -> WheelInput {
        WheelInput {
            omega,
            sample_dt,
            v_ref,
            pressure_mpa,
            target_mpa,
            braking,
            regenerating: false,
            anchored: true,
        }
    }

    #[test]
    fn sharp_deceleration_in_the_stepped_build_dumps_or_holds_by_the_rule() {
        // A wheel in the stepped build decelerates at 40 m/s²: −a counts once the slip
        // passes `slip_predict` (not before: a pressure step alone); then Bosch's rule
        // dumps at −a, the variant holds and dumps only once the slip passes λ1.
        for dumps in [true, false] {
            let p = AbsParams {
                step_build_decel_dumps: dumps,
                ..AbsParams::default()
            };
            let mut w = WheelAbs {
                state: in_phase(Phase::StepBuild),
                ..WheelAbs::default()
            };
            let (dt, v) = (0.005, 20.0);
            let mut omega = v / p.wheel_radius_m;
            let mut first = None;
            for _ in 0..12 {
                let action = w.step(&p, input(omega, dt, v, 2.0, 5.0, true), dt);
                if w.phase() != Phase::StepBuild && first.is_none() {
                    first = Some((action, w.slip()));
                }
                omega -= 40.0 * dt / p.wheel_radius_m;
            }
            let (action, slip) = first.expect("left the stepped build");
            assert!(p.slip_predict < slip && slip < p.slip_dump, "slip {slip}");
            if dumps {
                assert_eq!(action, Action::Dump);
            } else {
                assert_eq!(action, Action::Hold);
                assert_eq!(w.phase(), Phase::HoldDecel);
            }
        }
    }

    #[test]
    fn a_locking_wheel_is_held_then_dumped_then_rebuilt() {
        let p = AbsParams::default();
        let mut w = WheelAbs::default();
        let dt = 0.005;
        let v = 20.0;
        let mut omega = v / p.wheel_radius_m;
        assert_eq!(
            w.step(&p, input(omega, dt, v, 5.0, 5.0, true), dt),
            Action::Normal
        );
        // The wheel decelerates at 40 m/s²: hold, then dump once the slip passes 0.12.
        let mut phases = Vec::new();
        for _ in 0..40 {
            omega -= 40.0 * dt / p.wheel_radius_m;
            w.step(&p, input(omega, dt, v, 5.0, 5.0, true), dt);
            phases.push(w.phase());
        }
        assert!(phases.contains(&Phase::HoldDecel), "{phases:?}");
        assert!(phases.contains(&Phase::Dump), "{phases:?}");
        // The wheel spins up again at 30 m/s²: recover, boost, then build in steps.
        let mut phases = Vec::new();
        for _ in 0..60 {
            omega = (omega + 30.0 * dt / p.wheel_radius_m).min(v / p.wheel_radius_m);
            w.step(&p, input(omega, dt, v, 3.0, 5.0, true), dt);
            phases.push(w.phase());
        }
        assert!(
            phases.contains(&Phase::Boost) || phases.contains(&Phase::HoldRecover),
            "{phases:?}"
        );
        assert!(phases.contains(&Phase::StepBuild), "{phases:?}");
    }

    #[test]
    fn ends_below_the_exit_speed() {
        // The paper's 10 km/h (§5.4) and no hold, as the §5 scenario files set it.
        let p = AbsParams {
            exit_speed_kmh: 10.0,
            stop_hold_end_kmh: 10.0,
            ..AbsParams::default()
        };
        let mut w = WheelAbs {
            state: in_phase(Phase::Dump),
            ..WheelAbs::default()
        };
        assert_eq!(
            w.step(&p, input(5.0, 0.005, 9.0 / 3.6, 1.0, 5.0, true), 0.005),
            Action::Normal
        );
        assert_eq!(w.phase(), Phase::Off);
        // By default it cycles down to walking pace (dumping at 9 km/h), then holds what it
        // has (no lock-up in this cycle to re-apply a fraction of) down to 1 km/h.
        let p = AbsParams::default();
        let mut w = WheelAbs {
            state: in_phase(Phase::Dump),
            ..WheelAbs::default()
        };
        assert_ne!(
            w.step(&p, input(5.0, 0.005, 9.0 / 3.6, 1.0, 5.0, true), 0.005),
            Action::Normal
        );
        assert!(w.cycling());
        assert_eq!(
            w.step(&p, input(2.0, 0.005, 4.9 / 3.6, 1.0, 5.0, true), 0.005),
            Action::Track(1.0)
        );
        assert_eq!(w.phase(), Phase::StopHold);
        assert!(w.active() && !w.cycling());
        assert_eq!(
            w.step(&p, input(1.0, 0.005, 1.1 / 3.6, 1.0, 5.0, true), 0.005),
            Action::Track(1.0)
        );
        assert_eq!(
            w.step(&p, input(0.5, 0.005, 0.9 / 3.6, 1.0, 5.0, true), 0.005),
            Action::Normal
        );
        assert_eq!(w.phase(), Phase::Off);
        // A wheel ABS never acted on takes the driver's pressure below the exit speed.
        let mut w = WheelAbs::default();
        assert_eq!(
            w.step(&p, input(3.0, 0.005, 4.0 / 3.6, 1.0, 5.0, true), 0.005),
            Action::Normal
        );
    }

    /// The hold's edges: it lasts down to `stop_hold_end_kmh` itself; it steps down only
    /// past λ1, not at it, and only while the wheel decelerates, not at a steady speed.
    #[test]
    fn the_hold_ends_below_its_speed_and_steps_down_only_past_lambda1_decelerating() {
        // Binary-exact numbers, so that a slip is exactly λ1: R 0.5 m, 1 m/s (3.6 km/h,
        // below the exit speed), the wheel at 0.3125 m/s: slip 0.6875.
        let base = AbsParams {
            wheel_radius_m: 0.5,
            ..AbsParams::default()
        };
        let (v, omega) = (1.0, 0.625);
        // Locked up above the exit speed (1.5 m/s), then below it at the same wheel
        // speed: its acceleration stays exactly 0.
        let held = |p: &AbsParams| {
            let mut w = WheelAbs::default();
            assert_eq!(
                w.step(p, input(omega, 0.005, 1.5 * v, 6.0, 8.0, true), 0.005),
                Action::Dump
            );
            w.step(p, input(omega, 0.005, v, 4.0, 8.0, true), 0.005);
            assert_eq!(w.phase(), Phase::StopHold);
            w
        };
        let hold = Action::Track(base.reapply_fraction * 6.0);
        // Slipping past λ1 at a steady wheel speed (a = 0): no step down.
        let mut w = held(&base);
        for _ in 0..10 {
            assert_eq!(
                w.step(&base, input(omega, 0.005, v, 4.0, 8.0, true), 0.005),
                hold
            );
        }
        // At λ1 exactly, decelerating (the car and the wheel slower each step, by the same
        // binary fraction): no step down.
        let at_lambda1 = AbsParams {
            slip_dump: 0.6875,
            ..base
        };
        let mut w = held(&at_lambda1);
        for k in 1..=10 {
            let s = 1.0 - f64::from(k) / 1024.0;
            assert_eq!(
                w.step(
                    &at_lambda1,
                    input(omega * s, 0.005, v * s, 4.0, 8.0, true),
                    0.005
                ),
                hold
            );
        }
        // Down to the end speed itself (0.5 m/s): held; below it: the driver's pressure.
        let end = AbsParams {
            stop_hold_end_kmh: 0.5 * 3.6,
            ..base
        };
        let mut w = held(&end);
        assert_eq!(
            w.step(&end, input(omega, 0.005, 0.5, 4.0, 8.0, true), 0.005),
            hold
        );
        assert_eq!(
            w.step(&end, input(omega, 0.005, 0.49, 4.0, 8.0, true), 0.005),
            Action::Normal
        );
    }

    /// The hold below the exit speed is the cycle's re-apply pressure: a fraction of the
    /// lock-up's (6 MPa), never above the driver's target; a wheel that slips past λ1 in
    /// it anyway steps it down once a step period; the driver letting go ends it.
    #[test]
    fn below_the_exit_speed_it_holds_the_reapply_pressure_to_the_stop() {
        let p = AbsParams::default();
        let v = 6.0 / 3.6;
        let rolling = v / p.wheel_radius_m;
        let mut w = WheelAbs::default();
        // Locks up at 6 MPa above the exit speed: a dump.
        assert_eq!(
            w.step(&p, input(rolling * 0.7, 0.005, v, 6.0, 8.0, true), 0.005),
            Action::Dump
        );
        let hold = p.reapply_fraction * 6.0;
        let v = 4.0 / 3.6;
        let rolling = v / p.wheel_radius_m;
        assert_eq!(
            w.step(&p, input(rolling * 0.95, 0.005, v, 2.0, 8.0, true), 0.005),
            Action::Track(hold)
        );
        // Never above the target.
        assert_eq!(
            w.step(&p, input(rolling * 0.95, 0.005, v, 2.0, 1.5, true), 0.005),
            Action::Track(1.5)
        );
        // Slipping past λ1 and decelerating at 1.5 MPa held: steps down once its step
        // period has run.
        let mut stepped = Vec::new();
        for k in 0..8 {
            let omega = rolling * 0.7 - 0.05 * f64::from(k);
            stepped.push(w.step(&p, input(omega, 0.005, v, 1.5, 8.0, true), 0.005));
        }
        // Slipping but spinning back up (after the cycle's last dump): once its filtered
        // acceleration has turned (two samples), no step down.
        let spin_up = |k: i32| rolling * 0.7 - 0.35 + 0.03 * f64::from(k + 1);
        let mut held = Action::Normal;
        for k in 0..2 {
            held = w.step(&p, input(spin_up(k), 0.005, v, 1.0, 8.0, true), 0.005);
        }
        for k in 2..10 {
            assert_eq!(
                w.step(&p, input(spin_up(k), 0.005, v, 1.0, 8.0, true), 0.005),
                held
            );
        }
        let lowest = stepped
            .iter()
            .map(|a| match a {
                Action::Track(x) => *x,
                other => panic!("{other:?}"),
            })
            .fold(f64::INFINITY, f64::min);
        // 40 ms of slipping: down by the re-apply fraction once a step period (20 ms).
        let f = p.reapply_fraction;
        assert!((lowest - 1.5 * f * f).abs() < 1e-12, "{stepped:?}");
        assert_eq!(stepped[3], Action::Track(1.5 * f), "{stepped:?}");
        // The driver lets go: off.
        assert_eq!(
            w.step(&p, input(rolling, 0.005, v, 1.0, 0.0, false), 0.005),
            Action::Normal
        );
        assert_eq!(w.phase(), Phase::Off);
    }

    #[test]
    fn a_rolling_wheel_never_triggers() {
        let p = AbsParams::default();
        let mut w = WheelAbs::default();
        let mut v: f64 = 20.0;
        for _ in 0..1000 {
            v -= 6.0 * 0.005; // 6 m/s², rolling at slip 0.05
            let omega = v * 0.95 / p.wheel_radius_m;
            assert_eq!(
                w.step(&p, input(omega, 0.005, v.max(0.0), 5.0, 5.0, true), 0.005),
                Action::Normal
            );
            if v < 3.0 {
                break;
            }
        }
    }

    #[test]
    fn a_late_or_repeated_wheel_speed_sample_is_no_deceleration_spike() {
        // A wheel decelerating at 8 m/s² (below −a = 12), sampled every 5 ms. On the bus a
        // sample may come late: the step then sees no new sample (sample_dt 0), and the
        // next one two samples on (sample_dt 10 ms). Differenced per control step, that is
        // 0 then 16 m/s²: a false −a trigger. Over the samples' spacing it is 8 throughout.
        let p = AbsParams::default();
        let r = p.wheel_radius_m;
        let v0 = 20.0;
        let omega = |t: f64| (v0 - 8.0 * t) / r;
        let mut regular = WheelAbs::default();
        let mut late = WheelAbs::default();
        let dt = 0.005;
        for k in 0..40 {
            let t = k as f64 * dt;
            regular.step(&p, input(omega(t), dt, v0 - 8.0 * t, 5.0, 5.0, true), dt);
            let (sample_t, sample_dt) = match k % 4 {
                2 => (t - dt, 0.0),
                3 => (t, 2.0 * dt),
                _ => (t, dt),
            };
            let action = late.step(
                &p,
                input(omega(sample_t), sample_dt, v0 - 8.0 * t, 5.0, 5.0, true),
                dt,
            );
            assert_eq!(action, Action::Normal, "step {k}: no ABS on a late sample");
            assert!(
                late.accel_mps2() > -8.5,
                "step {k}: {} m/s²",
                late.accel_mps2()
            );
        }
        assert!((regular.accel_mps2() + 8.0).abs() < 0.1);
        assert!(
            (late.accel_mps2() + 8.0).abs() < 0.1,
            "{}",
            late.accel_mps2()
        );
    }

    #[test]
    fn a_pressure_step_without_slip_starts_no_abs() {
        // The driver stamps on the pedal: the wheels decelerate at −31 m/s² (past −a = 12)
        // while they still grip (slip 0.02, below λ1/2). That is no lock-up.
        let p = AbsParams::default();
        let r = p.wheel_radius_m;
        let dt = 0.005;
        let mut w = WheelAbs::default();
        let v = 27.0;
        let mut omega = v * 0.98 / r;
        for k in 0..10 {
            let a = w.step(&p, input(omega, dt, v, 2.0 + k as f64, 8.0, true), dt);
            assert_eq!(a, Action::Normal, "step {k}: {} m/s²", w.accel_mps2());
            omega -= 31.0 * dt / r;
            // The vehicle decelerates too, so the slip stays small.
            let v_now = v - 0.5 * k as f64 * dt;
            omega = omega.max(v_now * 0.97 / r);
        }
        // The same deceleration on a wheel that slips past λ1/2 predicts the lock-up.
        let mut w = WheelAbs::default();
        let mut omega = v * 0.92 / r;
        let mut held = false;
        for _ in 0..6 {
            held |= w.step(&p, input(omega, dt, v, 5.0, 8.0, true), dt) == Action::Hold;
            omega -= 31.0 * dt / r;
        }
        assert!(held, "a slipping wheel decelerating past −a is held");
    }

    // The state machine at its thresholds, with numbers that are exact in binary: R 0.5 m,
    // v 8 m/s, steps of 1/128 s, no acceleration filter. Slip s is ω = 16 (1 − s); an
    // acceleration a is Δω = a / 64 between two samples.
    const DT: f64 = 1.0 / 128.0;
    const V: f64 = 8.0;

    fn exact() -> AbsParams {
        AbsParams {
            wheel_radius_m: 0.5,
            accel_filter_s: 0.0,
            decel_threshold_mps2: 8.0,
            accel_threshold_mps2: 2.0,
            boost_threshold_mps2: 16.0,
            slip_dump: 0.25,
            slip_predict: 0.125,
            slip_max: 0.375,
            hold_max_s: 8.0 * DT,
            slip_recheck_s: 2.0 * DT,
            step_period_s: 2.0 * DT,
            step_mpa: 0.125,
            boost_step_mpa: 0.5,
            reapply_fraction: 0.75,
            exit_speed_kmh: 10.0,
            ..AbsParams::default()
        }
    }

    fn omega(slip: f64) -> f64 {
        16.0 * (1.0 - slip)
    }

    fn at(phase: Phase) -> WheelAbs {
        WheelAbs {
            state: in_phase(phase),
            ..WheelAbs::default()
        }
    }

    /// One step at slip `slip` with acceleration `a`, pressure 4 MPa, target 10 MPa.
    fn go(w: &mut WheelAbs, p: &AbsParams, slip: f64, a: f64) -> Action {
        let o = omega(slip);
        w.last_omega = Some(o - a / 64.0);
        w.step(p, input(o, DT, V, 4.0, 10.0, true), DT)
    }

    /// One step at slip `slip` with acceleration `a`, pressure `pressure_mpa`, target
    /// 10 MPa, the reference the ground sensor's when `anchored`.
    fn go_at(
        w: &mut WheelAbs,
        p: &AbsParams,
        (slip, a): (f64, f64),
        pressure_mpa: f64,
        anchored: bool,
    ) -> Action {
        let o = omega(slip);
        w.last_omega = Some(o - a / 64.0);
        let i = WheelInput {
            anchored,
            ..input(o, DT, V, pressure_mpa, 10.0, true)
        };
        w.step(p, i, DT)
    }

    #[test]
    fn a_lock_ups_first_dump_ends_at_its_floor_with_the_ground_sensor_only() {
        let p = AbsParams {
            dump_floor_fraction: 0.75,
            ..exact()
        };
        let locking = (0.375, -16.0);
        for anchored in [true, false] {
            let mut w = at(Phase::Off);
            assert_eq!(go_at(&mut w, &p, locking, 4.0, anchored), Action::Dump);
            assert_eq!(go_at(&mut w, &p, locking, 3.0, anchored), Action::Dump);
            // Below 3 MPa, 0.75 of the 4 it locked at, the wheel still past −a: held
            // with the ground sensor; dumped on without it.
            let want = if anchored { Action::Hold } else { Action::Dump };
            assert_eq!(
                go_at(&mut w, &p, locking, 2.875, anchored),
                want,
                "{anchored}"
            );
        }
        // Still slipping and decelerating: it dumps again, with no floor.
        let mut w = at(Phase::Off);
        go_at(&mut w, &p, locking, 4.0, true);
        go_at(&mut w, &p, locking, 2.875, true);
        assert_eq!(w.phase(), Phase::HoldRecover);
        assert_eq!(go_at(&mut w, &p, locking, 2.875, true), Action::Dump);
        assert_eq!(go_at(&mut w, &p, locking, 1.0, true), Action::Dump);
        // The floor at 0 is the dump the deceleration alone ends.
        let p0 = AbsParams {
            dump_floor_fraction: 0.0,
            ..exact()
        };
        let mut w = at(Phase::Off);
        go_at(&mut w, &p0, locking, 4.0, true);
        assert_eq!(go_at(&mut w, &p0, locking, 0.0, true), Action::Dump);
    }

    #[test]
    fn a_wheel_whose_cycle_ended_above_the_exit_speed_holds_below_it_until_the_stop_ends() {
        let p = exact();
        let mut w = at(Phase::Off);
        assert_eq!(go_at(&mut w, &p, (0.375, 0.0), 4.0, true), Action::Dump);
        // Its cycle ends in the stepped build, back at the driver's target.
        w.state = State::StepBuild(Steps::from(10.0));
        assert_eq!(go_at(&mut w, &p, (0.0, 0.0), 10.0, true), Action::Normal);
        assert_eq!(w.phase(), Phase::Off);
        // Below the exit speed (10 km/h here), the target risen to 6 MPa: held at the
        // re-apply level, 0.75 of the 4 MPa it locked at.
        let slow = |w: &mut WheelAbs, braking| {
            let i = input(2.0 / 0.5, DT, 2.0, 4.0, 6.0, braking);
            w.step(&p, i, DT)
        };
        assert_eq!(slow(&mut w, true), Action::Track(3.0));
        assert_eq!(w.phase(), Phase::StopHold);
        // The stop over (off the brake), the next one has no lock-up to hold for.
        assert_eq!(slow(&mut w, false), Action::Normal);
        assert_eq!(slow(&mut w, true), Action::Normal);
    }

    #[test]
    fn off_starts_on_slip_past_lambda1_or_on_minus_a_past_the_prediction() {
        let p = exact();
        assert_eq!(
            go(&mut at(Phase::Off), &p, 0.25, 0.0),
            Action::Normal,
            "at λ1 exactly"
        );
        assert_eq!(go(&mut at(Phase::Off), &p, 0.375, 0.0), Action::Dump);
        assert_eq!(
            go(&mut at(Phase::Off), &p, 0.2, -8.0),
            Action::Normal,
            "at −a exactly"
        );
        assert_eq!(go(&mut at(Phase::Off), &p, 0.2, -16.0), Action::Hold);
        assert_eq!(
            go(&mut at(Phase::Off), &p, 0.125, -16.0),
            Action::Normal,
            "at λ1/2 exactly"
        );
        assert_eq!(
            go(&mut at(Phase::Off), &p, 0.2, 0.0),
            Action::Normal,
            "slip alone, below λ1"
        );
        assert_eq!(
            go(&mut at(Phase::Off), &p, 0.0, -16.0),
            Action::Normal,
            "−a alone"
        );
    }

    #[test]
    fn hold_after_minus_a_dumps_past_lambda1_and_builds_after_hold_max() {
        let p = exact();
        assert_eq!(go(&mut at(Phase::HoldDecel), &p, 0.25, 0.0), Action::Hold);
        assert_eq!(go(&mut at(Phase::HoldDecel), &p, 0.375, 0.0), Action::Dump);
        // hold_max is 8 steps: the 8th holds, the 9th builds.
        let mut w = at(Phase::HoldDecel);
        for k in 1..=8 {
            assert_eq!(go(&mut w, &p, 0.1, 0.0), Action::Hold, "step {k}");
        }
        assert!(matches!(go(&mut w, &p, 0.1, 0.0), Action::Track(_)));
        assert_eq!(w.phase(), Phase::StepBuild);
    }

    #[test]
    fn a_dump_lasts_while_the_wheel_decelerates_past_minus_a() {
        let p = exact();
        assert_eq!(
            go(&mut at(Phase::Dump), &p, 0.3, -8.0),
            Action::Dump,
            "at −a exactly"
        );
        assert_eq!(go(&mut at(Phase::Dump), &p, 0.3, -16.0), Action::Dump);
        let mut w = at(Phase::Dump);
        assert_eq!(go(&mut w, &p, 0.3, -4.0), Action::Hold);
        assert_eq!(w.phase(), Phase::HoldRecover);
    }

    #[test]
    fn the_lock_up_pressure_is_remembered_through_the_cycle_and_forgotten_at_the_end() {
        let p = exact();
        let mut w = at(Phase::Off);
        assert_eq!(go(&mut w, &p, 0.375, 0.0), Action::Dump, "locks at 4 MPa");
        assert_eq!(go(&mut w, &p, 0.3, -4.0), Action::Hold, "recovering");
        assert_eq!(go(&mut w, &p, 0.2, 4.0), Action::Hold, "past +a");
        // Below +a again: re-applied at once to 0.75 of 4 MPa, above the 1 MPa it has.
        let o = omega(0.1);
        w.last_omega = Some(o);
        assert_eq!(
            w.step(&p, input(o, DT, V, 1.0, 10.0, true), DT),
            Action::Track(3.0)
        );
        // Released: the next cycle starts without a memory.
        w.step(&p, input(o, DT, V, 1.0, 10.0, false), DT);
        assert!(!w.active());
        assert_eq!(w.lock_mpa, 0.0);
    }

    #[test]
    fn a_wheel_the_motors_locked_gets_their_handed_over_share_back_at_once() {
        let p = exact();
        let step_with = |w: &mut WheelAbs, slip: f64, a: f64, pressure: f64, target: f64, regen| {
            let o = omega(slip);
            w.last_omega = Some(o - a / 64.0);
            let i = WheelInput {
                regenerating: regen,
                ..input(o, DT, V, pressure, target, true)
            };
            w.step(&p, i, DT)
        };
        let step = |w: &mut WheelAbs, slip, a, pressure, target| {
            step_with(w, slip, a, pressure, target, true)
        };
        // Locks at 0.5 MPa while the target is 1 MPa: the motors brake the rest.
        let mut w = at(Phase::Off);
        assert_eq!(step(&mut w, 0.375, 0.0, 0.5, 1.0), Action::Dump);
        // Regeneration withdrawn: the target takes the motors' share, 1 -> 5 MPa.
        assert_eq!(step(&mut w, 0.3, -4.0, 0.0, 5.0), Action::Hold);
        assert_eq!(step(&mut w, 0.2, 4.0, 0.0, 5.0), Action::Hold);
        // Re-applied to 0.75 of the 0.5 MPa it locked at and the 4 MPa handed over.
        assert_eq!(step(&mut w, 0.1, 0.0, 0.0, 5.0), Action::Track(3.375));
        // Locking again in the build, now on the hydraulics alone (the motors' share was
        // handed over): a target that rises after is not the lock-up's, 0.75 of 3 MPa.
        assert_eq!(step(&mut w, 0.4, 0.0, 3.0, 5.0), Action::Dump);
        assert_eq!(step(&mut w, 0.3, -4.0, 1.0, 6.0), Action::Hold);
        assert_eq!(step(&mut w, 0.2, 4.0, 1.0, 6.0), Action::Hold);
        assert_eq!(step(&mut w, 0.1, 0.0, 1.0, 6.0), Action::Track(2.25));
        // Locked on the hydraulics alone (no regeneration): a target that rises after is
        // the driver's, not braking the wheel locked with: 0.75 of 0.5 MPa.
        let mut w = at(Phase::Off);
        assert_eq!(step_with(&mut w, 0.375, 0.0, 0.5, 1.0, false), Action::Dump);
        assert_eq!(step_with(&mut w, 0.3, -4.0, 0.0, 5.0, false), Action::Hold);
        assert_eq!(step_with(&mut w, 0.2, 4.0, 0.0, 5.0, false), Action::Hold);
        assert_eq!(
            step_with(&mut w, 0.1, 0.0, 0.0, 5.0, false),
            Action::Track(0.375)
        );
        // A target that fell since hands nothing over: 0.75 of the 4 MPa it locked at.
        let mut w = at(Phase::Off);
        assert_eq!(step(&mut w, 0.375, 0.0, 4.0, 10.0), Action::Dump);
        assert_eq!(step(&mut w, 0.3, -4.0, 1.0, 8.0), Action::Hold);
        assert_eq!(step(&mut w, 0.2, 4.0, 1.0, 8.0), Action::Hold);
        assert_eq!(step(&mut w, 0.1, 0.0, 1.0, 8.0), Action::Track(3.0));
        // A cycle without a lock-up (a hold after -a, then the build) starts from the
        // pressure it has: the last cycle's lock-up is forgotten with its end.
        let o = omega(0.1);
        w.step(&p, input(o, DT, V, 1.0, 1.0, false), DT);
        assert_eq!(w.lock_target_mpa, None);
        assert_eq!(step(&mut w, 0.2, -16.0, 2.0, 5.0), Action::Hold);
        for _ in 0..8 {
            assert_eq!(step(&mut w, 0.2, 0.0, 2.0, 5.0), Action::Hold);
        }
        assert_eq!(step(&mut w, 0.2, 0.0, 2.0, 5.0), Action::Track(2.0));
    }

    #[test]
    fn a_recovered_wheel_boosts_from_the_reapply_level_while_the_reference_is_anchored() {
        let p = exact();
        // Locked at 8 MPa, now at 4 MPa (`go`'s pressure) and spinning up past +A.
        let locked = || WheelAbs {
            lock_mpa: 8.0,
            ..at(Phase::HoldRecover)
        };
        let boost = |slip: f64, anchored: bool| {
            let mut w = locked();
            let o = omega(slip);
            w.last_omega = Some(o - 32.0 / 64.0);
            let i = WheelInput {
                anchored,
                ..input(o, DT, V, 4.0, 10.0, true)
            };
            let a = w.step(&p, i, DT);
            assert_eq!(w.phase(), Phase::Boost, "slip {slip}, anchored {anchored}");
            a
        };
        // Back below λ1: from 0.75 of the lock-up's 8 MPa.
        assert_eq!(boost(0.1, true), Action::Track(6.0));
        // At λ1 exactly or past it: from the pressure it has.
        assert_eq!(boost(0.25, true), Action::Track(4.0));
        assert_eq!(boost(0.3, true), Action::Track(4.0));
        // Without the over-ground sensor: from the pressure it has, so that it spins back
        // up to the car's speed and the reference learns it.
        assert_eq!(boost(0.1, false), Action::Track(4.0));
    }

    #[test]
    fn recovering_the_wheel_is_held_dumped_again_boosted_or_rebuilt_by_the_thresholds() {
        let p = exact();
        // +a: exactly +a is not reached; above it, and then below it, rebuilds.
        let mut w = at(Phase::HoldRecover);
        assert_eq!(go(&mut w, &p, 0.1, 2.0), Action::Hold);
        assert_eq!(go(&mut w, &p, 0.1, 0.0), Action::Hold, "+a never reached");
        let mut w = at(Phase::HoldRecover);
        assert_eq!(go(&mut w, &p, 0.1, 4.0), Action::Hold);
        assert_eq!(
            go(&mut w, &p, 0.1, 2.0),
            Action::Hold,
            "at +a exactly: not below it"
        );
        assert!(matches!(go(&mut w, &p, 0.1, 0.0), Action::Track(_)));
        // +A: exactly +A holds, above it boosts from the pressure it has.
        assert_eq!(go(&mut at(Phase::HoldRecover), &p, 0.1, 16.0), Action::Hold);
        let mut w = at(Phase::HoldRecover);
        assert_eq!(go(&mut w, &p, 0.1, 32.0), Action::Track(4.0));
        assert_eq!(w.phase(), Phase::Boost);
        // Still past λ1 without reaching +a: dumps after slip_recheck (2 steps), on the 3rd.
        let mut w = at(Phase::HoldRecover);
        assert_eq!(go(&mut w, &p, 0.375, 0.0), Action::Hold);
        assert_eq!(go(&mut w, &p, 0.375, 0.0), Action::Hold);
        assert_eq!(go(&mut w, &p, 0.375, 0.0), Action::Dump);
        // At λ1 exactly, the recheck never runs.
        let mut w = at(Phase::HoldRecover);
        for _ in 0..6 {
            assert_eq!(go(&mut w, &p, 0.25, 0.0), Action::Hold);
        }
        // Once +a was reached the recheck does not count.
        let mut w = at(Phase::HoldRecover);
        for _ in 0..10 {
            assert_eq!(go(&mut w, &p, 0.375, 4.0), Action::Hold);
        }
        // −a past λ1 dumps at once; not at −a exactly, not at λ1 exactly, not below λ1.
        assert_eq!(
            go(&mut at(Phase::HoldRecover), &p, 0.375, -16.0),
            Action::Dump
        );
        assert_eq!(
            go(&mut at(Phase::HoldRecover), &p, 0.375, -8.0),
            Action::Hold
        );
        assert_eq!(
            go(&mut at(Phase::HoldRecover), &p, 0.25, -16.0),
            Action::Hold
        );
        assert_eq!(
            go(&mut at(Phase::HoldRecover), &p, 0.1, -16.0),
            Action::Hold
        );
        // Below λ1 for hold_max (8 steps) without reaching +a: builds on the 9th; at λ1
        // exactly it holds on.
        let mut w = at(Phase::HoldRecover);
        for k in 1..=8 {
            assert_eq!(go(&mut w, &p, 0.1, 0.0), Action::Hold, "step {k}");
        }
        assert!(matches!(go(&mut w, &p, 0.1, 0.0), Action::Track(_)));
        let mut w = at(Phase::HoldRecover);
        for _ in 0..12 {
            assert_eq!(go(&mut w, &p, 0.25, 0.0), Action::Hold);
        }
    }

    #[test]
    fn boost_builds_fast_while_the_wheel_accelerates_past_plus_a_big() {
        let p = exact();
        let mut w = WheelAbs {
            state: State::Boost(Steps::from(4.0)),
            ..WheelAbs::default()
        };
        assert_eq!(go(&mut w, &p, 0.1, 32.0), Action::Track(4.0));
        assert_eq!(
            go(&mut w, &p, 0.1, 16.0),
            Action::Track(4.5),
            "at +A exactly: on, a step per 2"
        );
        assert_eq!(go(&mut w, &p, 0.1, 32.0), Action::Track(4.5));
        assert_eq!(go(&mut w, &p, 0.1, 32.0), Action::Track(5.0));
        assert_eq!(go(&mut w, &p, 0.1, 4.0), Action::Hold);
        assert_eq!(w.phase(), Phase::HoldRecover);
        assert!(matches!(
            w.state,
            State::HoldRecover {
                reached_accel: true,
                ..
            }
        ));
        // Never past the driver's target.
        let mut w = WheelAbs {
            state: State::Boost(Steps::from(9.75)),
            ..WheelAbs::default()
        };
        go(&mut w, &p, 0.1, 32.0);
        assert_eq!(go(&mut w, &p, 0.1, 32.0), Action::Track(10.0));
    }

    #[test]
    fn the_stepped_build_climbs_a_step_per_period_and_dumps_by_its_rules() {
        let p = exact();
        let build = || WheelAbs {
            state: State::StepBuild(Steps::from(2.0)),
            ..WheelAbs::default()
        };
        let mut w = build();
        assert_eq!(go(&mut w, &p, 0.1, 0.0), Action::Track(2.0));
        assert_eq!(go(&mut w, &p, 0.1, 0.0), Action::Track(2.125));
        assert_eq!(go(&mut w, &p, 0.1, 0.0), Action::Track(2.125));
        assert_eq!(go(&mut w, &p, 0.1, 0.0), Action::Track(2.25));
        // λmax: exactly λmax builds on, past it dumps.
        assert!(matches!(go(&mut build(), &p, 0.375, 0.0), Action::Track(_)));
        assert_eq!(go(&mut build(), &p, 0.5, 0.0), Action::Dump);
        // −a on a wheel past λ1/2: holds (the variant); past λ1 dumps; at −a exactly, at
        // λ1/2 exactly, or with no deceleration, it builds on.
        let mut w = build();
        assert_eq!(go(&mut w, &p, 0.2, -16.0), Action::Hold);
        assert_eq!(w.phase(), Phase::HoldDecel);
        assert_eq!(
            go(&mut build(), &p, 0.25, -16.0),
            Action::Hold,
            "at λ1 exactly: hold"
        );
        assert_eq!(go(&mut build(), &p, 0.3, -16.0), Action::Dump);
        assert!(matches!(go(&mut build(), &p, 0.2, -8.0), Action::Track(_)));
        assert!(matches!(
            go(&mut build(), &p, 0.125, -16.0),
            Action::Track(_)
        ));
        assert!(matches!(go(&mut build(), &p, 0.2, 0.0), Action::Track(_)));
    }

    #[test]
    fn bad_samples_reset_the_wheel() {
        let p = exact();
        let dumping = || WheelAbs {
            state: in_phase(Phase::Dump),
            lock_mpa: 4.0,
            ..WheelAbs::default()
        };
        let mut w = dumping();
        assert_eq!(
            w.step(&p, input(f64::NAN, DT, V, 4.0, 10.0, true), DT),
            Action::Normal
        );
        assert_eq!(w.phase(), Phase::Off);
        // and the next good samples give a finite acceleration again
        w.step(&p, input(12.0, DT, V, 4.0, 10.0, true), DT);
        w.step(&p, input(11.0, DT, V, 4.0, 10.0, true), DT);
        assert!(w.accel_mps2().is_finite() && w.accel_mps2() < 0.0);
        let mut w = dumping();
        assert_eq!(
            w.step(&p, input(12.0, DT, f64::NAN, 4.0, 10.0, true), DT),
            Action::Normal
        );
        assert_eq!(w.phase(), Phase::Off);
        let mut w = dumping();
        assert_eq!(
            w.step(&p, input(12.0, DT, V, 4.0, 10.0, true), 0.0),
            Action::Normal
        );
        assert_eq!(w.phase(), Phase::Off);
        assert!(!WheelAbs::default().active());
        assert!(dumping().active());
    }

    #[test]
    fn the_acceleration_is_filtered_over_the_samples_own_spacing_and_kept_without_one() {
        // No sample this step: the last acceleration is kept.
        let p = exact();
        let mut w = WheelAbs {
            accel_mps2: -20.0,
            last_omega: Some(12.0),
            ..WheelAbs::default()
        };
        w.step(&p, input(12.0, 0.0, V, 4.0, 10.0, true), DT);
        assert_eq!(w.accel_mps2(), -20.0);
        // The very first sample, even without a spacing, is no acceleration.
        let mut w = WheelAbs::default();
        w.step(&p, input(12.0, 0.0, V, 4.0, 10.0, true), DT);
        assert_eq!(w.accel_mps2(), 0.0);
        // Filtered: τ 10 ms on samples 5 ms apart takes a third of a −12 m/s² step.
        let q = AbsParams {
            accel_filter_s: 0.01,
            ..exact()
        };
        let mut w = WheelAbs {
            last_omega: Some(12.0),
            ..WheelAbs::default()
        };
        w.step(
            &q,
            input(12.0 - 12.0 * 0.005 / 0.5, 0.005, V, 4.0, 10.0, true),
            0.005,
        );
        assert!((w.accel_mps2() + 4.0).abs() < 1e-9, "{}", w.accel_mps2());
    }

    #[test]
    fn abs_acts_down_to_the_exit_speed_and_no_slip_is_read_below_half_a_metre_a_second() {
        // At the exit speed exactly ABS still acts (8 m/s is 28.8 km/h, exactly).
        let p = AbsParams {
            exit_speed_kmh: V * 3.6,
            ..exact()
        };
        assert_eq!(go(&mut at(Phase::Dump), &p, 0.3, -16.0), Action::Dump);
        let p = AbsParams {
            exit_speed_kmh: 20.0,
            ..exact()
        };
        assert_eq!(
            go(&mut at(Phase::Dump), &p, 0.3, -16.0),
            Action::Dump,
            "28.8 km/h above 20"
        );
        let mut w = WheelAbs::default();
        w.step(&exact(), input(0.0, DT, 0.5, 4.0, 10.0, true), DT);
        assert_eq!(w.slip(), 0.0);
    }
}
