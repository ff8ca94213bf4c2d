//! `plant`: the physical world and the car's other units on SocketCAN.

use std::process::ExitCode;

use canio::Attach;
use clap::Parser;
use dbc::Network;
use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::Instant;

const EXAMPLES: &str = "\
Examples:
  cargo run --release --bin plant -- run scenarios/variable-strength.toml --out runs/vs
                                                      a scenario in one process, no vcan needed
  scripts/vcan-up.sh && cargo run --bin plant           the car of paper §5.1 on vcan0 and vcan1
  plant --speed-kmh 40 --brake 0.5:0,4.8:1            paper §5.3's driver: z rises 0.23/s from 0.5 s
  plant --mu 0.15 --speed-kmh 70                      on a slippery road
  plant --params my-car.toml                          override any parameter (see plant/src/*/params.rs)
  plant --restbus                                     only the DBC start values, no physics
  plant faults                                        the fault table: five scenarios x ten faults
  plant --scenario scenarios/abs.toml --clock lockstep   the time master of a lockstep run (scripts/run.sh)

Sends BCU_Status, TCU_Status, SNS_Pedal, SNS_Speed (vehicle network) and HU_WheelPressure,
WSS_WheelSpeed, HU_Status, INV_Status, INV_Speed (I/O network) at their DBC cycle times;
takes HCU_ValveDriveFront/Rear, MCU_InverterCmd and VCU_CvtCmd. When a command stops
arriving, the hardware fail-safe applies (valves de-energised, zero motor torque, CVT holds).

Exit codes: 0 stopped by a signal, 1 a CAN interface failed, 2 bad usage or a bad parameter file.";

/// The plant (hydraulics, car, battery, driver) of the ehb-emu brake emulator.
#[derive(Debug, Parser)]
// Negative numbers reach the range checks ("-50 km/h is not a speed"), not the option parser.
#[command(
    name = "plant",
    version,
    about = "The plant of ehb-emu: the hydraulic unit, the car, its battery, transmission and sensors as CAN nodes (real time or lockstep), and the whole car in one process (run, faults, sweep)",
    after_help = EXAMPLES,
    allow_negative_numbers = true
)]
struct Args {
    #[command(subcommand)]
    command: Option<Command>,
    /// SocketCAN interface of the vehicle network.
    #[arg(long, default_value_t = Network::Vehicle.info().default_interface.to_string())]
    iface: String,
    /// SocketCAN interface of the hardware I/O network.
    #[arg(long, default_value_t = Network::Io.info().default_interface.to_string())]
    io_iface: String,
    /// Initial vehicle speed, km/h.
    #[arg(long, default_value_t = 60.0, value_parser = parse_speed)]
    speed_kmh: f64,
    /// Initial state of charge, 0..1.
    #[arg(long, default_value_t = 0.7, value_parser = parse_fraction)]
    soc: f64,
    /// Initial CVT ratio.
    #[arg(long, default_value_t = 1.55)]
    cvt: f64,
    /// Road adhesion under every wheel, 0 < μ ≤ 2.
    #[arg(long, default_value_t = 0.8, value_parser = parse_mu)]
    mu: f64,
    /// Driver's braking strength as TIME:Z points, linear between them (default: paper §5.1, z rises 0.1/s from 0.5 s).
    #[arg(long, default_value = "0:0,0.5:0,10.5:1", value_parser = parse_profile)]
    brake: Driver,
    /// A TOML file overriding any subset of the parameters.
    #[arg(long)]
    params: Option<std::path::PathBuf>,
    /// Run this scenario in real time on the bus instead of the options above; the ECUs are
    /// other processes or real units (scripts/run.sh starts them).
    #[arg(long)]
    scenario: Option<std::path::PathBuf>,
    /// With --scenario: where to write the results [default: runs/NAME-UNIXTIME].
    #[arg(long)]
    out: Option<std::path::PathBuf>,
    /// With --scenario: the nodes whose frames start the scenario clock.
    #[arg(long, default_value = "VCU,HCU,MCU", value_parser = parse_nodes)]
    expect: Nodes,
    /// With --scenario: start anyway after this long without every expected node, s.
    #[arg(long, default_value_t = 10.0)]
    start_timeout: f64,
    /// With --scenario: realtime (the scenario on the monotonic clock; a real ECU can join)
    /// or lockstep (the plant sends SIM_Sync per 5 ms tick and waits for every node: the
    /// same summary as `plant run`, bit for bit, as fast as the machine allows).
    #[arg(long, default_value_t = canio::Clock::Realtime)]
    clock: canio::Clock,
    /// With --scenario, for a real HCU with its own hydraulic unit: brake the car with the
    /// wheel pressures the HCU reports (HCU_WheelPressure) instead of the plant's hydraulic
    /// model; they hold at the last report if it stops.
    #[arg(long)]
    external_hydraulics: bool,
    /// With --clock lockstep: continue without a node that has not finished a tick after
    /// this long (wall clock), s.
    #[arg(long, default_value_t = 2.0)]
    answer_timeout: f64,
    /// Send only the DBC start values (a restbus), no physics.
    #[arg(long)]
    restbus: bool,
    /// On the bus: run on SCHED_FIFO at this priority (1-99) with memory locked; needs
    /// root, CAP_SYS_NICE or an RLIMIT_RTPRIO (`ulimit -r`) at least this high.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(1..=99))]
    rt_priority: Option<u8>,
    /// More log output (-v debug, -vv trace). RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,
    /// Only warnings and errors.
    #[arg(short, long, global = true)]
    quiet: bool,
}

#[derive(Debug, clap::Subcommand)]
enum Command {
    /// Run a scenario file in one process: VCU, HCU, MCU and the plant on the memory bus.
    ///
    /// Prints the results beside the paper's values and writes DIR/summary.json, DIR/summary.md
    /// and, for the car, DIR/bus.log (every frame, `candump -L` format, interfaces named as
    /// the DBCs' defaults), DIR/timeseries.csv (every 10 ms, SI units in its header) and eleven
    /// figures as PNG and SVG (strength/speed/deceleration, forces by source, CVT ratio and
    /// distance, pressures, energy and SOC, wheel speeds and slip with ABS shaded, motors and
    /// battery, braking modes, valves and pump, steer and yaw, the path from above); for a
    /// bench scenario its timeseries.csv and the pressure-tracking figure (paper Fig. 11).
    /// Exit codes: 0 done, 1 the run failed (non-finite model state), 2 bad usage or a bad scenario file.
    Run {
        /// The scenario (see scenarios/).
        scenario: std::path::PathBuf,
        /// Output folder [default: runs/NAME-UNIXTIME].
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// One bus log per network (bus-vcan0.log with vehicle.dbc's frames, bus-vcan1.log
        /// with io.dbc's), as `cantools decode` wants them, instead of bus.log.
        #[arg(long)]
        log_per_network: bool,
        /// Write no figures (for batch use: the summaries, the log and the time series only).
        #[arg(long)]
        no_figures: bool,
    },
    /// The fault table: each scenario run in process with each of a set of
    /// scripted faults from 2 s (crashes, a restart, dropped frames, corrupt CRCs, a frozen
    /// counter, babble, a delay, a stuck value), judged against the required outcomes:
    /// the car stops; receivers reach their safe state within 50 ms of the last valid
    /// frame; a restarted node is accepted again; the stopping distance within 10 % of the
    /// reference (conventional mode, or the fault-free run for faults control rides
    /// through). Prints one row per run.
    /// Exit codes: 0 every row passes, 1 a row fails or a run failed, 2 a bad scenario file.
    Faults {
        /// The scenarios [default: the five of paper §5 in scenarios/].
        scenarios: Vec<std::path::PathBuf>,
        /// Parallel runs [default: the number of cores].
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Run a grid of scenario variants in parallel (see sweeps/).
    ///
    /// Writes DIR/sweep.csv (one row per run) and heatmaps of recovery rate, braking
    /// distance and peak slip over the first two axes, as PNG and SVG.
    /// Exit codes: 0 done (runs that failed are rows with an error), 2 bad usage or a bad sweep file.
    Sweep {
        /// The sweep file.
        sweep: std::path::PathBuf,
        /// Output folder [default: runs/NAME-UNIXTIME].
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Parallel runs [default: the number of cores].
        #[arg(long)]
        jobs: Option<usize>,
    },
}

#[path = "plant/buslog.rs"]
mod buslog;

/// Print to stdout; a closed pipe (`| head`) is not an error worth a panic.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

fn say_raw(s: &str) {
    use std::io::Write as _;
    let _ = std::io::stdout().write_all(s.as_bytes());
}

/// Run every point of a sweep on `jobs` threads; `progress(done, total)` after each run.
fn run_parallel(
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

fn default_out(name: &str) -> std::path::PathBuf {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    std::path::PathBuf::from("runs").join(format!("{name}-{secs}"))
}

/// Check before a run that `out` can take its files: the folder exists or can be made,
/// and a file can be written in it. A folder made only for the check is removed again,
/// so a run that fails later leaves nothing behind. One line and exit status 2 if not.
fn check_out(out: &std::path::Path) -> Result<(), ExitCode> {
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

fn run_sweep(
    path: &std::path::Path,
    out: Option<std::path::PathBuf>,
    jobs: Option<usize>,
) -> ExitCode {
    use std::io::IsTerminal as _;
    let name = path.display().to_string();
    let text = match std::fs::read_to_string(path) {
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
        std::fs::read_to_string(&p)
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

/// `f` over `items` on `jobs` threads, results in order.
fn par_map<T: Sync, R: Send>(items: &[T], jobs: usize, f: impl Fn(&T) -> R + Sync) -> Vec<R> {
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

fn run_fault_table(paths: Vec<std::path::PathBuf>, jobs: Option<usize>) -> ExitCode {
    let paths = if paths.is_empty() {
        [
            "variable-strength",
            "constant-strength",
            "conventional",
            "abs",
            "integrated",
        ]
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

fn load_scenario(path: &std::path::Path) -> Result<rig::scenario::Scenario, ExitCode> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| {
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
struct RunOptions {
    log_per_network: bool,
    figures: bool,
}

fn run_scenario(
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
        (rig::scenario::run_recorded(&scenario, sink), Some(log))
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

/// A scenario on the bus, the other nodes being processes (or real ECUs), in real time
/// or on the lockstep clock.
fn run_on_bus(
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

/// Write the summaries, the time series and the figures to `out` (besides the files
/// `already` written there), and print the results table and what was written.
fn write_outputs(
    scenario: &rig::scenario::Scenario,
    output: &rig::scenario::Output,
    out: &std::path::Path,
    already: Vec<std::path::PathBuf>,
    figures: bool,
) -> ExitCode {
    use std::io::Write as _;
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
    // The time series streams to its file.
    let csv = out.join("timeseries.csv");
    let streamed = std::fs::File::create(&csv).and_then(|f| {
        let mut w = std::io::BufWriter::with_capacity(1 << 16, f);
        match &scenario.kind {
            rig::scenario::Kind::Vehicle { params, .. } => {
                rig::scenario::write_timeseries(&mut w, &output.trace, &output.ecu, params)?
            }
            rig::scenario::Kind::Bench(cfg) => {
                w.write_all(rig::scenario::bench_csv(cfg, &output.bench).as_bytes())?
            }
        }
        w.flush()
    });
    if let Err(e) = streamed {
        eprintln!("error: cannot write {}: {e}", csv.display());
        return ExitCode::from(1);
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
        let figs = match &scenario.kind {
            rig::scenario::Kind::Vehicle { params, .. } => rig::report::figures(output, params),
            rig::scenario::Kind::Bench(cfg) => rig::report::bench_figures(cfg, &output.bench),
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
    say!("wrote {} to {}", names.join(", "), out.display());
    ExitCode::SUCCESS
}

/// Render figures as SVG and PNG, spread over the machine's cores.
fn render_all(
    figs: Vec<(&'static str, rig::plot::Figure)>,
) -> Vec<(&'static str, String, Option<Vec<u8>>)> {
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done = std::sync::Mutex::new(Vec::with_capacity(figs.len()));
    std::thread::scope(|scope| {
        for _ in 0..jobs.min(figs.len()) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                let Some((stem, fig)) = figs.get(i) else {
                    break;
                };
                let r = (
                    i,
                    *stem,
                    rig::plot::render_svg(fig),
                    rig::plot::render_png(fig),
                );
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

/// A list of DBC nodes.
#[derive(Clone, Debug)]
struct Nodes(Vec<dbc::NodeId>);

fn parse_nodes(s: &str) -> Result<Nodes, String> {
    let mut v = Vec::new();
    for name in s.split(',').map(str::trim).filter(|n| !n.is_empty()) {
        match dbc::NodeId::from_name(name) {
            Some(n) if [dbc::NodeId::Vcu, dbc::NodeId::Hcu, dbc::NodeId::Mcu].contains(&n) => {
                v.push(n)
            }
            _ => {
                return Err(format!(
                    "{name:?} is not an ECU of the DBCs (VCU, HCU, MCU)"
                ))
            }
        }
    }
    Ok(Nodes(v))
}

fn parse_speed(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if (0.0..=250.0).contains(&v) {
        Ok(v)
    } else {
        Err("the speed must lie in 0..250 km/h".into())
    }
}

fn parse_fraction(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err("the value must lie in 0..1".into())
    }
}

fn parse_mu(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if v > 0.0 && v <= 2.0 {
        Ok(v)
    } else {
        Err("μ must lie in (0, 2]".into())
    }
}

fn parse_profile(s: &str) -> Result<Driver, String> {
    let mut points = Vec::new();
    for part in s.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (t, z) = part
            .split_once(':')
            .ok_or_else(|| format!("{part:?} is not TIME:Z"))?;
        let t: f64 = t
            .trim()
            .parse()
            .map_err(|_| format!("time {t:?} is not a number"))?;
        let z: f64 = z
            .trim()
            .parse()
            .map_err(|_| format!("braking strength {z:?} is not a number"))?;
        if !t.is_finite() || t < 0.0 {
            return Err(format!("time {t} must be a number ≥ 0"));
        }
        if !(0.0..=1.5).contains(&z) {
            return Err(format!("braking strength {z} must lie in 0..1.5"));
        }
        if points.last().is_some_and(|&(tp, _)| t <= tp) {
            return Err(format!(
                "times must increase ({t} after {})",
                points.last().map_or(0.0, |p: &(f64, f64)| p.0)
            ));
        }
        points.push((t, z));
    }
    if points.is_empty() {
        return Err("give at least one TIME:Z point".into());
    }
    Ok(Driver {
        points,
        ..Driver::default()
    })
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
        Some(Command::Faults { .. } | Command::Sweep { .. })
    ) && args.verbose == 0
        && std::env::var_os("RUST_LOG").is_none()
    {
        std::env::set_var("RUST_LOG", "error");
    }
    canio::init_logging(args.verbose, args.quiet || (batch && args.verbose == 0));
    if let Some(Command::Sweep { sweep, out, jobs }) = args.command {
        return run_sweep(&sweep, out, jobs);
    }
    if let Some(Command::Faults { scenarios, jobs }) = args.command {
        return run_fault_table(scenarios, jobs);
    }
    if let Some(Command::Run {
        scenario,
        out,
        log_per_network,
        no_figures,
    }) = args.command
    {
        // The real-time options have no meaning for a scenario run: refuse them rather than ignore them.
        for id in [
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
        ] {
            if matches.value_source(id) == Some(clap::parser::ValueSource::CommandLine) {
                eprintln!("error: --{} does not apply to `plant run`: a scenario file sets the run (see scenarios/)", id.replace('_', "-"));
                return ExitCode::from(2);
            }
        }
        return run_scenario(
            &scenario,
            out,
            RunOptions {
                log_per_network,
                figures: !no_figures,
            },
        );
    }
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
    if args.scenario.is_none() {
        for id in ["clock", "answer_timeout", "external_hydraulics", "out"] {
            if matches.value_source(id) == Some(clap::parser::ValueSource::CommandLine) {
                eprintln!("error: --{} needs --scenario FILE", id.replace('_', "-"));
                return ExitCode::from(2);
            }
        }
    }
    if let Some(path) = &args.scenario {
        for id in [
            "speed_kmh",
            "soc",
            "cvt",
            "mu",
            "brake",
            "params",
            "restbus",
        ] {
            if matches.value_source(id) == Some(clap::parser::ValueSource::CommandLine) {
                eprintln!(
                    "error: --{} does not apply with --scenario: the scenario file sets the run",
                    id.replace('_', "-")
                );
                return ExitCode::from(2);
            }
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
        return run_on_bus(
            path,
            args.out.clone(),
            &attach,
            &args.expect.0,
            args.clock,
            (args.start_timeout, args.answer_timeout),
            args.external_hydraulics,
        );
    }
    if args.restbus {
        let mut node = plant::stand_in(Instant::ZERO);
        return canio::main_loop(&mut node, &attach);
    }
    let mut params = PlantParams::paper();
    if let Some(path) = &args.params {
        let name = path.display().to_string();
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("error: cannot read the parameter file {name}: {e}");
                return ExitCode::from(2);
            }
        };
        if let Err(e) = params.apply_toml(&text, &name) {
            eprintln!("error: {e}");
            return ExitCode::from(2);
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
    let mut node = World::new(
        Instant::ZERO,
        params,
        init,
        Road::uniform(args.mu),
        args.brake,
        0,
        0.0,
    );
    canio::main_loop(&mut node, &attach)
}
