//! The figures of a run (paper Figures 11, 14–22), as [`crate::plot::Figure`]s.
//!
//! Curves are told apart by colour and dash ([`crate::plot::Series::styled`]); dimensionless
//! quantities say what they are a fraction of, forces say where they act.

use crate::bench::BenchConfig;
use crate::plot::{Figure, Panel, Series};
use crate::scenario::{EcuSample, Output, HYDRAULIC_ON_MPA, REGEN_ON_NM};
use plant::hydraulic_node::Sample as BenchSample;
use plant::vehicle::Road;
use plant::world::{PlantParams, WorldSample};

/// Width and height of a figure, px.
pub const SIZE: (u32, u32) = (960, 640);
/// Height of a figure with four panels, px.
pub const TALL: u32 = 860;

fn fig(title: &str, panels: Vec<Panel>) -> Figure {
    let height = if panels.len() >= 4 { TALL } else { SIZE.1 };
    Figure {
        title: title.into(),
        x_label: "time (s)".into(),
        panels,
        width: SIZE.0,
        height,
    }
}

fn panel(y_label: &str, series: Vec<Series>) -> Panel {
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
    for e in &o.ecu {
        match (on(e), start) {
            (true, None) => start = Some(e.t_s),
            (false, Some(s)) => {
                v.push((s, e.t_s));
                start = None;
            }
            _ => {}
        }
    }
    if let (Some(s), Some(last)) = (start, o.ecu.last()) {
        v.push((s, last.t_s));
    }
    v
}

fn shaded(mut p: Panel, abs: &[(f64, f64)]) -> Panel {
    p.shade = abs.to_vec();
    p.shade_label = Some("ABS acting".into());
    p
}

/// The figures of a car run, by file stem.
pub fn figures(o: &Output, params: &PlantParams, road: &Road) -> Vec<(&'static str, Figure)> {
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
            .field("samples", &self.run.t.len())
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
    pub fn figure(&self, stem: &str) -> Option<Figure> {
        let c = &self.run;
        Some(match stem {
            "strength_speed_decel" => strength_speed_decel(c),
            "forces" => forces(c),
            "cvt_distance" => cvt_distance(c),
            "pressures" => pressures(c),
            "energy_soc" => energy_soc(c),
            "wheels_slip" => wheels_slip(c),
            "powertrain" => powertrain(c),
            "modes" => modes(c.o),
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
    t: &'a [WorldSample],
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
            t: &o.trace,
            g,
            weight: params.car.body.mass_kg * g,
            r: params.car.wheel.radius_m,
            abs: intervals(o, |e| !e.abs.is_empty()),
        }
    }

    /// A plant quantity over time.
    fn col(&self, f: &dyn Fn(&WorldSample) -> f64) -> Vec<(f64, f64)> {
        self.t.iter().map(|x| (x.t_s, f(x))).collect()
    }

    /// An ECU quantity over time.
    fn ecu(&self, f: &dyn Fn(&EcuSample) -> f64) -> Vec<(f64, f64)> {
        self.o.ecu.iter().map(|x| (x.t_s, f(x))).collect()
    }
}

/// The `strength_speed_decel` figure.
fn strength_speed_decel(c: &Run<'_>) -> Figure {
    let g = c.g;
    let abs = &c.abs;
    fig(
        "Braking strength, speed and deceleration (paper Fig. 14a, 16a, 18a)",
        vec![
            panel(
                "speed (km/h)",
                vec![Series::styled(
                    "vehicle speed",
                    c.col(&|x| x.speed_mps * 3.6),
                    0,
                )],
            ),
            shaded(
                panel(
                    "deceleration (m/s²)",
                    vec![
                        Series::styled("deceleration", c.col(&|x| -x.accel_mps2), 0),
                        Series::styled("target g·z", c.col(&|x| g * x.z_demand), 1),
                    ],
                ),
                abs,
            ),
            panel(
                "braking strength z (decel. / g)",
                vec![Series::styled("z (driver)", c.col(&|x| x.z_demand), 0)],
            ),
        ],
    )
}

/// The `forces` figure.
fn forces(c: &Run<'_>) -> Figure {
    let weight = c.weight;
    let abs = &c.abs;
    fig(
        "Braking force by source at the wheels, and at the road (paper Fig. 14b, 16b, 21b)",
        vec![shaded(
            panel(
                "braking force (N)",
                vec![
                    Series::styled("front motor", c.col(&|x| x.motor_force_n[0]), 1),
                    Series::styled("rear motor", c.col(&|x| x.motor_force_n[1]), 2),
                    Series::styled("front hydraulic", c.col(&|x| x.hydraulic_force_n[0]), 3),
                    Series::styled("rear hydraulic", c.col(&|x| x.hydraulic_force_n[1]), 5),
                    Series::styled(
                        "brakes' total",
                        c.col(&|x| {
                            x.motor_force_n[0]
                                + x.motor_force_n[1]
                                + x.hydraulic_force_n[0]
                                + x.hydraulic_force_n[1]
                        }),
                        0,
                    ),
                    Series::styled(
                        "tyre–road total",
                        c.col(&|x| x.tyre_force_n.iter().sum()),
                        6,
                    ),
                    Series::styled("required G·z", c.col(&|x| weight * x.z_demand), 4),
                ],
            ),
            abs,
        )],
    )
}

/// The `cvt_distance` figure.
fn cvt_distance(c: &Run<'_>) -> Figure {
    fig(
        "CVT ratio and braking distance (paper Fig. 14c, 16c)",
        vec![
            panel(
                "CVT ratio (input / output speed)",
                vec![Series::styled("CVT ratio", c.col(&|x| x.cvt_ratio), 0)],
            ),
            panel(
                "distance (m)",
                vec![Series::styled(
                    "braking distance",
                    c.col(&|x| x.distance_m),
                    0,
                )],
            ),
        ],
    )
}

/// The `pressures` figure.
fn pressures(c: &Run<'_>) -> Figure {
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
                            Series::styled("actual", c.col(&|x| x.wheel_pa[k] * 1e-6), 0),
                            Series::styled("driver's target", c.ecu(&|e| e.target_mpa[k]), 1),
                            Series::styled(
                                "ABS set-point",
                                c.ecu(&|e| {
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
fn energy_soc(c: &Run<'_>) -> Figure {
    fig(
        "Recovered energy and SOC (paper Fig. 15, 17, 22b)",
        vec![
            panel(
                "recovered energy (kJ)",
                vec![Series::styled(
                    "into the battery",
                    c.col(&|x| x.energy_recovered_j / 1e3),
                    0,
                )],
            ),
            panel(
                "state of charge (%)",
                vec![Series::styled("SOC", c.col(&|x| x.soc * 100.0), 0)],
            ),
        ],
    )
}

/// The `wheels_slip` figure.
fn wheels_slip(c: &Run<'_>) -> Figure {
    let r = c.r;
    let abs = &c.abs;
    fig(
        "Wheel speeds and slip, ABS shaded (paper Fig. 19, 20, 21a)",
        vec![
            shaded(
                panel("speed (km/h)", {
                    let mut v = vec![Series::styled("vehicle", c.col(&|x| x.speed_mps * 3.6), 0)];
                    v.extend((0..4).map(|k| {
                        Series::styled(WHEELS[k], c.col(&|x| x.omega_radps[k] * r * 3.6), k + 1)
                    }));
                    v
                }),
                abs,
            ),
            shaded(
                panel(
                    "slip (speed lost / vehicle speed)",
                    (0..4)
                        .map(|k| Series::styled(WHEELS[k], c.col(&|x| x.slip[k]), k + 1))
                        .collect(),
                ),
                abs,
            ),
        ],
    )
}

/// The `powertrain` figure.
fn powertrain(c: &Run<'_>) -> Figure {
    fig(
        "Motors and battery while braking (paper Fig. 15, 17)",
        vec![
            panel(
                "motor torque (N·m)",
                vec![
                    Series::styled("front motor", c.col(&|x| x.motor_nm[0]), 1),
                    Series::styled("rear motor", c.col(&|x| x.motor_nm[1]), 2),
                ],
            ),
            panel(
                "motor power (kW, < 0 generating)",
                vec![
                    Series::styled(
                        "front motor",
                        c.col(&|x| x.motor_nm[0] * x.motor_speed_radps[0] / 1e3),
                        1,
                    ),
                    Series::styled(
                        "rear motor",
                        c.col(&|x| x.motor_nm[1] * x.motor_speed_radps[1] / 1e3),
                        2,
                    ),
                ],
            ),
            panel(
                "battery current (A, < 0 charging)",
                vec![Series::styled(
                    "battery current",
                    c.col(&|x| x.battery_current_a),
                    0,
                )],
            ),
            panel(
                "battery power (kW, < 0 charging)",
                vec![Series::styled(
                    "at the terminals",
                    c.col(&|x| x.battery_voltage_v * x.battery_current_a / 1e3),
                    0,
                )],
            ),
        ],
    )
}

/// The `yaw` figure.
fn yaw(c: &Run<'_>) -> Figure {
    let abs = &c.abs;
    fig(
        "Steering, yaw and lateral offset",
        vec![
            panel(
                "road-wheel steer (°, + left)",
                vec![Series::styled(
                    "steer",
                    c.col(&|x| x.steer_rad.to_degrees()),
                    0,
                )],
            ),
            shaded(
                panel(
                    "yaw rate (°/s, + left)",
                    vec![Series::styled(
                        "yaw rate",
                        c.col(&|x| x.yaw_rate_radps.to_degrees()),
                        0,
                    )],
                ),
                abs,
            ),
            panel(
                "heading (°, + left)",
                vec![Series::styled(
                    "heading",
                    c.col(&|x| x.heading_rad.to_degrees()),
                    0,
                )],
            ),
            panel(
                "lateral offset (m, + left)",
                vec![Series::styled("centre of gravity", c.col(&|x| x.y_m), 0)],
            ),
        ],
    )
}

/// The `valves` figure.
fn valves(c: &Run<'_>) -> Figure {
    let t = c.t;
    fig(
        "Hydraulic unit: valves and pump (paper Fig. 4)",
        vec![
            panel(
                "inlet valve closed (duty)",
                (0..4)
                    .map(|k| Series::styled(SHORT[k], c.col(&|x| x.inlet_duty[k]), k + 1))
                    .collect(),
            ),
            panel(
                "outlet valve open (duty)",
                (0..4)
                    .map(|k| Series::styled(SHORT[k], c.col(&|x| x.outlet_duty[k]), k + 1))
                    .collect(),
            ),
            panel(
                "pump (r/min)",
                vec![Series::styled("pump motor", c.col(&|x| x.pump_rpm), 0)],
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
                    Series::lane(
                        *name,
                        &times(t),
                        |i| t[i].mode_valves[k],
                        (2 - k) as f64,
                        k + 1,
                    )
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
fn trajectory(o: &Output, road: &Road) -> Figure {
    let t = &o.trace;
    let path: Vec<(f64, f64)> = t.iter().map(|x| (x.x_m, x.y_m)).collect();
    // Where the car points, every second: a short line along its heading.
    let mut marks = Vec::new();
    let mut next = 0.0;
    for x in t {
        if x.t_s >= next {
            let (s, c) = x.heading_rad.sin_cos();
            marks.push((x.x_m, x.y_m));
            marks.push((x.x_m + 2.0 * c, x.y_m + 2.0 * s));
            marks.push((f64::NAN, f64::NAN));
            next += 1.0;
        }
    }
    let mut series = vec![
        Series::styled("centre of gravity", path, 0),
        Series::styled("heading, each 1 s", marks, 2),
    ];
    if let Road::Split { left, right } = *road {
        let (x0, x1) = t
            .iter()
            .fold((0.0f64, 0.0f64), |(a, b), x| (a.min(x.x_m), b.max(x.x_m)));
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

fn times(t: &[WorldSample]) -> Vec<f64> {
    t.iter().map(|x| x.t_s).collect()
}

/// Who brakes over time: each motor regenerating, each axle's hydraulics, the HCU's
/// mode and each wheel's ABS, one lane each.
fn modes(o: &Output) -> Figure {
    use dbc::vehicle::hcu_status::HcuMode;
    use dbc::vehicle::vcu_brake_cmd::BrakeModeReason;
    let t = &o.trace;
    let tt = times(t);
    let et: Vec<f64> = o.ecu.iter().map(|e| e.t_s).collect();
    let on_mpa = |x: &WorldSample, a: usize| {
        x.wheel_pa[2 * a].max(x.wheel_pa[2 * a + 1]) * 1e-6 > HYDRAULIC_ON_MPA
    };
    let mut series = vec![
        Series::lane(
            "front motor regenerating",
            &tt,
            |i| t[i].motor_nm[0] < -REGEN_ON_NM,
            9.0,
            1,
        ),
        Series::lane(
            "rear motor regenerating",
            &tt,
            |i| t[i].motor_nm[1] < -REGEN_ON_NM,
            8.0,
            2,
        ),
        Series::lane(
            "front hydraulics pressurised",
            &tt,
            |i| on_mpa(&t[i], 0),
            7.0,
            3,
        ),
        Series::lane(
            "rear hydraulics pressurised",
            &tt,
            |i| on_mpa(&t[i], 1),
            6.0,
            5,
        ),
        Series::lane(
            "VCU regenerative mode (§2.2)",
            &et,
            |i| o.ecu[i].vcu_mode == Some(BrakeModeReason::Regenerative),
            10.0,
            6,
        ),
        Series::lane(
            "HCU coordinated (decoupled)",
            &et,
            |i| o.ecu[i].hcu_mode == HcuMode::Coordinated,
            5.0,
            0,
        ),
        Series::lane(
            "HCU fault (fail-safe)",
            &et,
            |i| o.ecu[i].hcu_mode == HcuMode::Fault,
            4.0,
            4,
        ),
    ];
    for k in 0..4 {
        series.push(Series::lane(
            format!("ABS {}", SHORT[k]),
            &et,
            |i| o.ecu[i].abs.has(k),
            (3 - k) as f64,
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
pub fn bench_figures(cfg: &BenchConfig, trace: &[BenchSample]) -> Vec<(&'static str, Figure)> {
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
                    .collect(),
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
                                    .collect(),
                                k + 1,
                            )
                        })
                        .collect(),
                ),
            ],
        ),
    )]
}
