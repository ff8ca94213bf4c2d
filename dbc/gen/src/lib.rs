//! The code generator behind the `dbc` crate.
//!
//! The DBC files are the one source of truth for IDs, layouts, scales, cycle
//! times and transmitters. [`generate`] parses them with `can-dbc`
//! (`load`), checks the rules the project holds them to (one transmitter per
//! message, E2E layout, unique IDs, ...), and writes one Rust file (`emit`):
//! one module per network with a typed struct per message, an enum per value
//! table, range constants, and a static metadata table.
//!
//! A rule broken in a DBC is an error naming the file, the message and the signal.

mod emit;
mod load;
mod model;
mod names;

use std::path::{Path, PathBuf};

/// The generated code for the DBC files `files`, or the first broken rule
/// (`FILE: message ...`).
pub fn generate(files: &[PathBuf]) -> Result<String, String> {
    let mut networks = Vec::new();
    for f in files {
        networks.push(load::load_network(f).map_err(|e| format!("{}: {e}", f.display()))?);
    }
    load::check_across(&networks)?;
    emit::generate(&networks).map_err(|e| format!("writing the code: {e}"))
}

/// The generated code for DBC texts given as (file name, text): what [`generate`]
/// does after reading the files.
pub fn generate_texts(texts: &[(&str, &str)]) -> Result<String, String> {
    let mut networks = Vec::new();
    for (name, text) in texts {
        networks.push(load::load_text(name, text).map_err(|e| format!("{name}: {e}"))?);
    }
    load::check_across(&networks)?;
    emit::generate(&networks).map_err(|e| format!("writing the code: {e}"))
}

/// The DBC files of a folder, in name order.
pub fn dbc_files(dir: &Path) -> std::io::Result<Vec<PathBuf>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "dbc"))
        .collect();
    files.sort();
    Ok(files)
}
