//! Parameter sweeps: a grid of scenario variants, run in parallel.
//!
//! A sweep file names a base scenario and the grid:
//!
//! ```toml
//! name = "speed-mu"
//! base = "integrated.toml"          # relative to the sweep file
//! [grid]
//! "initial.speed_kmh" = [40, 60, 80]
//! "road.mu" = [0.2, 0.4, 0.8]
//! "initial.soc" = [0.7]
//! "driver.scale" = [0.5, 1.0]       # the braking-strength profile, scaled
//! "params.pump.speed_rpm" = [2500]  # any parameter-file field
//! ```
//!
//! Every combination is one run of [`crate::scenario::run`]; cost grows
//! linearly with the grid. The first two axes are the heatmaps' x and y.
//! This module runs one point at a time ([`run_point`]); spreading points
//! over threads is the binary's business (the library starts no thread).

use crate::scenario::{Kind, Scenario, Summary};
use std::collections::BTreeMap;

use plant::params::{ParamError, Section};
use runtime::toml_read::Doc;
use serde::Deserialize;
use toml::Spanned;

/// One axis of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Dotted key, e.g. `road.mu`.
    pub key: String,
    /// Values.
    pub values: Vec<f64>,
}

/// A sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// Name.
    pub name: String,
    /// The base scenario.
    pub base: Scenario,
    /// The grid, in file order.
    pub axes: Vec<Axis>,
}

/// Keys an axis may name besides `params.SECTION.FIELD`.
pub const KEYS: &[&str] = &[
    "initial.speed_kmh",
    "initial.soc",
    "initial.cvt_ratio",
    "road.mu",
    "driver.scale",
];

/// A sweep file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    name: Option<String>,
    base: Option<Spanned<String>>,
    grid: Option<Grid>,
}

/// `[grid]`: each axis's key and values, with where they stand in the file.
type Grid = Spanned<BTreeMap<String, Spanned<Vec<Spanned<f64>>>>>;

impl Sweep {
    /// Parse a sweep; `load_base` reads the base scenario's text by the name the file gives.
    pub fn parse(
        text: &str,
        file: &str,
        load_base: impl FnOnce(&str) -> Result<(String, String), String>,
    ) -> Result<Sweep, ParamError> {
        let doc = Doc::parse(text, file)?;
        let f: SweepFile = doc.read()?;
        let name = f
            .name
            .ok_or_else(|| doc.err(0, "name", "missing (a string)"))?;
        let base_v = f
            .base
            .ok_or_else(|| doc.err(0, "base", "missing: the scenario file to vary"))?;
        let (base_file, base_text) =
            load_base(base_v.get_ref()).map_err(|e| doc.err_at(&base_v, "base", e))?;
        let base = Scenario::parse(&base_text, &base_file)?;
        if !matches!(base.kind, Kind::Vehicle { .. }) {
            return Err(doc.err_at(
                &base_v,
                "base",
                "a sweep varies a car scenario, not a bench",
            ));
        }
        let grid = f
            .grid
            .ok_or_else(|| doc.err(0, "grid", "missing: [grid] with at least one axis"))?;
        let mut axes = Vec::new();
        // In file order (the table iterates by key).
        let mut entries: Vec<_> = grid.get_ref().iter().collect();
        entries.sort_by_key(|(_, v)| v.span().start);
        for (key, v) in entries {
            let path = format!("grid.{key}");
            if !KEYS.contains(&key.as_str()) && !key.starts_with("params.") {
                return Err(doc.err_at(
                    v,
                    &path,
                    format!(
                        "unknown axis; use {} or params.SECTION.FIELD",
                        KEYS.join(", ")
                    ),
                ));
            }
            let mut values = Vec::new();
            for x in v.get_ref() {
                values.push(doc.finite(Some(x), &path)?.unwrap_or_default());
            }
            if values.is_empty() {
                return Err(doc.err_at(v, &path, "give at least one value"));
            }
            let axis = Axis {
                key: key.clone(),
                values,
            };
            // Every value must make a valid scenario: check each now, before any run.
            for &x in &axis.values {
                let mut s = base.clone();
                apply(&mut s, &axis.key, x).map_err(|e| doc.err_at(v, &path, e))?;
            }
            axes.push(axis);
        }
        if axes.is_empty() {
            return Err(doc.err_at(&grid, "grid", "give at least one axis"));
        }
        Ok(Sweep { name, base, axes })
    }

    /// Number of runs.
    pub fn len(&self) -> usize {
        self.axes.iter().map(|a| a.values.len()).product()
    }

    /// True for an empty grid.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The axis values of run `i` (row-major, the last axis fastest).
    pub fn point(&self, mut i: usize) -> Vec<f64> {
        let mut v = vec![0.0; self.axes.len()];
        for (k, a) in self.axes.iter().enumerate().rev() {
            v[k] = a.values[i % a.values.len()];
            i /= a.values.len();
        }
        v
    }

    /// The scenario of run `i`.
    pub fn scenario(&self, i: usize) -> Result<Scenario, String> {
        let mut s = self.base.clone();
        for (a, x) in self.axes.iter().zip(self.point(i)) {
            apply(&mut s, &a.key, x)?;
        }
        Ok(s)
    }
}

/// Set one axis value in a scenario, with the same checks a scenario file gets.
fn apply(s: &mut Scenario, key: &str, x: f64) -> Result<(), String> {
    let Kind::Vehicle {
        initial,
        road,
        driver,
        params,
        ecus,
        ..
    } = &mut s.kind
    else {
        return Err("not a car scenario".into());
    };
    let check = |ok: bool, what: &str| {
        if ok {
            Ok(())
        } else {
            Err(format!("{x} is outside {what}"))
        }
    };
    match key {
        "initial.speed_kmh" => {
            check((0.0..=250.0).contains(&x), "[0, 250] km/h")?;
            initial.speed_mps = x / 3.6;
        }
        "initial.soc" => {
            check((0.0..=1.0).contains(&x), "[0, 1]")?;
            initial.soc = x;
        }
        "initial.cvt_ratio" => {
            check((0.4..=2.6).contains(&x), "[0.4, 2.6]")?;
            initial.cvt_ratio = x;
        }
        "road.mu" => {
            check(x > 0.0 && x <= 2.0, "(0, 2]")?;
            road.mu = [x; 4];
        }
        "driver.scale" => {
            check(
                x >= 0.0 && driver.points.iter().all(|p| p.1 * x <= 1.5),
                "a scale keeping z ≤ 1.5",
            )?;
            for p in &mut driver.points {
                p.1 *= x;
            }
        }
        other => {
            let rest = other
                .strip_prefix("params.")
                .ok_or_else(|| format!("unknown axis {other}"))?;
            let (section, field) = rest
                .split_once('.')
                .ok_or_else(|| format!("{other}: expected params.SECTION.FIELD"))?;
            if matches!(section, "vcu" | "hcu" | "mcu") {
                return set_ecu(ecus, section, field, x).map_err(|e| format!("{other}: {e}"));
            }
            let mut p = **params;
            {
                let [a, b, c, d, e, f, g, h, i, j] = p.hydraulics.sections();
                let [k, l, m, n, o, q] = p.car.sections();
                let mut all: [(&str, &mut dyn Section); 17] = [
                    a,
                    b,
                    c,
                    d,
                    e,
                    f,
                    g,
                    h,
                    i,
                    j,
                    k,
                    l,
                    m,
                    n,
                    o,
                    q,
                    ("plant_numerics", &mut p.numerics),
                ];
                let (_, sec) = all
                    .iter_mut()
                    .find(|(n, _)| *n == section)
                    .ok_or_else(|| format!("{other}: unknown section {section}"))?;
                let info = sec
                    .fields()
                    .iter()
                    .find(|fi| fi.name == field)
                    .ok_or_else(|| format!("{other}: unknown parameter {field}"))?;
                if !info.range.contains(x) {
                    return Err(format!(
                        "{x} {} is outside {} {}",
                        info.unit, info.range, info.unit
                    ));
                }
                sec.set(field, x);
            }
            p.hydraulics
                .check()
                .and_then(|()| p.car.check())
                .and_then(|()| p.check())?;
            **params = p;
        }
    }
    Ok(())
}

/// Set an ECU's calibration field (`[params.vcu]`, `[params.hcu]`, `[params.mcu]`), checked
/// as the scenario file's would be: its range and the calibration's own rules; a value set
/// here is the car's no longer (the VCU's mass, the HCU's wheel radius and mass).
fn set_ecu(
    ecus: &mut crate::scenario::EcuParams,
    section: &str,
    field: &str,
    x: f64,
) -> Result<(), String> {
    let mut e = ecus.clone();
    let sec: &mut dyn Section = match section {
        "vcu" => &mut e.vcu,
        "hcu" => &mut e.hcu,
        _ => &mut e.mcu,
    };
    let fields = sec.fields();
    let info = fields.iter().find(|f| f.name == field).ok_or_else(|| {
        let all: Vec<&str> = fields.iter().map(|f| f.name).collect();
        format!(
            "unknown parameter {field}; the section's parameters: {}",
            all.join(", ")
        )
    })?;
    if !x.is_finite() || !info.range.contains(x) {
        return Err(format!(
            "{x} {} is outside {} {}",
            info.unit, info.range, info.unit
        ));
    }
    sec.set(field, x);
    match (section, field) {
        ("vcu", "mass_kg") => e.vcu_mass_given = true,
        ("hcu", "wheel_radius_m") => e.hcu_radius_given = true,
        ("hcu", "vehicle_mass_kg") => e.hcu_mass_given = true,
        _ => {}
    }
    e.vcu.check()?;
    e.hcu.settle()?;
    e.mcu.check()?;
    *ecus = e;
    Ok(())
}

/// One run's results.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Axis values.
    pub point: Vec<f64>,
    /// The run's summary, or why it failed.
    pub result: Result<Summary, String>,
}

/// Run point `i` of the grid (one scenario run; the binary spreads points over threads).
pub fn run_point(sweep: &Sweep, i: usize) -> Row {
    let result = sweep.scenario(i).and_then(|s| {
        crate::scenario::run(&s)
            .map(|(r, _)| r)
            .map_err(|e| e.to_string())
    });
    Row {
        point: sweep.point(i),
        result,
    }
}

/// Metrics written per run and drawn as heatmaps.
pub const METRICS: &[&str] = &[
    "recovery_rate",
    "braking_distance_m",
    "peak_slip",
    "energy_recovered_kj",
    "stop_time_s",
    "soc_end",
    "final_heading_deg",
    "max_lateral_offset_m",
    "peak_yaw_rate_degps",
];

/// A run's metric (NaN where it has none: no braking distance or stop time for a car
/// that did not stop).
fn metric(s: &Summary, name: &str) -> f64 {
    if !s.stopped && matches!(name, "braking_distance_m" | "stop_time_s") {
        return f64::NAN;
    }
    match name {
        "recovery_rate" => s.recovery_rate,
        "braking_distance_m" => s.braking_distance_m,
        "peak_slip" => s.peak_slip,
        "energy_recovered_kj" => s.energy_recovered_kj,
        "stop_time_s" => s.stop_time_s,
        "soc_end" => s.soc_end,
        "final_heading_deg" => s.final_heading_deg,
        "max_lateral_offset_m" => s.max_lateral_offset_m,
        "peak_yaw_rate_degps" => s.peak_yaw_rate_degps,
        _ => f64::NAN,
    }
}

/// The table: one row per run, axis values then metrics.
pub fn csv(sweep: &Sweep, rows: &[Row]) -> String {
    let mut out: Vec<String> = sweep.axes.iter().map(|a| a.key.clone()).collect();
    out.push("stopped".into());
    out.extend(METRICS.iter().map(|m| m.to_string()));
    out.push("end_speed_kmh".into());
    out.push("error".into());
    let mut s = out.join(",") + "\n";
    for r in rows {
        let mut cells: Vec<String> = r.point.iter().map(|v| format!("{v}")).collect();
        match &r.result {
            Ok(sum) => {
                cells.push(sum.stopped.to_string());
                cells.extend(METRICS.iter().map(|m| {
                    let v = metric(sum, m);
                    if v.is_finite() {
                        format!("{v:.6}")
                    } else {
                        String::new()
                    }
                }));
                cells.push(format!("{:.6}", sum.end_speed_kmh));
                cells.push(String::new());
            }
            Err(e) => {
                cells.push(String::new());
                cells.extend(METRICS.iter().map(|_| String::new()));
                cells.push(String::new());
                cells.push(format!("\"{}\"", e.replace('"', "'")));
            }
        }
        s.push_str(&cells.join(","));
        s.push('\n');
    }
    s
}

/// An axis key as a reader names it, with its unit: `initial.speed_kmh` → "initial speed
/// (km/h)"; a `params.` key keeps its field name and the unit its suffix gives.
pub fn axis_label(key: &str) -> String {
    match key {
        "initial.speed_kmh" => "initial speed (km/h)".into(),
        "initial.soc" => "initial state of charge".into(),
        "initial.cvt_ratio" => "initial CVT ratio".into(),
        "road.mu" => "road adhesion μ".into(),
        "driver.scale" => "braking strength, × the scenario's".into(),
        _ => {
            let field = key.rsplit('.').next().unwrap_or(key);
            const UNITS: &[(&str, &str)] = &[
                ("_kmh", "km/h"),
                ("_mps2", "m/s²"),
                ("_mps", "m/s"),
                ("_mpa", "MPa"),
                ("_pa", "Pa"),
                ("_rpm", "r/min"),
                ("_kg", "kg"),
                ("_mm", "mm"),
                ("_m", "m"),
                ("_s", "s"),
                ("_hz", "Hz"),
                ("_nm", "N·m"),
                ("_n", "N"),
                ("_kw", "kW"),
                ("_w", "W"),
                ("_v", "V"),
                ("_a", "A"),
            ];
            match UNITS.iter().find(|(sfx, _)| field.ends_with(sfx)) {
                Some((sfx, unit)) => format!(
                    "{} ({unit})",
                    field[..field.len() - sfx.len()].replace('_', " ")
                ),
                None => key.to_string(),
            }
        }
    }
}

/// The heatmaps' metrics: key, title and the colour scale's label.
const HEATMAPS: [(&str, &str, &str); 3] = [
    (
        "recovery_rate",
        "Braking energy recovered",
        "recovered / kinetic energy (fraction)",
    ),
    (
        "braking_distance_m",
        "Braking distance",
        "braking distance (m)",
    ),
    ("peak_slip", "Peak wheel slip", "peak slip (fraction)"),
];

/// Heatmaps of the first two axes (the mean over any others) for recovery rate, distance and peak slip.
pub fn heatmaps(sweep: &Sweep, rows: &[Row]) -> Vec<(String, crate::plot::Heatmap)> {
    let x_axis = &sweep.axes[0];
    let y_axis = sweep.axes.get(1);
    let ys: Vec<f64> = y_axis.map_or(vec![0.0], |a| a.values.clone());
    let mut out = Vec::new();
    for (m, what, z_label) in HEATMAPS {
        let mut z = vec![vec![f64::NAN; x_axis.values.len()]; ys.len()];
        for (yi, y) in ys.iter().enumerate() {
            for (xi, x) in x_axis.values.iter().enumerate() {
                let vals: Vec<f64> = rows
                    .iter()
                    .filter(|r| r.point[0] == *x && (y_axis.is_none() || r.point[1] == *y))
                    .filter_map(|r| r.result.as_ref().ok().map(|s| metric(s, m)))
                    .collect();
                if !vals.is_empty() {
                    z[yi][xi] = vals.iter().sum::<f64>() / vals.len() as f64;
                }
            }
        }
        let title = if sweep.axes.len() > 2 {
            format!("{what}, sweep {} (mean over the other axes)", sweep.name)
        } else {
            format!("{what}, sweep {}", sweep.name)
        };
        out.push((
            m.to_string(),
            crate::plot::Heatmap {
                title,
                x_label: axis_label(&x_axis.key),
                y_label: y_axis.map_or(String::new(), |a| axis_label(&a.key)),
                x_values: x_axis.values.clone(),
                y_values: ys.clone(),
                z,
                z_label: z_label.into(),
                width: 800,
                height: 600,
            },
        ));
    }
    out
}
