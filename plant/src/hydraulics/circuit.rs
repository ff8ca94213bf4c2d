//! One brake circuit: supply node, two wheels with inlet and outlet valves,
//! the mode (isolation) valve to the master cylinder, the pump element, the
//! regulating valve and the low-pressure accumulator (Figure 5, eqs. 23–25).
//!
//! The stiff part of the hydraulic unit is orifice flow into small volumes
//! (model-notes.md, "Numerics"): the supply line of 2 cm³ behind an open
//! valve has a time constant of tens of microseconds. The three pressures of
//! a circuit (supply, two wheels) are therefore integrated with backward Euler,
//! the nonlinear system solved by Newton's method (the Jacobian is an arrow
//! matrix: wheels couple only through the supply node, so each iteration is
//! O(n)). Valve areas are the valves' exact means over the step; the
//! accumulator, the pump and the master cylinder enter explicitly (they are
//! slow or are pressure sources).

use super::caliper::PvCurve;
use super::orifice::flow;
use super::params::{FluidParams, HydraulicParams, PumpParams};
use super::valve::{Kind, Valve};

/// Largest Newton correction per iteration, Pa.
const MAX_STEP_PA: f64 = 2e6;
/// Newton stops when every correction is below this, Pa: a fiftieth of the wheel-pressure
/// sensors' 5 kPa resolution (io.dbc). The flows are carried to the accepted pressures to first
/// order, so the fluid balance closes to the square of the last correction (tests/hydraulics.rs:
/// < 0.1 mm³), not to the tolerance.
pub(crate) const TOL_PA: f64 = 100.0;
/// Newton iterations before a step is counted as not converged.
const MAX_ITER: usize = 40;

/// A wheel's brake: inlet (normally open) and outlet (normally closed) valve, caliper.
#[derive(Clone, Copy, Debug)]
pub struct Wheel {
    /// Inlet valve, supply to caliper.
    pub inlet: Valve,
    /// Outlet valve, caliper to accumulator.
    pub outlet: Valve,
    pv: PvCurve,
    /// Wheel-cylinder pressure, Pa.
    pub pressure_pa: f64,
    /// The volume the last step booked at the pressure it left (to first order in its
    /// last Newton correction), and that pressure: the next step's starting volume.
    booked: (f64, f64),
}

impl Wheel {
    /// Fluid volume in the caliper and hose, m³.
    pub fn volume_m3(&self) -> f64 {
        self.pv.volume(self.pressure_pa).0
    }

    /// Fluid volume the caliper and hose take at `pressure_pa`, m³.
    pub fn volume_at_m3(&self, pressure_pa: f64) -> f64 {
        self.pv.volume(pressure_pa).0
    }
}

/// Flows of the last step, m³/s (means over the step).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CircuitFlows {
    /// From the master cylinder through the isolation valve.
    pub from_master: f64,
    /// Delivered by the pump element.
    pub pump: f64,
    /// Part of the pump flow drawn from the reservoir (accumulator empty).
    pub pump_from_reservoir: f64,
    /// Through the regulating valve to the reservoir.
    pub relief: f64,
    /// Through the inlet valves.
    pub inlet: [f64; 2],
    /// Through the outlet valves.
    pub outlet: [f64; 2],
}

/// Cumulative fluid volumes through a circuit's boundaries, m³.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FluidTotals {
    /// In from the master cylinder.
    pub from_master: f64,
    /// In from the reservoir (pump priming path).
    pub from_reservoir: f64,
    /// Out through the regulating valve.
    pub relief: f64,
}

/// One circuit.
#[derive(Clone, Copy, Debug)]
pub struct Circuit {
    /// The two wheels.
    pub wheels: [Wheel; 2],
    /// Mode valve 2 (front) or 3 (rear), normally open.
    pub isolation: Valve,
    /// Supply node pressure, Pa.
    pub supply_pa: f64,
    /// Fluid in the low-pressure accumulator, m³.
    pub accumulator_m3: f64,
    /// Flows of the last step.
    pub flows: CircuitFlows,
    /// Steps whose Newton iteration did not converge.
    pub unconverged_steps: u64,
    /// Newton iterations since start (for profiling).
    pub newton_iterations: u64,
    /// Fluid balance since start, m³.
    pub totals: FluidTotals,
    supply_compliance: f64,
    /// The last step's change of supply and wheel pressures, Pa (Newton's start).
    last_change_pa: [f64; 3],
    fluid: FluidParams,
    pump: PumpParams,
}

impl Circuit {
    /// A circuit at zero pressure; `front` chooses the caliper size.
    pub fn new(p: &HydraulicParams, front: bool) -> Circuit {
        let scale = if front {
            p.brakes.front_caliper_volume_scale
        } else {
            p.brakes.rear_caliper_volume_scale
        };
        let pv = PvCurve::new(
            scale,
            p.brakes.hose_volume_m3,
            &p.fluid,
            p.fluid.hose_bulk_modulus_pa,
        );
        let wheel = Wheel {
            inlet: Valve::new(Kind::NormallyOpen, p.solenoid, p.inlet_valve),
            outlet: Valve::new(Kind::NormallyClosed, p.solenoid, p.outlet_valve),
            pv,
            pressure_pa: 0.0,
            booked: (0.0, pv.volume(0.0).0),
        };
        Circuit {
            wheels: [wheel, wheel],
            isolation: Valve::new(Kind::NormallyOpen, p.solenoid, p.isolation_valve),
            supply_pa: 0.0,
            accumulator_m3: 0.0,
            flows: CircuitFlows::default(),
            unconverged_steps: 0,
            newton_iterations: 0,
            totals: FluidTotals::default(),
            supply_compliance: p.pump.supply_volume_m3 / p.fluid.bulk_modulus_pa,
            last_change_pa: [0.0; 3],
            fluid: p.fluid,
            pump: p.pump,
        }
    }

    /// Accumulator pressure, Pa: a spring accumulator, linear up to its capacity, then stiff.
    pub fn accumulator_pa(&self) -> f64 {
        let cap = self.pump.accumulator_capacity_m3;
        let full = self.pump.accumulator_full_pressure_pa;
        if self.accumulator_m3 <= cap {
            full * self.accumulator_m3 / cap
        } else {
            // Beyond capacity the piston is on its stop: fluid compressibility only.
            full + (self.accumulator_m3 - cap) * self.fluid.bulk_modulus_pa / cap
        }
    }

    /// Advance by one step [t0, t1] with master-cylinder pressure `master_pa`
    /// and pump speed `pump_rpm`.
    pub fn step(&mut self, t0: f64, t1: f64, master_pa: f64, pump_rpm: f64, substep: f64) {
        let h = t1 - t0;
        let p_acc = self.accumulator_pa();
        let (a_iso, a_in, a_out) = self.advance_valves(t0, t1, master_pa, p_acc, substep);
        let (q_pump, from_acc) = self.pump_flow(h, p_acc, pump_rpm, a_iso);
        let valves = Openings {
            a_iso,
            iso_chi: self.isolation.perimeter_m(),
            iso_cq: self.isolation.cq(),
            a_in,
            chi_in: [
                self.wheels[0].inlet.perimeter_m(),
                self.wheels[1].inlet.perimeter_m(),
            ],
            cq_in: [self.wheels[0].inlet.cq(), self.wheels[1].inlet.cq()],
            a_out,
            chi_out: [
                self.wheels[0].outlet.perimeter_m(),
                self.wheels[1].outlet.perimeter_m(),
            ],
            cq_out: [self.wheels[0].outlet.cq(), self.wheels[1].outlet.cq()],
        };
        let (ps, pw, booked, mut q) = self.solve(h, &valves, master_pa, p_acc, q_pump);
        q.pump = q_pump;
        q.pump_from_reservoir = q_pump - from_acc;
        self.commit(h, ps, pw, booked, q, from_acc);
    }

    /// Where a step's Newton starts: the wheels' fluid volumes at the step's start (what
    /// the last step booked, unless the pressure was set since), and the supply's and
    /// wheels' pressures with the last step's change carried on (pressures move smoothly
    /// between valve edges; it converges to the same tolerance from anywhere near).
    fn newton_start(&self) -> ([f64; 2], f64, [f64; 2]) {
        let v0 = [0, 1].map(|k| {
            let w = &self.wheels[k];
            if w.booked.0 == w.pressure_pa {
                w.booked.1
            } else {
                w.pv.volume(w.pressure_pa).0
            }
        });
        let ps = self.supply_pa + self.last_change_pa[0];
        let pw = [
            self.wheels[0].pressure_pa + self.last_change_pa[1],
            self.wheels[1].pressure_pa + self.last_change_pa[2],
        ];
        (v0, ps, pw)
    }

    /// The supply's and the two wheels' pressures at the step's end (Newton on the
    /// implicit step, the arrow-shaped Jacobian solved through the supply node), the
    /// wheels' fluid volumes booked at them, and the flows.
    fn solve(
        &mut self,
        h: f64,
        o: &Openings,
        master_pa: f64,
        p_acc: f64,
        q_pump: f64,
    ) -> (f64, [f64; 2], [f64; 2], CircuitFlows) {
        let f = self.fluid;
        let pm = &self.pump;
        let Openings {
            a_iso,
            iso_chi,
            iso_cq,
            a_in,
            chi_in,
            cq_in,
            a_out,
            chi_out,
            cq_out,
        } = *o;
        let pv = [&self.wheels[0].pv, &self.wheels[1].pv];
        let s0 = self.supply_pa;
        let (v0, mut ps, mut pw) = self.newton_start();
        let mut booked = v0;
        let mut converged = false;
        let mut iterations = 0;
        let mut q = CircuitFlows::default();
        for _ in 0..MAX_ITER {
            iterations += 1;
            let (q_iso, d_iso) = flow(a_iso, iso_chi, iso_cq, master_pa - ps, &f);
            let (q_rel, d_rel) = relief(pm, ps);
            let mut r_s = self.supply_compliance * (ps - s0) / h - (q_iso + q_pump - q_rel);
            let mut j_ss = self.supply_compliance / h + d_iso + d_rel;
            let mut j_sk = [0.0; 2];
            let mut j_kk = [0.0; 2];
            let mut r_k = [0.0; 2];
            let (mut d_in_k, mut d_out_k) = ([0.0; 2], [0.0; 2]);
            let mut dv_k = [0.0; 2];
            for k in 0..2 {
                let (q_in, d_in) = flow(a_in[k], chi_in[k], cq_in[k], ps - pw[k], &f);
                let (q_out, d_out) = flow(a_out[k], chi_out[k], cq_out[k], pw[k] - p_acc, &f);
                let (v, dv) = pv[k].volume(pw[k]);
                r_s += q_in;
                j_ss += d_in;
                j_sk[k] = -d_in;
                r_k[k] = (v - v0[k]) / h - (q_in - q_out);
                j_kk[k] = dv / h + d_in + d_out;
                q.inlet[k] = q_in;
                q.outlet[k] = q_out;
                booked[k] = v;
                dv_k[k] = dv;
                d_in_k[k] = d_in;
                d_out_k[k] = d_out;
            }
            q.from_master = q_iso;
            q.relief = q_rel;
            // Arrow-matrix solve: J_ks = J_sk (symmetric coupling through the inlet valve).
            let mut schur = j_ss;
            let mut rhs = -r_s;
            for k in 0..2 {
                schur -= j_sk[k] * j_sk[k] / j_kk[k];
                rhs += j_sk[k] * r_k[k] / j_kk[k];
            }
            let ds = (rhs / schur).clamp(-MAX_STEP_PA, MAX_STEP_PA);
            let mut worst = ds.abs();
            ps += ds;
            let mut dk = [0.0; 2];
            for k in 0..2 {
                dk[k] = ((-r_k[k] - j_sk[k] * ds) / j_kk[k]).clamp(-MAX_STEP_PA, MAX_STEP_PA);
                pw[k] += dk[k];
                worst = worst.max(dk[k].abs());
            }
            if worst < TOL_PA {
                // The flows at the accepted pressures, to first order in this last correction,
                // so that the fluid books close whatever the correction was.
                q.from_master -= d_iso * ds;
                q.relief += d_rel * ds;
                for k in 0..2 {
                    q.inlet[k] += d_in_k[k] * (ds - dk[k]);
                    q.outlet[k] += d_out_k[k] * dk[k];
                    booked[k] += dv_k[k] * dk[k];
                }
                converged = true;
                break;
            }
        }
        self.newton_iterations += iterations;
        if !converged {
            self.unconverged_steps += 1;
            booked = [0, 1].map(|k| self.wheels[k].pv.volume(pw[k]).0);
        }
        (ps, pw, booked, q)
    }

    /// The valves over a step from `t0` to `t1`, with the pressures at its start: the
    /// isolation valve's, the inlets' and the outlets' mean open areas, m².
    fn advance_valves(
        &mut self,
        t0: f64,
        t1: f64,
        master_pa: f64,
        p_acc: f64,
        substep: f64,
    ) -> (f64, [f64; 2], [f64; 2]) {
        let a_iso = self
            .isolation
            .advance(t0, t1, master_pa - self.supply_pa, substep);
        let mut a_in = [0.0; 2];
        let mut a_out = [0.0; 2];
        for (k, w) in self.wheels.iter_mut().enumerate() {
            a_in[k] = w
                .inlet
                .advance(t0, t1, self.supply_pa - w.pressure_pa, substep);
            a_out[k] = w.outlet.advance(t0, t1, w.pressure_pa - p_acc, substep);
        }
        (a_iso, a_in, a_out)
    }

    /// The pump's delivery over a step of `h` s and how much of it the accumulator
    /// gives, m³/s (`a_iso`: the isolation valve's open area).
    fn pump_flow(&self, h: f64, p_acc: f64, pump_rpm: f64, a_iso: f64) -> (f64, f64) {
        // Pump element, eq. 25: q n, corrected by the density at the equivalent pressure.
        let pm = &self.pump;
        let p_eq =
            pm.effective_coefficient * p_acc + (1.0 - pm.effective_coefficient) * self.supply_pa;
        let q_pump = pm.displacement_ml_per_rev * 1e-6 * pump_rpm / 60.0
            * pm.volumetric_efficiency
            * (1.0 + p_eq / self.fluid.bulk_modulus_pa);
        let from_acc = q_pump.min(self.accumulator_m3 / h).max(0.0);
        // The reservoir primes the pump only while the circuit is shut off from the master
        // cylinder (the decoupled mode builds pressure that way). With the isolation valve
        // open the pump returns only what the accumulator holds, as a conventional ABS unit
        // does: reservoir fluid pumped back into the master cylinder read as the pedal
        // coming back to rest while the driver held it.
        let q_pump = if a_iso > 0.0 { from_acc } else { q_pump };
        (q_pump, from_acc)
    }

    /// Take the solved pressures `ps` (supply) and `pw` (wheels), the caliper volumes
    /// they hold and the step's flows `q`; book the accumulator and the totals.
    fn commit(
        &mut self,
        h: f64,
        ps: f64,
        pw: [f64; 2],
        booked: [f64; 2],
        q: CircuitFlows,
        from_acc: f64,
    ) {
        self.last_change_pa = [
            ps - self.supply_pa,
            pw[0] - self.wheels[0].pressure_pa,
            pw[1] - self.wheels[1].pressure_pa,
        ];
        self.supply_pa = ps;
        for k in 0..2 {
            self.wheels[k].pressure_pa = pw[k];
            self.wheels[k].booked = (pw[k], booked[k]);
        }
        self.accumulator_m3 =
            (self.accumulator_m3 + h * (q.outlet[0] + q.outlet[1] - from_acc)).max(0.0);
        self.totals.from_master += h * q.from_master;
        self.totals.from_reservoir += h * q.pump_from_reservoir;
        self.totals.relief += h * q.relief;
        self.flows = q;
    }

    /// Fluid stored in the circuit: calipers, accumulator and the compression of the supply line, m³.
    pub fn stored_m3(&self) -> f64 {
        self.wheels.iter().map(Wheel::volume_m3).sum::<f64>()
            + self.accumulator_m3
            + self.supply_compliance * self.supply_pa
    }

    /// True when every number of the state is finite.
    pub fn is_finite(&self) -> bool {
        self.supply_pa.is_finite()
            && self.accumulator_m3.is_finite()
            && self.isolation.is_finite()
            && self
                .wheels
                .iter()
                .all(|w| w.pressure_pa.is_finite() && w.inlet.is_finite() && w.outlet.is_finite())
    }
}
/// The relief valve's flow at supply pressure `ps` and its derivative (a linear
/// conductance above the relief pressure).
fn relief(pm: &PumpParams, ps: f64) -> (f64, f64) {
    let over = ps - pm.relief_pressure_pa;
    if over > 0.0 {
        (
            pm.relief_conductance_m3ps_per_pa * over,
            pm.relief_conductance_m3ps_per_pa,
        )
    } else {
        (0.0, 0.0)
    }
}

/// The valves' mean open areas over a step, m², with their orifices' wetted perimeters,
/// m, and discharge coefficients: what the step's flows are computed from.
#[derive(Clone, Copy)]
struct Openings {
    a_iso: f64,
    iso_chi: f64,
    iso_cq: f64,
    a_in: [f64; 2],
    chi_in: [f64; 2],
    cq_in: [f64; 2],
    a_out: [f64; 2],
    chi_out: [f64; 2],
    cq_out: [f64; 2],
}
