//! `plant`: the physical world and the car's other units on SocketCAN, and the whole car in
//! one process. By mode: `cli` (options), `inprocess` (`plant run`), `faults` (`plant
//! faults`), `sweep` (`plant sweep`), `bus` (on a real bus), `output` and `buslog` (what a
//! run writes); `main` below picks the mode and sets up logging and the real-time priority.

use std::process::ExitCode;

use canio::Attach;
use clap::Parser;
use dbc::Network;
use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::Instant;

/// Print to stdout; a closed pipe (`| head`) is not an error worth a panic.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

#[path = "plant/bus.rs"]
mod bus;
#[path = "plant/buslog.rs"]
mod buslog;
#[path = "plant/cli.rs"]
mod cli;
#[path = "plant/faults.rs"]
mod faults;
#[path = "plant/inprocess.rs"]
mod inprocess;
#[path = "plant/output.rs"]
mod output;
#[path = "plant/replay.rs"]
mod replay;
#[path = "plant/spill.rs"]
mod spill;
#[path = "plant/sweep.rs"]
mod sweep;

use bus::*;
use cli::*;
use faults::*;
use inprocess::*;
use output::*;
use replay::*;
use sweep::*;

/// The first of the options `ids` given on the command line, as `--flag`.
fn given(matches: &clap::ArgMatches, ids: &[&str]) -> Option<String> {
    ids.iter()
        .find(|id| matches.value_source(id) == Some(clap::parser::ValueSource::CommandLine))
        .map(|id| format!("--{}", id.replace('_', "-")))
}

fn main() -> ExitCode {
    use clap::{CommandFactory, FromArgMatches};
    let matches = Args::command().get_matches();
    let args = match Args::from_arg_matches(&matches) {
        Ok(a) => a,
        Err(e) => e.exit(),
    };
    // Batch commands are quiet by default (-v for the nodes' INFO lines): a run shows
    // warnings and its results; sweeps and the fault table, whose nodes warn by the hundred
    // by design, only errors beside their progress and table.
    let batch = matches!(args.command, Some(Command::Run { .. }));
    if matches!(
        args.command,
        Some(Command::Faults { .. } | Command::Sweep { .. } | Command::Replay { .. })
    ) && args.verbose == 0
        && std::env::var_os("RUST_LOG").is_none()
    {
        std::env::set_var("RUST_LOG", "error");
    }
    canio::init_logging(args.verbose, args.quiet || (batch && args.verbose == 0));
    match args.command {
        Some(command) => {
            let ifaces = [args.iface.clone(), args.io_iface.clone()];
            run_command(command, &matches, ifaces, args.rt_priority)
        }
        None => on_bus(&args, &matches),
    }
}

/// `plant run`, `plant sweep`, `plant faults`.
fn run_command(
    command: Command,
    matches: &clap::ArgMatches,
    ifaces: [String; 2],
    rt_priority: Option<u8>,
) -> ExitCode {
    match command {
        Command::Params => {
            say_raw(&rig::scenario::keys::parameters_text());
            ExitCode::SUCCESS
        }
        Command::Sweep { sweep, out, jobs } => run_sweep(&sweep, out, jobs),
        Command::Faults { scenarios, jobs } => run_fault_table(scenarios, jobs),
        Command::Replay {
            log,
            ecu,
            scenario,
            out,
            map,
            tolerances,
            timing_us,
            realtime,
            from_s,
        } => run_replay(ReplayArgs {
            log,
            ecu,
            scenario,
            out,
            map,
            tolerances,
            timing_us,
            realtime: realtime.then(|| RealtimeReplay {
                attach: vec![
                    Attach {
                        network: Network::Vehicle,
                        iface: ifaces[0].clone(),
                    },
                    Attach {
                        network: Network::Io,
                        iface: ifaces[1].clone(),
                    },
                ],
                from_s,
                rt_priority,
            }),
        }),
        Command::Run {
            scenario,
            out,
            log_per_network,
            no_figures,
        } => {
            // The real-time options have no meaning for a scenario run: refuse them rather than ignore them.
            let live = [
                "iface",
                "io_iface",
                "speed_kmh",
                "soc",
                "cvt",
                "mu",
                "brake",
                "params",
                "restbus",
                "clock",
                "answer_timeout",
                "external_hydraulics",
                "rt_priority",
                "keys",
                "no_secoc",
            ];
            if let Some(flag) = given(matches, &live) {
                eprintln!("error: {flag} does not apply to `plant run`: a scenario file sets the run (see scenarios/)");
                return ExitCode::from(2);
            }
            run_scenario(
                &scenario,
                out,
                RunOptions {
                    log_per_network,
                    figures: !no_figures,
                },
            )
        }
    }
}

/// The plant on the bus: a scenario (real time or lockstep), the stand-ins alone
/// (`--restbus`), or a free-running car.
fn on_bus(args: &Args, matches: &clap::ArgMatches) -> ExitCode {
    if let Some(p) = args.rt_priority {
        if let Err(e) = canio::set_rt_priority(p) {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    }
    let attach = [
        Attach {
            network: Network::Vehicle,
            iface: args.iface.clone(),
        },
        Attach {
            network: Network::Io,
            iface: args.io_iface.clone(),
        },
    ];
    let keys = match canio::load_keys(args.keys.as_deref()) {
        Ok(k) => k,
        Err(code) => return code,
    };
    let Some(path) = &args.scenario else {
        let scenario_only = [
            "clock",
            "answer_timeout",
            "external_hydraulics",
            "out",
            "hold",
            "report",
        ];
        if let Some(flag) = given(matches, &scenario_only) {
            eprintln!("error: {flag} needs --scenario FILE");
            return ExitCode::from(2);
        }
        if args.restbus {
            let clock = canio::Clock::Realtime;
            return match canio::secured(
                plant::stand_in(Instant::ZERO),
                &keys,
                !args.no_secoc,
                clock,
            ) {
                Ok(mut node) => canio::main_loop(&mut node, &attach),
                Err(code) => code,
            };
        }
        return free_running(args, &attach, &keys);
    };
    let free_only = [
        "speed_kmh",
        "soc",
        "cvt",
        "mu",
        "brake",
        "params",
        "restbus",
    ];
    if let Some(flag) = given(matches, &free_only) {
        eprintln!("error: {flag} does not apply with --scenario: the scenario file sets the run");
        return ExitCode::from(2);
    }
    for (name, v) in [
        ("start-timeout", args.start_timeout),
        ("answer-timeout", args.answer_timeout),
    ] {
        if !(v.is_finite() && (0.0..=86_400.0).contains(&v)) {
            eprintln!("error: --{name} must be a number of seconds from 0 to 86400, not {v}");
            return ExitCode::from(2);
        }
    }
    run_on_bus(
        path,
        args.out.clone(),
        &attach,
        &args.expect.0,
        args.clock,
        &BusOptions {
            start_timeout_s: args.start_timeout,
            answer_timeout_s: args.answer_timeout,
            external_hydraulics: args.external_hydraulics,
            report: args.report.clone(),
            hold: args.hold.clone(),
            keys,
            secoc: !args.no_secoc,
        },
    )
}

/// The car on the bus from the command line's initial state and road, until SIGINT.
fn free_running(args: &Args, attach: &[Attach], keys: &runtime::uds::Keys) -> ExitCode {
    let mut params = PlantParams::paper();
    if let Some(path) = &args.params {
        let name = path.display().to_string();
        let text = match canio::read_file(path) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("error: cannot read the parameter file {name}: {e}");
                return ExitCode::from(2);
            }
        };
        match rig::scenario::plant_params_of(&text, &name) {
            Ok(p) => params = p,
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let init = Initial {
        speed_mps: args.speed_kmh / 3.6,
        soc: args.soc,
        cvt_ratio: args.cvt,
    };
    tracing::info!(
        speed_kmh = args.speed_kmh,
        soc = args.soc,
        mu = args.mu,
        "plant starting"
    );
    let node = World::new(
        Instant::ZERO,
        params,
        init,
        Road::uniform(args.mu),
        args.brake.clone(),
        0,
        0.0,
    );
    match canio::secured(node, keys, !args.no_secoc, canio::Clock::Realtime) {
        Ok(mut node) => canio::main_loop(&mut node, attach),
        Err(code) => code,
    }
}
