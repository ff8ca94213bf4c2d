//! `timeseries.csv` and a bench run's CSV.

use super::EcuSample;
use crate::bench::BenchConfig;
use plant::world::{PlantParams, WorldSample};

/// Sample period of `timeseries.csv`, s (the plant records every 10 ms, and once more at the end).
pub const TIMESERIES_PERIOD_S: f64 = 0.01;

/// One column of `timeseries.csv`: its name (SI unit in the name), unit, meaning, and
/// how a row's cell is made from the plant's sample and the ECUs' last report.
#[derive(Clone, Copy, Debug)]
pub struct Column {
    /// The header's name.
    pub name: &'static str,
    /// Unit ("1" for a ratio, "" for a name or a flag).
    pub unit: &'static str,
    /// What it is.
    pub what: &'static str,
    /// The wheel or axle the cell reads (0 where it reads none).
    k: usize,
    cell: fn(&Row<'_>, usize) -> Cell,
}

/// What a row's cells are made from.
struct Row<'a> {
    x: &'a WorldSample,
    /// The ECUs' last report at the row's time (none before the first).
    e: Option<&'a EcuSample>,
    g: f64,
    weight_n: f64,
}

/// A cell: a number (6 decimals), a flag (0/1), a pressure in Pa from MPa (1 decimal,
/// empty when unknown), or a name (empty when none).
enum Cell {
    Num(f64),
    Flag(bool),
    Pa(f64),
    Name(Option<String>),
}

/// The table as it is built: one column, or one per wheel or axle.
struct Table(Vec<Column>);

type CellFn = fn(&Row<'_>, usize) -> Cell;

impl Table {
    fn one(
        mut self,
        name: &'static str,
        unit: &'static str,
        what: &'static str,
        cell: CellFn,
    ) -> Self {
        self.0.push(Column {
            name,
            unit,
            what,
            k: 0,
            cell,
        });
        self
    }

    fn each(
        mut self,
        names: &[&'static str],
        unit: &'static str,
        what: &'static str,
        cell: CellFn,
    ) -> Self {
        for (k, name) in names.iter().enumerate() {
            self.0.push(Column {
                name,
                unit,
                what,
                k,
                cell,
            });
        }
        self
    }
}

fn num(f: f64) -> Cell {
    Cell::Num(f)
}

fn ecu_flag(r: &Row<'_>, f: impl Fn(&EcuSample) -> bool) -> Cell {
    match r.e {
        Some(e) => Cell::Flag(f(e)),
        None => Cell::Name(None),
    }
}

fn ecu_pa(r: &Row<'_>, f: impl Fn(&EcuSample) -> f64) -> Cell {
    Cell::Pa(r.e.map_or(f64::NAN, f))
}

/// The columns of `timeseries.csv`, in order: one table makes the header, every row and
/// the column reference in docs/scenarios.md.
pub static COLUMNS: std::sync::LazyLock<Vec<Column>> = std::sync::LazyLock::new(|| {
    #[rustfmt::skip]
    let t = Table(Vec::new())
    .one("time_s", "s", "time from the run's start", |r, _| num(r.x.t_s))
    .one("speed_mps", "m/s", "the car's speed", |r, _| num(r.x.speed_mps))
    .one("distance_m", "m", "distance travelled", |r, _| num(r.x.distance_m))
    .one("accel_mps2", "m/s²", "longitudinal acceleration", |r, _| num(r.x.accel_mps2))
    .one("z_demand", "1", "the driver's braking strength", |r, _| num(r.x.z_demand))
    .one("decel_target_mps2", "m/s²", "g times the braking strength", |r, _| num(r.g * r.x.z_demand))
    .each(&["p_fl_pa", "p_fr_pa", "p_rl_pa", "p_rr_pa"], "Pa", "wheel-cylinder pressure", |r, k| num(r.x.wheel_pa[k]))
    .each(&["omega_fl_radps", "omega_fr_radps", "omega_rl_radps", "omega_rr_radps"], "rad/s", "wheel speed", |r, k| num(r.x.omega_radps[k]))
    .each(&["slip_fl", "slip_fr", "slip_rl", "slip_rr"], "1", "wheel slip", |r, k| num(r.x.slip[k]))
    .each(&["front_motor_torque_nm", "rear_motor_torque_nm"], "N·m", "motor torque (negative: regenerating)", |r, k| num(r.x.motor_nm[k]))
    .each(&["front_motor_force_n", "rear_motor_force_n"], "N", "regenerative braking force at the tyres", |r, k| num(r.x.motor_force_n[k]))
    .each(&["front_hydraulic_force_n", "rear_hydraulic_force_n"], "N", "hydraulic braking force at the tyres", |r, k| num(r.x.hydraulic_force_n[k]))
    .one("total_braking_force_n", "N", "regenerative and hydraulic braking force, both axles", |r, _| {
        num(r.x.motor_force_n[0] + r.x.motor_force_n[1] + r.x.hydraulic_force_n[0] + r.x.hydraulic_force_n[1])
    })
    .one("required_braking_force_n", "N", "the car's weight times the braking strength", |r, _| num(r.weight_n * r.x.z_demand))
    .one("cvt_ratio", "1", "CVT ratio", |r, _| num(r.x.cvt_ratio))
    .one("soc", "1", "battery state of charge", |r, _| num(r.x.soc))
    .one("energy_recovered_j", "J", "energy into the battery's terminals so far", |r, _| num(r.x.energy_recovered_j))
    .each(&["tyre_force_fl_n", "tyre_force_fr_n", "tyre_force_rl_n", "tyre_force_rr_n"], "N", "tyre-road braking force (positive decelerates)", |r, k| num(r.x.tyre_force_n[k]))
    .one("road_braking_force_n", "N", "the four tyres' braking force", |r, _| num(r.x.tyre_force_n.iter().sum()))
    .each(&["front_motor_speed_radps", "rear_motor_speed_radps"], "rad/s", "motor speed", |r, k| num(r.x.motor_speed_radps[k]))
    .each(&["front_motor_power_w", "rear_motor_power_w"], "W", "motor mechanical power (positive: driving)", |r, k| num(r.x.motor_nm[k] * r.x.motor_speed_radps[k]))
    .one("battery_voltage_v", "V", "battery terminal voltage", |r, _| num(r.x.battery_voltage_v))
    .one("battery_current_a", "A", "battery current (positive: discharging)", |r, _| num(r.x.battery_current_a))
    .one("battery_power_w", "W", "battery terminal power (positive: discharging)", |r, _| num(r.x.battery_voltage_v * r.x.battery_current_a))
    .each(&["inlet_duty_fl", "inlet_duty_fr", "inlet_duty_rl", "inlet_duty_rr"], "1", "inlet valve's energised fraction (1: closed)", |r, k| num(r.x.inlet_duty[k]))
    .each(&["outlet_duty_fl", "outlet_duty_fr", "outlet_duty_rl", "outlet_duty_rr"], "1", "outlet valve's energised fraction (1: open)", |r, k| num(r.x.outlet_duty[k]))
    .one("pump_rpm", "r/min", "reflux pump motor speed", |r, _| num(r.x.pump_rpm))
    .one("steer_rad", "rad", "road-wheel steering angle (positive left)", |r, _| num(r.x.steer_rad))
    .one("yaw_rate_radps", "rad/s", "yaw rate (positive left)", |r, _| num(r.x.yaw_rate_radps))
    .one("heading_rad", "rad", "heading from the start's direction (positive left)", |r, _| num(r.x.heading_rad))
    .one("x_m", "m", "position along the start's direction", |r, _| num(r.x.x_m))
    .one("y_m", "m", "lateral offset from the start's line (positive left)", |r, _| num(r.x.y_m))
    .one("lateral_mps", "m/s", "lateral velocity in body axes (positive left)", |r, _| num(r.x.lateral_mps))
    .one("lateral_accel_mps2", "m/s²", "lateral acceleration in body axes (positive left)", |r, _| num(r.x.lateral_accel_mps2))
    .each(&["tyre_lateral_force_fl_n", "tyre_lateral_force_fr_n", "tyre_lateral_force_rl_n", "tyre_lateral_force_rr_n"], "N", "tyre lateral force in wheel axes (positive left)", |r, k| num(r.x.tyre_lateral_force_n[k]))
    .each(&["wheel_load_fl_n", "wheel_load_fr_n", "wheel_load_rl_n", "wheel_load_rr_n"], "N", "vertical wheel load", |r, k| num(r.x.wheel_load_n[k]))
    .each(&["mode_valve1", "mode_valve2", "mode_valve3"], "", "mode valve energised, 0/1 (1: simulator open; 2, 3: front, rear isolation closed; paper Fig. 4)", |r, k| Cell::Flag(r.x.mode_valves[k]))
    .one("hcu_mode", "", "the HCU's braking mode (HCU_Status: Conventional, Coordinated or Fault)", |r, _| {
        Cell::Name(r.e.map(|e| format!("{:?}", e.hcu_mode)))
    })
    .one("vcu_mode", "", "the VCU's braking mode (VCU_BrakeCmd.BrakeModeReason: Regenerative or why conventional, paper §2.2)", |r, _| {
        Cell::Name(r.e.and_then(|e| e.vcu_mode).map(|m| format!("{m:?}")))
    })
    .each(&["abs_fl", "abs_fr", "abs_rl", "abs_rr"], "", "ABS acts on the wheel (HCU_Status), 0/1", |r, k| ecu_flag(r, |e| e.abs.has(k)))
    .each(&["p_target_fl_pa", "p_target_fr_pa", "p_target_rl_pa", "p_target_rr_pa"], "Pa", "the HCU's pressure target from the driver (empty when the HCU ran in another process)", |r, k| ecu_pa(r, |e| e.target_mpa[k]))
    .each(&["p_setpoint_fl_pa", "p_setpoint_fr_pa", "p_setpoint_rl_pa", "p_setpoint_rr_pa"], "Pa", "the pressure the HCU drove the wheel towards, ABS included (as the target)", |r, k| ecu_pa(r, |e| e.setpoint_mpa[k]));
    t.0
});

/// The header of `timeseries.csv`: the columns' names.
pub fn timeseries_columns() -> impl Iterator<Item = &'static str> {
    COLUMNS.iter().map(|c| c.name)
}

/// The column reference (Markdown): name, unit and meaning of each column, a wheel's
/// or an axle's columns in one row.
pub fn columns_markdown() -> String {
    let mut out = String::from("| column | unit | what |\n|---|---|---|\n");
    let mut k = 0;
    while k < COLUMNS.len() {
        let c = &COLUMNS[k];
        let n = COLUMNS[k..]
            .iter()
            .take_while(|d| d.what == c.what && d.unit == c.unit)
            .count();
        let names: Vec<String> = COLUMNS[k..k + n]
            .iter()
            .map(|d| format!("`{}`", d.name))
            .collect();
        out.push_str(&format!(
            "| {} | {} | {} |\n",
            names.join(", "),
            c.unit,
            c.what
        ));
        k += n;
    }
    out
}

/// A bench run's samples as CSV: time, the target and each wheel's pressure, and the
/// master cylinder's, SI units in the header.
pub fn bench_csv(cfg: &BenchConfig, trace: &[plant::hydraulic_node::Sample]) -> String {
    use std::fmt::Write as _;
    let mut out = String::from("time_s,p_target_pa,p_fl_pa,p_fr_pa,p_rl_pa,p_rr_pa,p_master_pa\n");
    for s in trace {
        let t = s.t_us as f64 * 1e-6;
        let _ = writeln!(
            out,
            "{t:.4},{:.1},{:.1},{:.1},{:.1},{:.1},{:.1}",
            cfg.target_at(t) * 1e6,
            s.wheel_pa[0],
            s.wheel_pa[1],
            s.wheel_pa[2],
            s.wheel_pa[3],
            s.master_pa
        );
    }
    out
}

/// The trace as CSV: a header of the [`COLUMNS`]' names, one row per sample. Powers are
/// positive when driving (motor) or discharging (battery); valve duties are energised
/// fractions (inlet 1 = closed, outlet 1 = open); mode valves are 0/1. The braking mode
/// (`hcu_mode`: Conventional, Coordinated or Fault; empty before the first `HCU_Status`)
/// and the ABS flags per wheel (0/1) are the last `HCU_Status` seen on the bus at the
/// row's time, the VCU's (`vcu_mode`: Regenerative or why it is conventional, paper §2.2)
/// its last `VCU_BrakeCmd` before that; the HCU's pressure targets (the driver's) and set-points (ABS included)
/// are its last control step's, empty when the HCU ran in another process.
pub fn timeseries_csv(
    trace: &[plant::world::WorldSample],
    ecu: &[EcuSample],
    params: &PlantParams,
) -> String {
    let mut v = Vec::new();
    // Writing to memory cannot fail.
    let _ = write_timeseries(&mut v, &trace, &ecu, params);
    String::from_utf8(v).unwrap_or_default()
}

/// [`timeseries_csv`], written to `out` row by row.
pub fn write_timeseries(
    out: &mut dyn std::io::Write,
    trace: &dyn super::Samples,
    ecu: &dyn super::EcuSamples,
    params: &PlantParams,
) -> std::io::Result<()> {
    let g = params.car.body.gravity_mps2;
    let mut line = timeseries_columns()
        .collect::<Vec<_>>()
        .join(",")
        .into_bytes();
    line.push(b'\n');
    out.write_all(&line)?;
    let mut failed = None;
    // Each row with the ECUs' last report at its time.
    super::samples::with_ecu(trace, ecu, &mut |x, e| {
        if failed.is_some() {
            return;
        }
        line.clear();
        let row = Row {
            x,
            e,
            g,
            weight_n: params.car.body.mass_kg * g,
        };
        for (i, c) in COLUMNS.iter().enumerate() {
            if i > 0 {
                line.push(b',');
            }
            // Writing to a String cannot fail.
            match (c.cell)(&row, c.k) {
                Cell::Num(v) => crate::fixed::push(&mut line, v, 6),
                Cell::Flag(b) => line.push(if b { b'1' } else { b'0' }),
                Cell::Pa(mpa) if mpa.is_finite() => crate::fixed::push(&mut line, mpa * 1e6, 1),
                Cell::Pa(_) | Cell::Name(None) => {}
                Cell::Name(Some(n)) => line.extend_from_slice(n.as_bytes()),
            }
        }
        line.push(b'\n');
        if let Err(e) = out.write_all(&line) {
            failed = Some(e);
        }
    });
    failed.map_or(Ok(()), Err)
}
