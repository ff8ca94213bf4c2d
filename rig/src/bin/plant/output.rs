//! What a batch command writes: the results table on stdout, the files of a run, the figures
//! rendered on all cores.

use crate::*;

pub(crate) fn say_raw(s: &str) {
    use std::io::Write as _;
    let _ = std::io::stdout().write_all(s.as_bytes());
}

pub(crate) fn default_out(name: &str) -> std::path::PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    std::path::PathBuf::from("runs").join(format!("{name}-{secs}"))
}

/// Check before a run that `out` can take its files: the folder exists or can be made,
/// and a file can be written in it. A folder made only for the check is removed again,
/// so a run that fails later leaves nothing behind. One line and exit status 2 if not.
pub(crate) fn check_out(out: &std::path::Path) -> Result<(), ExitCode> {
    let fail = |e: std::io::Error| {
        eprintln!(
            "error: cannot write to the output folder {}: {e}",
            out.display()
        );
        ExitCode::from(2)
    };
    let existed = out.is_dir();
    std::fs::create_dir_all(out).map_err(fail)?;
    let probe = out.join(".ehb-write-check");
    let written = std::fs::write(&probe, b"");
    let _ = std::fs::remove_file(&probe);
    if !existed {
        let _ = std::fs::remove_dir(out);
    }
    written.map_err(fail)
}

/// Write the summaries, the time series and the figures to `out` (besides the files
/// `already` written there), and print the results table and what was written.
pub(crate) fn write_outputs(
    scenario: &rig::scenario::Scenario,
    output: &rig::scenario::Output,
    out: &std::path::Path,
    already: Vec<std::path::PathBuf>,
    figures: bool,
) -> ExitCode {
    let summary = &output.summary;
    say_raw(&rig::scenario::table(scenario, summary));
    let json = match rig::scenario::summary_json(summary) {
        Ok(j) => j,
        Err(e) => {
            eprintln!("error: cannot write the summary: {e}");
            return ExitCode::from(1);
        }
    };
    if let Err(e) = std::fs::create_dir_all(out) {
        eprintln!("error: cannot create {}: {e}", out.display());
        return ExitCode::from(1);
    }
    let mut names: Vec<String> = already
        .iter()
        .filter_map(|p| p.file_name().map(|n| n.to_string_lossy().into_owned()))
        .collect();
    if let Err(c) = write_csv(scenario, output, out) {
        return c;
    }
    names.push("timeseries.csv".into());
    let mut write = |name: &str, bytes: &[u8]| -> Result<(), ExitCode> {
        std::fs::write(out.join(name), bytes).map_err(|e| {
            eprintln!("error: cannot write {}: {e}", out.join(name).display());
            ExitCode::from(1)
        })?;
        names.push(name.to_string());
        Ok(())
    };
    let md = rig::scenario::summary_markdown(scenario, summary);
    if let Err(c) =
        write("summary.json", json.as_bytes()).and_then(|()| write("summary.md", md.as_bytes()))
    {
        return c;
    }
    if figures {
        let source = match &scenario.kind {
            rig::scenario::Kind::Vehicle { params, road, .. } => {
                Some(rig::report::Figures::new(output, params, road))
            }
            rig::scenario::Kind::Bench(_) => None,
        };
        let figs: Vec<Maker<'_>> = match &scenario.kind {
            rig::scenario::Kind::Vehicle { .. } => source
                .iter()
                .flat_map(|source| {
                    rig::report::FIGURES.iter().map(move |&stem| -> Maker<'_> {
                        (stem, Box::new(move || source.figure(stem)))
                    })
                })
                .collect(),
            rig::scenario::Kind::Bench(cfg) => rig::report::bench_figures(cfg, &output.bench)
                .into_iter()
                .map(|(stem, fig)| -> Maker<'_> { (stem, Box::new(move || Some(fig.clone()))) })
                .collect(),
        };
        for (stem, svg, png) in render_all(figs) {
            let Some(png) = png else {
                eprintln!("error: cannot render {stem}.png");
                return ExitCode::from(1);
            };
            if let Err(c) = write(&format!("{stem}.svg"), svg.as_bytes())
                .and_then(|()| write(&format!("{stem}.png"), &png))
            {
                return c;
            }
        }
    }
    if let Some(e) = output.spill.as_ref().and_then(|f| f.0.error()) {
        eprintln!(
            "error: {e}: the summary, timeseries.csv and figures in {} are incomplete",
            out.display()
        );
        return ExitCode::from(1);
    }
    say!("wrote {} to {}", names.join(", "), out.display());
    ExitCode::SUCCESS
}

/// `timeseries.csv`, streamed to its file (a car's from its samples, a bench's table).
fn write_csv(
    scenario: &rig::scenario::Scenario,
    output: &rig::scenario::Output,
    out: &std::path::Path,
) -> Result<(), ExitCode> {
    use std::io::Write as _;
    let csv = out.join("timeseries.csv");
    let streamed = std::fs::File::create(&csv).and_then(|f| {
        let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
        match &scenario.kind {
            rig::scenario::Kind::Vehicle { params, .. } => rig::scenario::write_timeseries(
                &mut w,
                output.samples(),
                output.ecu_samples(),
                params,
            )?,
            rig::scenario::Kind::Bench(cfg) => {
                w.write_all(rig::scenario::bench_csv(cfg, &output.bench).as_bytes())?
            }
        }
        w.flush()
    });
    streamed.map_err(|e| {
        eprintln!("error: cannot write {}: {e}", csv.display());
        ExitCode::from(1)
    })
}

/// A figure's stem and how to build it (none: it cannot be built).
pub(crate) type Maker<'a> = (
    &'static str,
    Box<dyn Fn() -> Option<rig::plot::Figure<'a>> + Sync + 'a>,
);

/// Build and render figures as SVG and PNG, spread over the machine's cores: each thread
/// builds a figure, renders it and drops it before the next, so the figures' curves are
/// never all in memory at once. A figure that cannot be built or drawn has no PNG.
pub(crate) fn render_all(figs: Vec<Maker<'_>>) -> Vec<(&'static str, String, Option<Vec<u8>>)> {
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done = std::sync::Mutex::new(Vec::with_capacity(figs.len()));
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(figs.len()) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some((stem, make)) = figs.get(i) else {
                    break;
                };
                let r = match make() {
                    Some(fig) => {
                        let (svg, png) = rig::plot::render_both(&fig);
                        (i, *stem, svg, png)
                    }
                    None => (i, *stem, String::new(), None),
                };
                if let Ok(mut d) = done.lock() {
                    d.push(r);
                }
            });
        }
    });
    let mut v = done.into_inner().unwrap_or_default();
    v.sort_by_key(|r| r.0);
    v.into_iter()
        .map(|(_, s, svg, png)| (s, svg, png))
        .collect()
}
