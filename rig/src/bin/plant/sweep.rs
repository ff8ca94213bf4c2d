//! `plant sweep`: a grid of scenario variants on all cores.

use crate::*;

/// Run every point of a sweep on `jobs` threads; `progress(done, total)` after each run.
pub(crate) fn run_parallel(
    sweep: &rig::sweep::Sweep,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Vec<rig::sweep::Row> {
    use std::sync::atomic::{AtomicUsize, Ordering};
    use std::sync::Mutex;
    let n = sweep.len();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let rows: Mutex<Vec<Option<rig::sweep::Row>>> = Mutex::new(vec![None; n]);
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, n.max(1)) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                if i >= n {
                    break;
                }
                let row = rig::sweep::run_point(sweep, i);
                if let Ok(mut v) = rows.lock() {
                    v[i] = Some(row);
                }
                progress(done.fetch_add(1, Ordering::Relaxed) + 1, n);
            });
        }
    });
    rows.into_inner()
        .unwrap_or_default()
        .into_iter()
        .flatten()
        .collect()
}

pub(crate) fn run_sweep(
    path: &std::path::Path,
    out: Option<std::path::PathBuf>,
    jobs: Option<usize>,
) -> ExitCode {
    use std::io::IsTerminal as _;
    let name = path.display().to_string();
    let text = match canio::read_file(path) {
        Ok(t) => t,
        Err(e) => {
            eprintln!("error: cannot read the sweep {name}: {e}");
            return ExitCode::from(2);
        }
    };
    let dir = path
        .parent()
        .map(std::path::Path::to_path_buf)
        .unwrap_or_default();
    let load = |base: &str| {
        let p = dir.join(base);
        canio::read_file(&p)
            .map(|t| (p.display().to_string(), t))
            .map_err(|e| format!("cannot read {}: {e}", p.display()))
    };
    let sweep = match rig::sweep::Sweep::parse(&text, &name, load) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(2);
        }
    };
    let jobs = jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
        .max(1);
    let out = out.unwrap_or_else(|| default_out(&sweep.name));
    if let Err(code) = check_out(&out) {
        return code;
    }
    let tty = std::io::stderr().is_terminal();
    let t0 = std::time::Instant::now();
    let progress = |done: usize, total: usize| {
        if tty {
            let w = 30;
            let filled = done * w / total.max(1);
            eprint!(
                "\r[{}{}] {done}/{total}",
                "#".repeat(filled),
                " ".repeat(w - filled)
            );
            if done == total {
                eprintln!();
            }
        } else if done == total || done.is_multiple_of((total / 10).max(1)) {
            eprintln!("{done}/{total} runs");
        }
    };
    let rows = run_parallel(&sweep, jobs, &progress);
    let wall = t0.elapsed().as_secs_f64();
    let failed = rows.iter().filter(|r| r.result.is_err()).count();
    say!(
        "{} runs on {jobs} threads in {wall:.2} s ({:.1} runs/s), {failed} failed",
        rows.len(),
        rows.len() as f64 / wall.max(1e-9)
    );
    let mut files: Vec<(String, Vec<u8>)> = vec![(
        "sweep.csv".into(),
        rig::sweep::csv(&sweep, &rows).into_bytes(),
    )];
    for (m, hm) in rig::sweep::heatmaps(&sweep, &rows) {
        files.push((
            format!("{m}.svg"),
            rig::plot::render_heatmap_svg(&hm).into_bytes(),
        ));
        if let Some(png) = rig::plot::render_heatmap_png(&hm) {
            files.push((format!("{m}.png"), png));
        }
    }
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("error: cannot create {}: {e}", out.display());
        return ExitCode::from(1);
    }
    for (n, bytes) in &files {
        if let Err(e) = std::fs::write(out.join(n), bytes) {
            eprintln!("error: cannot write {}: {e}", out.join(n).display());
            return ExitCode::from(1);
        }
    }
    say!(
        "wrote {} to {}",
        files
            .iter()
            .map(|(n, _)| n.as_str())
            .collect::<Vec<_>>()
            .join(", "),
        out.display()
    );
    ExitCode::SUCCESS
}
