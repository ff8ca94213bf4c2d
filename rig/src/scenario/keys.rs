//! The scenario file's keys as data: each number's unit, range, default and meaning,
//! declared once for the reader (`file`) and for the key reference in
//! docs/scenarios.md ([`reference_markdown`]); the other keys' shapes beside them; and
//! the listing of every `[params.SECTION]` field (`plant params`).

use plant::params::{ParamError, Section};
use runtime::toml_read::Doc;
use toml::Spanned;

/// A number of the scenario file.
#[derive(Clone, Copy, Debug)]
pub struct NumKey {
    /// Dotted key.
    pub key: &'static str,
    /// Unit ("1" for a ratio).
    pub unit: &'static str,
    /// Lowest value.
    pub min: f64,
    /// Highest value.
    pub max: f64,
    /// Default; `None`: required (the reader gives NaN for the caller to refuse).
    pub default: Option<f64>,
    /// What it is.
    pub what: &'static str,
}

impl NumKey {
    /// The value `v` given for this key, checked, or the default.
    pub fn read(&self, doc: &Doc<'_>, v: Option<&Spanned<f64>>) -> Result<f64, ParamError> {
        doc.in_range(
            v,
            self.key,
            self.min,
            self.max,
            self.default.unwrap_or(f64::NAN),
        )
    }
}

const fn num(
    key: &'static str,
    unit: &'static str,
    (min, max): (f64, f64),
    default: Option<f64>,
    what: &'static str,
) -> NumKey {
    NumKey {
        key,
        unit,
        min,
        max,
        default,
        what,
    }
}

/// `initial.speed_kmh`.
pub const SPEED_KMH: NumKey = num(
    "initial.speed_kmh",
    "km/h",
    (0.0, 250.0),
    None,
    "the car's speed at the start",
);
/// `initial.soc`.
pub const SOC: NumKey = num(
    "initial.soc",
    "1",
    (0.0, 1.0),
    Some(0.7),
    "the battery's state of charge at the start (paper §5: 0.7)",
);
/// `initial.cvt_ratio`.
pub const CVT_RATIO: NumKey = num(
    "initial.cvt_ratio",
    "1",
    (0.4, 2.6),
    Some(1.55),
    "the CVT's ratio at the start",
);
/// `run.max_time_s`.
pub const MAX_TIME_S: NumKey = num(
    "run.max_time_s",
    "s",
    (0.1, 3600.0),
    Some(60.0),
    "the longest run",
);
/// `driver.preview_s` (proposed).
pub const PREVIEW_S: NumKey = num(
    "driver.preview_s",
    "s",
    (0.1, 5.0),
    Some(1.0),
    "with hold_lane: the driver's look-ahead time (proposed)",
);
/// `driver.steer_rate_degps` (proposed: ≈ 450 °/s at the steering wheel through 15:1).
pub const STEER_RATE_DEGPS: NumKey = num("driver.steer_rate_degps", "°/s", (1.0, 200.0), Some(30.0), "with hold_lane: the fastest road-wheel angle change (proposed: ≈ 450 °/s at the steering wheel through 15:1)");
/// `bench.peak_mpa`.
pub const BENCH_PEAK_MPA: NumKey = num(
    "bench.peak_mpa",
    "MPa",
    (0.0, 20.0),
    Some(5.0),
    "sine, sawtooth: the target's peak",
);
/// `bench.freq_hz`.
pub const BENCH_FREQ_HZ: NumKey = num(
    "bench.freq_hz",
    "Hz",
    (0.01, 50.0),
    Some(1.0),
    "sine: its frequency",
);
/// `bench.period_s`.
pub const BENCH_PERIOD_S: NumKey = num(
    "bench.period_s",
    "s",
    (0.05, 100.0),
    Some(1.0),
    "sawtooth: its period",
);
/// `bench.level_mpa`.
pub const BENCH_LEVEL_MPA: NumKey = num(
    "bench.level_mpa",
    "MPa",
    (0.0, 20.0),
    Some(3.0),
    "constant: the target",
);
/// `bench.dwell_s`.
pub const BENCH_DWELL_S: NumKey = num(
    "bench.dwell_s",
    "s",
    (0.01, 100.0),
    Some(0.5),
    "steps: the time on each level",
);
/// `bench.signal_s`.
pub const BENCH_SIGNAL_S: NumKey = num(
    "bench.signal_s",
    "s",
    (0.1, 600.0),
    Some(2.0),
    "how long the signal runs",
);
/// `bench.hold_mpa`.
pub const BENCH_HOLD_MPA: NumKey = num(
    "bench.hold_mpa",
    "MPa",
    (0.0, 20.0),
    Some(3.0),
    "the target held after the signal",
);
/// `bench.hold_s`.
pub const BENCH_HOLD_S: NumKey = num(
    "bench.hold_s",
    "s",
    (0.1, 600.0),
    Some(1.0),
    "how long it is held",
);
/// `bench.pwm_hz` (the HCU's default, paper Table 2).
pub const BENCH_PWM_HZ: NumKey = num(
    "bench.pwm_hz",
    "Hz",
    (10.0, 250.0),
    Some(90.0),
    "the valves' PWM frequency (the HCU's, paper Table 2)",
);

/// Every number of the scenario file, in the reference's order.
pub const NUMBERS: [NumKey; 15] = [
    SPEED_KMH,
    SOC,
    CVT_RATIO,
    PREVIEW_S,
    STEER_RATE_DEGPS,
    MAX_TIME_S,
    BENCH_PEAK_MPA,
    BENCH_FREQ_HZ,
    BENCH_PERIOD_S,
    BENCH_LEVEL_MPA,
    BENCH_DWELL_S,
    BENCH_SIGNAL_S,
    BENCH_HOLD_MPA,
    BENCH_HOLD_S,
    BENCH_PWM_HZ,
];

/// A key that is not one number: (key, value, default or "required", what). Its checks
/// are the reader's (`file`), its shape said here.
pub const OTHERS: [(&str, &str, &str, &str); 14] = [
    ("name", "string", "required", "the scenario's name (the summary, the output folder)"),
    ("description", "string", "\"\"", "what it reproduces"),
    ("road.mu", "one μ in (0, 2], two (a split road: left, right of the start's line) or four (each wheel its own: FL, FR, RL, RR)", "0.8", "the road's adhesion, the tyre curve's peak"),
    ("driver.strength", "[[time_s, z], ...], times rising, z in [0, 1.5]", "required", "the driver's braking strength, linear between the points, constant outside"),
    ("driver.steer_deg", "[[time_s, degrees], ...] within ±params.body.steer_max_deg", "straight ahead", "the road-wheel angle, positive left"),
    ("driver.hold_lane", "true or false", "false", "steer to hold the start's line (pure pursuit; not with steer_deg)"),
    ("run.until", "\"stopped\", \"released\" or \"max_time\"", "\"stopped\"", "when the run ends: the car at rest; at rest with the pedal up; at max_time_s"),
    ("run.seed", "integer in [0, 2^53]", "0", "the seed of the faults' random choices"),
    ("[paper]", "KEY = number, KEY a summary key", "none", "the paper's values, beside this run's in the results table"),
    ("[params.SECTION]", "FIELD = number", "the paper's car and the ECUs' calibrations", "any parameter of the plant or an ECU: `plant params` lists every section and field"),
    ("[[fault]]", "node, message, action, at_s, ...", "none", "scripted faults (docs/faults.md)"),
    ("[[diag]]", "at_s, ecu, request, ...", "none", "scripted tester requests (docs/diagnostics.md)"),
    ("bench.signal", "\"sine\", \"sawtooth\", \"steps\" or \"constant\"", "\"sine\"", "a bench scenario ([bench], no [initial], [road], [driver] or [params]): the pressure target's shape"),
    ("bench.levels_mpa", "[MPa, ...], each in [0, 20]", "required for steps", "steps: the levels"),
];

fn fmt_num(x: f64) -> String {
    format!("{x}")
}
/// The key reference (Markdown): every key of the scenario file, its value, unit,
/// default and meaning, in the file's order of tables.
pub fn reference_markdown() -> String {
    const ORDER: [&str; 11] = [
        "name",
        "description",
        "initial",
        "road",
        "driver",
        "run",
        "paper",
        "params",
        "fault",
        "diag",
        "bench",
    ];
    let mut rows: Vec<(&str, String)> = NUMBERS.iter().map(|k| (k.key, num_row(k))).collect();
    rows.extend(OTHERS.iter().map(|(key, value, default, what)| {
        (
            *key,
            format!("| `{key}` | {value} | | {default} | {what} |\n"),
        )
    }));
    let table_of = |key: &str| {
        let head = key.trim_matches(['[', ']']).split('.').next().unwrap_or("");
        ORDER.iter().position(|t| *t == head).unwrap_or(ORDER.len())
    };
    rows.sort_by_key(|(k, _)| table_of(k));
    let mut out = String::from("| key | value | unit | default | what |\n|---|---|---|---|---|\n");
    for (_, row) in rows {
        out.push_str(&row);
    }
    out
}

fn num_row(k: &NumKey) -> String {
    format!(
        "| `{}` | number in [{}, {}] | {} | {} | {} |\n",
        k.key,
        fmt_num(k.min),
        fmt_num(k.max),
        k.unit,
        k.default.map_or("required".to_string(), fmt_num),
        k.what
    )
}

/// One parameter of a `[params.SECTION]` table.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamRow {
    /// Who reads it: the plant, VCU, HCU or MCU.
    pub owner: &'static str,
    /// The section (`params.SECTION`).
    pub section: &'static str,
    /// The field's name (its unit in its suffix).
    pub field: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// Its default.
    pub default: f64,
    /// Its physical range.
    pub range: plant::params::Range,
    /// Where the default comes from (the paper's table or equation, or proposed).
    pub source: &'static str,
}

/// Every field of every `[params.SECTION]` a scenario file may set, with its default.
pub fn parameters() -> Vec<ParamRow> {
    let mut plant = plant::world::PlantParams::paper();
    let mut e = super::EcuParams::default();
    let mut sections: Vec<(&'static str, &'static str, &mut dyn Section)> = plant
        .sections()
        .into_iter()
        .map(|(n, s)| ("plant", n, s))
        .collect();
    sections.push(("VCU", "vcu", &mut e.vcu));
    sections.push(("HCU", "hcu", &mut e.hcu));
    sections.push(("MCU", "mcu", &mut e.mcu));
    let mut rows = Vec::new();
    for (owner, section, s) in sections {
        for f in s.fields() {
            rows.push(ParamRow {
                owner,
                section,
                field: f.name,
                unit: f.unit,
                default: s.field(f.name).unwrap_or(f64::NAN),
                range: f.range,
                source: f.source,
            });
        }
    }
    rows
}

/// [`parameters`] as text, one line per field (`plant params`).
pub fn parameters_text() -> String {
    let rows = parameters();
    let w = rows
        .iter()
        .map(|r| r.section.len() + r.field.len() + 1)
        .max()
        .unwrap_or(0);
    let wr = rows
        .iter()
        .map(|r| r.range.to_string().chars().count())
        .max()
        .unwrap_or(0);
    let mut out = format!(
        "{:<w$}  {:<7} {:>12}  {:<wr$}  source\n",
        "params.SECTION.FIELD", "unit", "default", "range"
    );
    for r in &rows {
        out.push_str(&format!(
            "{:<w$}  {:<7} {:>12}  {:<wr$}  {}\n",
            format!("{}.{}", r.section, r.field),
            r.unit,
            fmt_num(r.default),
            r.range.to_string(),
            r.source
        ));
    }
    out
}

/// [`parameters`] as Markdown, one table per section.
pub fn parameters_markdown() -> String {
    let mut out = String::new();
    let mut last = "";
    for r in parameters() {
        if r.section != last {
            out.push_str(&format!(
                "\n### `[params.{}]` ({})\n\n| field | unit | default | range | source |\n|---|---|---|---|---|\n",
                r.section, r.owner
            ));
            last = r.section;
        }
        out.push_str(&format!(
            "| `{}` | {} | {} | {} | {} |\n",
            r.field,
            r.unit,
            fmt_num(r.default),
            r.range,
            r.source.replace('|', "\\|")
        ));
    }
    out
}
