//! `plant replay`: a recorded bus into one emulated ECU, its answer compared with the log.

use std::process::ExitCode;

use super::{check_out, load_scenario};

/// What `plant replay` was given.
pub(crate) struct ReplayArgs {
    pub(crate) log: std::path::PathBuf,
    pub(crate) ecu: dbc::NodeId,
    pub(crate) scenario: Option<std::path::PathBuf>,
    pub(crate) out: Option<std::path::PathBuf>,
    pub(crate) map: Vec<(String, dbc::Network)>,
    pub(crate) tolerances: Option<std::path::PathBuf>,
    pub(crate) timing_us: u64,
}

fn usage(what: String) -> ExitCode {
    eprintln!("error: {what}");
    ExitCode::from(2)
}

pub(crate) fn run_replay(a: ReplayArgs) -> ExitCode {
    let name = a.log.display().to_string();
    let text = match canio::read_file(&a.log) {
        Ok(t) => t,
        Err(e) => return usage(format!("cannot read the log {name}: {e}")),
    };
    let log = match rig::replay::load(&text, &rig::replay::interface_map(&a.map)) {
        Ok(l) => l,
        Err(e) => return usage(format!("{name}: {e}")),
    };
    let params = match &a.scenario {
        None => rig::scenario::EcuParams::default(),
        Some(p) => match load_scenario(p) {
            Ok(s) => match s.kind {
                rig::scenario::Kind::Vehicle { ecus, params, .. } => ecus.for_car(&params),
                rig::scenario::Kind::Bench(_) => {
                    return usage(format!(
                        "{}: a bench scenario has no ECU calibration to replay with",
                        p.display()
                    ))
                }
            },
            Err(code) => return code,
        },
    };
    let tolerances = match &a.tolerances {
        None => rig::replay::Tolerances::new(),
        Some(p) => {
            let n = p.display().to_string();
            match canio::read_file(p)
                .map_err(|e| format!("cannot read {n}: {e}"))
                .and_then(|t| rig::replay::parse_tolerances(&t, &n))
            {
                Ok(t) => t,
                Err(e) => return usage(e),
            }
        }
    };
    let report = match rig::replay::replay(
        a.ecu,
        &log,
        &params,
        &tolerances,
        runtime::Duration::from_micros(a.timing_us),
    ) {
        Ok(r) => r,
        Err(e) => return usage(format!("{name}: {e}")),
    };
    let out = a
        .out
        .unwrap_or_else(|| super::default_out(&format!("replay-{}", a.ecu.name().to_lowercase())));
    if let Err(code) = check_out(&out) {
        return code;
    }
    let text = rig::replay::text(&report);
    say!("{text}");
    let json = match serde_json::to_string_pretty(&report) {
        Ok(j) => j + "\n",
        Err(e) => {
            eprintln!("error: the report as JSON: {e}");
            return ExitCode::from(1);
        }
    };
    let mut files = vec![
        ("replay.txt".to_string(), text.into_bytes()),
        ("replay.json".to_string(), json.into_bytes()),
    ];
    for (stem, fig) in rig::replay::figures(&report) {
        files.push((
            format!("{stem}.svg"),
            rig::plot::render_svg(&fig).into_bytes(),
        ));
        if let Some(png) = rig::plot::render_png(&fig) {
            files.push((format!("{stem}.png"), png));
        }
    }
    // The figures first, the report last: a folder with replay.json holds a whole report.
    files.rotate_left(2);
    if let Err(e) = std::fs::create_dir_all(&out) {
        eprintln!("error: cannot make {}: {e}", out.display());
        return ExitCode::from(1);
    }
    for (f, bytes) in &files {
        if let Err(e) = std::fs::write(out.join(f), bytes) {
            eprintln!("error: cannot write {}: {e}", out.join(f).display());
            return ExitCode::from(1);
        }
    }
    say!("wrote {} files to {}", files.len(), out.display());
    if report.within() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
