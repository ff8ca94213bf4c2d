//! The real-time loop: a sans-IO [`Node`] on SocketCAN interfaces, on the monotonic clock.
//!
//! One thread, one `poll(2)` over the sockets, a timer and a signal descriptor:
//! - the node's `poll_at` is an absolute `CLOCK_MONOTONIC` deadline on a timerfd
//!   (nanosecond resolution; re-armed only when the deadline changes);
//! - per wake-up the clock is read once, every socket that has frames is drained with
//!   `recvmmsg` (up to [`raw::BATCH`] frames a call) and each frame handed to the node
//!   stamped with that time, then the node is polled if due and its frames written with
//!   one `sendmmsg` per interface;
//! - each socket takes only what the node receives (`Node::receives`, from the DBC), so
//!   the kernel drops everything else before it costs a wake-up;
//! - SIGINT and SIGTERM arrive on a signalfd, so no handler runs inside the loop;
//! - an interface that goes down (`ENETDOWN`, as after `ip link set down` or a bus-off)
//!   does not stop the node: it keeps running (its inputs time out into its safe state),
//!   its frames for that interface are counted as dropped, and the socket is reopened
//!   every [`REOPEN_EVERY`] until the interface is up again. An interface that is gone
//!   (`ENODEV`) for [`GONE_AFTER`] ends the run with an error.
//!
//! Nothing allocates per frame or per poll.

use std::io;
use std::os::fd::AsFd;
use std::time::Duration as StdDuration;

use dbc::Network;
use nix::poll::{PollFd, PollFlags, PollTimeout};
use nix::sys::signal::{SigSet, Signal};
use nix::sys::signalfd::{SfdFlags, SignalFd};
use nix::sys::time::TimeSpec;
use nix::sys::timerfd::{ClockId, Expiration, TimerFd, TimerFlags, TimerSetTimeFlags};
use runtime::{Instant, Node, Outbox};

use crate::raw::{self, RawCan};
use crate::{Attach, CanioError, DriverStats, ENETDOWN, ENODEV};

/// How often a node tries to reopen an interface that went down.
pub const REOPEN_EVERY: StdDuration = StdDuration::from_millis(100);
/// How long an interface may be missing altogether before the node gives up.
pub const GONE_AFTER: StdDuration = StdDuration::from_secs(10);

/// A node is on at most both networks.
const MAX_PORTS: usize = 2;

const ENXIO: i32 = 6;

/// One attached interface.
struct Port {
    network: Network,
    iface: String,
    ids: Vec<(u32, bool)>,
    sock: Option<RawCan>,
    /// Since when it is down, monotonic.
    down_since: Option<StdDuration>,
    next_reopen: StdDuration,
    /// Times it went down.
    downs: u64,
    /// The kernel's drop count at the last report, and the total so far over reopenings.
    overflow_seen: u32,
    overflow: u64,
}

fn monotonic() -> StdDuration {
    match nix::time::clock_gettime(nix::time::ClockId::CLOCK_MONOTONIC) {
        Ok(t) => StdDuration::from(t),
        Err(_) => StdDuration::ZERO,
    }
}

fn is_down(e: &io::Error) -> bool {
    matches!(e.raw_os_error(), Some(ENETDOWN | ENODEV | ENXIO))
}

impl Port {
    fn open(a: &Attach, ids: Vec<(u32, bool)>) -> Result<Port, CanioError> {
        let sock = RawCan::open(&a.iface, Some(&ids)).map_err(|source| CanioError::Open {
            iface: a.iface.clone(),
            source,
        })?;
        Ok(Port {
            network: a.network,
            iface: a.iface.clone(),
            ids,
            sock: Some(sock),
            down_since: None,
            next_reopen: StdDuration::ZERO,
            downs: 0,
            overflow_seen: 0,
            overflow: 0,
        })
    }

    /// The interface failed with `e`: down (keep going) or a hard error.
    fn failed(&mut self, node: &str, e: io::Error, wall: StdDuration) -> Result<(), CanioError> {
        if !is_down(&e) {
            return Err(CanioError::Io {
                iface: self.iface.clone(),
                source: e,
            });
        }
        self.sock = None;
        self.down_since = Some(wall);
        self.next_reopen = wall + REOPEN_EVERY;
        self.downs += 1;
        self.overflow_seen = 0;
        tracing::warn!(
            node,
            iface = %self.iface,
            times = self.downs,
            "CAN interface down ({e}): running on without it, reopening every {} ms",
            REOPEN_EVERY.as_millis()
        );
        Ok(())
    }

    /// Try to reopen a port that is down; an error only when it has been gone too long.
    fn try_reopen(&mut self, node: &str, wall: StdDuration) -> Result<(), CanioError> {
        let Some(since) = self.down_since else {
            return Ok(());
        };
        if wall < self.next_reopen {
            return Ok(());
        }
        self.next_reopen = wall + REOPEN_EVERY;
        if !iface_up(&self.iface) {
            if !iface_exists(&self.iface) && wall.saturating_sub(since) >= GONE_AFTER {
                return Err(CanioError::Gone {
                    iface: self.iface.clone(),
                    after: wall.saturating_sub(since),
                });
            }
            return Ok(());
        }
        match RawCan::open(&self.iface, Some(&self.ids)) {
            Ok(s) => {
                self.sock = Some(s);
                self.down_since = None;
                tracing::warn!(
                    node,
                    iface = %self.iface,
                    down_ms = wall.saturating_sub(since).as_millis() as u64,
                    times = self.downs,
                    "CAN interface back up: reopened"
                );
                Ok(())
            }
            Err(_) => Ok(()),
        }
    }

    /// Account a socket's drop count (`SO_RXQ_OVFL`, cumulative per socket).
    fn overflowed(&mut self, node: &str, total: u32) {
        if total > self.overflow_seen {
            let new = total - self.overflow_seen;
            self.overflow += u64::from(new);
            self.overflow_seen = total;
            tracing::warn!(node, iface = %self.iface, dropped = new, total = self.overflow, "receive queue overflowed: the kernel dropped frames");
        }
    }
}

fn iface_flags(iface: &str) -> Option<u32> {
    let s = std::fs::read_to_string(format!("/sys/class/net/{iface}/flags")).ok()?;
    u32::from_str_radix(s.trim().trim_start_matches("0x"), 16).ok()
}

fn iface_up(iface: &str) -> bool {
    iface_flags(iface).is_some_and(|f| f & 1 != 0)
}

fn iface_exists(iface: &str) -> bool {
    std::path::Path::new(&format!("/sys/class/net/{iface}")).exists()
}

/// Per-run counts, reported at the stop.
#[derive(Debug, Default)]
struct Counts {
    stats: DriverStats,
    wakeups: u64,
    polls: u64,
    /// Polls that came more than 1 ms / 5 ms after their deadline, and the latest.
    late_1ms: u64,
    late_5ms: u64,
    max_late_us: u64,
}

/// Run `node` on the interfaces until SIGINT/SIGTERM, or until `done(node)` is true
/// (checked after every wake-up). The node's time origin is the moment this is called.
pub fn run_until<N: Node + ?Sized>(
    node: &mut N,
    attach: &[Attach],
    done: impl Fn(&N) -> bool,
) -> Result<DriverStats, CanioError> {
    let name = node.id().name();
    let sys = |what: &'static str| {
        move |e: nix::errno::Errno| CanioError::Setup {
            what,
            source: e.into(),
        }
    };
    // Signals first, so that a Ctrl-C during the set-up is not lost.
    let mut mask = SigSet::empty();
    mask.add(Signal::SIGINT);
    mask.add(Signal::SIGTERM);
    mask.thread_block()
        .map_err(sys("block SIGINT and SIGTERM"))?;
    let signals = SignalFd::with_flags(&mask, SfdFlags::SFD_NONBLOCK | SfdFlags::SFD_CLOEXEC)
        .map_err(sys("create a signalfd"))?;
    let timer = TimerFd::new(
        ClockId::CLOCK_MONOTONIC,
        TimerFlags::TFD_NONBLOCK | TimerFlags::TFD_CLOEXEC,
    )
    .map_err(sys("create a timerfd"))?;

    if attach.len() > MAX_PORTS {
        return Err(CanioError::Setup {
            what: "attach more than two interfaces",
            source: io::Error::from(io::ErrorKind::InvalidInput),
        });
    }
    let mut ports = Vec::with_capacity(attach.len());
    for a in attach {
        let ids = raw::receive_ids(a.network, |m| node.receives(m));
        let p = Port::open(a, ids)?;
        tracing::info!(node = name, network = a.network.info().name, iface = %a.iface, filter = p.ids.len(), "attached");
        ports.push(p);
    }
    let origin = monotonic();
    let node_time =
        |wall: StdDuration| Instant::from_micros(wall.saturating_sub(origin).as_micros() as u64);
    let mut out = Outbox::new();
    let mut c = Counts::default();
    let mut armed: Option<Instant> = None;
    let mut readable = [false; MAX_PORTS];
    loop {
        let due = node.poll_at();
        if armed != Some(due) {
            let at = origin + StdDuration::from_micros(due.as_micros());
            timer
                .set(
                    Expiration::OneShot(TimeSpec::from_duration(at)),
                    TimerSetTimeFlags::TFD_TIMER_ABSTIME,
                )
                .map_err(sys("arm the timerfd"))?;
            armed = Some(due);
        }
        let any_down = ports.iter().any(|p| p.sock.is_none());
        let (sig_ready, timer_ready) = {
            // The signal, the timer, and each open socket (unused slots: the timer again).
            let fd = |i: usize| {
                let f = ports
                    .get(i)
                    .and_then(|p| p.sock.as_ref())
                    .map_or(timer.as_fd(), |s| s.fd());
                PollFd::new(f, PollFlags::POLLIN)
            };
            let mut fds = [
                PollFd::new(signals.as_fd(), PollFlags::POLLIN),
                PollFd::new(timer.as_fd(), PollFlags::POLLIN),
                fd(0),
                fd(1),
            ];
            let timeout = if any_down {
                PollTimeout::try_from(REOPEN_EVERY).unwrap_or(PollTimeout::NONE)
            } else {
                PollTimeout::NONE
            };
            match nix::poll::poll(&mut fds, timeout) {
                Ok(_) | Err(nix::errno::Errno::EINTR) => {}
                Err(e) => return Err(sys("poll")(e)),
            }
            let ready = |f: &PollFd<'_>| f.revents().is_some_and(|r| !r.is_empty());
            for (i, p) in ports.iter().enumerate() {
                readable[i] = p.sock.is_some() && ready(&fds[2 + i]);
            }
            (ready(&fds[0]), ready(&fds[1]))
        };
        c.wakeups += 1;
        let wall = monotonic();
        let t = node_time(wall);
        runtime::logtime::set(t);
        if sig_ready {
            if let Ok(Some(si)) = signals.read_signal() {
                let sig = Signal::try_from(si.ssi_signo as i32).map_or("a signal", |s| s.as_str());
                tracing::info!(node = name, "{sig}");
            }
            stop_report(node, &ports, &c, "stopping");
            return Ok(c.stats);
        }
        if timer_ready {
            armed = None;
        }
        for (i, p) in ports.iter_mut().enumerate() {
            if p.sock.is_none() {
                p.try_reopen(name, wall)?;
                continue;
            }
            if !readable[i] {
                continue;
            }
            // Drain: a full batch means more may be waiting.
            let network = p.network;
            while let Some(sock) = p.sock.as_mut() {
                match sock.recv(|f| node.handle_frame(t, network, &f)) {
                    Ok(r) => {
                        c.stats.received += r.frames as u64;
                        c.stats.ignored += r.ignored as u64;
                        if let Some(total) = r.overflow_total {
                            p.overflowed(name, total);
                        }
                        if r.frames + r.ignored < raw::BATCH {
                            break;
                        }
                    }
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                    Err(e) => {
                        p.failed(name, e, wall)?;
                        break;
                    }
                }
            }
        }
        let due = node.poll_at();
        if t >= due {
            let late = t.saturating_since(due).as_micros();
            c.late_1ms += u64::from(late > 1_000);
            c.late_5ms += u64::from(late > 5_000);
            c.max_late_us = c.max_late_us.max(late);
            node.poll(t, &mut out);
            c.polls += 1;
        }
        send_all(name, &mut ports, &mut out, &mut c.stats, wall)?;
        if done(node) {
            stop_report(node, &ports, &c, "done");
            return Ok(c.stats);
        }
    }
}

/// Write the outbox, one `sendmmsg` per interface and batch; what does not fit in the
/// transmit queue is dropped and counted (a real controller would lose it too).
fn send_all(
    name: &str,
    ports: &mut [Port],
    out: &mut Outbox,
    stats: &mut DriverStats,
    wall: StdDuration,
) -> Result<(), CanioError> {
    if out.is_empty() {
        return Ok(());
    }
    for p in ports.iter_mut() {
        let network = p.network;
        let mut frames = out
            .frames()
            .iter()
            .filter(|(net, _)| *net == network)
            .map(|(_, f)| f);
        let Some(first) = frames.next() else {
            continue;
        };
        let mut batch = [first; raw::BATCH];
        let mut n = 1;
        loop {
            for f in frames.by_ref() {
                batch[n] = f;
                n += 1;
                if n == raw::BATCH {
                    break;
                }
            }
            match p.sock.as_mut().map(|s| s.send(&batch[..n])) {
                None => stats.send_dropped += n as u64,
                Some(Ok(sent)) => {
                    stats.sent += sent as u64;
                    if sent < n {
                        stats.send_dropped += (n - sent) as u64;
                        tracing::warn!(node = name, iface = %p.iface, dropped = stats.send_dropped, "transmit queue full: frames dropped");
                    }
                }
                Some(Err(e)) => {
                    stats.send_dropped += n as u64;
                    p.failed(name, e, wall)?;
                }
            }
            match frames.next() {
                Some(f) => {
                    batch[0] = f;
                    n = 1;
                }
                None => break,
            }
        }
    }
    stats.send_dropped += out
        .frames()
        .iter()
        .filter(|(net, _)| !ports.iter().any(|p| p.network == *net))
        .count() as u64;
    out.clear();
    Ok(())
}

/// Log, once at the end, the traffic and what each received message went through.
fn stop_report<N: Node + ?Sized>(node: &mut N, ports: &[Port], c: &Counts, what: &str) {
    let name = node.id().name();
    let s = &c.stats;
    tracing::info!(
        node = name,
        received = s.received,
        sent = s.sent,
        dropped = s.send_dropped,
        wakeups = c.wakeups,
        polls = c.polls,
        late_1ms = c.late_1ms,
        late_5ms = c.late_5ms,
        max_late_us = c.max_late_us,
        "{what}"
    );
    for p in ports {
        tracing::info!(
            node = name,
            iface = %p.iface,
            rx_queue_overflow = p.overflow,
            down = p.downs,
            "interface counts"
        );
    }
    crate::report_inputs(node);
    crate::log::flush_suppressed();
}
