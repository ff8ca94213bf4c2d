//! The generated parts of docs/scenarios.md are what the code says today: the
//! `timeseries.csv` column reference from the columns' table, so the two cannot drift.
//!
//!     cargo test -p rig --test docs
//!     EHB_BLESS=1 cargo test -p rig --test docs    # rewrite them

/// Replace the part between `begin` and the next END marker of `text` with `want`.
fn generated(text: &str, begin: &str, want: &str) -> String {
    const END: &str = "<!-- END generated -->\n";
    let (head, rest) = text
        .split_once(begin)
        .unwrap_or_else(|| panic!("the marker {begin}"));
    let (_, tail) = rest.split_once(END).expect("the END marker");
    format!("{head}{begin}{want}{END}{tail}")
}

#[test]
fn the_scenario_document_is_the_code() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../docs/scenarios.md");
    let text = std::fs::read_to_string(&path).expect("docs/scenarios.md");
    let doc = generated(
        &text,
        "<!-- BEGIN generated from rig::scenario::timeseries::COLUMNS (EHB_BLESS=1 cargo test -p rig --test docs rewrites it) -->\n",
        &rig::scenario::timeseries::columns_markdown(),
    );
    if std::env::var_os("EHB_BLESS").is_some() {
        std::fs::write(&path, &doc).expect("write docs/scenarios.md");
        return;
    }
    assert!(
        doc == text,
        "docs/scenarios.md's generated parts are not the code: EHB_BLESS=1 cargo test -p rig --test docs"
    );
}
