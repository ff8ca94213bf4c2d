//! The hydraulic unit of Figure 5: master cylinder and booster, stroke
//! simulator behind mode valve 1, two circuits (front: FL, FR behind mode
//! valve 2; rear: RL, RR behind mode valve 3) with inlet and outlet valves,
//! reflux pump, regulating valve, low-pressure accumulators, pressure sensors.
//!
//! De-energised, every valve is at rest: inlets open, outlets closed, valves
//! 2/3 open, valve 1 closed; the master cylinder brakes the car. That is the
//! hardware fail-safe, and what [`Commands::DEENERGISED`] gives.
//!
//! Booster and master cylinder (eqs. 10–22) are a quasi-static stand-in: the
//! master-cylinder pressure follows the pedal force times lever ratio and
//! servo ratio over the bore, through a first-order lag (the booster's air
//! valve and chamber filling). The masses and springs of eqs. 10–20 (grams to
//! a few hundred grams against contact stiffnesses of kN/mm) resonate well
//! above 100 Hz; at the 0.1–0.2 s time scale of a brake application they only
//! pass the force on, so the lag is what a measurement would see. The fluid
//! the master cylinder delivers is accounted for (pedal travel).

pub mod caliper;
pub mod circuit;
pub mod orifice;
pub mod params;
pub mod valve;

use caliper::PvCurve;
use circuit::Circuit;
pub use params::HydraulicParams;
use valve::{Kind, Valve};

/// Wheels in DBC order.
pub const WHEELS: [&str; 4] = ["FL", "FR", "RL", "RR"];

/// What drives the hydraulic unit's valves and pump (from `HCU_ValveDriveFront/Rear`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Commands {
    /// Front valve drivers powered.
    pub front_enabled: bool,
    /// Rear valve drivers and pump powered.
    pub rear_enabled: bool,
    /// Inlet valve energised fraction per wheel (FL, FR, RL, RR): 1 = closed.
    pub inlet_duty: [f64; 4],
    /// Outlet valve energised fraction per wheel: 1 = open.
    pub outlet_duty: [f64; 4],
    /// Mode valve 1 (simulator) energised = open.
    pub valve1: bool,
    /// Mode valve 2 (front isolation) energised = closed.
    pub valve2: bool,
    /// Mode valve 3 (rear isolation) energised = closed.
    pub valve3: bool,
    /// Reflux pump motor on.
    pub pump: bool,
    /// PWM frequency, Hz.
    pub pwm_hz: f64,
}

impl Commands {
    /// Nothing driven: the hardware fail-safe.
    pub const DEENERGISED: Commands = Commands {
        front_enabled: false,
        rear_enabled: false,
        inlet_duty: [0.0; 4],
        outlet_duty: [0.0; 4],
        valve1: false,
        valve2: false,
        valve3: false,
        pump: false,
        pwm_hz: 90.0,
    };
}

/// A state that went NaN or infinite: the run stops, naming the component.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct NonFinite {
    /// Which component.
    pub component: &'static str,
    /// Simulated time, µs.
    pub at_us: u64,
}

impl core::fmt::Display for NonFinite {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "the {} state became non-finite at t = {:.6} s",
            self.component,
            self.at_us as f64 * 1e-6
        )
    }
}

impl std::error::Error for NonFinite {}

/// The hydraulic unit.
#[derive(Clone, Debug)]
pub struct HydraulicUnit {
    p: HydraulicParams,
    /// Front circuit (FL, FR).
    pub front: Circuit,
    /// Rear circuit (RL, RR).
    pub rear: Circuit,
    valve1: Valve,
    simulator_pv: PvCurve,
    simulator_pa: f64,
    /// The simulator pressure's change in the last step it was solved, Pa (Newton's start).
    simulator_change_pa: f64,
    master_pa: f64,
    master_cmd_pa: f64,
    master_volume_m3: f64,
    pump_rpm: f64,
    pump_on: bool,
    sensors_pa: [f64; 5],
    step_index: u64,
    step_us: u64,
    commands: Commands,
    /// Per-step factors 1 − e^(−h/τ) of the booster, the pump motor and the sensors.
    decay: [f64; 3],
}

impl HydraulicUnit {
    /// A unit at rest, de-energised, at t = 0.
    pub fn new(p: HydraulicParams) -> HydraulicUnit {
        let front = Circuit::new(&p, true);
        let rear = Circuit::new(&p, false);
        let sim_scale = p.master.simulator_volume_scale * 2.0;
        // The four calipers' curves are one shape scaled (front 1, rear 0.4, twice each), and
        // PCHIP is linear in the scale: one curve with the summed scale is their sum.
        let simulator_pv = PvCurve::new(
            (p.brakes.front_caliper_volume_scale + p.brakes.rear_caliper_volume_scale) * sim_scale,
            2.0 * p.brakes.hose_volume_m3 * sim_scale,
            &p.fluid,
            p.fluid.hose_bulk_modulus_pa,
        );
        let step_us = ((p.numerics.hydraulic_step_s * 1e6).round() as u64).max(1);
        let h = step_us as f64 * 1e-6;
        let factor = |tau: f64| {
            if tau > 0.0 {
                1.0 - (-h / tau).exp()
            } else {
                1.0
            }
        };
        let decay = [
            factor(p.master.booster_lag_s),
            factor(p.pump.spin_up_time_constant_s),
            factor(p.numerics.sensor_lag_s),
        ];
        HydraulicUnit {
            decay,
            valve1: Valve::new(Kind::NormallyClosed, p.solenoid, p.simulator_valve),
            front,
            rear,
            simulator_pv,
            simulator_change_pa: 0.0,
            simulator_pa: 0.0,
            master_pa: 0.0,
            master_cmd_pa: 0.0,
            master_volume_m3: 0.0,
            pump_rpm: 0.0,
            pump_on: false,
            sensors_pa: [0.0; 5],
            step_index: 0,
            step_us,
            commands: Commands::DEENERGISED,
            p,
        }
    }

    /// The parameters.
    pub fn params(&self) -> &HydraulicParams {
        &self.p
    }

    /// Simulated time, µs.
    pub fn now_us(&self) -> u64 {
        self.step_index * self.step_us
    }

    /// The step, µs.
    pub fn step_us(&self) -> u64 {
        self.step_us
    }

    /// Apply new valve and pump commands from now on.
    pub fn apply(&mut self, cmd: &Commands) {
        let now = self.now_us() as f64 * 1e-6;
        let hz = if cmd.pwm_hz.is_finite() && cmd.pwm_hz > 0.0 {
            cmd.pwm_hz
        } else {
            90.0
        };
        let enabled = [
            cmd.front_enabled,
            cmd.front_enabled,
            cmd.rear_enabled,
            cmd.rear_enabled,
        ];
        for k in 0..4 {
            let w = self.wheel_mut(k);
            w.inlet.set_enabled(enabled[k]);
            w.outlet.set_enabled(enabled[k]);
            w.inlet.command(cmd.inlet_duty[k], hz);
            w.outlet.command(cmd.outlet_duty[k], hz);
        }
        if cmd.valve2 != self.commands.valve2 || cmd.front_enabled != self.commands.front_enabled {
            self.front
                .isolation
                .set(cmd.valve2 && cmd.front_enabled, now);
        }
        if cmd.valve3 != self.commands.valve3 || cmd.rear_enabled != self.commands.rear_enabled {
            self.rear.isolation.set(cmd.valve3 && cmd.rear_enabled, now);
        }
        if cmd.valve1 != self.commands.valve1 || cmd.rear_enabled != self.commands.rear_enabled {
            self.valve1.set(cmd.valve1 && cmd.rear_enabled, now);
        }
        self.pump_on = cmd.pump && cmd.rear_enabled;
        self.commands = *cmd;
    }

    /// The commands in force.
    pub fn commands(&self) -> &Commands {
        &self.commands
    }

    /// The driver's force on the pedal pad, N.
    pub fn set_pedal_force(&mut self, force_n: f64) {
        let m = &self.p.master;
        let area = core::f64::consts::PI * m.diameter_m * m.diameter_m / 4.0;
        self.master_cmd_pa = (force_n.max(0.0) * m.pedal_ratio * m.servo_ratio / area).max(0.0);
    }

    fn wheel_mut(&mut self, k: usize) -> &mut circuit::Wheel {
        if k < 2 {
            &mut self.front.wheels[k]
        } else {
            &mut self.rear.wheels[k - 2]
        }
    }

    /// True wheel-cylinder pressures (FL, FR, RL, RR), Pa.
    pub fn wheel_pressures_pa(&self) -> [f64; 4] {
        [
            self.front.wheels[0].pressure_pa,
            self.front.wheels[1].pressure_pa,
            self.rear.wheels[0].pressure_pa,
            self.rear.wheels[1].pressure_pa,
        ]
    }

    /// Sensor readings: wheels (FL, FR, RL, RR) and master cylinder, Pa.
    pub fn sensors_pa(&self) -> [f64; 5] {
        self.sensors_pa
    }

    /// Master-cylinder pressure, Pa.
    pub fn master_pa(&self) -> f64 {
        self.master_pa
    }

    /// Pump motor speed, r/min.
    pub fn pump_rpm(&self) -> f64 {
        self.pump_rpm
    }

    /// Fluid in both low-pressure accumulators, m³.
    pub fn accumulator_m3(&self) -> f64 {
        self.front.accumulator_m3 + self.rear.accumulator_m3
    }

    /// Fluid the master cylinder has delivered (to the circuits and the simulator), m³.
    pub fn master_volume_m3(&self) -> f64 {
        self.master_volume_m3
    }

    /// Stroke simulator piston travel, m.
    pub fn simulator_travel_m(&self) -> f64 {
        let d = self.p.master.simulator_diameter_m;
        self.simulator_volume_m3() / (core::f64::consts::PI * d * d / 4.0)
    }

    fn simulator_volume_m3(&self) -> f64 {
        self.simulator_pv.volume(self.simulator_pa).0
    }

    /// Newton steps that did not converge, in both circuits.
    pub fn unconverged_steps(&self) -> u64 {
        self.front.unconverged_steps + self.rear.unconverged_steps
    }

    /// Advance by one hydraulic step.
    pub fn step(&mut self) -> Result<(), NonFinite> {
        let t0_us = self.now_us();
        let t1_us = t0_us + self.step_us;
        let (t0, t1) = (t0_us as f64 * 1e-6, t1_us as f64 * 1e-6);
        let h = t1 - t0;
        let sub = self.p.numerics.valve_substep_s;
        // Booster and master cylinder: first-order lag (exact for a constant command).
        self.master_pa += (self.master_cmd_pa - self.master_pa) * self.decay[0];
        // Pump motor: first-order spin-up and run-down.
        let target = if self.pump_on {
            self.p.pump.speed_rpm
        } else {
            0.0
        };
        self.pump_rpm += (target - self.pump_rpm) * self.decay[1];

        self.front.step(t0, t1, self.master_pa, self.pump_rpm, sub);
        self.rear.step(t0, t1, self.master_pa, self.pump_rpm, sub);
        let q_sim = self.step_simulator(t0, t1);
        self.master_volume_m3 +=
            h * (self.front.flows.from_master + self.rear.flows.from_master + q_sim);

        // Pressure sensors: first-order lag.
        let k = self.decay[2];
        let truth = self.wheel_pressures_pa();
        for i in 0..4 {
            self.sensors_pa[i] += (truth[i] - self.sensors_pa[i]) * k;
        }
        self.sensors_pa[4] += (self.master_pa - self.sensors_pa[4]) * k;
        self.step_index += 1;
        self.check(t1_us)
    }

    /// Simulator behind valve 1, with a return check valve to the master
    /// cylinder (proposed: it empties when the pedal is released). Backward
    /// Euler on its pressure; returns the net flow from the master cylinder.
    fn step_simulator(&mut self, t0: f64, t1: f64) -> f64 {
        let h = t1 - t0;
        let f = self.p.fluid;
        let a1 = self.valve1.advance(
            t0,
            t1,
            self.master_pa - self.simulator_pa,
            self.p.numerics.valve_substep_s,
        );
        if a1 <= 0.0 && self.simulator_pa <= self.master_pa {
            // Valve 1 closed and the return check valve shut: nothing flows, and the Newton
            // iteration below would return the pressure unchanged after one pass.
            self.simulator_change_pa = 0.0;
            return 0.0;
        }
        let v0 = self.simulator_volume_m3();
        let check_area = orifice::seat_area(&self.p.simulator_valve, 1.0);
        let chi = orifice::seat_perimeter(&self.p.simulator_valve);
        let cq = self.p.simulator_valve.max_flow_coefficient;
        // Newton from the last step's change carried on, to the circuits' tolerance; the
        // flow is carried to the accepted pressure to first order (as in the circuits).
        let mut ps = self.simulator_pa + self.simulator_change_pa;
        let mut q = 0.0;
        for _ in 0..40 {
            let (q1, d1) = orifice::flow(a1, chi, cq, self.master_pa - ps, &f);
            let (qr, dr) = if ps > self.master_pa {
                orifice::flow(check_area, chi, cq, ps - self.master_pa, &f)
            } else {
                (0.0, 0.0)
            };
            let (v, dv) = self.simulator_pv.volume(ps);
            let r = (v - v0) / h - (q1 - qr);
            let j = dv / h + d1 + dr;
            let d = (-r / j).clamp(-2e6, 2e6);
            ps += d;
            q = q1 - qr - (d1 + dr) * d;
            if d.abs() < circuit::TOL_PA {
                break;
            }
        }
        self.simulator_change_pa = ps - self.simulator_pa;
        self.simulator_pa = ps;
        q
    }

    fn check(&self, at_us: u64) -> Result<(), NonFinite> {
        let bad = |component| Err(NonFinite { component, at_us });
        if !self.front.is_finite() {
            return bad("front brake circuit");
        }
        if !self.rear.is_finite() {
            return bad("rear brake circuit");
        }
        if !(self.master_pa.is_finite() && self.master_volume_m3.is_finite()) {
            return bad("master cylinder");
        }
        if !(self.simulator_pa.is_finite() && self.valve1.is_finite()) {
            return bad("stroke simulator");
        }
        if !self.pump_rpm.is_finite() {
            return bad("reflux pump");
        }
        Ok(())
    }

    /// Advance in whole steps while the next step ends at or before `t_us`.
    pub fn advance_to(&mut self, t_us: u64) -> Result<(), NonFinite> {
        while self.now_us() + self.step_us <= t_us {
            self.step()?;
        }
        Ok(())
    }
}
