//! `plant faults`: the fault table.

use crate::*;

/// `f` over `items` on `jobs` threads, results in order.
pub(crate) fn par_map<T: Sync, R: Send>(
    items: &[T],
    jobs: usize,
    f: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let out: std::sync::Mutex<Vec<Option<R>>> =
        std::sync::Mutex::new((0..items.len()).map(|_| None).collect());
    std::thread::scope(|sc| {
        for _ in 0..jobs.clamp(1, items.len().max(1)) {
            sc.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= items.len() {
                    break;
                }
                let r = f(&items[i]);
                if let Ok(mut g) = out.lock() {
                    g[i] = Some(r);
                }
            });
        }
    });
    out.into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect()
}

pub(crate) fn run_fault_table(paths: Vec<std::path::PathBuf>, jobs: Option<usize>) -> ExitCode {
    let paths = if paths.is_empty() {
        rig::scenario::PAPER_SCENARIOS
            .iter()
            .map(|n| std::path::PathBuf::from(format!("scenarios/{n}.toml")))
            .collect()
    } else {
        paths
    };
    let mut scenarios = Vec::new();
    for p in &paths {
        match load_scenario(p) {
            Ok(s) if matches!(s.kind, rig::scenario::Kind::Vehicle { .. }) => scenarios.push(s),
            Ok(_) => {
                eprintln!(
                    "error: {} is a bench scenario: the fault table needs the car",
                    p.display()
                );
                return ExitCode::from(2);
            }
            Err(code) => return code,
        }
    }
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
        .max(1);
    let t0 = std::time::Instant::now();
    let refs = par_map(&scenarios, jobs, rig::faults::references);
    let cases = rig::faults::cases();
    let work: Vec<(usize, usize)> = (0..scenarios.len())
        .flat_map(|s| (0..cases.len()).map(move |c| (s, c)))
        .collect();
    let rows: Result<Vec<_>, String> = par_map(&work, jobs, |&(si, ci)| {
        rig::faults::judge(&scenarios[si], &cases[ci], refs[si].clone()?)
    })
    .into_iter()
    .collect();
    match rows {
        Ok(rows) => {
            say_raw(&rig::faults::render(&rows));
            tracing::info!(
                runs = rows.len(),
                wall_s = format!("{:.2}", t0.elapsed().as_secs_f64()),
                "fault table done"
            );
            if rows.iter().all(|r| r.pass) {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            }
        }
        Err(e) => {
            eprintln!("error: a run failed: {e}");
            ExitCode::from(1)
        }
    }
}
