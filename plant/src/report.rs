//! The figures of a run (paper Figures 11, 14–22), as [`plot::Figure`]s.

use crate::plot::{Figure, Panel, Series};
use crate::scenario::Output;
use crate::world::PlantParams;

/// Width and height of every figure, px.
pub const SIZE: (u32, u32) = (960, 640);

fn fig(title: &str, panels: Vec<Panel>) -> Figure {
    Figure {
        title: title.into(),
        x_label: "time (s)".into(),
        panels,
        width: SIZE.0,
        height: SIZE.1,
    }
}

fn panel(y_label: &str, series: Vec<Series>) -> Panel {
    Panel {
        y_label: y_label.into(),
        series,
        ..Panel::default()
    }
}

/// Time intervals with ABS acting on any wheel.
fn abs_intervals(o: &Output) -> Vec<(f64, f64)> {
    let mut v = Vec::new();
    let mut start = None;
    for e in &o.ecu {
        let on = e.abs.iter().any(|&a| a);
        match (on, start) {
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

/// The six figures, by file stem.
pub fn figures(o: &Output, params: &PlantParams) -> Vec<(&'static str, Figure)> {
    let t = &o.trace;
    let g = params.car.body.gravity_mps2;
    let weight = params.car.body.mass_kg * g;
    let r = params.car.wheel.radius_m;
    let col = |f: &dyn Fn(&crate::world::WorldSample) -> f64| -> Vec<(f64, f64)> {
        t.iter().map(|x| (x.t_s, f(x))).collect()
    };
    let ecu = |f: &dyn Fn(&crate::scenario::EcuSample) -> f64| -> Vec<(f64, f64)> {
        o.ecu.iter().map(|x| (x.t_s, f(x))).collect()
    };
    let abs = abs_intervals(o);
    let shaded = |mut p: Panel| {
        p.shade = abs.clone();
        p.shade_label = Some("ABS acting".into());
        p
    };
    vec![
        (
            "strength_speed_decel",
            fig(
                "Braking strength, speed and deceleration (paper Fig. 14a, 16a, 18a)",
                vec![
                    panel(
                        "speed (km/h)",
                        vec![Series::styled(
                            "vehicle speed",
                            col(&|x| x.speed_mps * 3.6),
                            0,
                        )],
                    ),
                    shaded(panel(
                        "deceleration (m/s²)",
                        vec![
                            Series::styled("deceleration", col(&|x| -x.accel_mps2), 0),
                            Series::styled("target g·z", col(&|x| g * x.z_demand), 1),
                        ],
                    )),
                    panel(
                        "braking strength z (1)",
                        vec![Series::styled("z (driver)", col(&|x| x.z_demand), 0)],
                    ),
                ],
            ),
        ),
        (
            "forces",
            fig(
                "Braking force by source (paper Fig. 14b, 16b, 21b)",
                vec![shaded(panel(
                    "braking force (N)",
                    vec![
                        Series::styled("front motor", col(&|x| x.motor_force_n[0]), 1),
                        Series::styled("rear motor", col(&|x| x.motor_force_n[1]), 2),
                        Series::styled("front hydraulic", col(&|x| x.hydraulic_force_n[0]), 3),
                        Series::styled("rear hydraulic", col(&|x| x.hydraulic_force_n[1]), 5),
                        Series::styled(
                            "total",
                            col(&|x| {
                                x.motor_force_n[0]
                                    + x.motor_force_n[1]
                                    + x.hydraulic_force_n[0]
                                    + x.hydraulic_force_n[1]
                            }),
                            0,
                        ),
                        Series::styled("required G·z", col(&|x| weight * x.z_demand), 4),
                    ],
                ))],
            ),
        ),
        (
            "cvt_distance",
            fig(
                "CVT ratio and braking distance (paper Fig. 14c, 16c)",
                vec![
                    panel(
                        "CVT ratio (1)",
                        vec![Series::styled("CVT ratio", col(&|x| x.cvt_ratio), 0)],
                    ),
                    panel(
                        "distance (m)",
                        vec![Series::styled(
                            "braking distance",
                            col(&|x| x.distance_m),
                            0,
                        )],
                    ),
                ],
            ),
        ),
        (
            "pressures",
            fig(
                "Wheel-cylinder pressure, target and actual (paper Fig. 11, 14d, 16d)",
                vec![
                    shaded(panel(
                        "front pressure (MPa)",
                        vec![
                            Series::styled("FL actual", col(&|x| x.wheel_pa[0] * 1e-6), 0),
                            Series::styled("FL target", ecu(&|e| e.target_mpa[0]), 1),
                        ],
                    )),
                    shaded(panel(
                        "rear pressure (MPa)",
                        vec![
                            Series::styled("RL actual", col(&|x| x.wheel_pa[2] * 1e-6), 0),
                            Series::styled("RL target", ecu(&|e| e.target_mpa[2]), 1),
                        ],
                    )),
                ],
            ),
        ),
        (
            "energy_soc",
            fig(
                "Recovered energy and SOC (paper Fig. 15, 17, 22b)",
                vec![
                    panel(
                        "recovered energy (kJ)",
                        vec![Series::styled(
                            "into the battery",
                            col(&|x| x.energy_recovered_j / 1e3),
                            0,
                        )],
                    ),
                    panel("SOC (1)", vec![Series::styled("SOC", col(&|x| x.soc), 0)]),
                ],
            ),
        ),
        (
            "wheels_slip",
            fig(
                "Wheel speeds and slip, ABS shaded (paper Fig. 19, 20, 21a)",
                vec![
                    shaded(panel(
                        "speed (km/h)",
                        vec![
                            Series::styled("vehicle", col(&|x| x.speed_mps * 3.6), 0),
                            Series::styled(
                                "front-left wheel",
                                col(&|x| x.omega_radps[0] * r * 3.6),
                                1,
                            ),
                            Series::styled(
                                "rear-left wheel",
                                col(&|x| x.omega_radps[2] * r * 3.6),
                                2,
                            ),
                        ],
                    )),
                    shaded(panel(
                        "slip (1)",
                        vec![
                            Series::styled("front-left", col(&|x| x.slip[0]), 0),
                            Series::styled("rear-left", col(&|x| x.slip[2]), 1),
                        ],
                    )),
                ],
            ),
        ),
    ]
}
