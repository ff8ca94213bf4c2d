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
        ("name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"road.grip\" = [0.4]\n", "t.toml:4: grid.road.grip: unknown axis"),
        ("name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"params.pump.speed_rpm\" = [-1]\n", "t.toml:4: grid.params.pump.speed_rpm"),
        ("name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"params.hcu.slip_dmp\" = [0.1]\n", "t.toml:4: grid.params.hcu.slip_dmp: params.hcu.slip_dmp: unknown parameter slip_dmp; the section's parameters: wheel_radius_m,"),
        ("name = \"t\"\nbase = \"constant-strength.toml\"\n[grid]\n\"params.hcu.slip_dump\" = [0.5]\n", "t.toml:4: grid.params.hcu.slip_dump: params.hcu.slip_dump: slip_dump (λ1) must not be above slip_max"),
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
    let text = "name = \"t\"\nbase = \"split-mu.toml\"\n[grid]\n\"params.hcu.rear_split_max_mpa\" = [1, 100]\n\"params.vcu.mass_kg\" = [1800]\n";
    let s = Sweep::parse(text, "t.toml", base).expect("ECU sections are sweep axes");
    assert_eq!(s.len(), 2);
    let p = s.scenario(1).expect("point").ecu_params().expect("a car");
    assert_eq!(p.hcu.split.rear_split_max_mpa, 100.0);
    assert!(p.vcu_mass_given, "a swept mass is the VCU's, not the car's");
    let rows: Vec<_> = (0..s.len()).map(|i| run_point(&s, i)).collect();
    assert!(rows
        .iter()
        .all(|r| r.result.as_ref().is_ok_and(|x| x.stopped)));
}
