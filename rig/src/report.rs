//! The figures of a run (paper Figures 11, 14–22), as [`crate::plot::Figure`]s.
//!
//! Curves are told apart by colour and dash ([`crate::plot::Series::styled`]); dimensionless
//! quantities say what they are a fraction of, forces say where they act.

use crate::bench::BenchConfig;
use crate::plot::{Figure, Panel, Points, Series};
use crate::scenario::{EcuSample, Output, Samples, HYDRAULIC_ON_MPA, REGEN_ON_NM};
use plant::hydraulic_node::Sample as BenchSample;
use plant::vehicle::Road;
use plant::world::{PlantParams, WorldSample};

/// Width and height of a figure, px.
pub const SIZE: (u32, u32) = (960, 640);
/// Height of a figure with four panels, px.
pub const TALL: u32 = 860;

fn fig<'a>(title: &str, panels: Vec<Panel<'a>>) -> Figure<'a> {
    let height = if panels.len() >= 4 { TALL } else { SIZE.1 };
    Figure {
        title: title.into(),
        x_label: "time (s)".into(),
        panels,
        width: SIZE.0,
        height,
    }
}

fn panel<'a>(y_label: &str, series: Vec<Series<'a>>) -> Panel<'a> {
    Panel {
        y_label: y_label.into(),
        series,
        ..Panel::default()
    }
}

const WHEELS: [&str; 4] = ["front-left", "front-right", "rear-left", "rear-right"];
const SHORT: [&str; 4] = ["FL", "FR", "RL", "RR"];

/// Time intervals in which `on` holds for the ECU samples.
fn intervals(o: &Output, on: impl Fn(&EcuSample) -> bool) -> Vec<(f64, f64)> {
    let mut v = Vec::new();
    let mut start = None;
    let mut last = None;
    for e in o.ecu_samples().iter() {
        match (on(&e), start) {
            (true, None) => start = Some(e.t_s),
            (false, Some(s)) => {
                v.push((s, e.t_s));
                start = None;
            }
            _ => {}
        }
        last = Some(e.t_s);
    }
    if let (Some(s), Some(last)) = (start, last) {
        v.push((s, last));
    }
    v
}

fn shaded<'a>(mut p: Panel<'a>, abs: &[(f64, f64)]) -> Panel<'a> {
    p.shade = abs.to_vec();
    p.shade_label = Some("ABS acting".into());
    p
}

/// The figures of a car run, by file stem.
pub fn figures<'a>(
    o: &'a Output,
    params: &'a PlantParams,
    road: &'a Road,
) -> Vec<(&'static str, Figure<'a>)> {
    let source = Figures::new(o, params, road);
    FIGURES
        .iter()
        .filter_map(|&stem| Some((stem, source.figure(stem)?)))
        .collect()
}

/// The stems of a car run's figures, in [`figures`]' order.
pub const FIGURES: [&str; 11] = [
    "strength_speed_decel",
    "forces",
    "cvt_distance",
    "pressures",
    "energy_soc",
    "wheels_slip",
    "powertrain",
    "modes",
    "yaw",
    "trajectory",
    "valves",
];

/// A car run's figures, built one at a time from what they share (the run, the car, the
/// road, when ABS acted), so that a renderer holds one figure's curves at a time, not all
/// eleven (each curve has every sample of the run until it is drawn).
pub struct Figures<'a> {
    run: Run<'a>,
    road: &'a Road,
}

impl core::fmt::Debug for Figures<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Figures")
            .field("abs", &self.run.abs)
            .finish_non_exhaustive()
    }
}

impl<'a> Figures<'a> {
    /// What the figures of run `o` of a car with `params` on `road` share.
    pub fn new(o: &'a Output, params: &'a PlantParams, road: &'a Road) -> Figures<'a> {
        Figures {
            run: Run::new(o, params),
            road,
        }
    }

    /// The figure of this stem (none for a stem not in [`FIGURES`]).
    pub fn figure(&self, stem: &str) -> Option<Figure<'a>> {
        let c = &self.run;
        Some(match stem {
            "strength_speed_decel" => strength_speed_decel(c),
            "forces" => forces(c),
            "cvt_distance" => cvt_distance(c),
            "pressures" => pressures(c),
            "energy_soc" => energy_soc(c),
            "wheels_slip" => wheels_slip(c),
            "powertrain" => powertrain(c),
            "modes" => modes(c),
            "yaw" => yaw(c),
            "trajectory" => trajectory(c.o, self.road),
            "valves" => valves(c),
            _ => return None,
        })
    }
}

/// What the figures of a car run share: the run, the car, and when ABS acted.
struct Run<'a> {
    o: &'a Output,
    t: &'a dyn Samples,
    /// Gravity, m/s².
    g: f64,
    /// The car's weight, N.
    weight: f64,
    /// Wheel radius, m.
    r: f64,
    /// When ABS acted on some wheel, s.
    abs: Vec<(f64, f64)>,
}

impl<'a> Run<'a> {
    fn new(o: &'a Output, params: &'a PlantParams) -> Run<'a> {
        let g = params.car.body.gravity_mps2;
        Run {
            o,
            t: o.samples(),
            g,
            weight: params.car.body.mass_kg * g,
            r: params.car.wheel.radius_m,
            abs: intervals(o, |e| !e.abs.is_empty()),
        }
    }

    /// A plant quantity over time, read from the samples each time it is drawn.
    fn col(&self, f: impl Fn(&WorldSample) -> f64 + Send + Sync + 'a) -> Points<'a> {
        let t = self.t;
        Points::from_source(move |emit| t.each(&mut |x| emit((x.t_s, f(x)))))
    }

    /// An ECU quantity over time, as [`Run::col`].
    fn ecu(&self, f: impl Fn(&EcuSample) -> f64 + Send + Sync + 'a) -> Points<'a> {
        let e = self.o.ecu_samples();
        Points::from_source(move |emit| e.iter().for_each(|x| emit((x.t_s, f(&x)))))
    }
}

/// The `strength_speed_decel` figure.
fn strength_speed_decel<'a>(c: &Run<'a>) -> Figure<'a> {
    let g = c.g;
    let abs = &c.abs;
    fig(
        "Braking strength, speed and deceleration (paper Fig. 14a, 16a, 18a)",
        vec![
            panel(
                "speed (km/h)",
                vec![Series::styled(
                    "vehicle speed",
                    c.col(move |x| x.speed_mps * 3.6),
                    0,
                )],
            ),
            shaded(
                panel(
                    "deceleration (m/s²)",
                    vec![
                        Series::styled("deceleration", c.col(move |x| -x.accel_mps2), 0),
                        Series::styled("target g·z", c.col(move |x| g * x.z_demand), 1),
                    ],
                ),
                abs,
            ),
            panel(
                "braking strength z (decel. / g)",
                vec![Series::styled("z (driver)", c.col(move |x| x.z_demand), 0)],
            ),
        ],
    )
}

/// The `forces` figure.
fn forces<'a>(c: &Run<'a>) -> Figure<'a> {
    let weight = c.weight;
    let abs = &c.abs;
    fig(
        "Braking force by source at the wheels, and at the road (paper Fig. 14b, 16b, 21b)",
        vec![shaded(
            panel(
                "braking force (N)",
                vec![
                    Series::styled("front motor", c.col(move |x| x.motor_force_n[0]), 1),
                    Series::styled("rear motor", c.col(move |x| x.motor_force_n[1]), 2),
                    Series::styled("front hydraulic", c.col(move |x| x.hydraulic_force_n[0]), 3),
                    Series::styled("rear hydraulic", c.col(move |x| x.hydraulic_force_n[1]), 5),
                    Series::styled(
                        "brakes' total",
                        c.col(move |x| {
                            x.motor_force_n[0]
                                + x.motor_force_n[1]
                                + x.hydraulic_force_n[0]
                                + x.hydraulic_force_n[1]
                        }),
                        0,
                    ),
                    Series::styled(
                        "tyre–road total",
                        c.col(move |x| x.tyre_force_n.iter().sum()),
                        6,
                    ),
                    Series::styled("required G·z", c.col(move |x| weight * x.z_demand), 4),
                ],
            ),
            abs,
        )],
    )
}

/// The `cvt_distance` figure.
fn cvt_distance<'a>(c: &Run<'a>) -> Figure<'a> {
    fig(
        "CVT ratio and braking distance (paper Fig. 14c, 16c)",
        vec![
            panel(
                "CVT ratio (input / output speed)",
                vec![Series::styled("CVT ratio", c.col(move |x| x.cvt_ratio), 0)],
            ),
            panel(
                "distance (m)",
                vec![Series::styled(
                    "braking distance",
                    c.col(move |x| x.distance_m),
                    0,
                )],
            ),
        ],
    )
}

/// The `pressures` figure.
fn pressures<'a>(c: &Run<'a>) -> Figure<'a> {
    let o = c.o;
    fig(
        "Wheel-cylinder pressure: actual, driver's target, ABS set-point (paper Fig. 14d, 16d)",
        (0..4)
            .map(|k| {
                let own = intervals(o, |e| e.abs.has(k));
                shaded(
                    panel(
                        &format!("{} (MPa)", SHORT[k]),
                        vec![
                            Series::styled("actual", c.col(move |x| x.wheel_pa[k] * 1e-6), 0),
                            Series::styled("driver's target", c.ecu(move |e| e.target_mpa[k]), 1),
                            Series::styled(
                                "ABS set-point",
                                c.ecu(move |e| {
                                    if e.abs.has(k) {
                                        e.setpoint_mpa[k]
                                    } else {
                                        f64::NAN
                                    }
                                }),
                                2,
                            ),
                        ],
                    ),
                    &own,
                )
            })
            .collect(),
    )
}

/// The `energy_soc` figure.
fn energy_soc<'a>(c: &Run<'a>) -> Figure<'a> {
    fig(
        "Recovered energy and SOC (paper Fig. 15, 17, 22b)",
        vec![
            panel(
                "recovered energy (kJ)",
                vec![Series::styled(
                    "into the battery",
                    c.col(move |x| x.energy_recovered_j / 1e3),
                    0,
                )],
            ),
            panel(
                "state of charge (%)",
                vec![Series::styled("SOC", c.col(move |x| x.soc * 100.0), 0)],
            ),
        ],
    )
}

/// The `wheels_slip` figure.
fn wheels_slip<'a>(c: &Run<'a>) -> Figure<'a> {
    let r = c.r;
    let abs = &c.abs;
    fig(
        "Wheel speeds and slip, ABS shaded (paper Fig. 19, 20, 21a)",
        vec![
            shaded(
                panel("speed (km/h)", {
                    let mut v = vec![Series::styled(
                        "vehicle",
                        c.col(move |x| x.speed_mps * 3.6),
                        0,
                    )];
                    v.extend((0..4).map(|k| {
                        Series::styled(WHEELS[k], c.col(move |x| x.omega_radps[k] * r * 3.6), k + 1)
                    }));
                    v
                }),
                abs,
            ),
            shaded(
                panel(
                    "slip (speed lost / vehicle speed)",
                    (0..4)
                        .map(|k| Series::styled(WHEELS[k], c.col(move |x| x.slip[k]), k + 1))
                        .collect(),
                ),
                abs,
            ),
        ],
    )
}

/// The `powertrain` figure.
fn powertrain<'a>(c: &Run<'a>) -> Figure<'a> {
    fig(
        "Motors and battery while braking (paper Fig. 15, 17)",
        vec![
            panel(
                "motor torque (N·m)",
                vec![
                    Series::styled("front motor", c.col(move |x| x.motor_nm[0]), 1),
                    Series::styled("rear motor", c.col(move |x| x.motor_nm[1]), 2),
                ],
            ),
            panel(
                "motor power (kW, < 0 generating)",
                vec![
                    Series::styled(
                        "front motor",
                        c.col(move |x| x.motor_nm[0] * x.motor_speed_radps[0] / 1e3),
                        1,
                    ),
                    Series::styled(
                        "rear motor",
                        c.col(move |x| x.motor_nm[1] * x.motor_speed_radps[1] / 1e3),
                        2,
                    ),
                ],
            ),
            panel(
                "battery current (A, < 0 charging)",
                vec![Series::styled(
                    "battery current",
                    c.col(move |x| x.battery_current_a),
                    0,
                )],
            ),
            panel(
                "battery power (kW, < 0 charging)",
                vec![Series::styled(
                    "at the terminals",
                    c.col(move |x| x.battery_voltage_v * x.battery_current_a / 1e3),
                    0,
                )],
            ),
        ],
    )
}

/// The `yaw` figure.
fn yaw<'a>(c: &Run<'a>) -> Figure<'a> {
    let abs = &c.abs;
    fig(
        "Steering, yaw and lateral offset",
        vec![
            panel(
                "road-wheel steer (°, + left)",
                vec![Series::styled(
                    "steer",
                    c.col(move |x| x.steer_rad.to_degrees()),
                    0,
                )],
            ),
            shaded(
                panel(
                    "yaw rate (°/s, + left)",
                    vec![Series::styled(
                        "yaw rate",
                        c.col(move |x| x.yaw_rate_radps.to_degrees()),
                        0,
                    )],
                ),
                abs,
            ),
            panel(
                "heading (°, + left)",
                vec![Series::styled(
                    "heading",
                    c.col(move |x| x.heading_rad.to_degrees()),
                    0,
                )],
            ),
            panel(
                "lateral offset (m, + left)",
                vec![Series::styled(
                    "centre of gravity",
                    c.col(move |x| x.y_m),
                    0,
                )],
            ),
        ],
    )
}

/// A lane's point: its height where `on`, none elsewhere.
fn lane(on: bool, level: f64) -> f64 {
    if on {
        level
    } else {
        f64::NAN
    }
}

/// The `valves` figure.
fn valves<'a>(c: &Run<'a>) -> Figure<'a> {
    fig(
        "Hydraulic unit: valves and pump (paper Fig. 4)",
        vec![
            panel(
                "inlet valve closed (duty)",
                (0..4)
                    .map(|k| Series::styled(SHORT[k], c.col(move |x| x.inlet_duty[k]), k + 1))
                    .collect(),
            ),
            panel(
                "outlet valve open (duty)",
                (0..4)
                    .map(|k| Series::styled(SHORT[k], c.col(move |x| x.outlet_duty[k]), k + 1))
                    .collect(),
            ),
            panel(
                "pump (r/min)",
                vec![Series::styled("pump motor", c.col(move |x| x.pump_rpm), 0)],
            ),
            Panel {
                y_label: String::new(),
                series: [
                    "valve 1 (simulator) open",
                    "valve 2 (front isolation) closed",
                    "valve 3 (rear isolation) closed",
                ]
                .iter()
                .enumerate()
                .map(|(k, name)| {
                    let level = (2 - k) as f64;
                    Series::bar(*name, c.col(move |x| lane(x.mode_valves[k], level)), k + 1)
                })
                .collect(),
                categories: vec![
                    (0.0, "valve 3 closed".into()),
                    (1.0, "valve 2 closed".into()),
                    (2.0, "valve 1 open".into()),
                ],
                ..Panel::default()
            },
        ],
    )
}

/// The path of the centre of gravity seen from above, the start's direction to the
/// right, to scale (a metre across as long as a metre along); on a split road the line
/// where the left wheels' μ meets the right wheels' (the start's line).
fn trajectory<'a>(o: &'a Output, road: &Road) -> Figure<'a> {
    let t = o.samples();
    let path = Points::from_source(move |emit| t.each(&mut |x| emit((x.x_m, x.y_m))));
    // Where the car points, every second: a short line along its heading; and how far
    // along the path runs.
    let mut marks = Vec::new();
    let mut next = 0.0;
    let (mut x0, mut x1) = (0.0f64, 0.0f64);
    t.each(&mut |x| {
        if x.t_s >= next {
            let (s, c) = x.heading_rad.sin_cos();
            marks.push((x.x_m, x.y_m));
            marks.push((x.x_m + 2.0 * c, x.y_m + 2.0 * s));
            marks.push((f64::NAN, f64::NAN));
            next += 1.0;
        }
        (x0, x1) = (x0.min(x.x_m), x1.max(x.x_m));
    });
    let mut series = vec![
        Series::styled("centre of gravity", path, 0),
        Series::styled("heading, each 1 s", marks, 2),
    ];
    if let Road::Split { left, right } = *road {
        series.push(Series::styled(
            format!("μ split (left {left}, right {right})"),
            vec![(x0, 0.0), (x1, 0.0)],
            1,
        ));
    }
    Figure {
        title: "Top view: the path of the centre of gravity, heading each second".into(),
        x_label: "along the start's direction (m)".into(),
        panels: vec![Panel {
            equal_aspect: true,
            ..panel("across, + left (m)", series)
        }],
        width: SIZE.0,
        height: SIZE.1,
    }
}

/// Who brakes over time: each motor regenerating, each axle's hydraulics, the HCU's
/// mode and each wheel's ABS, one lane each.
fn modes<'a>(c: &Run<'a>) -> Figure<'a> {
    use dbc::vehicle::hcu_status::HcuMode;
    use dbc::vehicle::vcu_brake_cmd::BrakeModeReason;
    let on_mpa = |x: &WorldSample, a: usize| {
        x.wheel_pa[2 * a].max(x.wheel_pa[2 * a + 1]) * 1e-6 > HYDRAULIC_ON_MPA
    };
    let mut series = vec![
        Series::bar(
            "front motor regenerating",
            c.col(|x| lane(x.motor_nm[0] < -REGEN_ON_NM, 9.0)),
            1,
        ),
        Series::bar(
            "rear motor regenerating",
            c.col(|x| lane(x.motor_nm[1] < -REGEN_ON_NM, 8.0)),
            2,
        ),
        Series::bar(
            "front hydraulics pressurised",
            c.col(move |x| lane(on_mpa(x, 0), 7.0)),
            3,
        ),
        Series::bar(
            "rear hydraulics pressurised",
            c.col(move |x| lane(on_mpa(x, 1), 6.0)),
            5,
        ),
        Series::bar(
            "VCU regenerative mode (§2.2)",
            c.ecu(|e| lane(e.vcu_mode == Some(BrakeModeReason::Regenerative), 10.0)),
            6,
        ),
        Series::bar(
            "HCU coordinated (decoupled)",
            c.ecu(|e| lane(e.hcu_mode == HcuMode::Coordinated, 5.0)),
            0,
        ),
        Series::bar(
            "HCU fault (fail-safe)",
            c.ecu(|e| lane(e.hcu_mode == HcuMode::Fault, 4.0)),
            4,
        ),
    ];
    for k in 0..4 {
        let level = (3 - k) as f64;
        series.push(Series::bar(
            format!("ABS {}", SHORT[k]),
            c.ecu(move |e| lane(e.abs.has(k), level)),
            2,
        ));
    }
    let names = [
        "ABS RR",
        "ABS RL",
        "ABS FR",
        "ABS FL",
        "HCU fault (fail-safe)",
        "HCU coordinated",
        "rear hydraulic",
        "front hydraulic",
        "rear motor",
        "front motor",
        "VCU regenerative",
    ];
    fig(
        "Braking modes over time: who brakes (paper §4)",
        vec![Panel {
            y_label: String::new(),
            series,
            categories: names
                .iter()
                .enumerate()
                .map(|(k, n)| (k as f64, (*n).to_string()))
                .collect(),
            ..Panel::default()
        }],
    )
}

/// The pressure-tracking bench (paper §3.6, Fig. 11): each wheel's pressure against the
/// target, and the tracking error.
pub fn bench_figures(
    cfg: &BenchConfig,
    trace: &[BenchSample],
) -> Vec<(&'static str, Figure<'static>)> {
    let ts = |s: &BenchSample| s.t_us as f64 * 1e-6;
    let target: Vec<(f64, f64)> = trace
        .iter()
        .map(|s| (ts(s), cfg.target_at(ts(s))))
        .collect();
    let axle = |name: &str, ks: [usize; 2]| {
        let mut v = vec![Series::styled("target", target.clone(), 0)];
        v.extend(ks.iter().map(|&k| {
            Series::styled(
                format!("{} actual", SHORT[k]),
                trace
                    .iter()
                    .map(|s| (ts(s), s.wheel_pa[k] * 1e-6))
                    .collect::<Vec<_>>(),
                k + 1,
            )
        }));
        panel(name, v)
    };
    vec![(
        "bench_pressures",
        fig(
            "Pressure tracking on the bench: target and wheel-cylinder pressure (paper Fig. 11)",
            vec![
                axle("front pressure (MPa)", [0, 1]),
                axle("rear pressure (MPa)", [2, 3]),
                panel(
                    "actual − target (MPa)",
                    (0..4)
                        .map(|k| {
                            Series::styled(
                                SHORT[k],
                                trace
                                    .iter()
                                    .map(|s| {
                                        let t = ts(s);
                                        let e = s.wheel_pa[k] * 1e-6 - cfg.target_at(t);
                                        (t, if t >= cfg.lead_s { e } else { f64::NAN })
                                    })
                                    .collect::<Vec<_>>(),
                                k + 1,
                            )
                        })
                        .collect(),
                ),
            ],
        ),
    )]
}
