//! The IO side: runs a sans-IO [`Node`] on SocketCAN interfaces in real time.
//!
//! This is the only crate that opens sockets and reads the clock (the
//! monotonic clock, once per event). Node libraries never depend on it; their
//! thin binaries do.
//!
//! The real-time loop ([`rt::run_until`]) waits for whichever comes first: frames on
//! any attached interface (all that are queued, handed to `Node::handle_frame` with the
//! time of the wake-up), the node's `poll_at` deadline (then `Node::poll`, and the
//! frames it queued are written), or SIGINT/SIGTERM. Deadlines are absolute, on a
//! timerfd, so cyclic messages neither drift nor round to a millisecond. A lockstep
//! participant runs on the same loop ([`rt::run_lockstep_until`]).

use std::io;
use std::time::Duration as StdDuration;

pub mod log;
pub mod raw;
pub mod record;
pub mod rt;

pub use log::init as init_logging;

use dbc::Network;
use runtime::lockstep::Lockstep;
use runtime::{Instant, Node};

/// One network the node is attached to, and the interface that carries it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Attach {
    /// The network.
    pub network: Network,
    /// The SocketCAN interface, e.g. `vcan0` or `can0`.
    pub iface: String,
}

impl Attach {
    /// The network on its DBC's default interface.
    pub fn default_for(network: Network) -> Attach {
        Attach {
            network,
            iface: network.info().default_interface.to_string(),
        }
    }
}

/// Why the driver stopped.
#[derive(Debug)]
pub enum CanioError {
    /// An interface could not be opened.
    Open {
        /// Interface name.
        iface: String,
        /// The OS error.
        source: io::Error,
    },
    /// The loop could not set itself up (signals, timer).
    Setup {
        /// What it tried.
        what: &'static str,
        /// The OS error.
        source: io::Error,
    },
    /// An interface went away and did not come back.
    Gone {
        /// Interface name.
        iface: String,
        /// How long it was waited for.
        after: StdDuration,
    },
    /// Reading or writing an interface failed for good.
    Io {
        /// Interface name.
        iface: String,
        /// The OS error.
        source: io::Error,
    },
}

pub(crate) const ENODEV: i32 = nix::errno::Errno::ENODEV as i32;
const EAFNOSUPPORT: i32 = nix::errno::Errno::EAFNOSUPPORT as i32;
pub(crate) const ENETDOWN: i32 = nix::errno::Errno::ENETDOWN as i32;

impl core::fmt::Display for CanioError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CanioError::Open { iface, source } => match source.raw_os_error() {
                Some(ENODEV) if net_device_exists(iface) => write!(
                    f,
                    "{iface} is not a CAN interface (link type {}): name a CAN interface with --iface \
                     (vcan0, can0, ...; `ip -details link show type can` and `type vcan` list them)",
                    link_type(iface).map_or_else(|| "unknown".to_string(), |t| t.to_string())
                ),
                Some(ENODEV) if !can_loaded() => write!(
                    f,
                    "there is no CAN interface named {iface}, and this kernel has no CAN support loaded: \
                     load it (`sudo modprobe vcan` and `sudo scripts/vcan-up.sh {iface}`), or, where it has none \
                     (a container, CI, WSL), run in a Linux kernel with vcan as a process: \
                     `scripts/uml.sh scripts/run.sh SCENARIO` or `scripts/uml.sh sh -c 'BINARY ...'`"
                ),
                Some(ENODEV) => write!(
                    f,
                    "there is no CAN interface named {iface}: create it with `sudo scripts/vcan-up.sh {iface}` \
                     (or `ip link add dev {iface} type vcan && ip link set up {iface}`), or name another with --iface"
                ),
                Some(EAFNOSUPPORT) => write!(
                    f,
                    "cannot open {iface}: this kernel has no SocketCAN support (AF_CAN); load the can and vcan \
                     modules, or run on a Linux kernel with vcan as a process: scripts/uml.sh (User-Mode Linux)"
                ),
                Some(ENETDOWN) => write!(f, "CAN interface {iface} is down: `sudo ip link set up {iface}`"),
                _ => write!(f, "cannot open CAN interface {iface}: {source}"),
            },
            CanioError::Io { iface, source } => write!(f, "CAN interface {iface} failed: {source}"),
            CanioError::Setup { what, source } => write!(f, "cannot {what}: {source}"),
            CanioError::Gone { iface, after } => write!(
                f,
                "CAN interface {iface} disappeared and did not come back within {} s",
                after.as_secs()
            ),
        }
    }
}

impl std::error::Error for CanioError {}

/// True when a network device of this name exists, CAN or not.
fn net_device_exists(iface: &str) -> bool {
    !iface.contains('/') && std::path::Path::new("/sys/class/net").join(iface).exists()
}

/// The ARPHRD link type of a network device (280 is CAN).
fn link_type(iface: &str) -> Option<u32> {
    std::fs::read_to_string(
        std::path::Path::new("/sys/class/net")
            .join(iface)
            .join("type"),
    )
    .ok()?
    .trim()
    .parse()
    .ok()
}

/// True when the kernel's CAN core is loaded (`/proc/net/can` exists).
fn can_loaded() -> bool {
    std::path::Path::new("/proc/net/can").exists()
}

/// Traffic counts of a driver run.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DriverStats {
    /// Frames received and handed to the node.
    pub received: u64,
    /// Frames written.
    pub sent: u64,
    /// Frames the node queued that could not be written (transmit queue full).
    pub send_dropped: u64,
    /// Error, remote or FD frames received and ignored.
    pub ignored: u64,
    /// Times the driver woke up (a frame, the timer or a signal).
    pub wakeups: u64,
}

/// Each received message's report, logged once at the end: frames accepted, accepted
/// after a counter gap (frames lost on the way or in a full receive queue), rejected,
/// timeouts.
pub(crate) fn input_reports<N: Node + ?Sized>(node: &mut N) -> Vec<runtime::report::InputReport> {
    let name = node.id().name();
    node.input_counters()
        .into_iter()
        .map(|(input, c)| {
            tracing::info!(
                node = name,
                input,
                accepted = c.accepted,
                after_gap = c.after_gap,
                rejected = c.rejected(),
                timeouts = c.timeouts,
                stale = c.stale,
                "input counts"
            );
            let from = Network::ALL
                .iter()
                .flat_map(|n| n.info().messages.iter())
                .find(|m| m.name == input)
                .map_or("?", |m| m.transmitter.name());
            runtime::report::InputReport::new(input, from, &c)
        })
        .collect()
}

/// Write a stop report as JSON to `path`; a failure is logged (the run's data is in the
/// log too).
pub fn write_report(report: &runtime::report::StopReport, path: &std::path::Path) {
    let text = match serde_json::to_string_pretty(report) {
        Ok(t) => t,
        Err(e) => {
            tracing::error!("stop report not written: {e}");
            return;
        }
    };
    if let Err(e) = std::fs::write(path, text + "\n") {
        tracing::error!(file = %path.display(), "stop report not written: {e}");
    }
}

/// Read a scenario, parameter, fault or sweep file, refusing one larger than
/// [`runtime::toml_read::MAX_FILE_BYTES`] before it is read (`--params /dev/zero` is one
/// sentence, not an exhausted memory).
pub fn read_file(path: &std::path::Path) -> Result<String, String> {
    read_capped(path, runtime::toml_read::MAX_FILE_BYTES)
}

/// Read a text file of at most `max` bytes ([`runtime::toml_read::read_capped`]).
pub fn read_capped(path: &std::path::Path, max: u64) -> Result<String, String> {
    let f = std::fs::File::open(path).map_err(|e| e.to_string())?;
    runtime::toml_read::read_capped(f, max)
}

/// Which clock a node runs on.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Clock {
    /// The monotonic clock: cyclic tasks at the DBC periods (the mode a real ECU can join).
    #[default]
    Realtime,
    /// Virtual time from the plant's `SIM_Sync` (runtime::lockstep): bit-identical to the
    /// in-process run, as fast as the machine allows.
    Lockstep,
}

impl core::str::FromStr for Clock {
    type Err = String;
    fn from_str(s: &str) -> Result<Clock, String> {
        match s {
            "realtime" => Ok(Clock::Realtime),
            "lockstep" => Ok(Clock::Lockstep),
            other => Err(format!("{other:?} is not a clock: realtime or lockstep")),
        }
    }
}

impl core::fmt::Display for Clock {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Clock::Realtime => "realtime",
            Clock::Lockstep => "lockstep",
        })
    }
}

/// Run a node on `clock` until SIGINT/SIGTERM (or, on the lockstep clock, until the
/// plant ends the run): the body of every ECU binary. Exit codes as [`main_loop`]'s.
pub fn main_loop_on<N: Node>(
    node: N,
    attach: &[Attach],
    clock: Clock,
    report: Option<&std::path::Path>,
) -> std::process::ExitCode {
    let mut node = node;
    match clock {
        Clock::Realtime => main_loop_until(&mut node, attach, |_| false, report),
        Clock::Lockstep => {
            let name = node.id().name();
            let Some(mut f) = runtime::lockstep::Follower::new(node) else {
                eprintln!("error: {name} has no lockstep acknowledgement message in the DBC");
                return std::process::ExitCode::from(2);
            };
            tracing::info!(
                node = name,
                "waiting for SIM_Sync from the plant (plant --clock lockstep)"
            );
            block_on_lockstep(&mut f, attach)
        }
    }
}

/// The body of every ECU binary: build the node with `make` (its clock starting at the
/// given instant), wrap it with its scripted faults when `--faults FILE` says so, and
/// run it on `--clock`.
///
/// A crash without restart kills the process with SIGKILL, as a real crash would end
/// it. A crash with a restart keeps the process and starts a fresh node inside it after
/// the delay (so that a lockstep run stays the in-process run, bit for bit).
/// Exit codes: 0 stopped or the run ended, 1 an interface failed, 2 a bad fault file.
pub fn run_ecu<N: Node + 'static>(
    make: impl Fn(Instant) -> N + 'static,
    attach: &[Attach],
    common: &CommonArgs,
) -> std::process::ExitCode {
    if let Some(p) = common.rt_priority {
        if let Err(e) = set_rt_priority(p) {
            eprintln!("error: {e}");
            return std::process::ExitCode::from(1);
        }
    }
    let keys = match common.security_keys() {
        Ok(k) => k,
        Err(code) => return code,
    };
    let Some(path) = &common.faults else {
        return match secure(make(Instant::ZERO), &keys, common) {
            Ok(n) => main_loop_on(n, attach, common.clock, common.report.as_deref()),
            Err(code) => code,
        };
    };
    let name = path.display().to_string();
    let plan = match read_file(path)
        .map_err(|e| format!("cannot read the fault file {name}: {e}"))
        .and_then(|t| runtime::fault::parse(&t, &name).map_err(|e| e.to_string()))
    {
        Ok(p) if p.faults.is_empty() => {
            eprintln!(
                "error: {name} has no [[fault]] entries: nothing to apply (leave out --faults)"
            );
            return std::process::ExitCode::from(2);
        }
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    // SecOC inside the faults: a fault acts on what the unit puts on the wire; a restart
    // is a fresh unit, its SecOC state too. The keys were checked above (`secure`).
    let first = match secure(make(Instant::ZERO), &keys, common) {
        Ok(n) => n,
        Err(code) => return code,
    };
    let id = first.id();
    let (on, clock) = (!common.no_secoc, common.clock);
    let node = runtime::fault::Faulty::new(
        Box::new(first),
        Some(Box::new(move |at| {
            match secured(make(at), &keys, on, clock) {
                Ok(n) => Box::new(n) as Box<dyn Node>,
                Err(_) => Box::new(make(at)) as Box<dyn Node>,
            }
        })),
        &plan.faults,
        plan.seed,
    );
    for f in node.faults() {
        tracing::info!(node = id.name(), fault = %f.describe(), "scripted fault");
    }
    let fatal = |n: &runtime::fault::Faulty| n.crashed() && !n.restarts();
    let code = match common.clock {
        Clock::Realtime => {
            let mut node = node;
            let code = main_loop_until(&mut node, attach, fatal, common.report.as_deref());
            if !fatal(&node) {
                return code;
            }
            code
        }
        Clock::Lockstep => {
            let Some(mut f) = runtime::lockstep::Follower::new(node) else {
                eprintln!(
                    "error: {} has no lockstep acknowledgement message in the DBC",
                    id.name()
                );
                return std::process::ExitCode::from(2);
            };
            let code = block_on_lockstep_until(&mut f, attach, |f| fatal(f.node()));
            if !fatal(f.node()) {
                return code;
            }
            code
        }
    };
    tracing::warn!(
        node = id.name(),
        "scripted crash: the process kills itself with SIGKILL"
    );
    let _ = nix::sys::signal::raise(nix::sys::signal::Signal::SIGKILL);
    code
}

fn secure<N: Node>(
    n: N,
    keys: &runtime::uds::Keys,
    common: &CommonArgs,
) -> Result<runtime::secoc::Secured<N>, std::process::ExitCode> {
    secured(n, keys, !common.no_secoc, common.clock)
}

/// `n` with SecOC when `on` (`runtime::secoc`; its epoch base as [`epoch_base`] gives it);
/// a key missing from the file is one line, exit 2.
pub fn secured<N: Node>(
    n: N,
    keys: &runtime::uds::Keys,
    on: bool,
    clock: Clock,
) -> Result<runtime::secoc::Secured<N>, std::process::ExitCode> {
    runtime::secoc::Secured::new_if(on, n, keys, epoch_base(clock)).map_err(|e| {
        eprintln!("error: {e}");
        std::process::ExitCode::from(2)
    })
}

/// The keys of the key file `path` (keys/dev.toml's shape), or the development keys
/// without one; a file that cannot be read or used is one line on stderr, exit 2.
pub fn load_keys(
    path: Option<&std::path::Path>,
) -> Result<runtime::uds::Keys, std::process::ExitCode> {
    let Some(path) = path else {
        return Ok(runtime::uds::Keys::dev());
    };
    let name = path.display().to_string();
    let text = read_file(path).map_err(|e| {
        eprintln!("error: cannot read the key file {name}: {e}");
        std::process::ExitCode::from(2)
    })?;
    runtime::uds::Keys::parse(&text, &name).map_err(|e| {
        eprintln!("error: {e}");
        std::process::ExitCode::from(2)
    })
}

/// Run a lockstep participant until the run ends or SIGINT/SIGTERM; exit 0, or 1 when an
/// interface failed.
pub fn block_on_lockstep<L: Lockstep + ?Sized>(
    l: &mut L,
    attach: &[Attach],
) -> std::process::ExitCode {
    block_on_lockstep_until(l, attach, |_| false)
}

/// As [`block_on_lockstep`], and also stops once `done(l)` is true.
pub fn block_on_lockstep_until<L: Lockstep + ?Sized>(
    l: &mut L,
    attach: &[Attach],
    done: impl Fn(&L) -> bool,
) -> std::process::ExitCode {
    match rt::run_lockstep_until(l, attach, done) {
        Ok(_) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::from(1)
        }
    }
}

/// Run a node until SIGINT/SIGTERM or until `done(node)`, and write its stop report to
/// `report` when given; the exit code as [`main_loop`]'s.
pub fn main_loop_until<N: Node + ?Sized>(
    node: &mut N,
    attach: &[Attach],
    done: impl Fn(&N) -> bool,
    report: Option<&std::path::Path>,
) -> std::process::ExitCode {
    match rt::run_until(node, attach, done) {
        Ok(r) => {
            if let Some(path) = report {
                write_report(&r, path);
            }
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::from(1)
        }
    }
}

/// Put this thread on SCHED_FIFO at `priority` (1-99) and lock the process's memory
/// (so that a page fault does not stall a cycle). One sentence when the system refuses.
pub fn set_rt_priority(priority: u8) -> Result<(), String> {
    use thread_priority::{
        set_thread_priority_and_policy, thread_native_id, RealtimeThreadSchedulePolicy,
        ThreadPriority, ThreadPriorityValue, ThreadSchedulePolicy,
    };
    let value = ThreadPriorityValue::try_from(priority)
        .map_err(|e| format!("--rt-priority {priority}: {e}"))?;
    set_thread_priority_and_policy(
        thread_native_id(),
        ThreadPriority::Crossplatform(value),
        ThreadSchedulePolicy::Realtime(RealtimeThreadSchedulePolicy::Fifo),
    )
    .map_err(|e| {
        format!(
            "--rt-priority {priority}: SCHED_FIFO is not permitted here ({e:?}): run as root, \
             grant CAP_SYS_NICE, or raise the real-time priority limit (`ulimit -r {priority}`)"
        )
    })?;
    use nix::sys::mman::{mlockall, MlockAllFlags};
    if let Err(e) = mlockall(MlockAllFlags::MCL_CURRENT | MlockAllFlags::MCL_FUTURE) {
        tracing::warn!("--rt-priority: memory not locked ({e}); page faults may stall a cycle");
    }
    tracing::info!(priority, "running on SCHED_FIFO");
    Ok(())
}

/// The options every node binary shares (flatten into its `clap` arguments).
#[derive(Clone, Debug, clap::Args)]
pub struct CommonArgs {
    /// realtime: cyclic tasks on the monotonic clock at the DBC periods (a real ECU can
    /// join); lockstep: step on the plant's SIM_Sync, bit-identical to the in-process run.
    #[arg(long, default_value_t = Clock::Realtime)]
    pub clock: Clock,
    /// More log output (-v debug, -vv trace). RUST_LOG overrides.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Only warnings and errors.
    #[arg(short, long, global = true)]
    pub quiet: bool,
    /// Run on SCHED_FIFO at this priority (1-99) with memory locked: needs root,
    /// CAP_SYS_NICE or an RLIMIT_RTPRIO (`ulimit -r`) at least this high.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u8).range(1..=99))]
    pub rt_priority: Option<u8>,
    /// Apply the scripted faults of this scenario file (its `[[fault]]` entries for this
    /// node, seeded by `run.seed`), as the in-process run does.
    #[arg(long, value_name = "SCENARIO")]
    pub faults: Option<std::path::PathBuf>,
    /// Calibrate this ECU from a scenario file: its [params.vcu], [params.hcu] or
    /// [params.mcu] table (the VCU's mass and the HCU's wheel radius follow the car's
    /// [params.body] mass_kg and [params.wheel] radius_m unless set), as the in-process
    /// run does.
    #[arg(long, value_name = "SCENARIO")]
    pub params: Option<std::path::PathBuf>,
    /// At the stop, write this node's stop report (JSON: per input its frames accepted,
    /// rejected by reason and timed out, each fall-back, the late polls with their times,
    /// each interface) to FILE; `verdict` (scripts/run.sh) judges a run by these.
    #[arg(long, value_name = "FILE")]
    pub report: Option<std::path::PathBuf>,
    /// Take this ECU's SecurityAccess key (UDS 0x27) and the SecOC keys of the messages it
    /// sends and receives from FILE (keys/dev.toml's shape: `[VCU] security_access = "32
    /// hex digits"`, `[secoc] VCU_BrakeCmd = "..."`); without it the development keys of
    /// keys/dev.toml, which are not secret.
    #[arg(long, value_name = "FILE")]
    pub keys: Option<std::path::PathBuf>,
    /// Send and take the authenticated messages without SecOC (no authenticator frames, no
    /// check): for a bus whose other units do not speak it. Every emulated node of a run
    /// must agree (scripts/run.sh --no-secoc).
    #[arg(long)]
    pub no_secoc: bool,
}

impl CommonArgs {
    /// Set up logging as the options say.
    pub fn init_logging(&self) {
        init_logging(self.verbose, self.quiet);
    }

    /// This ECU's calibration: `from(text, file)` on the `--params` file, the
    /// default without one. A file that cannot be read or used is one line on
    /// stderr and exit status 2.
    pub fn calibration<P: Default>(
        &self,
        from: impl Fn(&runtime::toml_read::Doc<'_>) -> Result<P, runtime::params::ParamError>,
    ) -> Result<P, std::process::ExitCode> {
        let Some(path) = &self.params else {
            return Ok(P::default());
        };
        let name = path.display().to_string();
        let text = read_file(path).map_err(|e| {
            eprintln!("error: cannot read the parameter file {name}: {e}");
            std::process::ExitCode::from(2)
        })?;
        let p = runtime::toml_read::Doc::parse(&text, &name)
            .and_then(|doc| from(&doc))
            .map_err(|e| {
                eprintln!("error: {e}");
                std::process::ExitCode::from(2)
            })?;
        tracing::info!(file = %name, "calibration from the scenario file");
        Ok(p)
    }
}

impl CommonArgs {
    /// The key file's keys (`--keys`), the development keys without one. A file that
    /// cannot be read or used is one line on stderr and exit status 2.
    pub fn security_keys(&self) -> Result<runtime::uds::Keys, std::process::ExitCode> {
        load_keys(self.keys.as_deref())
    }
}

/// The first SecOC epoch of a sync master (`runtime::secoc`): 0 on the lockstep clock (the
/// run is the in-process one, bit for bit); in real time the wall clock in sync cycles
/// (100 ms) since 2025-01-01, so that a later run or a restarted master starts above every
/// epoch a receiver (or a recording) has seen.
pub fn epoch_base(clock: Clock) -> u32 {
    match clock {
        Clock::Lockstep => 0,
        Clock::Realtime => {
            const SINCE_S: u64 = 1_735_689_600; // 2025-01-01T00:00:00Z
            let cycle_ms = runtime::secoc::sync_message().cycle_time_ms.max(1) as u128;
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| {
                    ((d.as_millis().saturating_sub(u128::from(SINCE_S) * 1000)) / cycle_ms) as u32
                })
        }
    }
}

/// 64 bits from the system's random source (the SecurityAccess seeds'), or from the
/// clock when it cannot be read.
pub fn entropy() -> u64 {
    use std::io::Read;
    let mut b = [0u8; 8];
    match std::fs::File::open("/dev/urandom").and_then(|mut f| f.read_exact(&mut b)) {
        Ok(()) => u64::from_le_bytes(b),
        Err(_) => std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0x5EED, |d| d.as_nanos() as u64),
    }
}

/// Run a node on its interfaces until SIGINT/SIGTERM: the body of every node binary.
///
/// Returns the process exit code: 0 after a clean stop, 1 when an interface
/// failed (the error is logged as one sentence).
pub fn main_loop<N: Node + ?Sized>(node: &mut N, attach: &[Attach]) -> std::process::ExitCode {
    main_loop_until(node, attach, |_| false, None)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `--iface lo` is a device, but not a CAN one: the error says so instead of
    /// suggesting to create it as a vcan (Linux: loopback's link type is 772).
    #[test]
    fn a_device_that_is_not_can_is_named_as_such() {
        if !std::path::Path::new("/sys/class/net/lo").exists() {
            return; // not Linux with sysfs: nothing to check
        }
        assert!(net_device_exists("lo"));
        assert!(!net_device_exists("no-such-if0") && !net_device_exists("../lo"));
        assert_eq!(link_type("lo"), Some(772));
        let e = CanioError::Open {
            iface: "lo".into(),
            source: io::Error::from(nix::errno::Errno::ENODEV),
        };
        assert!(
            e.to_string()
                .starts_with("lo is not a CAN interface (link type 772)"),
            "{e}"
        );
    }
}
