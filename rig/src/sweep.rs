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
//! "params.pump.speed_rpm" = [2500]  # any key of the scenario file
//! ```
//!
//! Each point is the base scenario's text with its values written in ([`Value`]: a
//! number or a list, e.g. a split road's four μ), parsed by [`Scenario::parse`]: every
//! check lives there, and what the grid does not name stays as the base has it.
//!
//! Every combination is one run of [`crate::scenario::run`]; cost grows
//! linearly with the grid. The first two axes are the heatmaps' x and y.
//! This module runs one point at a time ([`run_point`]); spreading points
//! over threads is the binary's business (the library starts no thread).

use crate::scenario::{Kind, Scenario, Summary};
use std::collections::BTreeMap;

use plant::params::ParamError;
use runtime::toml_read::Doc;
use serde::Deserialize;
use toml::Spanned;

/// One axis of the grid.
#[derive(Clone, Debug, PartialEq)]
pub struct Axis {
    /// Dotted key of the scenario file, e.g. `road.mu`, or `driver.scale`.
    pub key: String,
    /// Values.
    pub values: Vec<Value>,
}

/// One value of an axis, as the sweep file writes it: a number, or a list of numbers
/// (the four wheels' μ of a split road).
#[derive(Clone, Debug, PartialEq)]
pub enum Value {
    /// A number.
    Number(f64),
    /// A list of numbers.
    List(Vec<f64>),
}

impl Value {
    /// The value as TOML, to write into the scenario (shortest round-trip numbers).
    fn toml(&self) -> String {
        match self {
            Value::Number(x) => toml_number(*x),
            Value::List(v) => {
                let items: Vec<String> = v.iter().map(|x| toml_number(*x)).collect();
                format!("[{}]", items.join(", "))
            }
        }
    }

    /// The value in a table cell or on a heatmap's axis: `0.4`, `0.8/0.2/0.8/0.2`.
    pub fn label(&self) -> String {
        match self {
            Value::Number(x) => format!("{x}"),
            Value::List(v) => {
                let items: Vec<String> = v.iter().map(|x| format!("{x}")).collect();
                items.join("/")
            }
        }
    }
}

/// A number as TOML writes it (a float keeps its point: `40.0`, not the integer `40`).
fn toml_number(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains(['.', 'e', 'E']) || !x.is_finite() {
        s
    } else {
        format!("{s}.0")
    }
}

impl<'de> Deserialize<'de> for Value {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Value, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Value;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str("a number or a list of numbers")
            }
            fn visit_f64<E>(self, x: f64) -> Result<Value, E> {
                Ok(Value::Number(x))
            }
            fn visit_i64<E>(self, x: i64) -> Result<Value, E> {
                Ok(Value::Number(x as f64))
            }
            fn visit_u64<E>(self, x: u64) -> Result<Value, E> {
                Ok(Value::Number(x as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Value, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = a.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Value::List(v))
            }
        }
        d.deserialize_any(V)
    }
}

/// A sweep.
#[derive(Clone, Debug, PartialEq)]
pub struct Sweep {
    /// Name.
    pub name: String,
    /// The base scenario.
    pub base: Scenario,
    /// The base scenario's file name and text: each point is this text with its axis
    /// values written in, parsed as any scenario file is.
    base_file: String,
    base_text: String,
    /// The grid, in file order.
    pub axes: Vec<Axis>,
}

/// The axis that is not a key of the scenario file: the braking-strength profile,
/// scaled.
pub const SCALE: &str = "driver.scale";

/// A sweep file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SweepFile {
    name: Option<String>,
    base: Option<Spanned<String>>,
    grid: Option<Grid>,
}

/// `[grid]`: each axis's key and values, with where they stand in the file.
type Grid = Spanned<BTreeMap<String, Spanned<Vec<Spanned<Value>>>>>;

impl Sweep {
    /// Parse a sweep; `load_base` reads the base scenario's text by the name the file gives.
    /// Every value of every axis is written into the base scenario and checked as a
    /// scenario file's would be, before any run.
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
        let mut sweep = Sweep {
            name,
            base,
            base_file,
            base_text,
            axes: Vec::new(),
        };
        // In file order (the table iterates by key).
        let mut entries: Vec<_> = grid.get_ref().iter().collect();
        entries.sort_by_key(|(_, v)| v.span().start);
        for (key, v) in entries {
            let path = format!("grid.{key}");
            let values: Vec<Value> = v.get_ref().iter().map(|x| x.get_ref().clone()).collect();
            if values.is_empty() {
                return Err(doc.err_at(v, &path, "give at least one value"));
            }
            // Every value must make a valid scenario: check each now, before any run.
            for x in v.get_ref() {
                sweep
                    .with(&[(key.as_str(), x.get_ref())])
                    .map_err(|e| doc.err_at(x, &path, e))?;
            }
            sweep.axes.push(Axis {
                key: key.clone(),
                values,
            });
        }
        if sweep.axes.is_empty() {
            return Err(doc.err_at(&grid, "grid", "give at least one axis"));
        }
        Ok(sweep)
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
    pub fn point(&self, mut i: usize) -> Vec<Value> {
        let mut v = vec![Value::Number(0.0); self.axes.len()];
        for (k, a) in self.axes.iter().enumerate().rev() {
            v[k] = a.values[i % a.values.len()].clone();
            i /= a.values.len();
        }
        v
    }

    /// The scenario of run `i`.
    pub fn scenario(&self, i: usize) -> Result<Scenario, String> {
        let point = self.point(i);
        let set: Vec<(&str, &Value)> = self
            .axes
            .iter()
            .zip(&point)
            .map(|(a, x)| (a.key.as_str(), x))
            .collect();
        self.with(&set)
    }

    /// The base scenario with `set`'s keys given these values: its text with each value
    /// written in (in place of the file's, or added), parsed as any scenario file.
    fn with(&self, set: &[(&str, &Value)]) -> Result<Scenario, String> {
        let mut text = self.base_text.clone();
        for (key, x) in set {
            text = if *key == SCALE {
                self.scaled(&text, x)?
            } else {
                patch(&text, &self.base_file, key, &x.toml())?
            };
        }
        Scenario::parse(&text, &self.base_file).map_err(|e| {
            // The axis's own key needs no repeating; another field is named.
            if set.iter().any(|(k, _)| *k == e.field) {
                e.reason
            } else {
                format!("{}: {}", e.field, e.reason)
            }
        })
    }

    /// `driver.strength` of `text` with every z times `x`.
    fn scaled(&self, text: &str, x: &Value) -> Result<String, String> {
        let Value::Number(x) = *x else {
            return Err("a scale is one number".into());
        };
        let Kind::Vehicle { driver, .. } = &self.base.kind else {
            return Err("not a car scenario".into());
        };
        if x < 0.0 {
            return Err(format!(
                "{x} is outside [0, ∞): a scale of the braking strength"
            ));
        }
        let points: Vec<String> = driver
            .points
            .iter()
            .map(|(t, z)| format!("[{}, {}]", toml_number(*t), toml_number(z * x)))
            .collect();
        patch(
            text,
            &self.base_file,
            "driver.strength",
            &format!("[{}]", points.join(", ")),
        )
    }
}

/// `text` with the value at dotted `key` replaced by `value` (TOML), or the key added:
/// after the last key of its table when the table is there, else in a new table at the
/// end.
fn patch(text: &str, file: &str, key: &str, value: &str) -> Result<String, String> {
    let doc = Doc::parse(text, file).map_err(|e| e.to_string())?;
    let parts: Vec<&str> = key.split('.').collect();
    let Some((field, table)) = parts.split_last() else {
        return Err("an empty key".into());
    };
    if let Some(v) = doc.get(&parts) {
        let r = v.span();
        return Ok(format!("{}{value}{}", &text[..r.start], &text[r.end..]));
    }
    let line = format!("{field} = {value}");
    let parent = if table.is_empty() {
        Some(doc.table())
    } else {
        doc.get(table).and_then(|t| t.get_ref().as_table())
    };
    match parent {
        // After the table's last value (the end of its line); a table without keys: at
        // its header, which the table's span begins with.
        Some(t) if !table.is_empty() => {
            let end = t
                .values()
                .map(|v| v.span().end)
                .max()
                .or_else(|| doc.get(table).map(|t| t.span().start))
                .unwrap_or(text.len());
            let eol = text[end..].find('\n').map_or(text.len(), |k| end + k);
            Ok(format!("{}\n{line}{}", &text[..eol], &text[eol..]))
        }
        // A top-level key: before the first table.
        Some(_) => Ok(format!("{line}\n{text}")),
        None => Ok(format!(
            "{}\n[{}]\n{line}\n",
            text.trim_end(),
            table.join(".")
        )),
    }
}

/// One run's results.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Axis values.
    pub point: Vec<Value>,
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
        let mut cells: Vec<String> = r.point.iter().map(Value::label).collect();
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
    let ys: Vec<Value> = y_axis.map_or(vec![Value::Number(0.0)], |a| a.values.clone());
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
                x_values: x_axis.values.iter().map(Value::label).collect(),
                y_values: ys.iter().map(Value::label).collect(),
                z,
                z_label: z_label.into(),
                width: 800,
                height: 600,
            },
        ));
    }
    out
}
