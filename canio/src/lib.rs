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
//! timerfd, so cyclic messages neither drift nor round to a millisecond. The lockstep
//! participant ([`run_lockstep`]) runs on tokio.

use std::future::Future;
use std::io;
use std::pin::Pin;
use std::time::Duration as StdDuration;

pub mod log;
pub mod raw;
pub mod rt;

pub use log::init as init_logging;

use dbc::{Frame, Network};
use runtime::lockstep::{Drive, Lockstep};
use runtime::{Instant, Node, Outbox};
use socketcan::tokio::CanSocket;
use socketcan::{CanFrame, EmbeddedFrame};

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

pub(crate) const ENODEV: i32 = 19;
const EAFNOSUPPORT: i32 = 97;
pub(crate) const ENETDOWN: i32 = 100;

impl core::fmt::Display for CanioError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            CanioError::Open { iface, source } => match source.raw_os_error() {
                Some(ENODEV) => write!(
                    f,
                    "there is no CAN interface named {iface}{}: create it with `sudo scripts/vcan-up.sh {iface}` \
                     (or `ip link add dev {iface} type vcan && ip link set up {iface}`), or name another with --iface",
                    if can_loaded() { "" } else { " (and this kernel has no CAN support loaded)" }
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
}

type Recv<'a> = Pin<Box<dyn Future<Output = (Network, &'a str, io::Result<CanFrame>)> + 'a>>;

struct Port {
    network: Network,
    iface: String,
    sock: CanSocket,
}

/// Open every interface, or say clearly which one failed and why.
fn open_all(attach: &[Attach]) -> Result<Vec<Port>, CanioError> {
    attach
        .iter()
        .map(|a| {
            CanSocket::open(&a.iface)
                .map(|sock| Port {
                    network: a.network,
                    iface: a.iface.clone(),
                    sock,
                })
                .map_err(|source| CanioError::Open {
                    iface: a.iface.clone(),
                    source,
                })
        })
        .collect()
}

fn to_socketcan(f: &Frame) -> Option<CanFrame> {
    CanFrame::new(f.id(), f.data())
}

fn from_socketcan(f: &CanFrame) -> Option<Frame> {
    match f {
        CanFrame::Data(d) => Frame::new(d.id(), d.data()),
        _ => None,
    }
}

/// Log, once at the end, what each received message went through: frames accepted,
/// accepted after a counter gap (frames lost on the way or in a full receive queue),
/// rejected, and timeouts.
pub(crate) fn report_inputs<N: Node + ?Sized>(node: &mut N) {
    let name = node.id().name();
    for (input, c) in node.input_counters() {
        tracing::info!(
            node = name,
            input,
            accepted = c.accepted,
            after_gap = c.after_gap,
            rejected = c.rejected(),
            timeouts = c.timeouts,
            "input counts"
        );
    }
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

/// How long a lockstep write waits for room in a full transmit queue before it fails.
const LOCKSTEP_WRITE_PATIENCE: StdDuration = StdDuration::from_secs(2);

/// Run a lockstep participant (runtime::lockstep) until the run ends or `shutdown` resolves.
///
/// Unlike the real-time loop, a full transmit queue is waited out, not dropped: a lost
/// frame would stop the clock.
pub async fn run_lockstep<L: Lockstep + ?Sized>(
    l: &mut L,
    attach: &[Attach],
    shutdown: impl Future<Output = ()>,
    done: impl Fn(&L) -> bool,
) -> Result<DriverStats, CanioError> {
    let ports = open_all(attach)?;
    for p in &ports {
        tracing::info!(node = l.name(), network = p.network.info().name, iface = %p.iface, "attached (lockstep clock)");
    }
    let origin = tokio::time::Instant::now();
    let wall = || Instant::from_micros(origin.elapsed().as_micros() as u64);
    let mut out = Outbox::new();
    let mut stats = DriverStats::default();
    tokio::pin!(shutdown);
    loop {
        let drive = l.drive(wall(), &mut out);
        for (network, f) in out.drain() {
            let Some(port) = ports.iter().find(|p| p.network == network) else {
                stats.send_dropped += 1;
                continue;
            };
            let Some(cf) = to_socketcan(&f) else {
                stats.send_dropped += 1;
                continue;
            };
            let give_up = tokio::time::Instant::now() + LOCKSTEP_WRITE_PATIENCE;
            loop {
                match port.sock.try_write_frame(cf) {
                    Ok(()) => {
                        stats.sent += 1;
                        break;
                    }
                    Err(e)
                        if (e.kind() == io::ErrorKind::WouldBlock
                            || e.raw_os_error() == Some(105))
                            && tokio::time::Instant::now() < give_up =>
                    {
                        tokio::time::sleep(StdDuration::from_micros(200)).await;
                    }
                    Err(source) => {
                        return Err(CanioError::Io {
                            iface: port.iface.clone(),
                            source,
                        })
                    }
                }
            }
        }
        if drive == Drive::Ended || done(l) {
            tracing::info!(
                node = l.name(),
                received = stats.received,
                sent = stats.sent,
                "lockstep run over"
            );
            return Ok(stats);
        }
        let wake = l.wake_at();
        let sleep = async {
            match wake {
                Some(t) => {
                    tokio::time::sleep_until(origin + StdDuration::from_micros(t.as_micros())).await
                }
                None => futures::future::pending().await,
            }
        };
        let recv = futures::future::select_all(ports.iter().map(|p| {
            let fut: Recv<'_> =
                Box::pin(async move { (p.network, p.iface.as_str(), p.sock.read_frame().await) });
            fut
        }));
        tokio::select! {
            biased;
            () = &mut shutdown => {
                tracing::info!(node = l.name(), received = stats.received, sent = stats.sent, "stopping");
                return Ok(stats);
            }
            ((network, iface, r), _, _) = recv => {
                match r {
                    Ok(cf) => match from_socketcan(&cf) {
                        Some(f) => {
                            stats.received += 1;
                            l.handle_frame(network, &f);
                        }
                        None => stats.ignored += 1,
                    },
                    Err(e) if e.kind() == io::ErrorKind::WouldBlock || e.kind() == io::ErrorKind::Interrupted => {}
                    Err(source) => return Err(CanioError::Io { iface: iface.to_string(), source }),
                }
                // Take whatever else is already queued before driving: one drive per batch,
                // not per frame (fewer wake-ups; the order per socket is kept).
                loop {
                    let mut any = false;
                    for p in &ports {
                        while let Ok(cf) = p.sock.try_read_frame() {
                            any = true;
                            match from_socketcan(&cf) {
                                Some(f) => {
                                    stats.received += 1;
                                    l.handle_frame(p.network, &f);
                                }
                                None => stats.ignored += 1,
                            }
                        }
                    }
                    if !any {
                        break;
                    }
                }
            }
            () = sleep => {}
        }
    }
}

/// Run a node on `clock` until SIGINT/SIGTERM (or, on the lockstep clock, until the
/// plant ends the run): the body of every ECU binary. Exit codes as [`main_loop`]'s.
pub fn main_loop_on<N: Node>(node: N, attach: &[Attach], clock: Clock) -> std::process::ExitCode {
    let mut node = node;
    match clock {
        Clock::Realtime => main_loop(&mut node, attach),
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
    let Some(path) = &common.faults else {
        return main_loop_on(make(Instant::ZERO), attach, common.clock);
    };
    let name = path.display().to_string();
    let plan = match std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read the fault file {name}: {e}"))
        .and_then(|t| runtime::fault::parse(&t, &name).map_err(|e| e.to_string()))
    {
        Ok(p) => p,
        Err(e) => {
            eprintln!("error: {e}");
            return std::process::ExitCode::from(2);
        }
    };
    let first = make(Instant::ZERO);
    let id = first.id();
    let node = runtime::fault::Faulty::new(
        Box::new(first),
        Some(Box::new(move |at| Box::new(make(at)) as Box<dyn Node>)),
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
            let code = main_loop_until(&mut node, attach, fatal);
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
    block_on(run_lockstep(l, attach, shutdown_signal(), done))
}

/// Run a node until SIGINT/SIGTERM or until `done(node)`; the exit code as [`main_loop`]'s.
pub fn main_loop_until<N: Node + ?Sized>(
    node: &mut N,
    attach: &[Attach],
    done: impl Fn(&N) -> bool,
) -> std::process::ExitCode {
    match rt::run_until(node, attach, done) {
        Ok(_) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::ExitCode::from(1)
        }
    }
}

/// Run a driver future on a single-threaded runtime: exit 0 when it ends well, 1 (and
/// one sentence on stderr) when an interface failed or the runtime cannot start.
fn block_on<T>(fut: impl Future<Output = Result<T, CanioError>>) -> std::process::ExitCode {
    let rt = match tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
    {
        Ok(rt) => rt,
        Err(e) => {
            tracing::error!("cannot start the async runtime: {e}");
            return std::process::ExitCode::from(1);
        }
    };
    match rt.block_on(fut) {
        Ok(_) => std::process::ExitCode::SUCCESS,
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

/// Resolves on SIGINT or SIGTERM.
pub async fn shutdown_signal() {
    use tokio::signal::unix::{signal, SignalKind};
    let term = signal(SignalKind::terminate());
    let int = signal(SignalKind::interrupt());
    match (term, int) {
        (Ok(mut t), Ok(mut i)) => {
            tokio::select! {
                _ = t.recv() => tracing::info!("SIGTERM"),
                _ = i.recv() => tracing::info!("SIGINT"),
            }
        }
        _ => {
            let _ = tokio::signal::ctrl_c().await;
        }
    }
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
    /// Apply the scripted faults of this scenario file (its [[fault]] entries for this
    /// node, seeded by run.seed), as the in-process run does.
    #[arg(long, value_name = "SCENARIO")]
    pub faults: Option<std::path::PathBuf>,
}

impl CommonArgs {
    /// Set up logging as the options say.
    pub fn init_logging(&self) {
        init_logging(self.verbose, self.quiet);
    }
}

/// Run a node on its interfaces until SIGINT/SIGTERM: the body of every node binary.
///
/// Returns the process exit code: 0 after a clean stop, 1 when an interface
/// failed (the error is logged as one sentence).
pub fn main_loop<N: Node + ?Sized>(node: &mut N, attach: &[Attach]) -> std::process::ExitCode {
    main_loop_until(node, attach, |_| false)
}
