//! Parameter files: overrides, and clear errors naming file, line and field.

use plant::hydraulics::HydraulicParams;
use plant::params::apply_toml;
use runtime::toml_read::Doc;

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

fn scenario_with(extra: &str) -> Result<rig::scenario::Scenario, String> {
    let path = format!(
        "{}/../scenarios/constant-strength.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).expect("scenario file") + extra;
    rig::scenario::Scenario::parse(&text, "car.toml").map_err(|e| e.to_string())
}

#[test]
fn the_ecus_calibrations_come_from_the_scenario_file() {
    let s = scenario_with(
        "\n[params.vcu]\nz_e = 0.75\n\n[params.hcu]\nslip_dump = 0.1\npwm_hz = 60\n\n[params.mcu]\nfront_peak_power_w = 20000\n",
    )
    .expect("parses");
    let e = s.ecu_params().expect("a car");
    assert_eq!(e.vcu.z_e, 0.75);
    assert_eq!(e.hcu.abs.slip_dump, 0.1);
    assert_eq!(e.hcu.pressure.pwm_hz, 60.0);
    assert_eq!(e.mcu.front_peak_power_w, 20_000.0);
    assert_eq!(
        e.vcu.z_d,
        vcu::strategy::VcuParams::default().z_d,
        "the rest keep their defaults"
    );
    // The ECU binaries read the same tables from the same file (--params FILE).
    let path = format!(
        "{}/../scenarios/constant-strength.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(path).expect("scenario file")
        + "\n[params.vcu]\nz_e = 0.75\n\n[params.hcu]\nslip_dump = 0.1\npwm_hz = 60\n\n[params.mcu]\nfront_peak_power_w = 20000\n";
    let doc = Doc::parse(&text, "car.toml").expect("parses");
    assert_eq!(
        vcu::strategy::VcuParams::from_scenario(&doc).expect("vcu"),
        e.vcu
    );
    assert_eq!(hcu::HcuParams::from_scenario(&doc).expect("hcu"), e.hcu);
    assert_eq!(
        mcu::limits::McuParams::from_scenario(&doc).expect("mcu"),
        e.mcu
    );
}

#[test]
fn the_vcus_mass_and_the_hcus_wheel_radius_follow_the_car_unless_set() {
    let e = scenario_with("\n[params.body]\nmass_kg = 2400\n\n[params.wheel]\nradius_m = 0.33\n")
        .expect("parses")
        .ecu_params()
        .expect("a car");
    assert_eq!(e.vcu.mass_kg, 2400.0);
    assert_eq!(
        (e.hcu.geometry.wheel_radius_m, e.hcu.abs.wheel_radius_m),
        (0.33, 0.33)
    );
    let e = scenario_with("\n[params.body]\nmass_kg = 2400\n\n[params.vcu]\nmass_kg = 2000\n\n[params.hcu]\nwheel_radius_m = 0.35\n")
        .expect("parses")
        .ecu_params()
        .expect("a car");
    assert_eq!(
        e.vcu.mass_kg, 2000.0,
        "a VCU calibrated for another mass keeps it"
    );
    assert_eq!(e.hcu.abs.wheel_radius_m, 0.35);
    // The binaries follow the car the same way.
    let path = format!(
        "{}/../scenarios/constant-strength.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text =
        std::fs::read_to_string(path).expect("scenario file") + "\n[params.body]\nmass_kg = 2400\n";
    assert_eq!(
        vcu::strategy::VcuParams::from_scenario(&Doc::parse(&text, "car.toml").expect("parses"))
            .expect("vcu")
            .mass_kg,
        2400.0
    );
}

#[test]
fn ecu_parameter_errors_name_file_line_and_field() {
    // The appended tables start two lines after the scenario's text.
    let base_lines = std::fs::read_to_string(format!(
        "{}/../scenarios/constant-strength.toml",
        env!("CARGO_MANIFEST_DIR")
    ))
    .expect("scenario file")
    .lines()
    .count();
    let cases = [
        (
            "[params.vcu]\nmass_g = 2000\n",
            "params.vcu.mass_g: wrong unit: this parameter is mass_kg in kg",
        ),
        (
            "[params.vcu]\nmas_kg = 2000\n",
            "params.vcu.mas_kg: unknown parameter; did you mean mass_kg? The section's parameters: mass_kg, gravity_mps2,",
        ),
        (
            "[params.hcu]\nquite_wrong = 1\n",
            "params.hcu.quite_wrong: unknown parameter The section's parameters: wheel_radius_m,",
        ),
        (
            "[params.vcu]\nmass_kg = nan\n",
            "params.vcu.mass_kg: NaN is not a finite number",
        ),
        (
            "[params.vcu]\nmass_kg = -5\n",
            "params.vcu.mass_kg: -5 kg is outside (0, ∞) kg",
        ),
        (
            "[params.hcu]\nslip_dump = \"low\"\n",
            "params.hcu.slip_dump: expected a number, found the string \"low\"",
        ),
        (
            "[params.hcu]\npwm_hz = 500\n",
            "params.hcu.pwm_hz: 500 Hz is outside [10, 250] Hz",
        ),
        (
            "[params.mcu]\nfront_peak_torque_nm = 0\n",
            "params.mcu.front_peak_torque_nm: 0 N·m is outside (0, ∞) N·m",
        ),
    ];
    for (extra, want) in cases {
        let e = scenario_with(&format!("\n{extra}")).expect_err(extra);
        let want = format!("car.toml:{}: {want}", base_lines + 3);
        // The unknown parameter's list of the section's fields is held to its start.
        if want.ends_with(',') {
            assert!(e.starts_with(&want), "{extra:?}: {e}");
        } else {
            assert_eq!(e, want, "{extra:?}");
        }
    }
    // Checks across fields name the table, at its line.
    let e = scenario_with("\n[params.hcu]\nslip_dump = 0.3\n").expect_err("λ1 above λmax");
    let at = format!("car.toml:{}: params.hcu: slip_dump", base_lines + 2);
    assert!(e.starts_with(&at), "{e}");
    let e = scenario_with("\n[params.vcu]\nz_d = 0.8\n").expect_err("z_d above z_e");
    let at = format!(
        "car.toml:{}: params.vcu: z_d must be below z_e",
        base_lines + 2
    );
    assert!(e.starts_with(&at), "{e}");
}

#[test]
fn every_ecu_field_documents_unit_source_and_range() {
    use plant::params::Section;
    let v = vcu::strategy::VcuParams::default();
    let h = hcu::HcuParams::default();
    let m = mcu::limits::McuParams::default();
    let sections: [(&str, &dyn Section); 3] = [("vcu", &v), ("hcu", &h), ("mcu", &m)];
    for (name, s) in sections {
        assert!(!s.fields().is_empty());
        for f in s.fields() {
            assert!(
                !f.unit.is_empty() && !f.source.is_empty(),
                "{name}.{}",
                f.name
            );
            let d = s.field(f.name).expect("field");
            assert!(
                f.range.contains(d),
                "{name}.{} default {d} outside {}",
                f.name,
                f.range
            );
        }
    }
}
