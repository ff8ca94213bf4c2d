//! The scenario file's format: the typed view serde reads, checked for meaning by
//! [`Scenario::parse`].

use std::collections::BTreeMap;

use serde::de::IgnoredAny;
use serde::Deserialize;
use toml::Spanned;

use super::keys;
use super::{EcuParams, Kind, Scenario, ECU_SECTIONS};
use crate::bench::{BenchConfig, Signal};
use plant::params::ParamError;
use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams};
use runtime::toml_read::Doc;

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

/// `road.mu`: one adhesion for all four wheels, or a list (split or per wheel).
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
                f.write_str("one μ, two (left, right) or four (FL, FR, RL, RR)")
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
    let speed = keys::SPEED_KMH
        .read(doc, i.speed_kmh.as_ref())
        .and_then(|x| {
            if x.is_nan() {
                Err(doc.err_at(ini, keys::SPEED_KMH.key, "missing"))
            } else {
                Ok(x)
            }
        })?;
    let soc = keys::SOC.read(doc, i.soc.as_ref())?;
    let cvt = keys::CVT_RATIO.read(doc, i.cvt_ratio.as_ref())?;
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
    let mut max_time_s = keys::MAX_TIME_S.read(doc, None)?;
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
        max_time_s = keys::MAX_TIME_S.read(doc, run.max_time_s.as_ref())?;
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

/// The road of a file without `[road]`: dry asphalt, μ 0.8 (proposed; model-notes.md).
pub const DEFAULT_MU: f64 = 0.8;

/// `[road] mu`: one μ (a uniform road), two (a split road: left, right of the start's
/// line) or four (each wheel its own: FL, FR, RL, RR); the dry road without it.
fn road(doc: &Doc<'_>, r: Option<&RoadFile>) -> Result<Road, ParamError> {
    let Some(mu) = r.and_then(|r| r.mu.as_ref()) else {
        return Ok(Road::uniform(DEFAULT_MU));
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
        Mu::PerWheel(v) if v.len() == 2 => Ok(Road::Split {
            left: check(v[0])?,
            right: check(v[1])?,
        }),
        Mu::PerWheel(v) if v.len() == 4 => {
            let mut m = [0.0; 4];
            for (k, x) in v.iter().enumerate() {
                m[k] = check(*x)?;
            }
            Ok(Road::PerWheel(m))
        }
        Mu::PerWheel(_) => Err(doc.err_at(
            mu,
            "road.mu",
            "give one μ, two (a split road: left, right) or four (FL, FR, RL, RR)",
        )),
    }
}

/// The paper's plant with the `[params.SECTION]` tables of a parameter or scenario file
/// (`plant --params FILE`; the ECUs' sections are theirs, other tables are not read). A
/// plant section at the top level (`[body]`) is refused with where it belongs.
pub fn plant_params_of(text: &str, file: &str) -> Result<PlantParams, ParamError> {
    let doc = Doc::parse(text, file)?;
    let sections: Vec<&str> = runtime::params::SCENARIO_SECTIONS.to_vec();
    for (k, _) in doc.table() {
        if sections.contains(&k.get_ref().as_ref()) {
            return Err(doc.err(
                k.span().start,
                k.get_ref(),
                format!(
                    "write it as [params.{}], as a scenario file does",
                    k.get_ref()
                ),
            ));
        }
    }
    plant_params(&doc)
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
    let preview_s = keys::PREVIEW_S.read(doc, drv.preview_s.as_ref())?;
    let rate = keys::STEER_RATE_DEGPS.read(doc, drv.steer_rate_degps.as_ref())?;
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
    let num = |k: &keys::NumKey, v: &Option<Spanned<f64>>| k.read(doc, v.as_ref());
    let kind = f.signal.as_ref().map_or("sine", |s| s.get_ref().as_str());
    let signal = match kind {
        "sine" => Signal::Sine {
            peak_mpa: num(&keys::BENCH_PEAK_MPA, &f.peak_mpa)?,
            freq_hz: num(&keys::BENCH_FREQ_HZ, &f.freq_hz)?,
        },
        "sawtooth" => Signal::Sawtooth {
            peak_mpa: num(&keys::BENCH_PEAK_MPA, &f.peak_mpa)?,
            period_s: num(&keys::BENCH_PERIOD_S, &f.period_s)?,
        },
        "constant" => Signal::Constant {
            level_mpa: num(&keys::BENCH_LEVEL_MPA, &f.level_mpa)?,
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
                dwell_s: num(&keys::BENCH_DWELL_S, &f.dwell_s)?,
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
    let mut cfg = BenchConfig::new(signal, num(&keys::BENCH_SIGNAL_S, &f.signal_s)?);
    cfg.hold_mpa = num(&keys::BENCH_HOLD_MPA, &f.hold_mpa)?;
    cfg.hold_s = num(&keys::BENCH_HOLD_S, &f.hold_s)?;
    cfg.hcu.pressure.pwm_hz = num(&keys::BENCH_PWM_HZ, &f.pwm_hz)?;
    Ok(cfg)
}
