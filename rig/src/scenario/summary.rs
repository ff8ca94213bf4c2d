//! The results of a run: the summary (`summary.json`), its table beside the paper's
//! values (the terminal and `summary.md`).

use serde::Serialize;

use super::{EcuSamples, Samples};
use super::{Output, Scenario};
use crate::conductor::EcuSample;
use plant::world::World;
use runtime::fault::Fault;

/// Times of the events the paper reports, s (None: did not happen).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Events {
    /// The front motor starts regenerating.
    pub front_motor_on: Option<f64>,
    /// A front wheel-cylinder pressure first exceeds 0.25 MPa.
    pub front_hydraulic_on: Option<f64>,
    /// A rear wheel-cylinder pressure first exceeds 0.25 MPa.
    pub rear_hydraulic_on: Option<f64>,
    /// Regenerative torque starts fading (speed below the MCU's fade start while regenerating).
    pub regen_fade: Option<f64>,
    /// ABS acts for the first time.
    pub abs_on: Option<f64>,
    /// ABS stops acting for the last time.
    pub abs_off: Option<f64>,
}

/// Mean slip while ABS acts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct AbsSlip {
    /// Front wheels.
    pub front: Option<f64>,
    /// Rear wheels.
    pub rear: Option<f64>,
}

/// Per-wheel results of a bench scenario.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BenchSummary {
    /// Fill delay per wheel (FL, FR, RL, RR), s.
    pub fill_delay_s: [Option<f64>; 4],
    /// Mean tracking error per wheel, MPa.
    pub tracking_error_mean_mpa: [f64; 4],
    /// Ripple per wheel, MPa peak-to-peak.
    pub ripple_pp_mpa: [f64; 4],
}

/// `summary.json` of a run: the summary, with no braking distance or stop time (null)
/// for a car that did not stop.
pub fn summary_json(r: &Summary) -> serde_json::Result<String> {
    let mut v = serde_json::to_value(r)?;
    if !r.stopped {
        v["braking_distance_m"] = serde_json::Value::Null;
        v["stop_time_s"] = serde_json::Value::Null;
    }
    serde_json::to_string_pretty(&v).map(|j| j + "\n")
}

/// The results of a run, written as `summary.json` (SI units as named).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Summary {
    /// Scenario name.
    pub scenario: String,
    /// Initial speed, km/h.
    pub initial_speed_kmh: f64,
    /// Distance until the car stops, m.
    pub braking_distance_m: f64,
    /// Time until the car stops, s (from the run's start).
    pub stop_time_s: f64,
    /// ½ M v0², kJ: the paper's "total braking energy".
    pub kinetic_energy_kj: f64,
    /// Energy into the battery's terminals, kJ.
    pub energy_recovered_kj: f64,
    /// energy_recovered / kinetic_energy.
    pub recovery_rate: f64,
    /// SOC at the start.
    pub soc_start: f64,
    /// SOC at the end.
    pub soc_end: f64,
    /// Closure error of the plant's energy ledger, fraction of its initial kinetic energy.
    pub energy_balance_error: f64,
    /// Event times.
    pub events: Events,
    /// Mean slip in ABS.
    pub abs_slip_mean: AbsSlip,
    /// Largest |a + g z| outside ABS, the hydraulic fill plateaus, the last 0.3 s and
    /// times when z exceeds the road's μ, m/s².
    pub max_decel_error_mps2: f64,
    /// True when the car came to a stop within the scenario's time. When it did not,
    /// `summary.json` has no braking distance or stop time (null), and the table says so.
    pub stopped: bool,
    /// Speed at the end of the run, km/h (0 when the car stopped).
    pub end_speed_kmh: f64,
    /// Largest wheel slip above 10 km/h, 1.
    pub peak_slip: f64,
    /// Heading at the end of the run against the start, degrees (positive to the left).
    pub final_heading_deg: f64,
    /// Largest lateral offset from the starting line, m.
    pub max_lateral_offset_m: f64,
    /// Largest yaw rate, degrees per second.
    pub peak_yaw_rate_degps: f64,
    /// Bench results (bench scenarios only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub bench: Option<BenchSummary>,
    /// The scripted faults of the run, described (none: omitted).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub faults: Vec<String>,
    /// The scripted tester requests and their answers (none: omitted).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub diag: Vec<crate::diag_script::DiagExchange>,
}

/// Pressure above which a circuit counts as braking, MPa (the bench's fill threshold).
pub const HYDRAULIC_ON_MPA: f64 = crate::bench::FILL_THRESHOLD_MPA;
/// Braking torque above which a motor counts as regenerating, N·m. Proposed.
pub const REGEN_ON_NM: f64 = 1.0;
/// Time after each hydraulic onset excluded from the deceleration error (the fill plateau), s. Proposed.
const FILL_PLATEAU_S: f64 = 0.3;
/// Speed below which the regenerative torque fades, km/h (the MCU's default; model-notes.md).
const FADE_START_KMH: f64 = 20.0;

/// The summary of a car scenario from the plant and the ECUs' samples (in-process or over vcan).
pub fn summarize(s: &Scenario, world: &mut World, ecu: Vec<EcuSample>) -> Output {
    world.record_final();
    let trace = world.take_trace();
    let summary = summary_of(s, world, &trace, &ecu);
    Output {
        summary,
        trace,
        ecu,
        bench: Vec::new(),
        dtcs: Vec::new(),
        spill: None,
    }
}

/// The summary of a car scenario at its end: the plant `world` (its car and ledger),
/// the plant's samples `trace` (its final one included) and the ECUs' samples.
pub fn summary_of(
    s: &Scenario,
    world: &World,
    trace: &dyn Samples,
    ecu: &dyn EcuSamples,
) -> Summary {
    let params = world.params();
    let initial = world.initial();
    let road = *world.car().road();
    let car = world.car();
    let g = params.car.body.gravity_mps2;
    let ke = 0.5 * params.car.body.mass_kg * initial.speed_mps * initial.speed_mps;
    let events = events(trace, ecu);
    // The car stands still at the end: its body at rest (a run to max_time or to the
    // pedal's release goes on after the stop). It stopped when it last came to rest.
    // At rest: below 1 mm/s (a car standing on released brakes creeps at 1e-17 m/s).
    const REST_MPS: f64 = 1e-3;
    let stopped = car.ground_speed_mps() <= REST_MPS;
    // One pass: the sample after the last one in motion, the extremes, the last heading.
    let mut moving = false;
    let mut rest_from = None;
    let (mut peak_slip, mut max_lateral, mut peak_yaw, mut heading) =
        (0.0f64, 0.0f64, 0.0f64, None);
    trace.each(&mut |x| {
        if moving {
            rest_from = Some(x.t_s);
        }
        moving = x.speed_mps.hypot(x.lateral_mps) > REST_MPS;
        if moving {
            rest_from = None;
        }
        if x.speed_mps * 3.6 > 10.0 {
            peak_slip = x.slip.iter().copied().fold(peak_slip, f64::max);
        }
        max_lateral = max_lateral.max(x.y_m.abs());
        peak_yaw = peak_yaw.max(x.yaw_rate_radps.abs().to_degrees());
        heading = Some(x.heading_rad.to_degrees());
    });
    let stop_t = match rest_from {
        Some(t) if stopped && s.end != crate::conductor::RunEnd::Stopped => t,
        _ => world.time_s(),
    };
    let l = car.ledger;
    Summary {
        scenario: s.name.clone(),
        initial_speed_kmh: initial.speed_mps * 3.6,
        braking_distance_m: car.distance_m,
        end_speed_kmh: car.speed_mps * 3.6,
        stop_time_s: stop_t,
        kinetic_energy_kj: ke / 1e3,
        energy_recovered_kj: l.battery_terminal_j / 1e3,
        recovery_rate: if ke > 0.0 {
            l.battery_terminal_j / ke
        } else {
            0.0
        },
        soc_start: initial.soc,
        soc_end: car.soc,
        energy_balance_error: l.closure_error(),
        events,
        abs_slip_mean: abs_slip_mean(trace, ecu),
        max_decel_error_mps2: max_decel_error(trace, &events, road.min_mu(), stop_t, g),
        stopped,
        peak_slip,
        final_heading_deg: heading.unwrap_or(0.0),
        max_lateral_offset_m: max_lateral,
        peak_yaw_rate_degps: peak_yaw,
        bench: None,
        faults: s.faults.iter().map(Fault::describe).collect(),
        diag: Vec::new(),
    }
}

fn abs_any(e: &EcuSample) -> bool {
    !e.abs.is_empty()
}

/// The paper's events: the first plant sample of each, ABS from the HCU's reports.
fn events(trace: &dyn Samples, ecu: &dyn EcuSamples) -> Events {
    let mut it = ecu.iter();
    let abs_on = it.by_ref().find(abs_any).map(|e| e.t_s);
    let abs_off = abs_on.and_then(|on| it.find(|e| e.t_s > on && !abs_any(e)).map(|e| e.t_s));
    let mut e = Events {
        abs_on,
        abs_off,
        ..Events::default()
    };
    let first = |slot: &mut Option<f64>, t: f64, on: bool| {
        if on && slot.is_none() {
            *slot = Some(t);
        }
    };
    trace.each(&mut |x| {
        let t = x.t_s;
        first(&mut e.front_motor_on, t, x.motor_nm[0] < -REGEN_ON_NM);
        first(
            &mut e.front_hydraulic_on,
            t,
            x.wheel_pa[0].max(x.wheel_pa[1]) * 1e-6 > HYDRAULIC_ON_MPA,
        );
        first(
            &mut e.rear_hydraulic_on,
            t,
            x.wheel_pa[2].max(x.wheel_pa[3]) * 1e-6 > HYDRAULIC_ON_MPA,
        );
        first(
            &mut e.regen_fade,
            t,
            x.speed_mps * 3.6 < FADE_START_KMH
                && (x.motor_nm[0] < -REGEN_ON_NM || x.motor_nm[1] < -REGEN_ON_NM),
        );
    });
    e
}

/// Each axle's mean slip over the plant samples at which ABS acted (the HCU's last
/// report at or before each).
fn abs_slip_mean(trace: &dyn Samples, ecu: &dyn EcuSamples) -> AbsSlip {
    let (mut front, mut rear, mut n) = (0.0, 0.0, 0u64);
    super::samples::with_ecu(trace, ecu, &mut |x, e| {
        if e.is_some_and(abs_any) {
            front += 0.5 * (x.slip[0] + x.slip[1]);
            rear += 0.5 * (x.slip[2] + x.slip[3]);
            n += 1;
        }
    });
    if n == 0 {
        return AbsSlip::default();
    }
    AbsSlip {
        front: Some(front / n as f64),
        rear: Some(rear / n as f64),
    }
}

/// The largest |a + g z| outside ABS, the hydraulic fill plateaus, the last 0.3 s and
/// where the demand passes the road's lowest μ, m/s².
fn max_decel_error(trace: &dyn Samples, e: &Events, mu_min: f64, stop_t: f64, g: f64) -> f64 {
    let excluded = |t: f64, z: f64| {
        // A demand beyond the road's adhesion cannot be followed.
        z > mu_min
            || [e.front_hydraulic_on, e.rear_hydraulic_on]
                .iter()
                .flatten()
                .any(|&on| t >= on && t < on + FILL_PLATEAU_S)
            || e.abs_on
                .is_some_and(|on| t >= on && e.abs_off.is_none_or(|off| t <= off))
            || t > stop_t - 0.3
    };
    let mut worst = 0.0f64;
    trace.each(&mut |x| {
        if !excluded(x.t_s, x.z_demand) && x.speed_mps > 0.0 {
            worst = worst.max((x.accel_mps2 + g * x.z_demand).abs());
        }
    });
    worst
}

/// One row of the results table: a summary key (with a wheel or axle), its unit and
/// this run's value (none: did not happen).
#[derive(Clone, Debug, PartialEq)]
pub struct TableRow {
    /// The summary key, as `summary.json` and `[paper]` name it.
    pub quantity: String,
    /// Its unit ("1" for a ratio).
    pub unit: &'static str,
    /// This run's value.
    pub value: Option<f64>,
}

/// The results table as data: its rows and its notes (a car that did not stop).
pub fn table_rows(r: &Summary) -> (Vec<TableRow>, Vec<String>) {
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    let mut row = |q: &str, unit: &'static str, value: Option<f64>| {
        rows.push(TableRow {
            quantity: q.to_string(),
            unit,
            value,
        })
    };
    if let Some(b) = &r.bench {
        for (k, w) in ["FL", "FR", "RL", "RR"].iter().enumerate() {
            row(&format!("fill_delay_s {w}"), "s", b.fill_delay_s[k]);
            row(
                &format!("tracking_error_mean_mpa {w}"),
                "MPa",
                Some(b.tracking_error_mean_mpa[k]),
            );
            row(
                &format!("ripple_pp_mpa {w}"),
                "MPa",
                Some(b.ripple_pp_mpa[k]),
            );
        }
        return (rows, notes);
    }
    if r.stopped {
        row("braking_distance_m", "m", Some(r.braking_distance_m));
        row("stop_time_s", "s", Some(r.stop_time_s));
    } else {
        notes.push(format!(
            "did not stop within {:.1} s: still {:.1} km/h after {:.1} m",
            r.stop_time_s, r.end_speed_kmh, r.braking_distance_m
        ));
    }
    let e = &r.events;
    for (q, unit, v) in [
        ("kinetic_energy_kj", "kJ", Some(r.kinetic_energy_kj)),
        ("energy_recovered_kj", "kJ", Some(r.energy_recovered_kj)),
        ("recovery_rate", "1", Some(r.recovery_rate)),
        ("soc_end", "1", Some(r.soc_end)),
        ("front_motor_on", "s", e.front_motor_on),
        ("front_hydraulic_on", "s", e.front_hydraulic_on),
        ("rear_hydraulic_on", "s", e.rear_hydraulic_on),
        ("regen_fade", "s", e.regen_fade),
        ("abs_on", "s", e.abs_on),
        ("abs_off", "s", e.abs_off),
        ("abs_slip_mean front", "1", r.abs_slip_mean.front),
        ("abs_slip_mean rear", "1", r.abs_slip_mean.rear),
        ("max_decel_error_mps2", "m/s²", Some(r.max_decel_error_mps2)),
        ("energy_balance_error", "1", Some(r.energy_balance_error)),
        ("final_heading_deg", "°", Some(r.final_heading_deg)),
        ("max_lateral_offset_m", "m", Some(r.max_lateral_offset_m)),
        ("peak_yaw_rate_degps", "°/s", Some(r.peak_yaw_rate_degps)),
    ] {
        row(q, unit, v);
    }
    (rows, notes)
}

fn cell(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |v| format!("{v:.4}"))
}

/// The results table: this run beside the paper's values (the paper's column only
/// when the scenario gives any); an event's time is from the run's start.
pub fn table(s: &Scenario, r: &Summary) -> String {
    use std::fmt::Write as _;
    let (rows, notes) = table_rows(r);
    let paper = !s.paper.is_empty();
    let mut out = String::new();
    let _ = writeln!(out, "scenario {}: {}", s.name, s.description);
    let _ = write!(out, "  {:<28} {:<5} {:>12}", "", "unit", "this run");
    out.push_str(if paper { "        paper\n" } else { "\n" });
    for n in &notes {
        let _ = writeln!(out, "  {n}");
    }
    for row in &rows {
        let _ = write!(
            out,
            "  {:<28} {:<5} {:>12}",
            row.quantity,
            row.unit,
            cell(row.value)
        );
        if paper {
            let _ = write!(out, " {:>12}", cell(s.paper.get(&row.quantity).copied()));
        }
        out.push('\n');
    }
    out
}

/// The results table as Markdown (`summary.md`), as [`table`].
pub fn summary_markdown(s: &Scenario, r: &Summary) -> String {
    let (rows, notes) = table_rows(r);
    let paper = !s.paper.is_empty();
    let mut out = format!("# {}\n\n{}\n\n", s.name, s.description);
    out.push_str(if paper {
        "| quantity | unit | this run | paper |\n|---|---|---|---|\n"
    } else {
        "| quantity | unit | this run |\n|---|---|---|\n"
    });
    for row in &rows {
        out.push_str(&format!(
            "| {} | {} | {} |",
            row.quantity,
            row.unit,
            cell(row.value)
        ));
        if paper {
            out.push_str(&format!(" {} |", cell(s.paper.get(&row.quantity).copied())));
        }
        out.push('\n');
    }
    for n in &notes {
        out.push_str(&format!("\n{n}\n"));
    }
    out
}
