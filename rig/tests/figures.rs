//! The figures of a run: what each shows, read from the figure descriptions (the pixels
//! are the plotter's business, tested in `plot`).

mod common;

use rig::plot::{Figure, Series};
use rig::scenario::{run_full, Kind, Scenario};

fn load(name: &str) -> Scenario {
    let path = format!("{}/../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("scenario file");
    Scenario::parse(&text, &path).expect("parses")
}

/// The run and its figures, their points held (read out of the run's samples).
fn figures(name: &str) -> (rig::scenario::Output, Vec<(&'static str, Figure<'static>)>) {
    let s = load(name);
    let out = run_full(&s).expect("runs");
    let figs = match &s.kind {
        Kind::Vehicle { params, road, .. } => rig::report::figures(&out, params, road)
            .into_iter()
            .map(|(stem, f)| (stem, f.into_owned()))
            .collect(),
        Kind::Bench(cfg) => rig::report::bench_figures(cfg, &out.bench),
    };
    (out, figs)
}

fn get<'a>(figs: &'a [(&str, Figure<'static>)], stem: &str) -> &'a Figure<'static> {
    &figs.iter().find(|(s, _)| *s == stem).expect(stem).1
}

fn labels<'a>(f: &'a Figure<'_>) -> Vec<&'a str> {
    f.panels
        .iter()
        .flat_map(|p| p.series.iter().map(|s| s.label.as_str()))
        .collect()
}

fn series<'a>(f: &'a Figure<'static>, panel: usize, label: &str) -> &'a Series<'static> {
    f.panels[panel]
        .series
        .iter()
        .find(|s| s.label == label)
        .expect(label)
}

#[test]
fn a_car_run_has_the_papers_figures_and_the_missing_ones() {
    let (_, figs) = figures("abs");
    let stems: Vec<&str> = figs.iter().map(|(s, _)| *s).collect();
    for want in common::CAR_FIGURES {
        assert!(stems.contains(&want), "{want} in {stems:?}");
    }
    // None besides them, made in the order `rig::report::FIGURES` lists (the renderer's).
    assert_eq!(stems.len(), common::CAR_FIGURES.len(), "{stems:?}");
    assert_eq!(stems, rig::report::FIGURES, "figures() against FIGURES");
    for (stem, f) in &figs {
        for p in &f.panels {
            // Dimensionless axes say what they are a fraction of, not "(1)".
            assert!(!p.y_label.contains("(1)"), "{stem}: {}", p.y_label);
            // Within a panel no two curves share colour and dash.
            for (i, a) in p.series.iter().enumerate() {
                for b in &p.series[i + 1..] {
                    assert!(
                        (a.color, a.dash) != (b.color, b.dash) || !p.categories.is_empty(),
                        "{stem}: {} and {} look alike",
                        a.label,
                        b.label
                    );
                }
            }
        }
    }
}

#[test]
fn every_wheel_is_plotted() {
    let (_, figs) = figures("abs");
    let w = labels(get(&figs, "wheels_slip"));
    for wheel in ["front-left", "front-right", "rear-left", "rear-right"] {
        assert_eq!(
            w.iter().filter(|l| **l == wheel).count(),
            2,
            "{wheel}: speed and slip"
        );
    }
    let p = get(&figs, "pressures");
    let names: Vec<&str> = p.panels.iter().map(|p| p.y_label.as_str()).collect();
    assert_eq!(names, ["FL (MPa)", "FR (MPa)", "RL (MPa)", "RR (MPa)"]);
}

#[test]
fn the_pressure_figure_shows_the_abs_set_point_during_abs() {
    let (out, figs) = figures("abs");
    let p = get(&figs, "pressures");
    let on = out.summary.events.abs_on.expect("ABS acted");
    let off = out.summary.events.abs_off.expect("ABS ended");
    for k in 0..4 {
        let set = series(p, k, "ABS set-point");
        let target = series(p, k, "driver's target");
        // Only while this wheel's ABS acts, and then it leaves the driver's target: it
        // dumps to 0 and re-applies below the lock-up pressure.
        let during: Vec<(f64, f64)> = set
            .points
            .to_vec()
            .iter()
            .copied()
            .filter(|q| q.1.is_finite())
            .collect();
        assert!(!during.is_empty());
        assert!(during
            .iter()
            .all(|q| q.0 >= on - 0.011 && q.0 <= off + 0.011));
        let peak = target
            .points
            .to_vec()
            .iter()
            .map(|t| t.1)
            .fold(0.0, f64::max);
        let below = during.iter().filter(|s| s.1 < 0.5 * peak).count();
        assert!(
            below > during.len() / 4,
            "wheel {k}: {below} of {}",
            during.len()
        );
    }
}

#[test]
fn the_force_figure_says_where_each_force_acts() {
    let (out, figs) = figures("abs");
    let f = get(&figs, "forces");
    assert!(f.title.contains("at the wheels") && f.title.contains("at the road"));
    let brakes = series(f, 0, "brakes' total");
    let road = series(f, 0, "tyre–road total");
    // On the ABS stop the tyres cannot pass the brakes' total to the road at every
    // instant: the two differ somewhere by more than 5 % of the car's weight.
    let Kind::Vehicle { params, .. } = &load("abs").kind else {
        panic!()
    };
    let weight = params.car.body.mass_kg * params.car.body.gravity_mps2;
    let gap = brakes
        .points
        .to_vec()
        .iter()
        .zip(&road.points.to_vec())
        .map(|(a, b)| (a.1 - b.1).abs())
        .fold(0.0, f64::max);
    assert!(gap > 0.05 * weight, "{gap} N");
    // The road force is the car's: Σ tyre force = m·(−a) − resistances, within 3 %
    // of the weight (rolling and air resistance at 50 km/h are ≈ 1.5 %).
    let t = &out.trace;
    for (x, q) in t.iter().zip(&road.points.to_vec()).skip(10) {
        let ma = -params.car.body.mass_kg * x.accel_mps2;
        assert!(
            (q.1 - ma).abs() < 0.03 * weight,
            "t {}: {} vs {ma}",
            x.t_s,
            q.1
        );
    }
}

#[test]
fn the_mode_timeline_follows_the_run() {
    let (out, figs) = figures("integrated");
    let m = get(&figs, "modes");
    let p = &m.panels[0];
    assert_eq!(p.categories.len(), p.series.len());
    let lane = |label: &str| {
        p.series
            .iter()
            .find(|s| s.label == label)
            .expect(label)
            .points
            .to_vec()
            .iter()
            .find(|q| q.1.is_finite())
            .map(|q| q.0)
    };
    let e = &out.summary.events;
    let close = |a: Option<f64>, b: Option<f64>| {
        let (a, b) = (a.expect("lane on"), b.expect("event"));
        assert!((a - b).abs() <= 0.011, "{a} vs {b}");
    };
    close(lane("front motor regenerating"), e.front_motor_on);
    close(lane("front hydraulics pressurised"), e.front_hydraulic_on);
    close(lane("rear hydraulics pressurised"), e.rear_hydraulic_on);
    let first_abs = ["ABS FL", "ABS FR", "ABS RL", "ABS RR"]
        .iter()
        .filter_map(|l| lane(l))
        .reduce(f64::min);
    close(first_abs, e.abs_on);
}

#[test]
fn the_bench_has_its_figure() {
    let (out, figs) = figures("pressure-sine");
    assert!(!out.bench.is_empty());
    let f = get(&figs, "bench_pressures");
    assert!(f.title.contains("Fig. 11"));
    let l = labels(f);
    for k in ["FL actual", "FR actual", "RL actual", "RR actual", "target"] {
        assert!(l.contains(&k), "{k}");
    }
}

#[test]
fn sweep_heatmaps_name_their_axes_and_scale() {
    assert_eq!(rig::sweep::axis_label("road.mu"), "road adhesion μ");
    assert_eq!(
        rig::sweep::axis_label("initial.speed_kmh"),
        "initial speed (km/h)"
    );
    assert_eq!(
        rig::sweep::axis_label("params.pump.speed_rpm"),
        "speed (r/min)"
    );
    let path = format!("{}/../sweeps/speed-mu.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("sweep");
    let dir = std::path::Path::new(&path)
        .parent()
        .expect("dir")
        .to_path_buf();
    let sweep = rig::sweep::Sweep::parse(&text, &path, |name| {
        let p = dir.join(name);
        std::fs::read_to_string(&p)
            .map(|t| (p.display().to_string(), t))
            .map_err(|e| e.to_string())
    })
    .expect("parses");
    for (_, hm) in rig::sweep::heatmaps(&sweep, &[]) {
        assert!(!hm.title.contains('_'), "{}", hm.title);
        assert!(!hm.x_label.contains('_') && !hm.y_label.contains('_'));
        assert!(hm.z_label.contains('('), "{}: unit or kind", hm.z_label);
    }
}

#[test]
fn the_trajectory_is_to_scale_and_a_split_road_shows_its_split() {
    let (out, figs) = figures("split-mu");
    let t = get(&figs, "trajectory");
    assert!(
        t.panels[0].equal_aspect,
        "a map: a metre across as long as one along"
    );
    let split = series(t, 0, "μ split (left 0.8, right 0.2)");
    let far = out.trace.iter().map(|x| x.x_m).fold(0.0, f64::max);
    assert_eq!(split.points.to_vec(), vec![(0.0, 0.0), (far, 0.0)]);
    // A uniform road has no split line.
    let (_, figs) = figures("integrated");
    assert!(!labels(get(&figs, "trajectory"))
        .iter()
        .any(|l| l.contains("split")));
}
