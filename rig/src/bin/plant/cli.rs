//! The command line: options, subcommands and their parsers.

use crate::*;

pub(crate) const EXAMPLES: &str = "\
Examples:
  cargo run --release --bin plant -- run scenarios/variable-strength.toml --out runs/vs
                                                      a scenario in one process, no vcan needed
  scripts/vcan-up.sh && cargo run --bin plant           the car of paper §5.1 on vcan0 and vcan1
  plant --speed-kmh 40 --brake 0.5:0,4.8:1            paper §5.3's driver: z rises 0.23/s from 0.5 s
  plant --mu 0.15 --speed-kmh 70                      on a slippery road
  plant --params my-car.toml                          [params.SECTION] tables, as in a scenario (plant params lists them)
  plant --restbus                                     only the DBC start values, no physics
  plant faults                                        the fault table: five scenarios x eleven faults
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
pub(crate) struct Args {
    #[command(subcommand)]
    pub(crate) command: Option<Command>,
    /// SocketCAN interface of the vehicle network.
    #[arg(long, global = true, default_value_t = Network::Vehicle.info().default_interface.to_string())]
    pub(crate) iface: String,
    /// SocketCAN interface of the hardware I/O network.
    #[arg(long, global = true, default_value_t = Network::Io.info().default_interface.to_string())]
    pub(crate) io_iface: String,
    /// Initial vehicle speed, km/h.
    #[arg(long, default_value_t = 60.0, value_parser = parse_speed)]
    pub(crate) speed_kmh: f64,
    /// Initial state of charge, 0..1.
    #[arg(long, default_value_t = 0.7, value_parser = parse_fraction)]
    pub(crate) soc: f64,
    /// Initial CVT ratio.
    #[arg(long, default_value_t = 1.55)]
    pub(crate) cvt: f64,
    /// Road adhesion under every wheel, 0 < μ ≤ 2.
    #[arg(long, default_value_t = 0.8, value_parser = parse_mu)]
    pub(crate) mu: f64,
    /// Driver's braking strength as TIME:Z points, linear between them (default: paper §5.1, z rises 0.1/s from 0.5 s).
    #[arg(long, default_value = "0:0,0.5:0,10.5:1", value_parser = parse_profile)]
    pub(crate) brake: Driver,
    /// A TOML file of [params.SECTION] tables, as a scenario file writes them (a scenario
    /// file itself does): the plant's sections override its parameters, the ECUs' are
    /// theirs. `plant params` lists every section and field.
    #[arg(long)]
    pub(crate) params: Option<std::path::PathBuf>,
    /// Run this scenario in real time on the bus instead of the options above; the ECUs are
    /// other processes or real units (scripts/run.sh starts them).
    #[arg(long)]
    pub(crate) scenario: Option<std::path::PathBuf>,
    /// With --scenario: where to write the results [default: runs/NAME-UNIXTIME].
    #[arg(long)]
    pub(crate) out: Option<std::path::PathBuf>,
    /// With --scenario: the nodes whose frames start the scenario clock.
    #[arg(long, default_value = "VCU,HCU,MCU", value_parser = parse_nodes)]
    pub(crate) expect: Nodes,
    /// With --scenario: start anyway after this long without every expected node, s.
    #[arg(long, default_value_t = 10.0)]
    pub(crate) start_timeout: f64,
    /// With --scenario: realtime (the scenario on the monotonic clock; a real ECU can join)
    /// or lockstep (the plant sends SIM_Sync per 5 ms tick and waits for every node: the
    /// same summary as `plant run`, bit for bit, as fast as the machine allows).
    #[arg(long, default_value_t = canio::Clock::Realtime)]
    pub(crate) clock: canio::Clock,
    /// With --scenario, for a real HCU with its own hydraulic unit: brake the car with the
    /// wheel pressures the HCU reports (HCU_WheelPressure) instead of the plant's hydraulic
    /// model; they hold at the last report if it stops.
    #[arg(long)]
    pub(crate) external_hydraulics: bool,
    /// With --clock lockstep: continue without a node that has not finished a tick after
    /// this long (wall clock), s.
    #[arg(long, default_value_t = 2.0)]
    pub(crate) answer_timeout: f64,
    /// With --scenario in real time: once the run is over, write this (empty) marker file
    /// and keep the standing car on the bus until SIGINT/SIGTERM, then write the results
    /// (scripts/run.sh stops the ECUs then, while every input they have is alive).
    #[arg(long, value_name = "MARKER")]
    pub(crate) hold: Option<std::path::PathBuf>,
    /// At the stop, write the plant's stop report (JSON: the scenario's run on its clock,
    /// each input's frames accepted, rejected and timed out, each hardware fail-safe, the
    /// late polls with their times) to FILE; `verdict` judges a run by it.
    #[arg(long, value_name = "FILE")]
    pub(crate) report: Option<std::path::PathBuf>,
    /// The SecOC keys of the messages the plant's stand-ins send and take (keys/dev.toml's
    /// shape, `[secoc]`); without it the development keys of keys/dev.toml, not secret.
    #[arg(long, value_name = "FILE")]
    pub(crate) keys: Option<std::path::PathBuf>,
    /// Send and take the authenticated messages without SecOC (for units that do not speak
    /// it); every emulated node of a run must agree.
    #[arg(long)]
    pub(crate) no_secoc: bool,
    /// Send only the DBC start values (a restbus), no physics.
    #[arg(long)]
    pub(crate) restbus: bool,
    /// On the bus: run on SCHED_FIFO at this priority (1-99) with memory locked; needs
    /// root, CAP_SYS_NICE or an RLIMIT_RTPRIO (`ulimit -r`) at least this high.
    #[arg(long, global = true, value_name = "N", value_parser = clap::value_parser!(u8).range(1..=99))]
    pub(crate) rt_priority: Option<u8>,
    /// More log output (-v debug, -vv trace). RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub(crate) verbose: u8,
    /// Only warnings and errors.
    #[arg(short, long, global = true)]
    pub(crate) quiet: bool,
}

#[derive(Debug, clap::Subcommand)]
pub(crate) enum Command {
    /// List every parameter a scenario's [params.SECTION] (or --params FILE) may set: the
    /// plant's and the ECUs', with unit, default, range and source.
    #[command(after_help = "Examples:
  plant params                         every section and field
  plant params | grep '^hcu\\.'         the HCU's calibration")]
    Params,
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
    #[command(after_help = "Examples:
  plant run scenarios/integrated.toml --out runs/integrated          paper §5.5, figures and all
  plant run scenarios/abs.toml --out runs/abs --no-figures           the summaries, log and time series
  plant run scenarios/split-mu.toml --out runs/split --log-per-network   logs cantools decodes per DBC")]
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
    #[command(after_help = "Examples:
  plant faults                                          the five §5 scenarios × every fault (50 rows)
  plant faults scenarios/integrated.toml --jobs 2       one scenario, on two cores")]
    Faults {
        /// The scenarios [default: the five of paper §5 in scenarios/].
        scenarios: Vec<std::path::PathBuf>,
        /// Parallel runs [default: the number of cores].
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Replay a recorded bus into one emulated ECU and compare what it sends with the log.
    ///
    /// The ECU (with the scenario's calibration, or the defaults) takes every frame of the
    /// log another node sent, at the log's times, on virtual time; what it sends is compared
    /// per message and signal with the log's frames of its node: values beyond one step of
    /// the signal's resolution (or a tolerance from --tolerances), frames more than
    /// --timing-us from the recorded ones, missing and extra frames. E2E counters and CRCs,
    /// SecOC freshness and MACs are not compared (a replay starts its own). SecOC is on when
    /// the log carries authenticators (the development keys). Writes DIR/replay.txt,
    /// DIR/replay.json and a figure per differing signal (recorded and replayed, PNG and SVG).
    /// Exit codes: 0 within tolerance, 1 not, 2 bad usage or a bad log (one line; nothing written).
    #[command(after_help = "Examples:
  plant run scenarios/integrated.toml --out runs/int --no-figures
  plant replay runs/int/bus.log --ecu hcu --scenario scenarios/integrated.toml --out runs/int-hcu
  plant replay can.log --ecu vcu --map can0=vehicle --tolerances tol.toml
  hcu & plant replay runs/int/bus.log --ecu hcu --realtime --out runs/int-hcu-rt
                                       the log played on vcan0/vcan1 to the HCU binary there
A tolerance file:  [tolerance]  \"HCU_Status.FrontHydForceAct\" = 50.0   (physical units)")]
    Replay {
        /// The recorded bus (candump -L lines, e.g. a run's bus.log).
        log: std::path::PathBuf,
        /// The ECU under test: vcu, hcu or mcu.
        #[arg(long, value_parser = parse_ecu)]
        ecu: dbc::NodeId,
        /// A scenario file whose calibration the ECU takes ([params.vcu], [params.hcu],
        /// [params.mcu], following the car) [default: the defaults].
        #[arg(long)]
        scenario: Option<std::path::PathBuf>,
        /// Output folder [default: runs/replay-NODE-UNIXTIME].
        #[arg(long)]
        out: Option<std::path::PathBuf>,
        /// Map an interface of the log to a network, IFACE=NETWORK (vcan0 = vehicle and
        /// vcan1 = io are known).
        #[arg(long, value_name = "IFACE=NETWORK", value_parser = runtime::compare::parse_map)]
        map: Vec<(String, dbc::Network)>,
        /// Per-signal tolerances, a TOML [tolerance] table of "MESSAGE.SIGNAL" = value.
        #[arg(long)]
        tolerances: Option<std::path::PathBuf>,
        /// How far a frame may be from the recorded one, µs [default: 0, virtual time is exact].
        #[arg(long, default_value_t = 0)]
        timing_us: u64,
        /// Play the log in real time on --iface and --io-iface to the unit under test there
        /// (the emulated binary or a real ECU, started fresh: its SecOC epoch must not be
        /// past the log's), instead of the emulated ECU in process. The unit keeps its own
        /// cycle: the log is played in step with it (each instant's frames just after its
        /// step of that instant, as the recording's bus gave them), frames pair at its
        /// phase, timing is held to the DBC's jitter bound per message, a value may match
        /// the recorded one a frame before or after.
        #[arg(long)]
        realtime: bool,
        /// With --realtime: compare from this time of the log on, s (the unit, running
        /// before the replay began, first takes the replay's inputs in).
        #[arg(long, default_value_t = 0.1)]
        from_s: f64,
    },
    /// Run a grid of scenario variants in parallel (see sweeps/).
    ///
    /// Writes DIR/sweep.csv (one row per run) and heatmaps of recovery rate, braking
    /// distance and peak slip over the first two axes, as PNG and SVG.
    /// Exit codes: 0 done (runs that failed are rows with an error), 2 bad usage or a bad sweep file.
    #[command(after_help = "Examples:
  plant sweep sweeps/speed-mu.toml --out runs/speed-mu   initial speed × road μ, table and heatmaps
  A sweep file's [grid] takes any numeric key of the scenario file (initial.speed_kmh, road.mu,
  params.SECTION.FIELD, the ECUs' params.hcu.slip_dump included) and driver.scale; a value is
  a number or a list: \"road.mu\" = [0.8, [0.8, 0.2]] (a uniform and a split road).")]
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

pub(crate) fn parse_ecu(s: &str) -> Result<dbc::NodeId, String> {
    match dbc::NodeId::from_name(s.trim()) {
        Some(n) if [dbc::NodeId::Vcu, dbc::NodeId::Hcu, dbc::NodeId::Mcu].contains(&n) => Ok(n),
        _ => Err(format!(
            "{s:?} is not one of the emulated ECUs: vcu, hcu, mcu"
        )),
    }
}

/// A list of DBC nodes.
#[derive(Clone, Debug)]
pub(crate) struct Nodes(pub(crate) Vec<dbc::NodeId>);

pub(crate) fn parse_nodes(s: &str) -> Result<Nodes, String> {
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

pub(crate) fn parse_speed(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if (0.0..=250.0).contains(&v) {
        Ok(v)
    } else {
        Err("the speed must lie in 0..250 km/h".into())
    }
}

pub(crate) fn parse_fraction(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err("the value must lie in 0..1".into())
    }
}

pub(crate) fn parse_mu(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("{s:?} is not a number"))?;
    if v > 0.0 && v <= 2.0 {
        Ok(v)
    } else {
        Err("μ must lie in (0, 2]".into())
    }
}

pub(crate) fn parse_profile(s: &str) -> Result<Driver, String> {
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
        points.push((t, z));
    }
    if points.is_empty() {
        return Err("give at least one TIME:Z point".into());
    }
    Driver::check_strength(&points).map_err(|(i, why)| format!("point {}: {why}", i + 1))?;
    Ok(Driver {
        points,
        ..Driver::default()
    })
}
