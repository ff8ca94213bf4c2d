//! Typed parameters with units and sources, loadable from TOML.
//!
//! The machinery every parameter table of the project shares (the plant's and
//! the ECUs'). A table is a [`Section`]: named `f64` fields, each with its unit
//! in its name and in [`FieldInfo::unit`], where its default comes from in
//! [`FieldInfo::source`] (a table or equation of the paper, Yang, Li, Zhang,
//! Energies 2018, or "proposed" with the reading in model-notes.md) and its
//! physical range. [`params!`](crate::params!) declares such a struct;
//! [`section!`](crate::section!) makes one of chosen fields of an existing
//! struct (the ECUs' calibrations, which also hold tables and switches).
//!
//! A TOML file overrides any subset: `[section]` tables, keys named as the
//! fields of the section. Unknown keys,
//! keys with the wrong unit suffix, non-numbers, NaN, infinities and values
//! outside a field's physical range are rejected with the file, the line and
//! the field ([`ParamError`]).

use core::fmt;

/// Physical range a parameter must lie in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Lower bound.
    pub min: f64,
    /// True when the lower bound itself is excluded.
    pub min_exclusive: bool,
    /// Upper bound (inclusive).
    pub max: f64,
}

impl Range {
    /// (0, ∞): masses, volumes, stiffnesses.
    pub const POSITIVE: Range = Range {
        min: 0.0,
        min_exclusive: true,
        max: f64::MAX,
    };
    /// [0, ∞).
    pub const NON_NEGATIVE: Range = Range {
        min: 0.0,
        min_exclusive: false,
        max: f64::MAX,
    };
    /// (0, 1]: efficiencies, fractions.
    pub const FRACTION: Range = Range {
        min: 0.0,
        min_exclusive: true,
        max: 1.0,
    };
    /// [min, max].
    pub const fn between(min: f64, max: f64) -> Range {
        Range {
            min,
            min_exclusive: false,
            max,
        }
    }
    /// (min, max].
    pub const fn above(min: f64, max: f64) -> Range {
        Range {
            min,
            min_exclusive: true,
            max,
        }
    }

    /// True when `v` lies in the range.
    pub fn contains(&self, v: f64) -> bool {
        let lo = if self.min_exclusive {
            v > self.min
        } else {
            v >= self.min
        };
        lo && v <= self.max
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let lo = if self.min_exclusive { "(" } else { "[" };
        if self.max == f64::MAX {
            write!(f, "{lo}{}, ∞)", self.min)
        } else {
            write!(f, "{lo}{}, {}]", self.min, self.max)
        }
    }
}

/// What the loader and the docs know about one field.
#[derive(Clone, Copy, Debug)]
pub struct FieldInfo {
    /// Field name (with its unit suffix).
    pub name: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// Where the default comes from.
    pub source: &'static str,
    /// Physical range.
    pub range: Range,
}

/// A section of parameters, as the loader sees it.
pub trait Section {
    /// The fields.
    fn fields(&self) -> &'static [FieldInfo];
    /// Set a field by name (the value already checked against its range);
    /// false when there is no such field.
    fn set(&mut self, name: &str, value: f64) -> bool;
    /// A field's value by name.
    fn field(&self, name: &str) -> Option<f64>;
}

/// Declares a parameter struct: fields are `f64`, each with unit, source, range and default.
#[macro_export]
macro_rules! params {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            $(
                $(#[doc = $doc:literal])*
                $field:ident : $unit:literal, $source:literal, $range:expr, $default:expr;
            )*
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub struct $name {
            $(
                $(#[doc = $doc])*
                #[doc = concat!("\n\nUnit: ", $unit, ". Source: ", $source, ".")]
                pub $field: f64,
            )*
        }

        impl Default for $name {
            fn default() -> Self {
                Self { $($field: $default,)* }
            }
        }

        impl $name {
            /// Every field with its unit, source and range.
            pub const FIELDS: &'static [$crate::params::FieldInfo] = &[
                $($crate::params::FieldInfo { name: stringify!($field), unit: $unit, source: $source, range: $range },)*
            ];
        }

        impl $crate::params::Section for $name {
            fn fields(&self) -> &'static [$crate::params::FieldInfo] {
                Self::FIELDS
            }
            fn set(&mut self, name: &str, value: f64) -> bool {
                match name {
                    $(stringify!($field) => { self.$field = value; true })*
                    _ => false,
                }
            }
            fn field(&self, name: &str) -> Option<f64> {
                match name {
                    $(stringify!($field) => Some(self.$field),)*
                    _ => None,
                }
            }
        }
    };
}

/// A parameter file that cannot be used (file, line, field, reason).
pub use crate::toml_read::FileError as ParamError;

/// Unit suffixes a field name may end in, to tell a wrong unit from a typo.
const UNIT_SUFFIXES: &[&str] = &[
    "_m",
    "_mm",
    "_cm",
    "_kg",
    "_g",
    "_n",
    "_nm",
    "_pa",
    "_mpa",
    "_bar",
    "_s",
    "_ms",
    "_us",
    "_v",
    "_a",
    "_ohm",
    "_h",
    "_mh",
    "_hz",
    "_rpm",
    "_m3",
    "_cm3",
    "_ml",
    "_m2",
    "_mm2",
    "_kgm3",
    "_m2ps",
    "_n_per_m",
    "_n_per_mm",
    "_pa_s",
    "_kw",
    "_w",
    "_ah",
    "_kmh",
    "_mps",
    "_mps2",
    "_radps",
    "_deg",
    "_rad",
    "_pct",
    "_kgm2",
    "_ml_per_rev",
    "_m3ps_per_pa",
    "_per_mpa",
    "_per_mpa_s",
    "_s_per_mpa",
    "_ns_per_m",
];

fn split_unit(name: &str) -> (&str, &str) {
    let mut best = (name, "");
    for s in UNIT_SUFFIXES {
        if let Some(base) = name.strip_suffix(s) {
            if s.len() > best.1.len() {
                best = (base, s);
            }
        }
    }
    best
}

use crate::toml_read::{line_of, number, Doc};

/// Apply the TOML `text` (from `file`) to `sections`, named by their table names.
///
/// All or nothing: on error, nothing is changed.
pub fn apply_toml(
    text: &str,
    file: &str,
    sections: &mut [(&str, &mut dyn Section)],
) -> Result<(), ParamError> {
    let doc = parse(text, file)?;
    apply_table(doc.get_ref(), text, file, "", sections)
}

/// Parse a TOML text, or say where it is broken.
pub use crate::toml_read::parse;

/// 1-based line of a byte offset.
pub fn line_at(text: &str, offset: usize) -> usize {
    line_of(text, offset)
}

/// Apply an already parsed table of sections (all or nothing); `prefix` goes
/// before the field paths in errors (e.g. `params.`).
pub fn apply_table(
    doc: &toml::de::DeTable<'_>,
    text: &str,
    file: &str,
    prefix: &str,
    sections: &mut [(&str, &mut dyn Section)],
) -> Result<(), ParamError> {
    let err = |line: usize, field: String, reason: String| ParamError {
        file: file.to_string(),
        line,
        field: format!("{prefix}{field}"),
        reason,
    };
    let mut updates: Vec<(usize, String, f64)> = Vec::new();
    for (key, value) in doc {
        let sname = key.get_ref().as_ref();
        let line = line_of(text, key.span().start);
        let Some(idx) = sections.iter().position(|(n, _)| *n == sname) else {
            let names: Vec<&str> = sections.iter().map(|(n, _)| *n).collect();
            return Err(err(
                line,
                sname.to_string(),
                format!("unknown section; the sections are {}", names.join(", ")),
            ));
        };
        let Some(table) = value.get_ref().as_table() else {
            return Err(err(
                line,
                sname.to_string(),
                "must be a table of parameters".into(),
            ));
        };
        for (fkey, fval) in table {
            let fname = fkey.get_ref().as_ref();
            let path = format!("{sname}.{fname}");
            let line = line_of(text, fkey.span().start);
            let fields = sections[idx].1.fields();
            let Some(info) = fields.iter().find(|f| f.name == fname) else {
                let (base, suffix) = split_unit(fname);
                if let Some(f) = fields
                    .iter()
                    .find(|f| !suffix.is_empty() && split_unit(f.name).0 == base)
                {
                    return Err(err(
                        line,
                        path,
                        format!("wrong unit: this parameter is {} in {}", f.name, f.unit),
                    ));
                }
                return Err(err(line, path, unknown_field(fname, fields)));
            };
            let vline = line_of(text, fval.span().start);
            let v = number(fval.get_ref()).map_err(|r| err(vline, path.clone(), r))?;
            if !v.is_finite() {
                return Err(err(vline, path, format!("{v} is not a finite number")));
            }
            if !info.range.contains(v) {
                return Err(err(
                    vline,
                    path,
                    format!("{v} {} is outside {} {}", info.unit, info.range, info.unit),
                ));
            }
            updates.push((idx, fname.to_string(), v));
        }
    }
    for (idx, name, v) in updates {
        sections[idx].1.set(&name, v);
    }
    Ok(())
}

/// Makes chosen `f64` fields of an existing struct a [`Section`]: each key names
/// the field it sets (a path into the struct, e.g. `abs.slip_dump`), its unit,
/// source and range. The struct keeps its `Default` and its other fields.
#[macro_export]
macro_rules! section {
    (
        $ty:ty {
            $( $key:ident => $($path:ident).+ : $unit:literal, $source:literal, $range:expr; )*
        }
    ) => {
        impl $ty {
            /// The fields a parameter file may set, with unit, source and range.
            pub const FIELDS: &'static [$crate::params::FieldInfo] = &[
                $($crate::params::FieldInfo { name: stringify!($key), unit: $unit, source: $source, range: $range },)*
            ];
        }

        impl $crate::params::Section for $ty {
            fn fields(&self) -> &'static [$crate::params::FieldInfo] {
                Self::FIELDS
            }
            fn set(&mut self, name: &str, value: f64) -> bool {
                match name {
                    $(stringify!($key) => { self.$($path).+ = value; true })*
                    _ => false,
                }
            }
            fn field(&self, name: &str) -> Option<f64> {
                match name {
                    $(stringify!($key) => Some(self.$($path).+),)*
                    _ => None,
                }
            }
        }
    };
}

/// Why `name` is no field of `fields`: the nearest field when one is near (an edit or
/// two, as a typo is), then every field of the section.
fn unknown_field(name: &str, fields: &[FieldInfo]) -> String {
    fn distance(a: &str, b: &str) -> usize {
        let b: Vec<char> = b.chars().collect();
        let mut row: Vec<usize> = (0..=b.len()).collect();
        for (i, ca) in a.chars().enumerate() {
            let mut prev = row[0];
            row[0] = i + 1;
            for (j, cb) in b.iter().enumerate() {
                let cur = row[j + 1];
                row[j + 1] = (prev + usize::from(ca != *cb)).min(row[j] + 1).min(cur + 1);
                prev = cur;
            }
        }
        row[b.len()]
    }
    let near = fields
        .iter()
        .map(|f| (distance(name, f.name), f.name))
        .min()
        .filter(|(d, _)| *d <= 2)
        .map_or(String::new(), |(_, n)| format!("; did you mean {n}?"));
    let all: Vec<&str> = fields.iter().map(|f| f.name).collect();
    format!(
        "unknown parameter{near} The section's parameters: {}",
        all.join(", ")
    )
}

/// Apply the `[params.NAME]` table of a scenario file to `section`, ignoring
/// every other table (the plant's sections, the other ECUs'): what an ECU
/// binary reads from the scenario it is started with. A file without that
/// table leaves `section` as it is. Errors name the file, the line and
/// `params.NAME.field`.
pub fn apply_scenario_section(
    doc: &Doc<'_>,
    name: &str,
    section: &mut dyn Section,
) -> Result<(), ParamError> {
    let Some(params) = doc.get(&["params"]) else {
        return Ok(());
    };
    let Some(table) = params.get_ref().as_table() else {
        return Err(doc.err_at(params, "params", "must be a table of parameter sections"));
    };
    let mut only = toml::de::DeTable::new();
    for (k, v) in table {
        if k.get_ref() == name {
            only.insert(k.clone(), v.clone());
        }
    }
    apply_table(
        &only,
        doc.text(),
        doc.file(),
        "params.",
        &mut [(name, section)],
    )
}

/// An ECU's calibration from a scenario file: `p` (its defaults), then each
/// `(section, field, key)` of `follow` that the file sets for the car
/// (`params.section.field`, e.g. the body's mass) into the calibration's `key`,
/// then `[params.NAME]`, then `finish` (cross-field checks, derived fields), whose
/// error is reported against `params.NAME`.
pub fn scenario_calibration<P: Section>(
    doc: &Doc<'_>,
    name: &str,
    mut p: P,
    follow: &[(&str, &str, &str)],
    finish: impl FnOnce(&mut P) -> Result<(), String>,
) -> Result<P, ParamError> {
    check_sections(doc)?;
    for (section, field, key) in follow {
        let Some(at) = doc.get(&["params", section, field]) else {
            continue;
        };
        let here = format!("params.{section}.{field}");
        let v = crate::toml_read::number(at.get_ref()).map_err(|r| doc.err_at(at, &here, r))?;
        if !(v.is_finite() && v > 0.0) {
            return Err(doc.err_at(at, &here, format!("must be a number above 0, not {v}")));
        }
        p.set(key, v);
    }
    apply_scenario_section(doc, name, &mut p)?;
    finish(&mut p).map_err(|reason| {
        // A rule across fields: at the section's line (where the file sets them).
        let line = doc
            .table()
            .get("params")
            .and_then(|v| v.get_ref().as_table())
            .and_then(|t| t.get_key_value(name))
            .map_or(0, |(k, _)| line_of(doc.text(), k.span().start));
        ParamError {
            file: doc.file().to_string(),
            line,
            field: format!("params.{name}"),
            reason,
        }
    })?;
    Ok(p)
}

/// Every section a scenario's `[params]` may hold: the plant's (`plant::world::PlantParams`'s
/// sections, a test in rig keeps the two lists equal) and the three ECUs'. An ECU binary
/// refuses a scenario with any other, as the plant does.
pub const SCENARIO_SECTIONS: [&str; 20] = [
    "fluid",
    "solenoid",
    "inlet_valve",
    "outlet_valve",
    "isolation_valve",
    "simulator_valve",
    "brakes",
    "pump",
    "master",
    "hydraulic_numerics",
    "body",
    "wheel",
    "front_motor",
    "rear_motor",
    "driveline",
    "battery",
    "plant_numerics",
    "vcu",
    "hcu",
    "mcu",
];

/// Refuse a `[params.X]` whose X is no section of [`SCENARIO_SECTIONS`] (a typo such as
/// `[params.vcux]` would otherwise calibrate nothing, silently).
pub fn check_sections(doc: &Doc<'_>) -> Result<(), ParamError> {
    let Some(params) = doc.get(&["params"]) else {
        return Ok(());
    };
    let Some(table) = params.get_ref().as_table() else {
        return Err(doc.err_at(params, "params", "must be a table of parameter sections"));
    };
    for (k, _) in table {
        let name: &str = k.get_ref().as_ref();
        if !SCENARIO_SECTIONS.contains(&name) {
            return Err(ParamError {
                file: doc.file().to_string(),
                line: line_of(doc.text(), k.span().start),
                field: format!("params.{name}"),
                reason: format!(
                    "unknown section; the sections are {}",
                    SCENARIO_SECTIONS.join(", ")
                ),
            });
        }
    }
    Ok(())
}

/// A number under `params.SECTION.FIELD` of a scenario file, if present and a
/// number (not range-checked: the section that owns it checks it).
pub fn scenario_number(doc: &Doc<'_>, section: &str, field: &str) -> Option<f64> {
    doc.number(&["params", section, field])
}
