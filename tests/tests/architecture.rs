//! Architecture invariants, checked on the source (ARCHITECTURE.md lists them).

use std::path::{Path, PathBuf};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(rd) = std::fs::read_dir(dir) else {
        return out;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out
}

/// Node and runtime libraries do no IO and read no clock: sockets, threads and
/// the wall clock live only in the thin binaries (`src/main.rs`, `src/bin/`) and in `canio`.
#[test]
fn node_libraries_are_sans_io() {
    let forbidden = [
        "canio",
        "socketcan",
        "tokio",
        "Instant::now",
        "SystemTime",
        "std::thread",
        "std::net",
        "std::fs",
        "std::process",
    ];
    for krate in ["vcu", "hcu", "mcu", "plant", "rig", "runtime", "dbc"] {
        for f in rust_files(&root().join(krate).join("src")) {
            if f.file_name().is_some_and(|n| n == "main.rs")
                || f.components().any(|c| c.as_os_str() == "bin")
            {
                continue;
            }
            let text = std::fs::read_to_string(&f).expect("read");
            for word in forbidden {
                for (i, line) in text.lines().enumerate() {
                    let code = line.split("//").next().unwrap_or("");
                    assert!(
                        !code.contains(word),
                        "{}:{}: `{word}` in a sans-IO library",
                        f.display(),
                        i + 1
                    );
                }
            }
        }
    }
}

/// The physics depends on no ECU (and on nothing that runs one): `plant` meets the VCU,
/// HCU and MCU only as frames of the DBCs.
#[test]
fn the_physics_depends_on_no_ecu() {
    let text = std::fs::read_to_string(root().join("plant/Cargo.toml")).expect("plant/Cargo.toml");
    let deps: Vec<&str> = text
        .split("[dependencies]")
        .nth(1)
        .expect("a [dependencies] table")
        .split("\n[")
        .next()
        .unwrap_or("")
        .lines()
        .filter_map(|l| l.split(['.', ' ', '=']).next())
        .filter(|n| !n.is_empty() && !n.starts_with('#'))
        .collect();
    for ecu in ["vcu", "hcu", "mcu", "canio", "rig"] {
        assert!(!deps.contains(&ecu), "plant depends on {ecu}: {deps:?}");
    }
    assert!(
        deps.contains(&"dbc") && deps.contains(&"runtime"),
        "{deps:?}"
    );
}

/// No import circle between a library's top-level modules: each file's `crate::MODULE`
/// references, by the top-level module the file belongs to, form a graph without cycles.
#[test]
fn no_module_imports_itself_back() {
    for krate in ["plant", "rig", "hcu", "vcu", "mcu", "runtime", "canio"] {
        let src = root().join(krate).join("src");
        let mut edges: std::collections::BTreeMap<String, std::collections::BTreeSet<String>> =
            Default::default();
        for f in rust_files(&src) {
            let rel = f.strip_prefix(&src).expect("in src");
            if rel.components().any(|c| c.as_os_str() == "bin") {
                continue;
            }
            let first = rel.components().next().expect("a file");
            let module = first
                .as_os_str()
                .to_string_lossy()
                .trim_end_matches(".rs")
                .to_string();
            if module == "lib" || module == "main" {
                continue;
            }
            let text = std::fs::read_to_string(&f).expect("read");
            for line in text.lines() {
                let code = line.split("//").next().unwrap_or("");
                for part in code.split("crate::").skip(1) {
                    let name: String = part
                        .chars()
                        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_')
                        .collect();
                    if !name.is_empty()
                        && name != module
                        && name.chars().next().is_some_and(|c| c.is_ascii_lowercase())
                        && (src.join(format!("{name}.rs")).exists() || src.join(&name).is_dir())
                    {
                        edges.entry(module.clone()).or_default().insert(name);
                    }
                }
            }
        }
        // Depth-first search for a back edge.
        fn visit(
            n: &str,
            edges: &std::collections::BTreeMap<String, std::collections::BTreeSet<String>>,
            path: &mut Vec<String>,
            done: &mut std::collections::BTreeSet<String>,
        ) -> Option<Vec<String>> {
            if let Some(i) = path.iter().position(|p| p == n) {
                let mut cycle = path[i..].to_vec();
                cycle.push(n.to_string());
                return Some(cycle);
            }
            if done.contains(n) {
                return None;
            }
            path.push(n.to_string());
            for m in edges.get(n).into_iter().flatten() {
                if let Some(c) = visit(m, edges, path, done) {
                    return Some(c);
                }
            }
            path.pop();
            done.insert(n.to_string());
            None
        }
        let mut done = Default::default();
        for n in edges.keys() {
            if let Some(c) = visit(n, &edges, &mut Vec::new(), &mut done) {
                panic!("{krate}: modules import each other: {}", c.join(" -> "));
            }
        }
    }
}

/// No CAN ID is typed by hand outside the DBC crate: every frame is built from
/// the generated code (tests may forge frames on purpose).
#[test]
fn no_hand_written_can_ids() {
    for krate in ["vcu", "hcu", "mcu", "plant", "rig", "runtime", "canio"] {
        for f in rust_files(&root().join(krate).join("src")) {
            // The candump parser builds IDs from the log text it reads, and the raw socket
            // from the kernel's frames it receives: not by hand.
            if f.ends_with("runtime/src/candump.rs") || f.ends_with("canio/src/raw.rs") {
                continue;
            }
            let text = std::fs::read_to_string(&f).expect("read");
            let body = text.split("#[cfg(test)]").next().unwrap_or("");
            for (i, line) in body.lines().enumerate() {
                let code = line.split("//").next().unwrap_or("");
                assert!(
                    !code.contains("StandardId::new(") && !code.contains("ExtendedId::new("),
                    "{}:{}: CAN ID built by hand",
                    f.display(),
                    i + 1
                );
            }
        }
    }
}
