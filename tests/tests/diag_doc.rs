//! docs/diagnostics.md's generated part is what the ECUs answer from: each ECU's
//! addresses (the DBC), live data and calibration identifiers and DTCs
//! (`runtime::ecu::diagnostics_tables`), so a tester's documentation cannot drift.
//!
//!     cargo test -p system-tests --test diag_doc
//!     EHB_BLESS=1 cargo test -p system-tests --test diag_doc    # rewrite it

const BEGIN: &str = "<!-- BEGIN generated from the ECUs by runtime::ecu::diagnostics_tables (EHB_BLESS=1 cargo test -p system-tests --test diag_doc rewrites it) -->\n";
const END: &str = "<!-- END generated -->\n";

#[test]
fn the_diagnostics_document_is_what_the_ecus_answer() {
    use runtime::ecu::diagnostics_tables;
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/diagnostics.md");
    let text = std::fs::read_to_string(&path).expect("docs/diagnostics.md");
    let (head, rest) = text.split_once(BEGIN).expect("the BEGIN marker");
    let (_, tail) = rest.split_once(END).expect("the END marker");
    let want = [
        diagnostics_tables::<vcu::VcuApp>(),
        diagnostics_tables::<hcu::HcuApp>(),
        diagnostics_tables::<mcu::McuApp>(),
    ]
    .concat();
    let doc = format!("{head}{BEGIN}{want}{END}{tail}");
    if std::env::var_os("EHB_BLESS").is_some() {
        std::fs::write(&path, &doc).expect("write docs/diagnostics.md");
        return;
    }
    assert!(
        doc == text,
        "docs/diagnostics.md is not what the ECUs answer: EHB_BLESS=1 cargo test -p system-tests --test diag_doc"
    );
}
