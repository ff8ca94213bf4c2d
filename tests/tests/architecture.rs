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
    for krate in ["vcu", "hcu", "mcu", "plant", "runtime", "dbc"] {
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

/// No CAN ID is typed by hand outside the DBC crate: every frame is built from
/// the generated code (tests may forge frames on purpose).
#[test]
fn no_hand_written_can_ids() {
    for krate in ["vcu", "hcu", "mcu", "plant", "runtime", "canio"] {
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
