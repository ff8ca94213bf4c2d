//! The ECUs read a scenario's `[params]` with the plant's rules: the same sections, a
//! followed car value that is not physical refused, a cross-field error at its line.

use runtime::toml_read::Doc;

#[test]
fn the_ecus_know_every_section_the_plant_and_the_rig_know() {
    let mut all = plant::world::PlantParams::section_names();
    all.extend(rig::scenario::ECU_SECTIONS);
    assert_eq!(all, runtime::params::SCENARIO_SECTIONS);
}

fn vcu(text: &str) -> Result<vcu::strategy::VcuParams, String> {
    let doc = Doc::parse(text, "s.toml").map_err(|e| e.to_string())?;
    vcu::strategy::VcuParams::from_scenario(&doc).map_err(|e| e.to_string())
}

#[test]
fn an_unknown_section_is_refused_by_every_ecu() {
    let text = "name = \"x\"\n[params.vcux]\nmass_kg = 1500\n";
    assert_eq!(
        vcu(text).unwrap_err().split("; the sections are").next(),
        Some("s.toml:2: params.vcux: unknown section")
    );
    let doc = Doc::parse(text, "s.toml").expect("parses");
    assert!(hcu::HcuParams::from_scenario(&doc).is_err());
    assert!(mcu::limits::McuParams::from_scenario(&doc).is_err());
    // The plant's own sections and the ECUs' pass.
    assert!(vcu("[params.body]\nmass_kg = 1500\n[params.hcu]\n").is_ok());
}

#[test]
fn a_car_value_an_ecu_follows_must_be_physical() {
    for bad in ["0", "-1800", "nan"] {
        let e = vcu(&format!("\n[params.body]\nmass_kg = {bad}\n")).unwrap_err();
        assert!(
            e.starts_with("s.toml:3: params.body.mass_kg: must be a number above 0"),
            "{e}"
        );
    }
    assert_eq!(
        vcu("[params.body]\nmass_kg = 1500\n").expect("ok").mass_kg,
        1500.0
    );
}

#[test]
fn a_cross_field_error_names_the_sections_line() {
    let e = vcu("name = \"x\"\n\n[params.vcu]\nz_d = 0.7\nz_e = 0.6\n").unwrap_err();
    assert!(
        e.starts_with("s.toml:3: params.vcu: z_d must be below z_e"),
        "{e}"
    );
}
