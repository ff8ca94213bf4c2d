//! Sweeps: parsing, the grid, the table, the heatmaps.

use rig::sweep::{csv, heatmaps, run_point, Sweep};

fn base(name: &str) -> Result<(String, String), String> {
    let p = format!("{}/../scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
    std::fs::read_to_string(&p)
        .map(|t| (p, t))
        .map_err(|e| e.to_string())
}

#[test]
fn a_small_grid_runs_every_point_and_writes_its_table() {
    let text = "name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"road.mu\" = [0.4, 0.8]\n\"initial.speed_kmh\" = [40, 60]\n\"params.pump.speed_rpm\" = [2500]\n";
    let s = Sweep::parse(text, "t.toml", base).expect("parses");
    assert_eq!(s.len(), 4);
    assert_eq!(s.axes[0].key, "road.mu", "axes in file order");
    let rows: Vec<_> = (0..s.len()).map(|i| run_point(&s, i)).collect();
    assert_eq!(rows.len(), 4);
    assert!(rows.iter().all(|r| r.result.is_ok()));
    // The same point run alone gives the same result (runs are independent and deterministic).
    let alone = rig::scenario::run(&s.scenario(3).expect("point"))
        .expect("runs")
        .0;
    assert_eq!(rows[3].result.as_ref().expect("ok"), &alone);
    // Faster from 40 km/h than from 60, on the same road.
    let d = |i: usize| rows[i].result.as_ref().expect("ok").braking_distance_m;
    assert!(d(0) < d(1) && d(2) < d(3));
    let table = csv(&s, &rows);
    assert_eq!(table.lines().count(), 5);
    assert!(
        table.starts_with("road.mu,initial.speed_kmh,params.pump.speed_rpm,stopped,recovery_rate")
    );
    assert!(
        table
            .lines()
            .skip(1)
            .all(|l| l.split(',').nth(3) == Some("true")),
        "{table}"
    );
    let maps = heatmaps(&s, &rows);
    assert_eq!(maps.len(), 3);
    for (_, m) in &maps {
        assert_eq!((m.z.len(), m.z[0].len()), (2, 2));
        let png = rig::plot::render_heatmap_png(m).expect("png");
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
        assert!(rig::plot::render_heatmap_svg(m).contains("<svg"));
    }
}

#[test]
fn bad_sweeps_are_refused_before_any_run() {
    for (text, want) in [
        ("name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"road.mu\" = [0.4, 3.0]\n", "t.toml:4: grid.road.mu: 3 is outside (0, 2]"),
        ("name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"road.grip\" = [0.4]\n", "t.toml:4: grid.road.grip: unknown key; expected mu"),
        ("name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"params.pump.speed_rpm\" = [-1]\n", "t.toml:4: grid.params.pump.speed_rpm"),
        ("name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"params.hcu.slip_dmp\" = [0.1]\n", "t.toml:4: grid.params.hcu.slip_dmp: unknown parameter; did you mean slip_dump? The section's parameters: wheel_radius_m,"),
        ("name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"params.hcu.slip_dump\" = [0.5]\n", "t.toml:4: grid.params.hcu.slip_dump: params.hcu: slip_dump (λ1) must not be above slip_max"),
        ("name = \"t\"\nbase = \"nope.toml\"\n[grid]\n\"road.mu\" = [0.4]\n", "t.toml:2: base: "),
        ("name = \"t\"\nbase = \"pressure-sine.toml\"\n[grid]\n\"road.mu\" = [0.4]\n", "t.toml:2: base: a sweep varies a car scenario"),
        ("name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n", "t.toml:3: grid: give at least one axis"),
    ] {
        let e = Sweep::parse(text, "t.toml", base).expect_err(text).to_string();
        assert!(e.starts_with(want), "{text:?}\n  got:  {e}\n  want: {want}");
    }
}

#[test]
fn a_sweep_takes_the_ecus_calibration_too() {
    let text = "name = \"t\"\nbase = \"split-mu.toml\"\n[grid]\n\"params.hcu.rear_split_max_mpa\" = [1, 100]\n\"params.vcu.mass_kg\" = [1900]\n\"params.body.mass_kg\" = [2000]\n";
    let s = Sweep::parse(text, "t.toml", base).expect("ECU sections are sweep axes");
    assert_eq!(s.len(), 2);
    let p = s.scenario(1).expect("point").ecu_params().expect("a car");
    assert_eq!(p.hcu.split.rear_split_max_mpa, 100.0);
    // The VCU's own mass is its own; the HCU's follows the swept car's.
    assert_eq!(p.vcu.mass_kg, 1900.0);
    assert_eq!(p.hcu.abs.vehicle_mass_kg, 2000.0);
    let rows: Vec<_> = (0..s.len()).map(|i| run_point(&s, i)).collect();
    assert!(rows
        .iter()
        .all(|r| r.result.as_ref().is_ok_and(|x| x.stopped)));
}

#[test]
fn a_sweep_writes_any_scenario_key_in_and_keeps_the_rest() {
    // A base with [initial] lacking soc, a [paper] table after it, no [params].
    let base_text = "name = \"b\"\n[initial]\nspeed_kmh = 60.0\n[road]\nmu = [0.8, 0.2]\n\
                     [driver]\nstrength = [[0.0, 0.0], [0.5, 0.0], [0.8, 0.6]]\n[paper]\nsoc_end = 0.7\n";
    let load = |_: &str| Ok(("b.toml".to_string(), base_text.to_string()));
    let text = "name = \"t\"\nbase = \"b.toml\"\n[grid]\n\"initial.soc\" = [0.5]\n\
                \"driver.scale\" = [0.5]\n\"params.pump.speed_rpm\" = [2500]\n\"initial.speed_kmh\" = [40]\n";
    let s = Sweep::parse(text, "t.toml", load).expect("parses");
    let p = s.scenario(0).expect("point");
    let rig::scenario::Kind::Vehicle {
        initial,
        road,
        driver,
        params,
        ..
    } = &p.kind
    else {
        panic!("a car")
    };
    // Added to its table (in front of [paper]), replaced, added as a new table, scaled.
    assert_eq!(initial.soc, 0.5);
    assert!((initial.speed_mps - 40.0 / 3.6).abs() < 1e-12);
    assert_eq!(params.hydraulics.pump.speed_rpm, 2500.0);
    assert_eq!(driver.points, vec![(0.0, 0.0), (0.5, 0.0), (0.8, 0.3)]);
    // What the grid does not name stays: the split road, the paper's values.
    assert_eq!(
        *road,
        plant::vehicle::Road::Split {
            left: 0.8,
            right: 0.2
        }
    );
    assert_eq!(p.paper.get("soc_end"), Some(&0.7));
}

#[test]
fn a_split_or_four_wheel_mu_is_a_sweep_value() {
    use plant::vehicle::Road;
    let text = "name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"road.mu\" = [0.8, [0.8, 0.2], [0.8, 0.8, 0.2, 0.2]]\n";
    let s = Sweep::parse(text, "t.toml", base).expect("parses");
    let road = |i: usize| match s.scenario(i).expect("point").kind {
        rig::scenario::Kind::Vehicle { road, .. } => road,
        _ => panic!("a car"),
    };
    assert_eq!(road(0), Road::Uniform(0.8));
    assert_eq!(
        road(1),
        Road::Split {
            left: 0.8,
            right: 0.2
        }
    );
    assert_eq!(road(2), Road::PerWheel([0.8, 0.8, 0.2, 0.2]));
    let rows: Vec<_> = (0..s.len()).map(|i| run_point(&s, i)).collect();
    let table = csv(&s, &rows);
    let cells: Vec<&str> = table
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap_or(""))
        .collect();
    assert_eq!(cells, ["0.8", "0.8/0.2", "0.8/0.8/0.2/0.2"], "{table}");
    // Less grip under some wheels: farther than the uniform dry road.
    let d = |i: usize| rows[i].result.as_ref().expect("ok").braking_distance_m;
    assert!(d(1) > d(0) && d(2) > d(0), "{} {} vs {}", d(1), d(2), d(0));
    // Three wheels are refused as the scenario file's would be.
    let text =
        "name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"road.mu\" = [[0.8, 0.2, 0.5]]\n";
    let e = Sweep::parse(text, "t.toml", base)
        .expect_err("three wheels")
        .to_string();
    assert!(
        e.starts_with("t.toml:4: grid.road.mu: give one μ, two"),
        "{e}"
    );
}
