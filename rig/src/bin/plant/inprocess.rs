//! `plant run`: a scenario in one process, its bus log streamed.

use crate::*;

pub(crate) fn load_scenario(path: &std::path::Path) -> Result<rig::scenario::Scenario, ExitCode> {
    let name = path.display().to_string();
    let text = canio::read_file(path).map_err(|e| {
        eprintln!("error: cannot read the scenario {name}: {e}");
        ExitCode::from(2)
    })?;
    rig::scenario::Scenario::parse(&text, &name).map_err(|e| {
        eprintln!("error: {e}");
        ExitCode::from(2)
    })
}

/// What `plant run` writes besides the summaries.
#[derive(Clone, Copy, Debug)]
pub(crate) struct RunOptions {
    pub(crate) log_per_network: bool,
    pub(crate) figures: bool,
}

pub(crate) fn run_scenario(
    path: &std::path::Path,
    out: Option<std::path::PathBuf>,
    opts: RunOptions,
) -> ExitCode {
    let scenario = match load_scenario(path) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let out = out.unwrap_or_else(|| default_out(&scenario.name));
    if let Err(code) = check_out(&out) {
        return code;
    }
    let t0 = std::time::Instant::now();
    // A car's frames stream to the log as the run goes (a bench has no bus log).
    let (result, log) = if matches!(scenario.kind, rig::scenario::Kind::Vehicle { .. }) {
        let started =
            std::fs::create_dir_all(&out).and_then(|()| buslog::start(&out, opts.log_per_network));
        let (sink, log) = match started {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: cannot write the bus log in {}: {e}", out.display());
                return ExitCode::from(1);
            }
        };
        // The plant's samples go to a file in the output folder as the run goes (it has
        // no name: nothing is left of it), read back for the summary, CSV and figures.
        let spill = match spill::TraceFile::create(&out) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("error: cannot write the trace in {}: {e}", out.display());
                return ExitCode::from(1);
            }
        };
        (
            rig::scenario::run_streamed(&scenario, sink, Box::new(spill)),
            Some(log),
        )
    } else {
        (rig::scenario::run_full(&scenario), None)
    };
    let mut written = Vec::new();
    if let Some(log) = log {
        let files = log.files.clone();
        if let Err(e) = log.finish() {
            eprintln!("error: cannot write the bus log: {e}");
            return ExitCode::from(1);
        }
        written.extend(files);
    }
    let output = match result {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: the run failed: {e}");
            for f in &written {
                eprintln!("note: {} holds the frames up to the failure", f.display());
            }
            return ExitCode::from(1);
        }
    };
    tracing::info!(
        scenario = %scenario.name,
        wall_s = format!("{:.3}", t0.elapsed().as_secs_f64()),
        "in-process run done"
    );
    write_outputs(&scenario, &output, &out, written, opts.figures)
}
