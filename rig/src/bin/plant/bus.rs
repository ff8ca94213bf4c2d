//! The plant on a real bus: a scenario (real time or lockstep) or the free-running car.

use crate::*;

/// A scenario on the bus, the other nodes being processes (or real ECUs), in real time
/// or on the lockstep clock.
pub(crate) fn run_on_bus(
    path: &std::path::Path,
    out: Option<std::path::PathBuf>,
    attach: &[Attach],
    expect: &[dbc::NodeId],
    clock: canio::Clock,
    stop: &BusOptions,
) -> ExitCode {
    let start_timeout_s = stop.start_timeout_s;
    let external_hydraulics = stop.external_hydraulics;
    let scenario = match load_scenario(path) {
        Ok(s) => s,
        Err(code) => return code,
    };
    let (Some(world), rig::scenario::Kind::Vehicle { max_time_s, .. }) =
        (scenario.world(), &scenario.kind)
    else {
        eprintln!(
            "error: {} is a bench scenario; run it with `plant run`",
            path.display()
        );
        return ExitCode::from(2);
    };
    let world = if external_hydraulics {
        tracing::info!(
            "wheel pressures from the HCU's HCU_WheelPressure; the hydraulic model stands idle"
        );
        world.with_external_hydraulics(Instant::ZERO)
    } else {
        world
    };
    let out = out.unwrap_or_else(|| default_out(&scenario.name));
    if let Err(code) = check_out(&out) {
        return code;
    }
    let secs = |s: f64| runtime::Duration::from_micros((s * 1e6) as u64);
    if clock == canio::Clock::Lockstep {
        return on_lockstep(&scenario, world, *max_time_s, &out, attach, expect, stop);
    }
    let mut conductor =
        rig::conductor::Conductor::new(world, expect, secs(start_timeout_s), secs(*max_time_s))
            .with_end(scenario.end);
    if stop.hold.is_some() {
        conductor = conductor.holding();
    }
    let mut node = match canio::secured(conductor, &stop.keys, stop.secoc, clock) {
        Ok(n) => n,
        Err(code) => return code,
    };
    tracing::info!(scenario = %scenario.name, expect = ?expect.iter().map(|n| n.name()).collect::<Vec<_>>(), "waiting for the nodes");
    // Holding: once the run is over, say so in the marker file, and run on until a signal.
    let marked = std::cell::Cell::new(false);
    let done = |c: &runtime::secoc::Secured<rig::conductor::Conductor>| match &stop.hold {
        None => c.inner().finished(),
        Some(marker) => {
            if c.inner().held() && !marked.get() {
                marked.set(true);
                if let Err(e) = std::fs::write(marker, b"") {
                    tracing::error!(file = %marker.display(), "cannot write the run-over marker: {e}");
                }
            }
            false
        }
    };
    let code = canio::main_loop_until(&mut node, attach, done, stop.report.as_deref());
    if code != ExitCode::SUCCESS {
        return code;
    }
    if node.inner().started().is_none() {
        eprintln!("error: stopped before the scenario started");
        return ExitCode::from(1);
    }
    let (world, ecu) = node.inner_mut().result();
    let output = rig::scenario::summarize(&scenario, world, ecu);
    write_outputs(&scenario, &output, &out, Vec::new(), true)
}

/// The scenario as the lockstep clock's master: bit for bit the in-process run.
fn on_lockstep(
    scenario: &rig::scenario::Scenario,
    world: plant::world::World,
    max_time_s: f64,
    out: &std::path::Path,
    attach: &[Attach],
    expect: &[dbc::NodeId],
    stop: &BusOptions,
) -> ExitCode {
    let secs = |s: f64| runtime::Duration::from_micros((s * 1e6) as u64);
    let (start_timeout_s, answer_timeout_s) = (stop.start_timeout_s, stop.answer_timeout_s);
    let clock = canio::Clock::Lockstep;
    let conductor = rig::scenario::in_process_conductor(world, max_time_s).with_end(scenario.end);
    let conductor = match canio::secured(conductor, &stop.keys, stop.secoc, clock) {
        Ok(c) => c,
        Err(code) => return code,
    };
    let mut master = runtime::lockstep::Master::new(
        conductor,
        expect,
        |c: &runtime::secoc::Secured<rig::conductor::Conductor>| c.inner().finished(),
        secs(start_timeout_s),
        secs(answer_timeout_s),
    );
    tracing::info!(scenario = %scenario.name, expect = ?expect.iter().map(|n| n.name()).collect::<Vec<_>>(), "lockstep: waiting for the nodes' Ready");
    let t0 = std::time::Instant::now();
    let code = canio::block_on_lockstep(&mut master, attach);
    if code != ExitCode::SUCCESS {
        return code;
    }
    if !master.started() {
        eprintln!("error: stopped before the scenario started");
        return ExitCode::from(1);
    }
    let wall = t0.elapsed().as_secs_f64();
    let ticks = master.ticks();
    tracing::info!(
        ticks,
        wall_s = format!("{wall:.3}"),
        ticks_per_s = format!("{:.0}", ticks as f64 / wall.max(1e-9)),
        "lockstep: done"
    );
    // A node lost from a lockstep run makes its result not the in-process one, unless
    // the scenario scripts that node's crash.
    let mut lost = false;
    if master.foreign_syncs() > 0 {
        eprintln!(
            "error: another time master sent {} SIM_Sync frames on the bus: this is not the in-process result",
            master.foreign_syncs()
        );
        lost = true;
    }
    for (n, t) in master.dropped() {
        let scripted = scenario
            .faults
            .iter()
            .any(|f| f.node == *n && matches!(f.action, runtime::fault::Action::Crash { .. }));
        if scripted {
            eprintln!(
                "warning: {} stopped answering at tick {t} (its scripted crash); the run went on without it",
                n.name()
            );
        } else {
            eprintln!(
                "error: {} stopped answering at tick {t}: the lockstep run lost it, so this is not the \
                 in-process result (another SIM_Sync sender or a flood on the bus?)",
                n.name()
            );
            lost = true;
        }
    }
    let cond = master.node_mut().inner_mut();
    let ecu = cond.take_ecu();
    let output = rig::scenario::summarize(scenario, cond.world_mut(), ecu);
    let code = write_outputs(scenario, &output, out, Vec::new(), true);
    if lost {
        ExitCode::from(1)
    } else {
        code
    }
}

/// How a run on the bus starts, ends and reports.
#[derive(Debug)]
pub(crate) struct BusOptions {
    /// Start without the nodes not heard after this long, s.
    pub(crate) start_timeout_s: f64,
    /// Lockstep: go on without a node that has not answered a tick after this long, s.
    pub(crate) answer_timeout_s: f64,
    /// Brake with the wheel pressures a real HCU reports.
    pub(crate) external_hydraulics: bool,
    /// Write the stop report here (JSON).
    pub(crate) report: Option<std::path::PathBuf>,
    /// Once the run is over, write this marker file and keep the car on the bus until a
    /// signal (scripts/run.sh then stops the ECUs while their inputs are alive).
    pub(crate) hold: Option<std::path::PathBuf>,
    /// The SecOC keys.
    pub(crate) keys: runtime::uds::Keys,
    /// Authenticate (SecOC) or not.
    pub(crate) secoc: bool,
}
