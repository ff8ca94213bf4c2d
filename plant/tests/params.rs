//! Parameter files: overrides, and clear errors naming file, line and field.

use plant::hydraulics::HydraulicParams;
use plant::params::apply_toml;

fn load(text: &str) -> Result<HydraulicParams, String> {
    let mut p = HydraulicParams::paper();
    apply_toml(text, "test.toml", &mut p.sections()).map_err(|e| e.to_string())?;
    p.check()?;
    Ok(p)
}

#[test]
fn overrides_a_subset_and_keeps_the_rest() {
    let p = load("[pump]\nspeed_rpm = 3000\n\n[brakes]\npad_friction = 0.35\n").expect("loads");
    assert_eq!(p.pump.speed_rpm, 3000.0);
    assert_eq!(p.brakes.pad_friction, 0.35);
    assert_eq!(
        p.pump.displacement_ml_per_rev, 1.0,
        "untouched fields keep the paper's value"
    );
    assert_eq!(p.solenoid, HydraulicParams::paper().solenoid);
    assert_eq!(load("").expect("empty file"), HydraulicParams::paper());
}

#[test]
fn errors_name_file_line_and_field() {
    let cases = [
        ("[pump]\nspeed_rmp = 3000\n", "test.toml:2: pump.speed_rmp: unknown parameter"),
        ("[pump]\n\nspeed_rpm = -1\n", "test.toml:3: pump.speed_rpm: -1 r/min is outside (0, ∞) r/min"),
        ("[solenoid]\narmature_mass_g = 15\n", "test.toml:2: solenoid.armature_mass_g: wrong unit: this parameter is armature_mass_kg in kg"),
        ("[brakes]\npad_friction = 2.5\n", "test.toml:2: brakes.pad_friction: 2.5 1 is outside [0.05, 1] 1"),
        ("[fluid]\ndensity_kgm3 = nan\n", "test.toml:2: fluid.density_kgm3: NaN is not a finite number"),
        ("[fluid]\ndensity_kgm3 = \"heavy\"\n", "test.toml:2: fluid.density_kgm3: expected a number, found the string \"heavy\""),
        ("[fluids]\ndensity_kgm3 = 1000\n", "test.toml:1: fluids: unknown section"),
        ("[pump\nspeed_rpm = 1\n", "test.toml:1: "),
        ("[pump]\nspeed_rpm = 1e400\n", "test.toml:2: pump.speed_rpm: inf is not a finite number"),
        ("pump = 3\n", "test.toml:1: pump: must be a table of parameters"),
    ];
    for (text, want) in cases {
        let e = load(text).expect_err(text);
        assert!(e.starts_with(want), "{text:?}\n  got:  {e}\n  want: {want}");
    }
}

#[test]
fn all_or_nothing() {
    let mut p = HydraulicParams::paper();
    let text = "[pump]\nspeed_rpm = 3000\nvolumetric_efficiency = 1.5\n";
    let r = apply_toml(text, "x.toml", &mut p.sections());
    assert!(r.is_err());
    assert_eq!(
        p.pump.speed_rpm, 2500.0,
        "nothing applied when any line is wrong"
    );
}

#[test]
fn cross_field_checks() {
    let e =
        load("[inlet_valve]\nball_radius_m = 0.0003\n").expect_err("ball smaller than the seat");
    assert!(e.contains("ball_radius_m"), "{e}");
}

#[test]
fn every_field_documents_unit_source_and_range() {
    let mut p = HydraulicParams::paper();
    for (name, s) in p.sections() {
        for f in s.fields() {
            assert!(
                !f.unit.is_empty() && !f.source.is_empty(),
                "{name}.{}",
                f.name
            );
            let v = s.field(f.name).expect("field");
            assert!(
                f.range.contains(v),
                "{name}.{} default {v} outside {}",
                f.name,
                f.range
            );
        }
    }
}
