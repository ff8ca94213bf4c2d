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
    (start_timeout_s, answer_timeout_s): (f64, f64),
    external_hydraulics: bool,
) -> ExitCode {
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
        let conductor =
            rig::scenario::in_process_conductor(world, *max_time_s).with_end(scenario.end);
        let mut master = runtime::lockstep::Master::new(
            conductor,
            expect,
            rig::conductor::Conductor::finished,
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
        let cond = master.node_mut();
        let ecu = cond.take_ecu();
        let output = rig::scenario::summarize(&scenario, cond.world_mut(), ecu);
        let code = write_outputs(&scenario, &output, &out, Vec::new(), true);
        return if lost { ExitCode::from(1) } else { code };
    }
    let mut node =
        rig::conductor::Conductor::new(world, expect, secs(start_timeout_s), secs(*max_time_s))
            .with_end(scenario.end);
    tracing::info!(scenario = %scenario.name, expect = ?expect.iter().map(|n| n.name()).collect::<Vec<_>>(), "waiting for the nodes");
    let code = canio::main_loop_until(&mut node, attach, rig::conductor::Conductor::finished);
    if code != ExitCode::SUCCESS {
        return code;
    }
    if node.started().is_none() {
        eprintln!("error: stopped before the scenario started");
        return ExitCode::from(1);
    }
    let ecu = node.take_ecu();
    let output = rig::scenario::summarize(&scenario, node.world_mut(), ecu);
    write_outputs(&scenario, &output, &out, Vec::new(), true)
}
