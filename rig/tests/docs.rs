//! The generated parts of docs/scenarios.md and docs/parameters.md are what the code
//! says today: the scenario file's key reference from its declared keys, the
//! `timeseries.csv` column reference from the columns' table, every `[params.SECTION]`
//! field from the sections themselves, so the documents cannot drift.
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

fn check(name: &str, parts: &[(&str, String)]) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../docs")
        .join(name);
    let text = std::fs::read_to_string(&path).expect("the document");
    let mut doc = text.clone();
    for (begin, want) in parts {
        doc = generated(&doc, begin, want);
    }
    if std::env::var_os("EHB_BLESS").is_some() {
        std::fs::write(&path, &doc).expect("write the document");
        return;
    }
    assert!(
        doc == text,
        "docs/{name}'s generated parts are not the code: EHB_BLESS=1 cargo test -p rig --test docs"
    );
}

#[test]
fn the_scenario_document_is_the_code() {
    check(
        "scenarios.md",
        &[
            (
                "<!-- BEGIN generated from rig::scenario::keys (EHB_BLESS=1 cargo test -p rig --test docs rewrites it) -->\n",
                rig::scenario::keys::reference_markdown(),
            ),
            (
                "<!-- BEGIN generated from rig::scenario::timeseries::COLUMNS (EHB_BLESS=1 cargo test -p rig --test docs rewrites it) -->\n",
                rig::scenario::timeseries::columns_markdown(),
            ),
        ],
    );
}

#[test]
fn the_parameter_document_is_the_code() {
    check(
        "parameters.md",
        &[(
            "<!-- BEGIN generated from rig::scenario::keys::parameters (EHB_BLESS=1 cargo test -p rig --test docs rewrites it) -->\n",
            rig::scenario::keys::parameters_markdown(),
        )],
    );
}
