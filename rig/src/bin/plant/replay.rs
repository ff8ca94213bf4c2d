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
    pub(crate) realtime: Option<RealtimeReplay>,
}

/// `--realtime`: where the unit under test is, and from when to compare.
pub(crate) struct RealtimeReplay {
    pub(crate) attach: Vec<canio::Attach>,
    pub(crate) from_s: f64,
    pub(crate) rt_priority: Option<u8>,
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
    if !log.iter().any(|t| t.message.transmitter == a.ecu) {
        return usage(format!(
            "{name}: {}",
            rig::replay::ReplayError::NodeNotInLog(a.ecu)
        ));
    }
    let mut received = None;
    let report = match &a.realtime {
        None => match rig::replay::replay(
            a.ecu,
            &log,
            &params,
            &tolerances,
            runtime::Duration::from_micros(a.timing_us),
        ) {
            Ok(r) => r,
            Err(e) => return usage(format!("{name}: {e}")),
        },
        Some(rt) => {
            if !(rt.from_s.is_finite() && rt.from_s >= 0.0) {
                return usage(format!("--from-s {}: takes seconds ≥ 0", rt.from_s));
            }
            if let Some(p) = rt.rt_priority {
                if let Err(e) = canio::set_rt_priority(p) {
                    eprintln!("error: {e}");
                    return ExitCode::from(1);
                }
            }
            let mut player = rig::replay::Player::new(a.ecu, &log);
            tracing::info!(
                frames = log.len(),
                "replay: playing the log to the {} on the bus",
                a.ecu.name()
            );
            if let Err(e) = canio::rt::run_until(&mut player, &rt.attach, |p| p.finished()) {
                eprintln!("error: {e}");
                return ExitCode::from(1);
            }
            if !player.finished() {
                eprintln!("error: stopped before the log's end: nothing compared");
                return ExitCode::from(1);
            }
            // What the unit sent, as a log (its times the player's, from the log's zero).
            let mut sent = Vec::new();
            for t in player.received() {
                runtime::candump::format_into(
                    &mut sent,
                    t.at.as_micros(),
                    t.network.info().default_interface,
                    &t.frame,
                );
            }
            received = Some(sent);
            let from = runtime::Instant::from_micros((rt.from_s * 1e6) as u64);
            rig::replay::compare_realtime(a.ecu, &log, player.received(), &tolerances, from)
        }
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
    if let Some(sent) = received {
        files.push(("received.log".to_string(), sent));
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
