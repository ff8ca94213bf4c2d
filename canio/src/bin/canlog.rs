//! `canlog`: record CAN interfaces in `candump -L`'s format, a batch of frames per
//! system call (see `canio::record`).
//!
//!     canlog [IFACE]... [-r BYTES] [--gaps FILE] > bus.log
//!
//! Every `--linger` (50 ms) it takes what the sockets hold, a batch per call: the receive
//! buffer (`-r`) must hold that much traffic (a lockstep run, some 15,000 frames a second:
//! `-r 33554432`, as `scripts/run.sh` gives it; a loss is reported, never silent). The lines are candump's, byte for byte (receive timestamp, interface, frame), so any
//! tool that reads candump logs reads them. Frames the kernel drops from a full receive
//! queue are counted and, with `--gaps`, each loss is a line `UNIX_SECONDS WHY` of that
//! file (what `verdict --recorder` reads), so that a hole in the log is known. The kernel
//! tells a socket's losses with the next frame it queues there (as candump's DROPCOUNT).
//!
//! Exit codes: 0 stopped by SIGINT or SIGTERM (everything taken so far is written),
//! 1 an interface cannot be opened or failed (it went down: one line says which and
//! what to do), 2 bad usage.

use std::io::Write;
use std::os::fd::AsFd;
use std::process::ExitCode;
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use canio::record::{RecordSocket, BATCH};
use clap::Parser;
use nix::poll::{PollFd, PollFlags, PollTimeout};
use nix::sys::signal::{SigSet, Signal};
use nix::sys::signalfd::{SfdFlags, SignalFd};

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Record CAN interfaces as candump -L does (the same lines), taking a batch of frames \
             per system call.",
    after_help = "Examples:\n  canlog vcan0 vcan1 > bus.log\n  canlog -r 33554432 vcan0 vcan1 --gaps gaps.txt > bus.log\n  \
                  canlog vcan0 | conformance -\n\n\
                  Exit codes: 0 stopped by SIGINT or SIGTERM, 1 an interface cannot be opened or failed, 2 bad usage."
)]
struct Args {
    /// The interfaces to record (at most 16).
    #[arg(default_values_t = ["vcan0".to_string(), "vcan1".to_string()])]
    ifaces: Vec<String>,
    /// Each socket's receive buffer in bytes (as candump -r; root may exceed rmem_max).
    #[arg(short = 'r', long, value_name = "BYTES")]
    rcvbuf: Option<usize>,
    /// Append a line `UNIX_SECONDS WHY` to FILE for every loss: frames the kernel dropped
    /// from a full receive queue, an interface that failed.
    #[arg(long, value_name = "FILE")]
    gaps: Option<std::path::PathBuf>,
    /// After taking what was queued, wait this long (ms) before looking again, so that
    /// frames gather and are taken a batch per call rather than one per wake-up (the kernel
    /// keeps each frame's receive time: the lines do not depend on when they are taken).
    #[arg(long, value_name = "MS", default_value_t = 50, value_parser = clap::value_parser!(u64).range(0..=1000))]
    linger: u64,
}

/// Written out at least this often while frames come (a reader follows the log live).
const FLUSH_EVERY: Duration = Duration::from_millis(200);
/// Written out when this much has gathered.
const FLUSH_AT: usize = 1 << 16;

fn unix_now() -> f64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

fn gap(file: Option<&std::path::Path>, why: &str) {
    eprintln!("canlog: {why}");
    if let Some(path) = file {
        let line = format!("{:.6} {why}\n", unix_now());
        let ok = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(path)
            .and_then(|mut f| f.write_all(line.as_bytes()));
        if let Err(e) = ok {
            eprintln!("canlog: cannot write {}: {e}", path.display());
        }
    }
}

/// SIGINT and SIGTERM on a signalfd, and a recording socket on each interface; the exit
/// code when either fails (said on stderr).
fn open(args: &Args) -> Result<(SignalFd, Vec<RecordSocket>), ExitCode> {
    let mut mask = SigSet::empty();
    mask.add(Signal::SIGINT);
    mask.add(Signal::SIGTERM);
    let signals = match mask
        .thread_block()
        .and_then(|()| SignalFd::with_flags(&mask, SfdFlags::SFD_NONBLOCK | SfdFlags::SFD_CLOEXEC))
    {
        Ok(s) => s,
        Err(e) => {
            eprintln!("canlog: cannot take SIGINT and SIGTERM: {e}");
            return Err(ExitCode::from(1));
        }
    };
    let mut socks = Vec::new();
    for iface in &args.ifaces {
        match RecordSocket::open(iface, args.rcvbuf) {
            Ok(s) => socks.push(s),
            Err(source) => {
                let e = canio::CanioError::Open {
                    iface: iface.clone(),
                    source,
                };
                eprintln!("canlog: {e}");
                return Err(ExitCode::from(1));
            }
        }
    }
    Ok((signals, socks))
}

/// Read everything socket `s` holds into `text`, saying in the gaps file what the kernel
/// dropped since the last read; an error (said there too) ends the recording.
fn drain(
    s: &mut RecordSocket,
    text: &mut String,
    dropped: &mut u32,
    gaps: Option<&std::path::Path>,
) -> Result<(), ()> {
    loop {
        match s.take(text) {
            Ok(t) => {
                if let Some(total) = t.dropped_total {
                    if total > *dropped {
                        let new = total - *dropped;
                        *dropped = total;
                        gap(
                            gaps,
                            &format!(
                                "{}: the kernel dropped {new} frames from the full receive queue ({total} in all)",
                                s.iface()
                            ),
                        );
                    }
                }
                if t.frames + t.odd < BATCH {
                    return Ok(());
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
            Err(e) => {
                gap(gaps, &format!("{}: read: {e}", s.iface()));
                return Err(());
            }
        }
    }
}

fn main() -> ExitCode {
    let args = Args::parse();
    if args.ifaces.len() > 16 {
        eprintln!("canlog: at most 16 interfaces, not {}", args.ifaces.len());
        return ExitCode::from(2);
    }
    let (signals, mut socks) = match open(&args) {
        Ok(x) => x,
        Err(code) => return code,
    };
    let gaps = args.gaps.as_deref();
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let mut text = String::with_capacity(FLUSH_AT + BATCH * 96);
    let mut dropped = vec![0u32; socks.len()];
    let mut last_flush = Instant::now();
    let mut code = ExitCode::SUCCESS;
    'run: loop {
        let mut fds: Vec<PollFd<'_>> = socks
            .iter()
            .map(|s| PollFd::new(s.fd(), PollFlags::POLLIN))
            .collect();
        fds.push(PollFd::new(signals.as_fd(), PollFlags::POLLIN));
        let timeout = if text.is_empty() {
            PollTimeout::NONE
        } else {
            PollTimeout::try_from(FLUSH_EVERY).unwrap_or(PollTimeout::NONE)
        };
        match nix::poll::poll(&mut fds, timeout) {
            Ok(_) | Err(nix::errno::Errno::EINTR) => {}
            Err(e) => {
                eprintln!("canlog: poll: {e}");
                code = ExitCode::from(1);
                break;
            }
        }
        let ready: Vec<bool> = fds
            .iter()
            .map(|f| f.revents().is_some_and(|r| !r.is_empty()))
            .collect();
        drop(fds);
        for (i, s) in socks.iter_mut().enumerate() {
            if !ready[i] {
                continue;
            }
            if drain(s, &mut text, &mut dropped[i], gaps).is_err() {
                code = ExitCode::from(1);
                break 'run;
            }
        }
        let stop = ready[socks.len()];
        if text.len() >= FLUSH_AT || last_flush.elapsed() >= FLUSH_EVERY || stop {
            if let Err(e) = out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
                eprintln!("canlog: cannot write the log: {e}");
                return ExitCode::from(1);
            }
            text.clear();
            last_flush = Instant::now();
        }
        if stop {
            break;
        }
        std::thread::sleep(Duration::from_millis(args.linger));
    }
    if let Err(e) = out.write_all(text.as_bytes()).and_then(|()| out.flush()) {
        eprintln!("canlog: cannot write the log: {e}");
        return ExitCode::from(1);
    }
    code
}
