//! The generator on small DBC texts: what it writes for a valid network, and the
//! error (naming the message and the signal) for each rule a DBC can break.

/// A one-message network: an E2E-protected command with a physical, a signed and
/// an enum signal.
fn net(extra_signal: &str, extra_tail: &str) -> String {
    format!(
        r#"VERSION ""

NS_ :
	CM_
	BA_DEF_
	BA_
	VAL_
	BA_DEF_DEF_

BS_:

BU_: ECU ACT

BO_ 16 ECU_Cmd: 8 ECU
 SG_ CRC : 0|8@1+ (1,0) [0|255] "" ACT
 SG_ Counter : 8|4@1+ (1,0) [0|14] "" ACT
 SG_ Enable : 12|1@1+ (1,0) [0|1] "" ACT
 SG_ ForceTgt : 16|16@1+ (0.5,0) [0|20000] "N" ACT
 SG_ Offset : 32|8@1- (1,0) [-100|100] "mm" ACT
{extra_signal}

CM_ "Test network.";
CM_ BU_ ECU "The controller.";
CM_ BU_ ACT "The actuator.";
CM_ BO_ 16 "A command.";
CM_ SG_ 16 CRC "E2E CRC.";
CM_ SG_ 16 Counter "E2E counter.";
CM_ SG_ 16 Enable "On or off.";
CM_ SG_ 16 ForceTgt "A force.";
CM_ SG_ 16 Offset "A signed offset.";
CM_ SG_ 16 Extra "The signal a test adds.";
BA_DEF_  "DBName" STRING ;
BA_DEF_  "Baudrate" INT 1000 1000000;
BA_DEF_  "EhbDefaultInterface" STRING ;
BA_DEF_ BO_  "GenMsgCycleTime" INT 0 65535;
BA_DEF_ BO_  "E2E_Profile" ENUM  "None","P11";
BA_DEF_ BO_  "E2E_DataID" INT 0 65535;
BA_DEF_ BO_  "E2E_MaxDeltaCounter" INT 1 14;
BA_DEF_ BO_  "EhbJitterP99MaxUs" INT 1 1000000;
BA_DEF_ SG_  "GenSigStartValue" INT 0 2147483647;
BA_DEF_DEF_  "DBName" "";
BA_DEF_DEF_  "Baudrate" 500000;
BA_DEF_DEF_  "EhbDefaultInterface" "vcan0";
BA_DEF_DEF_  "GenMsgCycleTime" 0;
BA_DEF_DEF_  "E2E_Profile" "None";
BA_DEF_DEF_  "E2E_DataID" 0;
BA_DEF_DEF_  "E2E_MaxDeltaCounter" 2;
BA_DEF_DEF_  "EhbJitterP99MaxUs" 2000;
BA_DEF_DEF_  "GenSigStartValue" 0;
BA_ "DBName" "test";
BA_ "GenMsgCycleTime" BO_ 16 10;
BA_ "E2E_Profile" BO_ 16 1;
BA_ "E2E_DataID" BO_ 16 7;
BA_ "GenSigStartValue" SG_ 16 ForceTgt 40;
VAL_ 16 Enable 0 "Disabled" 1 "Enabled" ;
{extra_tail}
"#
    )
}

fn generate(text: &str) -> Result<String, String> {
    dbcgen::generate_texts(&[("test.dbc", text)])
}

#[test]
fn a_valid_network_becomes_typed_code() {
    let code = generate(&net("", "")).expect("valid");
    for want in [
        // A module per network and per message, the struct with unit-named fields.
        "pub mod test {",
        "pub mod ecu_cmd {",
        "pub struct EcuCmd {",
        "pub force_tgt_n: f64,",
        "pub offset_mm: f64,",
        "pub enable: Enable,",
        // The value table as an enum, the range as constants.
        "Disabled = 0,",
        "pub const FORCE_TGT_N_MAX: f64 = 20000.0;",
        "pub const OFFSET_MM_MIN: f64 = -100.0;",
        // E2E from the attributes, the start value from GenSigStartValue (40 · 0.5 N).
        "e2e: Some(E2eConfig { data_id: 7, max_delta_counter: 2 })",
        "force_tgt_n: 40_f64 * 0.5 + 0.0,",
        "cycle_time_ms: 10,",
        // The signed signal is sign-extended on decode.
        "as i64) << 56) >> 56;",
    ] {
        assert!(code.contains(want), "missing {want:?}");
    }
    // The E2E signals are not fields.
    assert!(!code.contains("pub crc:") && !code.contains("pub counter:"));
}

#[test]
fn each_broken_rule_is_named() {
    for (signal, tail, want) in [
        (
            " SG_ Extra : 20|8@1+ (1,0) [0|255] \"\" ACT",
            "",
            "message ECU_Cmd signal Extra: overlaps another signal",
        ),
        (
            " SG_ Extra : 60|8@1+ (1,0) [0|255] \"\" ACT",
            "",
            "message ECU_Cmd signal Extra: does not fit in 8 bytes",
        ),
        (
            " SG_ Extra : 40|8@1+ (0,0) [0|255] \"\" ACT",
            "",
            "message ECU_Cmd signal Extra: factor must be finite and non-zero",
        ),
        (
            " SG_ Extra : 40|8@1+ (1,0) [0|1000] \"\" ACT",
            "",
            "message ECU_Cmd signal Extra: [min|max] does not fit the raw bit range",
        ),
        (
            " SG_ Extra : 40|1@1+ (1,0) [0|1] \"\" ACT",
            "",
            "message ECU_Cmd signal Extra: a one-bit signal needs a VAL_ table",
        ),
        (
            " SG_ Extra : 40|8@1+ (1,0) [0|255] \"\" NOBODY",
            "",
            "message ECU_Cmd signal Extra: receiver NOBODY is not in BU_",
        ),
        (
            " SG_ Extra : 40|8@1+ (1,0) [0|255] \"furlong\" ACT",
            "",
            "message ECU_Cmd signal Extra",
        ),
        (
            "",
            "BA_ \"GenSigStartValue\" SG_ 16 Offset 200;",
            "message ECU_Cmd signal Offset: GenSigStartValue lies outside [min|max]",
        ),
        (
            "",
            "BA_ \"EhbJitterP99MaxUs\" BO_ 16 0;",
            "message ECU_Cmd: every message states its p99 jitter bound",
        ),
        (
            " SG_ Extra : 40|2@1+ (1,0) [0|3] \"\" ACT",
            "VAL_ 16 Extra 0 \"Off\" 1 \"On\" ;\nBA_ \"GenSigStartValue\" SG_ 16 Extra 2;",
            "message ECU_Cmd signal Extra: GenSigStartValue 2 has no VAL_ entry",
        ),
    ] {
        let e = generate(&net(signal, tail)).expect_err(want);
        assert!(e.starts_with("test.dbc: "), "{e}");
        assert!(e.contains(want), "got: {e}\nwant: {want}");
    }
}

#[test]
fn a_signal_past_a_short_dlc_is_refused() {
    let text = net(" SG_ Extra : 48|8@1+ (1,0) [0|255] \"\" ACT", "")
        .replace("BO_ 16 ECU_Cmd: 8 ECU", "BO_ 16 ECU_Cmd: 6 ECU");
    let e = generate(&text).expect_err("outside the DLC");
    assert!(
        e.contains("message ECU_Cmd signal Extra: lies outside the DLC"),
        "{e}"
    );
}

#[test]
fn networks_are_checked_against_each_other() {
    let a = net("", "");
    let b = a.replace("BA_ \"DBName\" \"test\";", "BA_ \"DBName\" \"other\";");
    let e = dbcgen::generate_texts(&[("a.dbc", &a), ("b.dbc", &b)]).expect_err("one interface");
    assert_eq!(e, "b.dbc and a.dbc both default to interface vcan0");
    let b = b.replace(
        "\"EhbDefaultInterface\" \"vcan0\"",
        "\"EhbDefaultInterface\" \"vcan1\"",
    );
    let e = dbcgen::generate_texts(&[("a.dbc", &a), ("b.dbc", &b)]).expect_err("one data ID");
    assert_eq!(e, "ECU_Cmd: E2E_DataID 7 already used by ECU_Cmd");
    let b = b.replace(
        "BA_ \"E2E_DataID\" BO_ 16 7;",
        "BA_ \"E2E_DataID\" BO_ 16 8;",
    );
    let e = dbcgen::generate_texts(&[("a.dbc", &a), ("b.dbc", &b)]).expect_err("one name");
    assert_eq!(e, "message name ECU_Cmd used in b.dbc and a.dbc");
}

#[test]
fn a_network_without_a_name_is_refused() {
    let text = net("", "").replace("BA_ \"DBName\" \"test\";", "");
    assert_eq!(
        generate(&text).expect_err("no DBName"),
        "test.dbc: no DBName attribute"
    );
}

/// Four per-wheel signals and two flags sharing a `VAL_TABLE_`.
fn wheels_net() -> String {
    net(
        " SG_ PressureFL : 40|6@1+ (0.5,0) [0|20] \"MPa\" ACT\n SG_ PressureFR : 46|6@1+ (0.5,0) [0|20] \"MPa\" ACT\n SG_ PressureRL : 52|6@1+ (0.5,0) [0|20] \"MPa\" ACT\n SG_ PressureRR : 58|6@1+ (0.5,0) [0|20] \"MPa\" ACT\n SG_ Other : 13|1@1+ (1,0) [0|1] \"\" ACT",
        "VAL_ 16 Other 0 \"Disabled\" 1 \"Enabled\" ;\nCM_ SG_ 16 PressureFL \"p\";\nCM_ SG_ 16 PressureFR \"p\";\nCM_ SG_ 16 PressureRL \"p\";\nCM_ SG_ 16 PressureRR \"p\";\nCM_ SG_ 16 Other \"o\";",
    )
    .replace("BU_: ECU ACT\n", "BU_: ECU ACT\n\nVAL_TABLE_ Enablement 0 \"Disabled\" 1 \"Enabled\" ;\n")
}

#[test]
fn shared_tables_flags_wheels_and_saturation() {
    let code = generate(&wheels_net()).expect("valid");
    for want in [
        // One enum for the table, re-exported under each signal's name.
        "pub mod values {",
        "pub enum Enablement {",
        "pub use crate::values::Enablement as Enable;",
        "pub use crate::values::Enablement as Other;",
        // A 0/1 table is a flag.
        "pub const fn from_bool(set: bool) -> Self { if set { Self::Enabled } else { Self::Disabled } }",
        // The four wheels as one value, both ways.
        "pub const fn pressure_per_wheel_mpa(&self) -> Wheels<f64> { [self.pressure_fl_mpa, self.pressure_fr_mpa, self.pressure_rl_mpa, self.pressure_rr_mpa] }",
        "pub fn set_pressure_per_wheel_mpa(&mut self, w: Wheels<f64>)",
        // Saturation to the DBC's ranges.
        "force_tgt_n: self.force_tgt_n.clamp(FORCE_TGT_N_MIN, FORCE_TGT_N_MAX),",
    ] {
        assert!(code.contains(want), "missing {want:?}");
    }
    assert_eq!(code.matches("pub enum Enablement").count(), 1);
}

#[test]
fn value_tables_are_checked() {
    let text = wheels_net().replace("VAL_TABLE_ Enablement", "VAL_TABLE_ enablement");
    assert!(generate(&text)
        .expect_err("lower case")
        .contains("VAL_TABLE_ enablement: name it in CamelCase"));
    let a = wheels_net();
    let b = a
        .replace("BA_ \"DBName\" \"test\";", "BA_ \"DBName\" \"other\";")
        .replace(
            "\"EhbDefaultInterface\" \"vcan0\"",
            "\"EhbDefaultInterface\" \"vcan1\"",
        )
        .replace(
            "BA_ \"E2E_DataID\" BO_ 16 7;",
            "BA_ \"E2E_DataID\" BO_ 16 8;",
        )
        .replace("ECU_Cmd", "ECU_Cmd2")
        .replace(
            "VAL_TABLE_ Enablement 0 \"Disabled\" 1 \"Enabled\"",
            "VAL_TABLE_ Enablement 0 \"Off\" 1 \"On\"",
        );
    let e = dbcgen::generate_texts(&[("a.dbc", &a), ("b.dbc", &b)]).expect_err("two meanings");
    assert_eq!(e, "VAL_TABLE_ Enablement differs between a.dbc and b.dbc");
}
