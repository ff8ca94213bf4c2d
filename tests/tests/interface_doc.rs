//! docs/interface.md's generated part is what `dbc::doc` renders from the DBCs today, so
//! the contract a third party implements cannot drift from the DBCs.
//!
//!     cargo test -p system-tests --test interface_doc
//!     EHB_BLESS=1 cargo test -p system-tests --test interface_doc    # rewrite it

const BEGIN: &str = "<!-- BEGIN generated from dbc/*.dbc by dbc::doc (EHB_BLESS=1 cargo test -p system-tests --test interface_doc rewrites it) -->\n";
const END: &str = "<!-- END generated -->\n";

#[test]
fn the_interface_document_is_the_dbcs() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/interface.md");
    let text = std::fs::read_to_string(&path).expect("docs/interface.md");
    let (head, rest) = text.split_once(BEGIN).expect("the BEGIN marker");
    let (_, tail) = rest.split_once(END).expect("the END marker");
    let want = dbc::doc::interface_tables(runtime::health::TIMEOUT_PERIODS);
    let doc = format!("{head}{BEGIN}{want}{END}{tail}");
    if std::env::var_os("EHB_BLESS").is_some() {
        std::fs::write(&path, &doc).expect("write docs/interface.md");
        return;
    }
    assert!(
        doc == text,
        "docs/interface.md is not the DBCs: EHB_BLESS=1 cargo test -p system-tests --test interface_doc"
    );
}
