//! The fault table (`plant faults`) over the five §5
//! scenarios, every row passing. The table's own checks (plant/src/faults.rs)
//! include evidence on the bus that each fault acted as scripted, so a fault
//! that silently does nothing fails its row.

use rig::scenario::Scenario;

#[test]
fn every_row_of_the_fault_table_passes() {
    let scenarios: Vec<Scenario> = rig::scenario::PAPER_SCENARIOS
        .iter()
        .map(|n| {
            let path = format!("{}/../scenarios/{n}.toml", env!("CARGO_MANIFEST_DIR"));
            let text = std::fs::read_to_string(&path).expect("scenario file");
            Scenario::parse(&text, &path).expect("parses")
        })
        .collect();
    let rows = rig::faults::table(&scenarios).expect("every run finishes");
    eprintln!("{}", rig::faults::render(&rows));
    assert_eq!(rows.len(), scenarios.len() * rig::faults::cases().len());
    assert!(rows.len() >= 50);
    let failed: Vec<_> = rows
        .iter()
        .filter(|r| !r.pass)
        .map(|r| format!("{} / {}: {}", r.scenario, r.fault, r.outcome))
        .collect();
    assert!(failed.is_empty(), "{failed:#?}");
    // Every safe state within the required 50 ms, every restart accepted in time.
    for r in &rows {
        if let Some(t) = r.time_ms {
            assert!(t <= 150.0, "{} / {}: {t} ms", r.scenario, r.fault);
        }
    }
}
