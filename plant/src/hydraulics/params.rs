//! Parameters of the hydraulic unit (paper §3, Tables 2 and 3).

use crate::params::{params, Range, Section};

params! {
    /// Brake fluid, DOT4 (model-notes.md, "Fluid").
    pub struct FluidParams {
        /// Density.
        density_kgm3: "kg/m³", "proposed (DOT4, model-notes.md)", Range::between(500.0, 2000.0), 1050.0;
        /// Kinematic viscosity (η in eq. 9).
        kinematic_viscosity_m2ps: "m²/s", "proposed (DOT4 6 mm²/s, model-notes.md)", Range::above(0.0, 1e-3), 6e-6;
        /// Bulk modulus of the fluid (K_e in eq. 24, β_fluid in eq. 28).
        bulk_modulus_pa: "Pa", "proposed (1.5 GPa, model-notes.md)", Range::above(1e7, 1e10), 1.5e9;
        /// Bulk modulus of the flexible hoses (β_hose in eq. 28).
        hose_bulk_modulus_pa: "Pa", "proposed (0.1–0.3 GPa, model-notes.md)", Range::above(1e6, 1e10), 0.2e9;
        /// Critical Reynolds number of the laminar/turbulent transition (λ_c in eq. 9).
        critical_reynolds: "1", "proposed (100–1000, model-notes.md)", Range::above(1.0, 1e5), 500.0;
    }
}

params! {
    /// The solenoid of every high-speed switch valve (eqs. 3–4, Table 3).
    pub struct SolenoidParams {
        /// Mass of moving iron and push rod (m in eq. 3).
        armature_mass_kg: "kg", "Table 3 (15 g)", Range::POSITIVE, 0.015;
        /// Return spring stiffness (k in eq. 3).
        spring_stiffness_n_per_m: "N/m", "Table 3 (1.6 N/mm)", Range::POSITIVE, 1600.0;
        /// Return spring preload (k G_0 in eq. 3).
        spring_preload_n: "N", "Table 3", Range::NON_NEGATIVE, 7.0;
        /// Air gap with the valve at rest.
        air_gap_m: "m", "Table 3 (0.3 mm)", Range::POSITIVE, 0.3e-3;
        /// Spool travel between its stops.
        stroke_m: "m", "Table 3 (0.22 mm)", Range::POSITIVE, 0.22e-3;
        /// Coil turns.
        coil_turns: "1", "Table 3", Range::POSITIVE, 380.0;
        /// Coil circuit resistance (R in eq. 4).
        coil_resistance_ohm: "Ω", "Table 3", Range::POSITIVE, 5.0;
        /// Drive voltage (U in eq. 4).
        supply_voltage_v: "V", "Table 3", Range::POSITIVE, 12.0;
        /// Turn-off clamp voltage magnitude of the driver.
        clamp_voltage_v: "V", "proposed (−24…−48 V, model-notes.md)", Range::NON_NEGATIVE, 48.0;
        /// Pole face area (A_p in L(x) = N² μ0 A_p / (g0 − x + g_r)).
        pole_area_m2: "m²", "proposed (model-notes.md)", Range::POSITIVE, 2e-5;
        /// Residual (non-closing) gap of the magnetic circuit (g_r).
        residual_gap_m: "m", "proposed (model-notes.md)", Range::POSITIVE, 0.1e-3;
        /// Viscous damping of the spool (b in eq. 3, taken linear).
        damping_ns_per_m: "N·s/m", "proposed (a third of critical damping)", Range::NON_NEGATIVE, 3.0;
    }
}

params! {
    /// A valve's seat and orifice (eqs. 5, 8, 9).
    pub struct SeatParams {
        /// Seat hole diameter (d_s).
        seat_diameter_m: "m", "proposed (inlet 0.6–0.8 mm, outlet 0.5 mm, model-notes.md)", Range::POSITIVE, 0.7e-3;
        /// Radius of the valve ball (R in eq. 8); must exceed half the seat diameter.
        ball_radius_m: "m", "proposed", Range::POSITIVE, 0.6e-3;
        /// Maximum flow coefficient (C_q,max in eq. 9).
        max_flow_coefficient: "1", "proposed (0.7, model-notes.md)", Range::FRACTION, 0.7;
    }
}

impl SeatParams {
    /// Inlet valve seat (normally open).
    pub fn inlet() -> SeatParams {
        SeatParams::default()
    }
    /// Outlet valve seat (normally closed).
    pub fn outlet() -> SeatParams {
        SeatParams {
            seat_diameter_m: 0.5e-3,
            ball_radius_m: 0.4e-3,
            ..SeatParams::default()
        }
    }
    /// Mode-switching valves 2 and 3 (normally open, master cylinder to circuit): proposed larger bore.
    pub fn isolation() -> SeatParams {
        SeatParams {
            seat_diameter_m: 1.5e-3,
            ball_radius_m: 1.0e-3,
            ..SeatParams::default()
        }
    }
    /// Mode-switching valve 1 (normally closed, master cylinder to simulator): proposed.
    pub fn simulator() -> SeatParams {
        SeatParams {
            seat_diameter_m: 1.0e-3,
            ball_radius_m: 0.7e-3,
            ..SeatParams::default()
        }
    }
}

params! {
    /// Wheel brakes (Table 2 as corrected in model-notes.md; eqs. 29–30 as a p–V characteristic).
    pub struct BrakeParams {
        /// Front wheel-cylinder diameter (Table 2, front and rear swapped back).
        front_cylinder_diameter_m: "m", "Table 2 (60.12 mm, corrected)", Range::POSITIVE, 60.12e-3;
        /// Rear wheel-cylinder diameter.
        rear_cylinder_diameter_m: "m", "Table 2 (38.34 mm, corrected)", Range::POSITIVE, 38.34e-3;
        /// Front effective disc radius.
        front_disc_radius_m: "m", "Table 2", Range::POSITIVE, 0.120;
        /// Rear effective disc radius.
        rear_disc_radius_m: "m", "Table 2", Range::POSITIVE, 0.128;
        /// Pad friction coefficient.
        pad_friction: "1", "proposed (0.35–0.40, model-notes.md)", Range::between(0.05, 1.0), 0.38;
        /// Scale of the front caliper p–V table (1 = model-notes.md's table).
        front_caliper_volume_scale: "1", "proposed (model-notes.md caliper p–V)", Range::POSITIVE, 1.0;
        /// Scale of the rear caliper p–V table.
        rear_caliper_volume_scale: "1", "proposed (rear ≈ 0.4 × front, model-notes.md)", Range::POSITIVE, 0.4;
        /// Volume of one wheel's flexible hose (eq. 28 compliance V/β).
        hose_volume_m3: "m³", "proposed", Range::NON_NEGATIVE, 2e-6;
    }
}

params! {
    /// Reflux pump (eq. 25, Table 2), one element per circuit on one motor.
    pub struct PumpParams {
        /// Displacement per revolution (q).
        displacement_ml_per_rev: "mL/r", "Table 2", Range::POSITIVE, 1.0;
        /// Motor speed when running (n).
        speed_rpm: "r/min", "Table 2", Range::POSITIVE, 2500.0;
        /// Volumetric efficiency.
        volumetric_efficiency: "1", "proposed (0.9, model-notes.md)", Range::FRACTION, 0.9;
        /// Spin-up (and run-down) time constant of the motor.
        spin_up_time_constant_s: "s", "proposed (50 ms, model-notes.md)", Range::POSITIVE, 0.05;
        /// Weight of the inlet pressure in the equivalent pressure (f in eq. 25).
        effective_coefficient: "1", "proposed", Range::between(0.0, 1.0), 0.5;
        /// Opening pressure of the regulating (relief) valve from supply to reservoir.
        relief_pressure_pa: "Pa", "Table 2 (11 MPa)", Range::POSITIVE, 11e6;
        /// Flow conductance of the regulating valve above its opening pressure.
        relief_conductance_m3ps_per_pa: "m³/(s·Pa)", "proposed (passes the pump flow 0.5 MPa above opening)", Range::POSITIVE, 7.5e-11;
        /// Rigid supply line volume per circuit, between pump, valves 2/3 and the inlet valves.
        supply_volume_m3: "m³", "proposed", Range::POSITIVE, 2e-6;
        /// Low-pressure accumulator capacity per circuit.
        accumulator_capacity_m3: "m³", "proposed", Range::POSITIVE, 3e-6;
        /// Low-pressure accumulator pressure when full.
        accumulator_full_pressure_pa: "Pa", "proposed", Range::POSITIVE, 0.3e6;
    }
}

params! {
    /// Vacuum booster and master cylinder as a quasi-static stand-in (eqs. 10–22), and the stroke simulator.
    pub struct MasterParams {
        /// Master-cylinder bore.
        diameter_m: "m", "Table 2 (22.2 mm)", Range::POSITIVE, 22.2e-3;
        /// Booster output force / input force.
        servo_ratio: "1", "proposed (6–8, model-notes.md)", Range::between(1.0, 20.0), 7.0;
        /// Booster response time constant (vacuum and air valve dynamics).
        booster_lag_s: "s", "proposed (0.1–0.2 s, model-notes.md)", Range::POSITIVE, 0.15;
        /// Pedal lever ratio (pedal pad travel / push-rod travel).
        pedal_ratio: "1", "proposed", Range::between(1.0, 10.0), 4.0;
        /// Stroke simulator volume / volume of the four calipers at the same pressure (1 = same pedal feel).
        simulator_volume_scale: "1", "proposed", Range::POSITIVE, 1.0;
        /// Stroke simulator piston diameter (for its travel).
        simulator_diameter_m: "m", "proposed", Range::POSITIVE, 20e-3;
    }
}

params! {
    /// Pressure sensors and numerics.
    pub struct HydraulicNumerics {
        /// Time constant of the pressure sensors.
        sensor_lag_s: "s", "proposed", Range::NON_NEGATIVE, 1e-3;
        /// Step of the hydraulic network (backward Euler).
        hydraulic_step_s: "s", "proposed (22 steps per 11.1 ms PWM period; the bench figures change by < 0.02 MPa from 0.1 ms, rig/examples/step_study.rs)", Range::between(1e-6, 2e-3), 5e-4;
        /// Sub-step of a valve's coil and spool while it moves.
        valve_substep_s: "s", "proposed (a pulse's open time, ∫ area dt, within 0.025 ms = 1.5 % of a 1 µs sub-step; 25 µs: 0.008 ms, 100 µs: 0.06 ms; plant/examples/pulse_map.rs, tested in valve.rs; the coil is integrated exactly)", Range::between(1e-7, 1e-4), 5e-5;
    }
}

/// Every parameter of the hydraulic unit.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct HydraulicParams {
    /// `[fluid]`
    pub fluid: FluidParams,
    /// `[solenoid]`
    pub solenoid: SolenoidParams,
    /// `[inlet_valve]`
    pub inlet_valve: SeatParams,
    /// `[outlet_valve]`
    pub outlet_valve: SeatParams,
    /// `[isolation_valve]` (valves 2 and 3)
    pub isolation_valve: SeatParams,
    /// `[simulator_valve]` (valve 1)
    pub simulator_valve: SeatParams,
    /// `[brakes]`
    pub brakes: BrakeParams,
    /// `[pump]`
    pub pump: PumpParams,
    /// `[master]`
    pub master: MasterParams,
    /// `[hydraulic_numerics]`
    pub numerics: HydraulicNumerics,
}

impl HydraulicParams {
    /// The paper's values, with the proposed ones where it gives none.
    pub fn paper() -> HydraulicParams {
        HydraulicParams {
            fluid: FluidParams::default(),
            solenoid: SolenoidParams::default(),
            inlet_valve: SeatParams::inlet(),
            outlet_valve: SeatParams::outlet(),
            isolation_valve: SeatParams::isolation(),
            simulator_valve: SeatParams::simulator(),
            brakes: BrakeParams::default(),
            pump: PumpParams::default(),
            master: MasterParams::default(),
            numerics: HydraulicNumerics::default(),
        }
    }

    /// The sections as TOML tables.
    pub fn sections(&mut self) -> [(&'static str, &mut dyn Section); 10] {
        [
            ("fluid", &mut self.fluid),
            ("solenoid", &mut self.solenoid),
            ("inlet_valve", &mut self.inlet_valve),
            ("outlet_valve", &mut self.outlet_valve),
            ("isolation_valve", &mut self.isolation_valve),
            ("simulator_valve", &mut self.simulator_valve),
            ("brakes", &mut self.brakes),
            ("pump", &mut self.pump),
            ("master", &mut self.master),
            ("hydraulic_numerics", &mut self.numerics),
        ]
    }

    /// Checks across fields that a single range cannot express.
    pub fn check(&self) -> Result<(), String> {
        for (name, s) in [
            ("inlet_valve", &self.inlet_valve),
            ("outlet_valve", &self.outlet_valve),
            ("isolation_valve", &self.isolation_valve),
            ("simulator_valve", &self.simulator_valve),
        ] {
            if s.ball_radius_m <= s.seat_diameter_m / 2.0 {
                return Err(format!(
                    "{name}.ball_radius_m must exceed half of seat_diameter_m"
                ));
            }
        }
        if self.solenoid.stroke_m >= self.solenoid.air_gap_m + self.solenoid.residual_gap_m {
            return Err("solenoid.stroke_m must be smaller than air_gap_m + residual_gap_m".into());
        }
        if self.numerics.valve_substep_s > self.numerics.hydraulic_step_s {
            return Err(
                "hydraulic_numerics.valve_substep_s must not exceed hydraulic_step_s".into(),
            );
        }
        Ok(())
    }
}
