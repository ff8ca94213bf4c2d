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
    let params = match calibration(a.scenario.as_deref()) {
        Ok(p) => p,
        Err(code) => return code,
    };
    let tolerances = match tolerances(a.tolerances.as_deref()) {
        Ok(t) => t,
        Err(code) => return code,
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
        Some(rt) => match play(a.ecu, &log, rt, &tolerances) {
            Ok((r, sent)) => {
                received = Some(sent);
                r
            }
            Err(code) => return code,
        },
    };
    let out = a
        .out
        .unwrap_or_else(|| super::default_out(&format!("replay-{}", a.ecu.name().to_lowercase())));
    if let Err(code) = write(&out, &report, received) {
        return code;
    }
    if report.within() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}

/// The ECUs' calibration: the scenario's, following its car, or the defaults.
fn calibration(scenario: Option<&std::path::Path>) -> Result<rig::scenario::EcuParams, ExitCode> {
    let Some(p) = scenario else {
        return Ok(rig::scenario::EcuParams::default());
    };
    match load_scenario(p)?.kind {
        rig::scenario::Kind::Vehicle { ecus, .. } => Ok(*ecus),
        rig::scenario::Kind::Bench(_) => Err(usage(format!(
            "{}: a bench scenario has no ECU calibration to replay with",
            p.display()
        ))),
    }
}

/// The tolerance file's, or none.
fn tolerances(path: Option<&std::path::Path>) -> Result<rig::replay::Tolerances, ExitCode> {
    let Some(p) = path else {
        return Ok(rig::replay::Tolerances::new());
    };
    let n = p.display().to_string();
    canio::read_file(p)
        .map_err(|e| format!("cannot read {n}: {e}"))
        .and_then(|t| rig::replay::parse_tolerances(&t, &n))
        .map_err(usage)
}

/// `--realtime`: the log played to the unit on the bus, compared; and what it sent, as a
/// log (its times the player's, from the log's zero).
fn play(
    ecu: dbc::NodeId,
    log: &[rig::replay::Timed],
    rt: &RealtimeReplay,
    tolerances: &rig::replay::Tolerances,
) -> Result<(rig::replay::Report, Vec<u8>), ExitCode> {
    if !(rt.from_s.is_finite() && rt.from_s >= 0.0) {
        return Err(usage(format!("--from-s {}: takes seconds ≥ 0", rt.from_s)));
    }
    let fail = |e: String| {
        eprintln!("error: {e}");
        ExitCode::from(1)
    };
    if let Some(p) = rt.rt_priority {
        canio::set_rt_priority(p).map_err(fail)?;
    }
    let mut player = rig::replay::Player::new(ecu, log);
    tracing::info!(
        frames = log.len(),
        "replay: playing the log to the {} on the bus",
        ecu.name()
    );
    canio::rt::run_until(&mut player, &rt.attach, |p| p.finished())
        .map_err(|e| fail(e.to_string()))?;
    match player.phase_us() {
        Some(us) => tracing::info!(
            phase_us = us,
            "replay: played in step with the {}: each instant's frames just after its step of that instant",
            ecu.name()
        ),
        None => tracing::warn!(
            "replay: the {} sent nothing before its inputs: played at the log's times",
            ecu.name()
        ),
    }
    if !player.finished() {
        return Err(fail(
            "stopped before the log's end: nothing compared".into(),
        ));
    }
    let mut sent = Vec::new();
    for t in player.received() {
        runtime::candump::format_into(
            &mut sent,
            t.at.as_micros(),
            t.network.info().default_interface,
            &t.frame,
        );
    }
    let from = runtime::Instant::from_micros((rt.from_s * 1e6) as u64);
    let r = rig::replay::compare_realtime(ecu, log, player.received(), tolerances, from);
    Ok((r, sent))
}

/// Print the report and write it, its figures and what the unit sent to `out`.
fn write(
    out: &std::path::Path,
    report: &rig::replay::Report,
    received: Option<Vec<u8>>,
) -> Result<(), ExitCode> {
    check_out(out)?;
    let text = rig::replay::text(report);
    say!("{text}");
    let json = match serde_json::to_string_pretty(report) {
        Ok(j) => j + "\n",
        Err(e) => {
            eprintln!("error: the report as JSON: {e}");
            return Err(ExitCode::from(1));
        }
    };
    let mut files = vec![
        ("replay.txt".to_string(), text.into_bytes()),
        ("replay.json".to_string(), json.into_bytes()),
    ];
    for (stem, fig) in rig::replay::figures(report) {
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
    if let Err(e) = std::fs::create_dir_all(out) {
        eprintln!("error: cannot make {}: {e}", out.display());
        return Err(ExitCode::from(1));
    }
    for (f, bytes) in &files {
        if let Err(e) = std::fs::write(out.join(f), bytes) {
            eprintln!("error: cannot write {}: {e}", out.join(f).display());
            return Err(ExitCode::from(1));
        }
    }
    say!("wrote {} files to {}", files.len(), out.display());
    Ok(())
}
