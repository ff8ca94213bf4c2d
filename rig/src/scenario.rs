//! Scenarios as data (`scenarios/*.toml`), and the in-process run.
//!
//! A scenario file names the initial state, the road, the driver's braking
//! strength profile, the paper's values for the results table, and any
//! parameter overrides (`[params.SECTION]`, the same sections as a
//! parameter file). A bench scenario (`[bench]`) drives only the HCU and the
//! hydraulic unit (paper §3.6).
//!
//! [`run`] puts the VCU, HCU, MCU and the plant on the memory bus — the same
//! node code that runs as processes on vcan — until the car stops, and
//! returns a [`Summary`]; it reads no clock and touches no file.

use std::collections::BTreeMap;

use serde::de::IgnoredAny;
use serde::{Deserialize, Serialize};
use toml::Spanned;

use crate::bench::{BenchConfig, Signal};
use dbc::NodeId;
use plant::params::ParamError;
use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::fault::Fault;
use runtime::membus::MemoryBus;
use runtime::secoc::Secured;
use runtime::toml_read::Doc;
use runtime::Instant;

/// What the scenario runs.
#[derive(Clone, Debug, PartialEq)]
pub enum Kind {
    /// The whole car.
    Vehicle {
        /// Initial state.
        initial: Initial,
        /// Road.
        road: Road,
        /// Driver.
        driver: Driver,
        /// Longest run, s.
        max_time_s: f64,
        /// Plant parameters (paper values with the file's overrides).
        params: Box<PlantParams>,
        /// The ECUs' calibrations (`[params.vcu]`, `[params.hcu]`, `[params.mcu]`).
        ecus: Box<EcuParams>,
    },
    /// The pressure-tracking bench.
    Bench(Box<BenchConfig>),
}

/// The ECUs' calibrations of a car scenario: the defaults with the file's
/// `[params.vcu]`, `[params.hcu]` and `[params.mcu]`. Where the file does not set
/// them, the VCU's and the HCU's vehicle mass and the HCU's wheel radius follow the car's
/// (`[params.body] mass_kg`, `[params.wheel] radius_m`), also when a sweep
/// changes the car. The ECU binaries read the same tables with `--params FILE`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EcuParams {
    /// The VCU's.
    pub vcu: vcu::strategy::VcuParams,
    /// The HCU's.
    pub hcu: hcu::HcuParams,
    /// The MCU's.
    pub mcu: mcu::limits::McuParams,
    /// `[params.vcu] mass_kg` was given: the VCU's mass does not follow the car's.
    pub vcu_mass_given: bool,
    /// `[params.hcu] wheel_radius_m` was given: the HCU's radius does not follow the car's.
    pub hcu_radius_given: bool,
    /// `[params.hcu] vehicle_mass_kg` was given: the HCU's mass does not follow the car's.
    pub hcu_mass_given: bool,
}

impl EcuParams {
    /// The tables of a scenario file (the plant's sections are the plant's to check).
    pub fn from_scenario(doc: &Doc<'_>) -> Result<EcuParams, ParamError> {
        let given =
            |section, field| runtime::params::scenario_number(doc, section, field).is_some();
        Ok(EcuParams {
            vcu: vcu::strategy::VcuParams::from_scenario(doc)?,
            hcu: hcu::HcuParams::from_scenario(doc)?,
            mcu: mcu::limits::McuParams::from_scenario(doc)?,
            vcu_mass_given: given("vcu", "mass_kg"),
            hcu_radius_given: given("hcu", "wheel_radius_m"),
            hcu_mass_given: given("hcu", "vehicle_mass_kg"),
        })
    }

    /// The calibrations for the car `plant` (mass and wheel radius followed unless given).
    pub fn for_car(&self, plant: &PlantParams) -> EcuParams {
        let mut e = self.clone();
        if !e.vcu_mass_given {
            e.vcu.mass_kg = plant.car.body.mass_kg;
        }
        if !e.hcu_mass_given {
            e.hcu.abs.vehicle_mass_kg = plant.car.body.mass_kg;
        }
        if !e.hcu_radius_given {
            e.hcu.geometry.wheel_radius_m = plant.car.wheel.radius_m;
            e.hcu.abs.wheel_radius_m = plant.car.wheel.radius_m;
        }
        e
    }
}

/// The sections of `[params]` that are the ECUs' (the rest are the plant's).
pub const ECU_SECTIONS: [&str; 3] = ["vcu", "hcu", "mcu"];

/// The five scenarios of paper §5, by file stem in `scenarios/`.
pub const PAPER_SCENARIOS: [&str; 5] = [
    "variable-strength",
    "constant-strength",
    "conventional",
    "abs",
    "integrated",
];

/// A scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Name (the file's `name`).
    pub name: String,
    /// What it reproduces.
    pub description: String,
    /// What runs.
    pub kind: Kind,
    /// The paper's values, by summary key, for the results table.
    pub paper: BTreeMap<String, f64>,
    /// Scripted faults (`[[fault]]`), applied to the ECUs' output.
    pub faults: Vec<Fault>,
    /// Seed of the faults' random choices (`run.seed`).
    pub seed: u64,
    /// When the run is over (`run.until`: stopped, released or max_time).
    pub end: crate::conductor::RunEnd,
    /// Scripted tester requests (`[[diag]]`), their answers into the summary.
    pub diag: Vec<crate::diag_script::DiagRequest>,
}

/// A scenario file as written: the typed view serde reads, checked for meaning
/// by [`Scenario::parse`].
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    name: String,
    #[serde(default)]
    description: String,
    initial: Option<Spanned<InitialFile>>,
    road: Option<RoadFile>,
    driver: Option<Spanned<DriverFile>>,
    run: Option<RunFile>,
    #[serde(default)]
    paper: BTreeMap<String, Spanned<f64>>,
    /// Applied from the parsed tables (the parameter sections check their own keys).
    #[allow(dead_code)]
    params: Option<IgnoredAny>,
    bench: Option<Spanned<BenchFile>>,
    /// Read by [`runtime::fault::from_doc`].
    #[allow(dead_code)]
    fault: Option<IgnoredAny>,
    /// Scripted tester requests ([`crate::diag_script`]).
    diag: Option<Vec<Spanned<crate::diag_script::DiagFile>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InitialFile {
    speed_kmh: Option<Spanned<f64>>,
    soc: Option<Spanned<f64>>,
    cvt_ratio: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RoadFile {
    mu: Option<Spanned<Mu>>,
}

/// `road.mu`: one adhesion for all four wheels, or one per wheel.
#[derive(Debug)]
enum Mu {
    One(f64),
    PerWheel(Vec<f64>),
}

impl<'de> Deserialize<'de> for Mu {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Mu, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Mu;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str("one μ or four (FL, FR, RL, RR)")
            }
            fn visit_f64<E>(self, x: f64) -> Result<Mu, E> {
                Ok(Mu::One(x))
            }
            fn visit_i64<E>(self, x: i64) -> Result<Mu, E> {
                Ok(Mu::One(x as f64))
            }
            fn visit_u64<E>(self, x: u64) -> Result<Mu, E> {
                Ok(Mu::One(x as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Mu, A::Error> {
                let mut v = Vec::new();
                while let Some(x) = a.next_element::<f64>()? {
                    v.push(x);
                }
                Ok(Mu::PerWheel(v))
            }
        }
        d.deserialize_any(V)
    }
}

/// `[[time_s, value], ...]`.
type Points = Spanned<Vec<Spanned<Point>>>;

/// `[time_s, value]`: exactly two numbers.
#[derive(Clone, Copy, Debug)]
struct Point(f64, f64);

impl<'de> Deserialize<'de> for Point {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Point, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = Point;
            fn expecting(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
                f.write_str("a point [time_s, value]")
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut a: A) -> Result<Point, A::Error> {
                use serde::de::Error;
                let t = a
                    .next_element::<f64>()?
                    .ok_or_else(|| A::Error::invalid_length(0, &self))?;
                let x = a
                    .next_element::<f64>()?
                    .ok_or_else(|| A::Error::invalid_length(1, &self))?;
                let mut n = 2;
                while a.next_element::<IgnoredAny>()?.is_some() {
                    n += 1;
                }
                if n != 2 {
                    return Err(A::Error::invalid_length(n, &self));
                }
                Ok(Point(t, x))
            }
        }
        d.deserialize_seq(V)
    }
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct DriverFile {
    strength: Option<Points>,
    steer_deg: Option<Points>,
    hold_lane: Option<Spanned<bool>>,
    preview_s: Option<Spanned<f64>>,
    steer_rate_degps: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RunFile {
    max_time_s: Option<Spanned<f64>>,
    /// Read by [`runtime::fault::from_doc`].
    #[allow(dead_code)]
    seed: Option<IgnoredAny>,
    until: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct BenchFile {
    signal: Option<Spanned<String>>,
    peak_mpa: Option<Spanned<f64>>,
    freq_hz: Option<Spanned<f64>>,
    period_s: Option<Spanned<f64>>,
    levels_mpa: Option<Spanned<Vec<Spanned<f64>>>>,
    dwell_s: Option<Spanned<f64>>,
    level_mpa: Option<Spanned<f64>>,
    signal_s: Option<Spanned<f64>>,
    hold_mpa: Option<Spanned<f64>>,
    hold_s: Option<Spanned<f64>>,
    pwm_hz: Option<Spanned<f64>>,
}

impl Scenario {
    /// Parse a scenario from its TOML text; `file` names it in errors.
    pub fn parse(text: &str, file: &str) -> Result<Scenario, ParamError> {
        let doc = Doc::parse(text, file)?;
        let f: ScenarioFile = doc.read()?;
        let mut paper = BTreeMap::new();
        for (key, v) in &f.paper {
            let x = doc
                .finite(Some(v), &format!("paper.{key}"))?
                .unwrap_or_default();
            paper.insert(key.clone(), x);
        }
        let (kind, end) = match &f.bench {
            Some(b) => {
                for key in ["initial", "road", "driver", "params", "fault", "diag"] {
                    if let Some(v) = doc.get(&[key]) {
                        return Err(doc.err_at(v, key, "a bench scenario drives only the hydraulic unit: no [initial], [road], [driver] or [params]"));
                    }
                }
                (
                    Kind::Bench(Box::new(bench(&doc, b)?)),
                    crate::conductor::RunEnd::Stopped,
                )
            }
            None => vehicle(&doc, &f)?,
        };
        // `[[fault]]` and `run.seed`: the ECU binaries read them with the same reader.
        let plan = runtime::fault::from_doc(&doc)?;
        let diag = match &f.diag {
            Some(d) => crate::diag_script::parse(&doc, d)?,
            None => Vec::new(),
        };
        Ok(Scenario {
            name: f.name,
            description: f.description,
            kind,
            paper,
            faults: plan.faults,
            seed: plan.seed,
            end,
            diag,
        })
    }
}

/// A car scenario's initial state, road, driver, run and calibrations, and when its
/// run ends.
fn vehicle(
    doc: &Doc<'_>,
    f: &ScenarioFile,
) -> Result<(Kind, crate::conductor::RunEnd), ParamError> {
    let ini = f
        .initial
        .as_ref()
        .ok_or_else(|| doc.err(0, "initial", "missing (or give [bench])"))?;
    let i = ini.get_ref();
    let speed = doc
        .in_range(
            i.speed_kmh.as_ref(),
            "initial.speed_kmh",
            0.0,
            250.0,
            f64::NAN,
        )
        .and_then(|x| {
            if x.is_nan() {
                Err(doc.err_at(ini, "initial.speed_kmh", "missing"))
            } else {
                Ok(x)
            }
        })?;
    let soc = doc.in_range(i.soc.as_ref(), "initial.soc", 0.0, 1.0, 0.7)?;
    let cvt = doc.in_range(i.cvt_ratio.as_ref(), "initial.cvt_ratio", 0.4, 2.6, 1.55)?;
    let road = road(doc, f.road.as_ref())?;
    let drv = f
        .driver
        .as_ref()
        .ok_or_else(|| doc.err(0, "driver", "missing"))?;
    let sv = drv
        .get_ref()
        .strength
        .as_ref()
        .ok_or_else(|| doc.err_at(drv, "driver.strength", "missing: [[time_s, z], ...]"))?;
    let points: Vec<(f64, f64)> = time_points(doc, sv, "driver.strength", Driver::check_strength)?
        .into_iter()
        .map(|(_, t, z)| (t, z))
        .collect();
    if points.is_empty() {
        return Err(doc.err_at(sv, "driver.strength", "give at least one point"));
    }
    let (steer, steer_points) = steering(doc, drv.get_ref())?;
    let mut max_time_s = 60.0;
    let mut end = crate::conductor::RunEnd::Stopped;
    if let Some(run) = &f.run {
        if let Some(v) = &run.until {
            end = crate::conductor::RunEnd::from_name(v.get_ref()).ok_or_else(|| {
                doc.err_at(
                    v,
                    "run.until",
                    format!(
                        "{:?} is not an end: stopped, released or max_time",
                        v.get_ref()
                    ),
                )
            })?;
        }
        max_time_s = doc.in_range(run.max_time_s.as_ref(), "run.max_time_s", 0.1, 3600.0, 60.0)?;
    }
    let params = plant_params(doc)?;
    // The steering within the car's steering range.
    let max = params.car.body.steer_max_deg;
    if let Some((off, deg)) = steer_points.iter().find(|p| p.1.abs() > max) {
        return Err(doc.err(
            *off,
            "driver.steer_deg",
            format!("{deg}° is outside the steering range ±{max}° (params.body.steer_max_deg)"),
        ));
    }
    let ecus = EcuParams::from_scenario(doc)?;
    let kind = Kind::Vehicle {
        initial: Initial {
            speed_mps: speed / 3.6,
            soc,
            cvt_ratio: cvt,
        },
        road,
        driver: Driver { points, steer },
        max_time_s,
        params: Box::new(params),
        ecus: Box::new(ecus),
    };
    Ok((kind, end))
}

/// `[road]`: a uniform μ, four per-wheel ones (FL, FR, RL, RR), or the default dry road.
fn road(doc: &Doc<'_>, r: Option<&RoadFile>) -> Result<Road, ParamError> {
    let Some(mu) = r.and_then(|r| r.mu.as_ref()) else {
        return Ok(Road::uniform(0.8));
    };
    let check = |x: f64| -> Result<f64, ParamError> {
        if x > 0.0 && x <= 2.0 {
            Ok(x)
        } else {
            Err(doc.err_at(mu, "road.mu", format!("{x} is outside (0, 2]")))
        }
    };
    match mu.get_ref() {
        Mu::One(x) => Ok(Road::uniform(check(*x)?)),
        Mu::PerWheel(v) if v.len() == 4 => {
            let mut road = Road::uniform(0.8);
            for (k, x) in v.iter().enumerate() {
                road.mu[k] = check(*x)?;
            }
            Ok(road)
        }
        Mu::PerWheel(_) => Err(doc.err_at(mu, "road.mu", "give one μ or four (FL, FR, RL, RR)")),
    }
}

/// The paper's plant with the file's `[params.SECTION]` tables (the ECUs' sections are theirs).
fn plant_params(doc: &Doc<'_>) -> Result<PlantParams, ParamError> {
    let mut params = PlantParams::paper();
    let Some(v) = doc.get(&["params"]) else {
        return Ok(params);
    };
    let t = v
        .get_ref()
        .as_table()
        .ok_or_else(|| doc.err_at(v, "params", "must be a table"))?;
    let mut plant_only = toml::de::DeTable::new();
    for (k, v) in t {
        if !ECU_SECTIONS.contains(&k.get_ref().as_ref()) {
            plant_only.insert(k.clone(), v.clone());
        }
    }
    params
        .apply_table(&plant_only, doc.text(), doc.file(), "params.")
        .map_err(|mut e| {
            if e.reason.starts_with("unknown section") {
                e.reason = format!("{}, {}", e.reason, ECU_SECTIONS.join(", "));
            }
            e
        })?;
    Ok(params)
}

/// The points of a `[[time_s, value], ...]` field, checked by `check` (index and
/// reason of the first bad point), with each point's offset.
fn time_points(
    doc: &Doc<'_>,
    v: &Points,
    field: &str,
    check: impl Fn(&[(f64, f64)]) -> Result<(), (usize, String)>,
) -> Result<Vec<(usize, f64, f64)>, ParamError> {
    let points: Vec<(f64, f64)> = v
        .get_ref()
        .iter()
        .map(|p| (p.get_ref().0, p.get_ref().1))
        .collect();
    check(&points).map_err(|(i, why)| doc.err_at(&v.get_ref()[i], field, why))?;
    Ok(v.get_ref()
        .iter()
        .zip(points)
        .map(|(p, (t, x))| (p.span().start, t, x))
        .collect())
}

/// The lane-holding driver's look-ahead time, s. Proposed.
const PREVIEW_S: f64 = 1.0;
/// The lane-holding driver's fastest road-wheel angle change, °/s (≈ 450 °/s at the
/// steering wheel through a 15:1 steering). Proposed.
const STEER_RATE_DEGPS: f64 = 30.0;

/// `[driver]`'s steering: `steer_deg = [[time_s, angle], ...]` (road-wheel angle,
/// positive left) or `hold_lane = true` (with `preview_s`, `steer_rate_degps`); straight
/// ahead without either. Returns the steering and each point's (offset, degrees).
fn steering(
    doc: &Doc<'_>,
    drv: &DriverFile,
) -> Result<(plant::world::Steering, Vec<(usize, f64)>), ParamError> {
    use plant::world::Steering;
    let hold = drv.hold_lane.as_ref().is_some_and(|h| *h.get_ref());
    let mut points = Vec::new();
    let mut offsets = Vec::new();
    if let Some(sv) = &drv.steer_deg {
        if hold {
            return Err(doc.err_at(
                sv,
                "driver.steer_deg",
                "give steer_deg or hold_lane = true, not both",
            ));
        }
        for (off, t, deg) in time_points(doc, sv, "driver.steer_deg", |p| {
            plant::world::check_profile(p, f64::is_finite, " and the angle a finite number")
        })? {
            points.push((t, deg.to_radians()));
            offsets.push((off, deg));
        }
    }
    if !hold {
        for (key, v) in [
            ("preview_s", &drv.preview_s),
            ("steer_rate_degps", &drv.steer_rate_degps),
        ] {
            if let Some(v) = v {
                return Err(doc.err_at(
                    v,
                    &format!("driver.{key}"),
                    "applies only with hold_lane = true",
                ));
            }
        }
        return Ok((Steering::Points(points), offsets));
    }
    let preview_s = doc.in_range(
        drv.preview_s.as_ref(),
        "driver.preview_s",
        0.1,
        5.0,
        PREVIEW_S,
    )?;
    let rate = doc.in_range(
        drv.steer_rate_degps.as_ref(),
        "driver.steer_rate_degps",
        1.0,
        200.0,
        STEER_RATE_DEGPS,
    )?;
    Ok((
        Steering::HoldLane {
            preview_s,
            rate_radps: rate.to_radians(),
        },
        offsets,
    ))
}

/// `[bench]`: the pressure-tracking bench's signal and settings.
fn bench(doc: &Doc<'_>, b: &Spanned<BenchFile>) -> Result<BenchConfig, ParamError> {
    let f = b.get_ref();
    let num = |k: &str, v: &Option<Spanned<f64>>, lo: f64, hi: f64, def: f64| {
        doc.in_range(v.as_ref(), &format!("bench.{k}"), lo, hi, def)
    };
    let kind = f.signal.as_ref().map_or("sine", |s| s.get_ref().as_str());
    let signal = match kind {
        "sine" => Signal::Sine {
            peak_mpa: num("peak_mpa", &f.peak_mpa, 0.0, 20.0, 5.0)?,
            freq_hz: num("freq_hz", &f.freq_hz, 0.01, 50.0, 1.0)?,
        },
        "sawtooth" => Signal::Sawtooth {
            peak_mpa: num("peak_mpa", &f.peak_mpa, 0.0, 20.0, 5.0)?,
            period_s: num("period_s", &f.period_s, 0.05, 100.0, 1.0)?,
        },
        "constant" => Signal::Constant {
            level_mpa: num("level_mpa", &f.level_mpa, 0.0, 20.0, 3.0)?,
        },
        "steps" => {
            let v = f
                .levels_mpa
                .as_ref()
                .ok_or_else(|| doc.err_at(b, "bench.levels_mpa", "missing"))?;
            let mut levels = Vec::new();
            for x in v.get_ref() {
                if !(0.0..=20.0).contains(x.get_ref()) {
                    return Err(doc.err_at(
                        x,
                        "bench.levels_mpa",
                        "each level is a number in [0, 20] MPa",
                    ));
                }
                levels.push(*x.get_ref());
            }
            Signal::Steps {
                levels_mpa: levels,
                dwell_s: num("dwell_s", &f.dwell_s, 0.01, 100.0, 0.5)?,
            }
        }
        other => {
            return Err(doc.err(
                f.signal.as_ref().map_or(0, |v| v.span().start),
                "bench.signal",
                format!("{other:?}: expected sine, sawtooth, steps or constant"),
            ))
        }
    };
    let mut cfg = BenchConfig::new(signal, num("signal_s", &f.signal_s, 0.1, 600.0, 2.0)?);
    cfg.hold_mpa = num("hold_mpa", &f.hold_mpa, 0.0, 20.0, cfg.hold_mpa)?;
    cfg.hold_s = num("hold_s", &f.hold_s, 0.1, 600.0, cfg.hold_s)?;
    cfg.hcu.pressure.pwm_hz = num("pwm_hz", &f.pwm_hz, 10.0, 250.0, cfg.hcu.pressure.pwm_hz)?;
    Ok(cfg)
}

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

/// Why a run failed.
#[derive(Debug)]
pub enum RunError {
    /// The memory bus stopped.
    Bus(runtime::membus::BusError),
    /// The model went non-finite.
    Model(plant::hydraulics::NonFinite),
    /// The bench failed.
    Bench(crate::bench::BenchError),
    /// A node has no SecOC key for a message it sends or receives.
    Keys(String),
}

impl core::fmt::Display for RunError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RunError::Bus(e) => write!(f, "{e}"),
            RunError::Model(e) => write!(f, "{e}"),
            RunError::Bench(e) => write!(f, "{e}"),
            RunError::Keys(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for RunError {}

fn end_ms_of(max_time_s: f64) -> u64 {
    (max_time_s * 1000.0) as u64
}

/// Pressure above which a circuit counts as braking, MPa (the bench's fill threshold).
pub const HYDRAULIC_ON_MPA: f64 = crate::bench::FILL_THRESHOLD_MPA;
/// Braking torque above which a motor counts as regenerating, N·m. Proposed.
pub const REGEN_ON_NM: f64 = 1.0;
/// Time after each hydraulic onset excluded from the deceleration error (the fill plateau), s. Proposed.
const FILL_PLATEAU_S: f64 = 0.3;
/// Speed below which the regenerative torque fades, km/h (the MCU's default; model-notes.md).
const FADE_START_KMH: f64 = 20.0;

pub use crate::conductor::EcuSample;

/// Everything a run produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    /// The summary.
    pub summary: Summary,
    /// The plant's samples (10 ms, and once at the end).
    pub trace: Vec<plant::world::WorldSample>,
    /// The ECUs' samples (10 ms).
    pub ecu: Vec<EcuSample>,
    /// A bench run's hydraulic samples (0.5 ms); empty for a car.
    pub bench: Vec<plant::hydraulic_node::Sample>,
    /// The DTCs each ECU stored in the run (`VCU U0129-87`), in ECU order: what a tester
    /// would read at its end.
    pub dtcs: Vec<String>,
}

/// Run a scenario in one process.
pub fn run(s: &Scenario) -> Result<(Summary, Vec<plant::world::WorldSample>), RunError> {
    run_with(s, |_| {})
}

/// Run a scenario with the HCU's calibration changed by `tune` (for studies).
pub fn run_with(
    s: &Scenario,
    tune: impl FnOnce(&mut hcu::HcuParams),
) -> Result<(Summary, Vec<plant::world::WorldSample>), RunError> {
    run_full_with(s, tune, None, None, true).map(|o| (o.summary, o.trace))
}

/// Run a scenario and keep the ECUs' samples too.
pub fn run_full(s: &Scenario) -> Result<Output, RunError> {
    run_full_with(s, |_| {}, None, None, true)
}

/// As [`run_full`], without SecOC authentication (every node sends and takes frames
/// as they are): what authentication must not change.
pub fn run_unauthenticated(s: &Scenario) -> Result<Output, RunError> {
    run_full_with(s, |_| {}, None, None, false)
}

/// As [`run_full`], and write every frame to `log` in `candump -L` format.
pub fn run_logged(s: &Scenario, log: Box<dyn std::io::Write>) -> Result<Output, RunError> {
    run_full_with(
        s,
        |_| {},
        Some(Box::new(runtime::candump::Recorder::new(
            log,
            runtime::candump::VIRTUAL_EPOCH_US,
        ))),
        None,
        true,
    )
}

/// As [`run_full`], and hand every frame to `sink`.
pub fn run_recorded(
    s: &Scenario,
    sink: Box<dyn runtime::candump::FrameSink>,
) -> Result<Output, RunError> {
    run_full_with(s, |_| {}, Some(sink), None, true)
}

/// As [`run_full`], with `tap` on both networks too (a node that listens: tests, the fault table).
pub fn run_tapped(s: &Scenario, tap: &mut dyn runtime::Node) -> Result<Output, RunError> {
    run_full_with(s, |_| {}, None, Some(tap), true)
}

impl Scenario {
    /// The plant of this car scenario at time zero, sampling every 10 ms (`None` for a bench).
    pub fn world(&self) -> Option<World> {
        match &self.kind {
            Kind::Bench(_) => None,
            Kind::Vehicle {
                initial,
                road,
                driver,
                max_time_s,
                params,
                ..
            } => Some(car_world(params, initial, road, driver, *max_time_s)),
        }
    }

    /// The ECUs' calibrations for this car scenario (`None` for a bench): see [`EcuParams`].
    pub fn ecu_params(&self) -> Option<EcuParams> {
        match &self.kind {
            Kind::Bench(_) => None,
            Kind::Vehicle { params, ecus, .. } => Some(ecus.for_car(params)),
        }
    }

    /// The plant of this car scenario on virtual time (in process, or the lockstep
    /// master): see [`in_process_conductor`].
    pub fn conductor(&self) -> Option<crate::conductor::Conductor> {
        let Kind::Vehicle { max_time_s, .. } = &self.kind else {
            return None;
        };
        Some(in_process_conductor(self.world()?, *max_time_s).with_end(self.end))
    }
}

fn car_world(
    params: &PlantParams,
    initial: &Initial,
    road: &Road,
    driver: &Driver,
    max_time_s: f64,
) -> World {
    World::new(
        Instant::ZERO,
        *params,
        *initial,
        *road,
        driver.clone(),
        10_000,
        max_time_s,
    )
}

/// The plant of a run on virtual time (in process, or the lockstep master over a bus):
/// nothing to wait for, the end checked every 10 ms, no linger.
pub fn in_process_conductor(world: World, max_time_s: f64) -> crate::conductor::Conductor {
    crate::conductor::Conductor::new(
        world,
        &[],
        runtime::Duration::ZERO,
        runtime::Duration::from_millis(end_ms_of(max_time_s)),
    )
    .with_linger(runtime::Duration::ZERO)
}

fn run_full_with(
    s: &Scenario,
    tune: impl FnOnce(&mut hcu::HcuParams),
    log: Option<Box<dyn runtime::candump::FrameSink>>,
    mut tap: Option<&mut dyn runtime::Node>,
    secoc: bool,
) -> Result<Output, RunError> {
    // The development keys: a scenario run is the bench's own, on virtual time (epoch base 0).
    let keys = runtime::uds::Keys::dev();
    let mut no_tap = Silent;
    match &s.kind {
        Kind::Bench(cfg) => {
            let (r, bench) = crate::bench::run_traced(cfg).map_err(RunError::Bench)?;
            let b = BenchSummary {
                fill_delay_s: r.wheels.map(|w| w.fill_delay_s),
                tracking_error_mean_mpa: r.wheels.map(|w| w.tracking_error_mean_mpa),
                ripple_pp_mpa: r.wheels.map(|w| w.ripple_pp_mpa),
            };
            Ok(Output {
                summary: Summary {
                    scenario: s.name.clone(),
                    bench: Some(b),
                    ..Summary::default()
                },
                trace: Vec::new(),
                ecu: Vec::new(),
                bench,
                dtcs: Vec::new(),
            })
        }
        Kind::Vehicle {
            initial,
            road,
            driver,
            max_time_s,
            params,
            ecus,
        } => {
            let mut ecus = ecus.for_car(params);
            tune(&mut ecus.hcu);
            let world = car_world(params, initial, road, driver, *max_time_s);
            let mut plant = Secured::new_if(
                secoc,
                in_process_conductor(world, *max_time_s).with_end(s.end),
                &keys,
                0,
            )
            .map_err(RunError::Keys)?;
            let mut bus = MemoryBus::new();
            if let Some(w) = log {
                bus.record_with(w);
            }
            let step_ms = 10;
            let mut t_ms = 0;
            let mut targets = Vec::with_capacity((end_ms_of(*max_time_s) / 10 + 1) as usize);
            let mut script = crate::diag_script::Script::new(&s.diag);
            // The ECUs always inside their scripted faults (none: they pass every frame).
            let mut ecus = ecus_with_faults(&s.faults, s.seed, &ecus, secoc);
            while !plant.inner().finished() {
                t_ms += step_ms;
                let [a, b, c] = &mut ecus;
                let t: &mut dyn runtime::Node = match tap.as_deref_mut() {
                    Some(t) => t,
                    None => &mut no_tap,
                };
                bus.run_until(
                    &mut [a, b, c, &mut plant, t, &mut script],
                    Instant::from_millis(t_ms),
                )
                .map_err(RunError::Bus)?;
                if let Some(e) = plant.inner().world().error() {
                    return Err(RunError::Model(e));
                }
                // The HCU's targets are not on the bus: read beside it (none while crashed).
                let hcu =
                    runtime::Node::as_any(&ecus[1]).and_then(|h| h.downcast_ref::<hcu::Hcu>());
                if let Some(h) = hcu {
                    targets.push((t_ms * 1000, h.targets_mpa(), h.setpoints_mpa()));
                }
            }
            let [a, b, c] = &ecus;
            let dtcs = stored_dtcs(&[a, b, c], Instant::from_millis(t_ms));
            bus.finish().map_err(RunError::Bus)?;
            // The HCU's targets (not on the bus) beside the ABS flags it reported, for the figures.
            let plant = plant.inner_mut();
            let mut ecu = plant.take_ecu();
            for e in &mut ecu {
                let us = (e.t_s * 1e6).round() as u64;
                if let Ok(k) = targets.binary_search_by_key(&us, |(t, _, _)| *t) {
                    e.target_mpa = targets[k].1;
                    e.setpoint_mpa = targets[k].2;
                }
            }
            let origin_s = plant.started().map_or(0.0, |t| t.as_micros() as f64 * 1e-6);
            let mut out = summarize(s, plant.world_mut(), ecu);
            out.summary.diag = script.exchanges(origin_s);
            out.dtcs = dtcs;
            Ok(out)
        }
    }
}

/// The DTCs each ECU stored (its stop report's), `VCU U0129-87`.
fn stored_dtcs(ecus: &[&dyn runtime::Node], now: Instant) -> Vec<String> {
    let mut v = Vec::new();
    for n in ecus {
        let mut r = runtime::report::StopReport::default();
        n.account(now, &mut r);
        v.extend(
            r.dtcs
                .iter()
                .map(|d| format!("{} {}", n.id().name(), d.dtc)),
        );
    }
    v
}

/// A node that hears nothing and says nothing (the place of an absent tap).
struct Silent;

impl runtime::Node for Silent {
    fn id(&self) -> NodeId {
        NodeId::Sim
    }
    fn networks(&self) -> &'static [dbc::Network] {
        &[]
    }
    fn handle_frame(&mut self, _: Instant, _: dbc::Network, _: &dbc::Frame) {}
    fn poll(&mut self, _: Instant, _: &mut runtime::Outbox) {}
    fn poll_at(&self) -> Instant {
        Instant::from_micros(u64::MAX)
    }
}

/// VCU, HCU and MCU, each with SecOC (when `secoc`, the development keys, epoch base 0)
/// inside its scripted faults ([`runtime::fault::Faulty`]: a fault acts on the frames the
/// unit puts on the wire, its authenticators and the sync included); a restart makes a
/// fresh node, its SecOC state too, whose clock starts then. The ECU binaries do the same
/// with `--faults FILE`.
pub fn ecus_with_faults(
    faults: &[Fault],
    seed: u64,
    ecus: &EcuParams,
    secoc: bool,
) -> [runtime::fault::Faulty; 3] {
    use runtime::fault::Faulty;
    fn boxed<N: runtime::Node + 'static>(secoc: bool, n: N) -> Box<dyn runtime::Node> {
        // The development keys have every key (runtime::secoc's tests).
        let keys = runtime::uds::Keys::dev();
        match Secured::new_if(secoc, n, &keys, 0) {
            Ok(n) => Box::new(n),
            Err(e) => panic!("the development keys: {e}"),
        }
    }
    let (vp, hp, mp) = (ecus.vcu.clone(), ecus.hcu, ecus.mcu);
    let vp2 = vp.clone();
    [
        Faulty::new(
            boxed(secoc, vcu::Vcu::with_params(Instant::ZERO, vp)),
            Some(Box::new(move |at| {
                boxed(secoc, vcu::Vcu::with_params(at, vp2.clone()))
            })),
            faults,
            seed,
        ),
        Faulty::new(
            boxed(secoc, hcu::Hcu::with_params(Instant::ZERO, hp)),
            Some(Box::new(move |at| {
                boxed(secoc, hcu::Hcu::with_params(at, hp))
            })),
            faults,
            seed,
        ),
        Faulty::new(
            boxed(secoc, mcu::Mcu::with_params(Instant::ZERO, mp)),
            Some(Box::new(move |at| {
                boxed(secoc, mcu::Mcu::with_params(at, mp))
            })),
            faults,
            seed,
        ),
    ]
}

/// The summary of a car scenario from the plant and the ECUs' samples (in-process or over vcan).
pub fn summarize(s: &Scenario, world: &mut World, ecu: Vec<EcuSample>) -> Output {
    world.record_final();
    let params = world.params();
    let initial = world.initial();
    let road = *world.car().road();
    let car = world.car();
    let trace = world.trace().to_vec();
    let g = params.car.body.gravity_mps2;
    let ke = 0.5 * params.car.body.mass_kg * initial.speed_mps * initial.speed_mps;
    let abs_any = |e: &EcuSample| !e.abs.is_empty();
    let abs_on = ecu.iter().find(|e| abs_any(e)).map(|e| e.t_s);
    let abs_off = abs_on.and_then(|on| {
        ecu.iter()
            .find(|e| e.t_s > on && !abs_any(e))
            .map(|e| e.t_s)
    });
    // ABS state at a plant sample: the last ECU sample at or before it.
    let abs_at = |t: f64| {
        let k = ecu.partition_point(|e| e.t_s <= t + 1e-9);
        k > 0 && abs_any(&ecu[k - 1])
    };
    let (mut slip_front, mut slip_rear, mut slip_n) = (0.0, 0.0, 0u64);
    for x in trace.iter().filter(|x| abs_at(x.t_s)) {
        slip_front += 0.5 * (x.slip[0] + x.slip[1]);
        slip_rear += 0.5 * (x.slip[2] + x.slip[3]);
        slip_n += 1;
    }
    let first =
        |f: &dyn Fn(&plant::world::WorldSample) -> bool| trace.iter().find(|x| f(x)).map(|x| x.t_s);
    let events = Events {
        front_motor_on: first(&|x| x.motor_nm[0] < -REGEN_ON_NM),
        front_hydraulic_on: first(&|x| x.wheel_pa[0].max(x.wheel_pa[1]) * 1e-6 > HYDRAULIC_ON_MPA),
        rear_hydraulic_on: first(&|x| x.wheel_pa[2].max(x.wheel_pa[3]) * 1e-6 > HYDRAULIC_ON_MPA),
        regen_fade: first(&|x| {
            x.speed_mps * 3.6 < FADE_START_KMH
                && (x.motor_nm[0] < -REGEN_ON_NM || x.motor_nm[1] < -REGEN_ON_NM)
        }),
        abs_on,
        abs_off,
    };
    // The car stands still at the end: its body at rest (a run to max_time or to the
    // pedal's release goes on after the stop). It stopped when it last came to rest.
    // At rest: below 1 mm/s (a car standing on released brakes creeps at 1e-17 m/s).
    const REST_MPS: f64 = 1e-3;
    let stopped = car.ground_speed_mps() <= REST_MPS;
    let stop_t = match trace
        .iter()
        .rposition(|x| x.speed_mps.hypot(x.lateral_mps) > REST_MPS)
    {
        Some(k) if stopped && s.end != crate::conductor::RunEnd::Stopped => {
            trace.get(k + 1).map_or(world.time_s(), |x| x.t_s)
        }
        _ => world.time_s(),
    };
    let mu_min = road.mu.iter().copied().fold(f64::INFINITY, f64::min);
    let excluded = |t: f64, z: f64| {
        // A demand beyond the road's adhesion cannot be followed.
        z > mu_min
            || [events.front_hydraulic_on, events.rear_hydraulic_on]
                .iter()
                .flatten()
                .any(|&on| t >= on && t < on + FILL_PLATEAU_S)
            || abs_on.is_some_and(|on| t >= on && abs_off.is_none_or(|off| t <= off))
            || t > stop_t - 0.3
    };
    let max_decel_error = trace
        .iter()
        .filter(|x| !excluded(x.t_s, x.z_demand) && x.speed_mps > 0.0)
        .map(|x| (x.accel_mps2 + g * x.z_demand).abs())
        .fold(0.0, f64::max);
    let l = car.ledger;
    let summary = Summary {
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
        abs_slip_mean: if slip_n > 0 {
            AbsSlip {
                front: Some(slip_front / slip_n as f64),
                rear: Some(slip_rear / slip_n as f64),
            }
        } else {
            AbsSlip::default()
        },
        max_decel_error_mps2: max_decel_error,
        stopped,
        peak_slip: trace
            .iter()
            .filter(|x| x.speed_mps * 3.6 > 10.0)
            .flat_map(|x| x.slip.iter().copied())
            .fold(0.0, f64::max),
        final_heading_deg: trace.last().map_or(0.0, |x| x.heading_rad.to_degrees()),
        max_lateral_offset_m: trace.iter().map(|x| x.y_m.abs()).fold(0.0, f64::max),
        peak_yaw_rate_degps: trace
            .iter()
            .map(|x| x.yaw_rate_radps.abs().to_degrees())
            .fold(0.0, f64::max),
        bench: None,
        faults: s.faults.iter().map(Fault::describe).collect(),
        diag: Vec::new(),
    };
    Output {
        summary,
        trace,
        ecu,
        bench: Vec::new(),
        dtcs: Vec::new(),
    }
}

/// The results table: this run beside the paper's values.
pub fn table(s: &Scenario, r: &Summary) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(out, "scenario {}: {}", s.name, s.description);
    let _ = writeln!(out, "  {:<28} {:>12} {:>12}", "", "this run", "paper");
    let paper = |k: &str| {
        s.paper
            .get(k)
            .map_or("-".to_string(), |v| format!("{v:.4}"))
    };
    let row = |out: &mut String, k: &str, v: Option<f64>| {
        let _ = writeln!(
            out,
            "  {:<28} {:>12} {:>12}",
            k,
            v.map_or("-".to_string(), |v| format!("{v:.4}")),
            paper(k)
        );
    };
    if let Some(b) = &r.bench {
        for (k, w) in ["FL", "FR", "RL", "RR"].iter().enumerate() {
            row(&mut out, &format!("fill_delay_s {w}"), b.fill_delay_s[k]);
            row(
                &mut out,
                &format!("tracking_error_mean_mpa {w}"),
                Some(b.tracking_error_mean_mpa[k]),
            );
            row(
                &mut out,
                &format!("ripple_pp_mpa {w}"),
                Some(b.ripple_pp_mpa[k]),
            );
        }
        return out;
    }
    if r.stopped {
        row(&mut out, "braking_distance_m", Some(r.braking_distance_m));
        row(&mut out, "stop_time_s", Some(r.stop_time_s));
    } else {
        out.push_str(&format!(
            "  did not stop within {:.1} s: still {:.1} km/h after {:.1} m\n",
            r.stop_time_s, r.end_speed_kmh, r.braking_distance_m
        ));
    }
    row(&mut out, "kinetic_energy_kj", Some(r.kinetic_energy_kj));
    row(&mut out, "energy_recovered_kj", Some(r.energy_recovered_kj));
    row(&mut out, "recovery_rate", Some(r.recovery_rate));
    row(&mut out, "soc_end", Some(r.soc_end));
    row(&mut out, "front_motor_on", r.events.front_motor_on);
    row(&mut out, "front_hydraulic_on", r.events.front_hydraulic_on);
    row(&mut out, "rear_hydraulic_on", r.events.rear_hydraulic_on);
    row(&mut out, "regen_fade", r.events.regen_fade);
    row(&mut out, "abs_on", r.events.abs_on);
    row(&mut out, "abs_off", r.events.abs_off);
    row(&mut out, "abs_slip_mean front", r.abs_slip_mean.front);
    row(&mut out, "abs_slip_mean rear", r.abs_slip_mean.rear);
    row(
        &mut out,
        "max_decel_error_mps2",
        Some(r.max_decel_error_mps2),
    );
    row(
        &mut out,
        "energy_balance_error",
        Some(r.energy_balance_error),
    );
    row(&mut out, "final_heading_deg", Some(r.final_heading_deg));
    row(
        &mut out,
        "max_lateral_offset_m",
        Some(r.max_lateral_offset_m),
    );
    row(&mut out, "peak_yaw_rate_degps", Some(r.peak_yaw_rate_degps));
    out
}

/// Sample period of `timeseries.csv`, s (the plant records every 10 ms, and once more at the end).
pub const TIMESERIES_PERIOD_S: f64 = 0.01;

/// The columns of `timeseries.csv`, SI units in the names.
pub const TIMESERIES_COLUMNS: &[&str] = &[
    "time_s",
    "speed_mps",
    "distance_m",
    "accel_mps2",
    "z_demand",
    "decel_target_mps2",
    "p_fl_pa",
    "p_fr_pa",
    "p_rl_pa",
    "p_rr_pa",
    "omega_fl_radps",
    "omega_fr_radps",
    "omega_rl_radps",
    "omega_rr_radps",
    "slip_fl",
    "slip_fr",
    "slip_rl",
    "slip_rr",
    "front_motor_torque_nm",
    "rear_motor_torque_nm",
    "front_motor_force_n",
    "rear_motor_force_n",
    "front_hydraulic_force_n",
    "rear_hydraulic_force_n",
    "total_braking_force_n",
    "required_braking_force_n",
    "cvt_ratio",
    "soc",
    "energy_recovered_j",
    "tyre_force_fl_n",
    "tyre_force_fr_n",
    "tyre_force_rl_n",
    "tyre_force_rr_n",
    "road_braking_force_n",
    "front_motor_speed_radps",
    "rear_motor_speed_radps",
    "front_motor_power_w",
    "rear_motor_power_w",
    "battery_voltage_v",
    "battery_current_a",
    "battery_power_w",
    "inlet_duty_fl",
    "inlet_duty_fr",
    "inlet_duty_rl",
    "inlet_duty_rr",
    "outlet_duty_fl",
    "outlet_duty_fr",
    "outlet_duty_rl",
    "outlet_duty_rr",
    "pump_rpm",
    "steer_rad",
    "yaw_rate_radps",
    "heading_rad",
    "x_m",
    "y_m",
    "lateral_mps",
    "lateral_accel_mps2",
    "tyre_lateral_force_fl_n",
    "tyre_lateral_force_fr_n",
    "tyre_lateral_force_rl_n",
    "tyre_lateral_force_rr_n",
    "wheel_load_fl_n",
    "wheel_load_fr_n",
    "wheel_load_rl_n",
    "wheel_load_rr_n",
    "mode_valve1",
    "mode_valve2",
    "mode_valve3",
    "hcu_mode",
    "vcu_mode",
    "abs_fl",
    "abs_fr",
    "abs_rl",
    "abs_rr",
    "p_target_fl_pa",
    "p_target_fr_pa",
    "p_target_rl_pa",
    "p_target_rr_pa",
    "p_setpoint_fl_pa",
    "p_setpoint_fr_pa",
    "p_setpoint_rl_pa",
    "p_setpoint_rr_pa",
];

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

/// The trace as CSV: a header of [`TIMESERIES_COLUMNS`], one row per sample. Powers are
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
    let _ = write_timeseries(&mut v, trace, ecu, params);
    String::from_utf8(v).unwrap_or_default()
}

/// [`timeseries_csv`], written to `out` row by row.
pub fn write_timeseries(
    out: &mut dyn std::io::Write,
    trace: &[plant::world::WorldSample],
    ecu: &[EcuSample],
    params: &PlantParams,
) -> std::io::Result<()> {
    use std::fmt::Write as _;
    let g = params.car.body.gravity_mps2;
    let weight = params.car.body.mass_kg * g;
    let mut line = TIMESERIES_COLUMNS.join(",");
    line.push('\n');
    out.write_all(line.as_bytes())?;
    for x in trace {
        line.clear();
        let total = x.motor_force_n[0]
            + x.motor_force_n[1]
            + x.hydraulic_force_n[0]
            + x.hydraulic_force_n[1];
        let v = [
            x.t_s,
            x.speed_mps,
            x.distance_m,
            x.accel_mps2,
            x.z_demand,
            g * x.z_demand,
            x.wheel_pa[0],
            x.wheel_pa[1],
            x.wheel_pa[2],
            x.wheel_pa[3],
            x.omega_radps[0],
            x.omega_radps[1],
            x.omega_radps[2],
            x.omega_radps[3],
            x.slip[0],
            x.slip[1],
            x.slip[2],
            x.slip[3],
            x.motor_nm[0],
            x.motor_nm[1],
            x.motor_force_n[0],
            x.motor_force_n[1],
            x.hydraulic_force_n[0],
            x.hydraulic_force_n[1],
            total,
            weight * x.z_demand,
            x.cvt_ratio,
            x.soc,
            x.energy_recovered_j,
            x.tyre_force_n[0],
            x.tyre_force_n[1],
            x.tyre_force_n[2],
            x.tyre_force_n[3],
            x.tyre_force_n.iter().sum(),
            x.motor_speed_radps[0],
            x.motor_speed_radps[1],
            x.motor_nm[0] * x.motor_speed_radps[0],
            x.motor_nm[1] * x.motor_speed_radps[1],
            x.battery_voltage_v,
            x.battery_current_a,
            x.battery_voltage_v * x.battery_current_a,
            x.inlet_duty[0],
            x.inlet_duty[1],
            x.inlet_duty[2],
            x.inlet_duty[3],
            x.outlet_duty[0],
            x.outlet_duty[1],
            x.outlet_duty[2],
            x.outlet_duty[3],
            x.pump_rpm,
            x.steer_rad,
            x.yaw_rate_radps,
            x.heading_rad,
            x.x_m,
            x.y_m,
            x.lateral_mps,
            x.lateral_accel_mps2,
            x.tyre_lateral_force_n[0],
            x.tyre_lateral_force_n[1],
            x.tyre_lateral_force_n[2],
            x.tyre_lateral_force_n[3],
            x.wheel_load_n[0],
            x.wheel_load_n[1],
            x.wheel_load_n[2],
            x.wheel_load_n[3],
        ];
        // Writing to a String cannot fail.
        for f in v {
            let _ = write!(line, "{f:.6},");
        }
        for b in x.mode_valves {
            line.push(if b { '1' } else { '0' });
            line.push(',');
        }
        // The HCU's last status at this time (samples are in time order).
        let seen = ecu.partition_point(|e| e.t_s <= x.t_s + 1e-9);
        match seen.checked_sub(1).map(|i| &ecu[i]) {
            Some(e) => {
                let _ = write!(line, "{:?},", e.hcu_mode);
                if let Some(m) = e.vcu_mode {
                    let _ = write!(line, "{m:?}");
                }
                for a in (0..4).map(|k| e.abs.has(k)) {
                    line.push(',');
                    line.push(if a { '1' } else { '0' });
                }
                for v in e.target_mpa.iter().chain(&e.setpoint_mpa) {
                    line.push(',');
                    if v.is_finite() {
                        let _ = write!(line, "{:.1}", v * 1e6);
                    }
                }
            }
            None => line.push_str(",,,,,,,,,,,,,"),
        }
        line.push('\n');
        out.write_all(line.as_bytes())?;
    }
    Ok(())
}

/// The results table as Markdown (`summary.md`).
pub fn summary_markdown(s: &Scenario, r: &Summary) -> String {
    let mut out = format!(
        "# {}\n\n{}\n\n| quantity | this run | paper |\n|---|---|---|\n",
        s.name, s.description
    );
    let mut notes = String::new();
    for line in table(s, r).lines().skip(2) {
        if line.trim_start().starts_with("did not stop") {
            notes.push_str(&format!("\n{}\n", line.trim()));
            continue;
        }
        let cells: Vec<&str> = line.split_whitespace().collect();
        if cells.len() >= 3 {
            let (name, vals) = cells.split_at(cells.len() - 2);
            out.push_str(&format!(
                "| {} | {} | {} |\n",
                name.join(" "),
                vals[0],
                vals[1]
            ));
        }
    }
    out + &notes
}
