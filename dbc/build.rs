//! Generates the typed codec from the DBC files in this folder (`dbcgen` does the
//! work: reading, the project's DBC rules, the code) into `$OUT_DIR/generated.rs`.
//! A rule broken in a DBC stops the build with a message naming the file, the
//! message and the signal.

use std::path::PathBuf;

fn main() {
    let dir =
        PathBuf::from(std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR"));
    let files = dbcgen::dbc_files(&dir).expect("read the dbc folder");
    println!("cargo:rerun-if-changed=build.rs");
    for f in &files {
        println!("cargo:rerun-if-changed={}", f.display());
    }
    let code = dbcgen::generate(&files).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        panic!("{e}");
    });
    let out =
        PathBuf::from(std::env::var("OUT_DIR").expect("cargo sets OUT_DIR")).join("generated.rs");
    std::fs::write(out, code).expect("write generated.rs");
}
