//! Every scenario in scenarios/ against its recorded result: the summary's numbers within
//! 1e-9 relative (libm's last bits may differ between CPUs), and with
//! `EHB_GOLDEN_EXACT=1` (a refactor on the machine that recorded them) the summary, the bus
//! log and the time series byte for byte (FNV-1a digests). A model change re-records
//! them, and the diff of rig/tests/golden/*.json shows what moved:
//!
//!     EHB_GOLDEN_EXACT=1 cargo test --release -p rig --test golden   # a refactor
//!     EHB_BLESS=1 cargo test --release -p rig --test golden          # re-record

mod common;

use rig::scenario::{Kind, Scenario};

/// FNV-1a, 64 bits: enough to tell two logs apart, and dependency-free.
fn fnv(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for &b in bytes {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    format!("{h:016x}")
}

fn record(path: &std::path::Path) -> String {
    let text = std::fs::read_to_string(path).expect("scenario");
    let s = Scenario::parse(&text, &path.display().to_string()).expect("parses");
    let log = runtime::candump::MemoryLog::new();
    let out = rig::scenario::run_logged(&s, Box::new(log.clone())).expect("runs");
    let series = match &s.kind {
        Kind::Vehicle { params, .. } => rig::scenario::timeseries_csv(&out.trace, &out.ecu, params),
        Kind::Bench(cfg) => rig::scenario::bench_csv(cfg, &out.bench),
    };
    let summary: serde_json::Value =
        serde_json::from_str(&rig::scenario::summary_json(&out.summary).expect("json"))
            .expect("json");
    let v = serde_json::json!({
        "summary": summary,
        "bus_log_fnv1a": fnv(&log.take()),
        "timeseries_fnv1a": fnv(series.as_bytes()),
    });
    serde_json::to_string_pretty(&v).expect("json") + "\n"
}

#[test]
fn every_scenario_gives_its_recorded_result() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let golden = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden");
    let bless = std::env::var_os("EHB_BLESS").is_some();
    let exact = std::env::var_os("EHB_GOLDEN_EXACT").is_some();
    let mut paths: Vec<_> = std::fs::read_dir(root.join("scenarios"))
        .expect("scenarios/")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    let mut moved = Vec::new();
    for p in &paths {
        let name = p.file_stem().expect("name").to_string_lossy().into_owned();
        let now = record(p);
        let file = golden.join(format!("{name}.json"));
        if bless {
            std::fs::create_dir_all(&golden).expect("dir");
            std::fs::write(&file, &now).expect("write");
            continue;
        }
        match std::fs::read_to_string(&file) {
            Ok(was) if was == now => {}
            Ok(_) if exact => moved.push(format!("{name}: differs from {}", file.display())),
            Ok(was) => {
                let (a, b): (serde_json::Value, serde_json::Value) = (
                    serde_json::from_str(&was).expect("json"),
                    serde_json::from_str(&now).expect("json"),
                );
                if let Err(e) = common::same_json(&a["summary"], &b["summary"], &name, "the record")
                {
                    moved.push(e);
                }
            }
            Err(_) => moved.push(format!("{name}: no {}", file.display())),
        }
    }
    assert!(
        moved.is_empty(),
        "{moved:#?}\nif the change is meant, re-record: EHB_BLESS=1 cargo test --release -p rig --test golden"
    );
}
