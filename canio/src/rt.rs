//! The real-time loop: a sans-IO [`Node`] on SocketCAN interfaces, on the monotonic clock.
//!
//! One thread, one `poll(2)` over the sockets, a timer and a signal descriptor:
//! - the node's `poll_at` is an absolute `CLOCK_MONOTONIC` deadline on a timerfd
//!   (nanosecond resolution; re-armed only when the deadline changes);
//! - per wake-up the clock is read once, every socket that has frames is drained with
//!   `recvmmsg` (up to [`raw::BATCH`] frames a call) and each frame handed to the node
//!   stamped with that time, then the node is polled if due and its frames written with
//!   one `sendmmsg` per interface;
//! - a wake-up a whole cycle of the node's fastest task after its deadline is a stall
//!   (the machine held every process): the node's time resumes at the missed deadline
//!   (`runtime::stall`), so it neither integrates nor judges time it did not run; each
//!   stall is in the stop report;
//! - each socket takes only what the node receives (`Node::receives`, from the DBC), so
//!   the kernel drops everything else before it costs a wake-up;
//! - SIGINT and SIGTERM arrive on a signalfd, so no handler runs inside the loop;
//! - an interface that goes down (`ENETDOWN`, as after `ip link set down` or a bus-off)
//!   does not stop the node: it keeps running (its inputs time out into its safe state),
//!   its frames for that interface are counted as dropped, and the socket is reopened
//!   every [`REOPEN_EVERY`] until the interface is up again. An interface that is gone
//!   (`ENODEV`) for [`GONE_AFTER`] ends the run with an error.
//!
//! Nothing allocates per frame or per poll but the receive headers, renewed after each
//! batch received (`raw::rx_headers`).

use std::io;
use std::os::fd::{AsFd, BorrowedFd};
use std::time::Duration as StdDuration;

use dbc::Network;
use nix::poll::{PollFd, PollFlags, PollTimeout};
use nix::sys::signal::{SigSet, Signal};
use nix::sys::signalfd::{SfdFlags, SignalFd};
use nix::sys::time::TimeSpec;
use nix::sys::timerfd::{ClockId, Expiration, TimerFd, TimerFlags, TimerSetTimeFlags};
use runtime::lockstep::{Drive, Lockstep};
use runtime::stall::StallClock;
use runtime::{Instant, Node, Outbox};

use crate::raw::{self, RawCan};
use crate::{Attach, CanioError, DriverStats, ENETDOWN, ENODEV};

/// How often a node tries to reopen an interface that went down.
pub const REOPEN_EVERY: StdDuration = StdDuration::from_millis(100);
/// How long an interface may be missing altogether before the node gives up.
pub const GONE_AFTER: StdDuration = StdDuration::from_secs(10);

/// A node is on at most both networks.
const MAX_PORTS: usize = 2;
/// Sockets one wait watches: a lockstep party's ports and their doorbells.
const MAX_WATCHED: usize = 2 * MAX_PORTS;

const ENXIO: i32 = nix::errno::Errno::ENXIO as i32;

/// One attached interface.
struct Port {
    network: Network,
    iface: String,
    /// The identifiers the kernel lets through (`None`: all).
    ids: Option<Vec<(u32, bool)>>,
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
    fn open(a: &Attach, ids: Option<Vec<(u32, bool)>>) -> Result<Port, CanioError> {
        let sock = RawCan::open(&a.iface, ids.as_deref()).map_err(|source| CanioError::Open {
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
        match RawCan::open(&self.iface, self.ids.as_deref()) {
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
    /// The polls and how late they came (with the late ones' times).
    polls: runtime::report::PollReport,
}

/// What the loop waits on besides the sockets: SIGINT/SIGTERM on a signalfd, and a
/// timerfd on an absolute `CLOCK_MONOTONIC` deadline (re-armed only when it changes).
struct Waiter {
    signals: SignalFd,
    timer: TimerFd,
    armed: Option<Option<StdDuration>>,
}

/// Why [`Waiter::wait`] returned.
struct Woke {
    /// SIGINT or SIGTERM came (its name).
    signal: Option<&'static str>,
    /// The monotonic clock at the wake-up: the one read of it per wake-up.
    wall: StdDuration,
}

fn setup_error(what: &'static str) -> impl Fn(nix::errno::Errno) -> CanioError {
    move |e| CanioError::Setup {
        what,
        source: e.into(),
    }
}

impl Waiter {
    /// Block SIGINT/SIGTERM (so that a Ctrl-C during the set-up is not lost) and make the
    /// descriptors.
    fn new() -> Result<Waiter, CanioError> {
        let mut mask = SigSet::empty();
        mask.add(Signal::SIGINT);
        mask.add(Signal::SIGTERM);
        mask.thread_block()
            .map_err(setup_error("block SIGINT and SIGTERM"))?;
        let signals = SignalFd::with_flags(&mask, SfdFlags::SFD_NONBLOCK | SfdFlags::SFD_CLOEXEC)
            .map_err(setup_error("create a signalfd"))?;
        let timer = TimerFd::new(
            ClockId::CLOCK_MONOTONIC,
            TimerFlags::TFD_NONBLOCK | TimerFlags::TFD_CLOEXEC,
        )
        .map_err(setup_error("create a timerfd"))?;
        Ok(Waiter {
            signals,
            timer,
            armed: None,
        })
    }

    /// Wait until a socket in `socks` has frames (marked in `readable`), the monotonic
    /// clock reaches `deadline` (none: no deadline), a signal comes, or, when `reopen`
    /// (a port is down), [`REOPEN_EVERY`] has passed. The clock is read after the wait
    /// when `read_clock` (else [`Woke::wall`] is zero).
    fn wait(
        &mut self,
        socks: &[Option<BorrowedFd<'_>>; MAX_WATCHED],
        reopen: bool,
        deadline: Option<StdDuration>,
        read_clock: bool,
        readable: &mut [bool; MAX_WATCHED],
    ) -> Result<Woke, CanioError> {
        // A timer armed for no later than the new deadline is kept: it wakes the loop
        // early, once, which then re-arms it; re-arming costs a system call per wait when
        // the deadline moves later at every wake-up (the lockstep master's answer timeout).
        let keep = match (self.armed, deadline) {
            (Some(Some(armed)), Some(new)) => armed <= new,
            (Some(Some(_)), None) => true,
            _ => false,
        };
        if !keep && self.armed != Some(deadline) {
            match deadline {
                Some(at) => self.timer.set(
                    Expiration::OneShot(TimeSpec::from_duration(at)),
                    TimerSetTimeFlags::TFD_TIMER_ABSTIME,
                ),
                None => self.timer.unset(),
            }
            .map_err(setup_error("arm the timerfd"))?;
            self.armed = Some(deadline);
        }
        let (sig_ready, timer_ready) = {
            // The signal, the timer, and each watched socket (unused slots: the timer again).
            let fd =
                |i: usize| PollFd::new(socks[i].unwrap_or(self.timer.as_fd()), PollFlags::POLLIN);
            let mut fds = [
                PollFd::new(self.signals.as_fd(), PollFlags::POLLIN),
                PollFd::new(self.timer.as_fd(), PollFlags::POLLIN),
                fd(0),
                fd(1),
                fd(2),
                fd(3),
            ];
            let timeout = if reopen {
                PollTimeout::try_from(REOPEN_EVERY).unwrap_or(PollTimeout::NONE)
            } else {
                PollTimeout::NONE
            };
            match nix::poll::poll(&mut fds, timeout) {
                Ok(_) | Err(nix::errno::Errno::EINTR) => {}
                Err(e) => return Err(setup_error("poll")(e)),
            }
            let ready = |f: &PollFd<'_>| f.revents().is_some_and(|r| !r.is_empty());
            for (i, r) in readable.iter_mut().enumerate() {
                *r = socks[i].is_some() && ready(&fds[2 + i]);
            }
            (ready(&fds[0]), ready(&fds[1]))
        };
        if timer_ready {
            // Fired: the next wait re-arms it, which also clears it.
            self.armed = None;
        }
        let wall = if read_clock {
            monotonic()
        } else {
            StdDuration::ZERO
        };
        let signal = if sig_ready {
            Some(match self.signals.read_signal() {
                Ok(Some(si)) => {
                    Signal::try_from(si.ssi_signo as i32).map_or("a signal", |s| s.as_str())
                }
                _ => "a signal",
            })
        } else {
            None
        };
        Ok(Woke { signal, wall })
    }
}

/// The ports' open sockets, to wait on.
fn port_fds(ports: &[Port]) -> [Option<BorrowedFd<'_>>; MAX_WATCHED] {
    let mut socks = [None; MAX_WATCHED];
    for (s, p) in socks.iter_mut().zip(ports) {
        *s = p.sock.as_ref().map(RawCan::fd);
    }
    socks
}

/// Open every interface, each socket taking only the identifiers `ids` gives for its
/// network (`None`: everything).
fn open_ports(
    name: &str,
    attach: &[Attach],
    ids: impl Fn(Network) -> Option<Vec<(u32, bool)>>,
) -> Result<Vec<Port>, CanioError> {
    if attach.len() > MAX_PORTS {
        return Err(CanioError::Setup {
            what: "attach more than two interfaces",
            source: io::Error::from(io::ErrorKind::InvalidInput),
        });
    }
    attach
        .iter()
        .map(|a| {
            let p = Port::open(a, ids(a.network))?;
            tracing::info!(node = name, network = a.network.info().name, iface = %a.iface, filter = p.ids.as_ref().map_or(0, Vec::len), "attached");
            Ok(p)
        })
        .collect()
}

/// Take everything queued on port `p` (`recvmmsg` until a batch is not full), handing
/// each frame to `f`.
fn drain(
    name: &str,
    p: &mut Port,
    stats: &mut DriverStats,
    wall: StdDuration,
    mut f: impl FnMut(Network, &dbc::Frame),
) -> Result<(), CanioError> {
    let network = p.network;
    while let Some(sock) = p.sock.as_mut() {
        match sock.recv(|frame| f(network, &frame)) {
            Ok(r) => {
                stats.received += r.frames as u64;
                stats.ignored += r.ignored as u64;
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
    Ok(())
}

/// Run `node` on the interfaces until SIGINT/SIGTERM, or until `done(node)` is true
/// (checked after every wake-up). The node's time origin is the moment this is called.
/// Returns the node's stop report (also logged).
pub fn run_until<N: Node + ?Sized>(
    node: &mut N,
    attach: &[Attach],
    done: impl Fn(&N) -> bool,
) -> Result<runtime::report::StopReport, CanioError> {
    let name = node.id().name();
    let mut waiter = Waiter::new()?;
    let mut ports = open_ports(name, attach, |network| {
        Some(raw::receive_ids(network, |m| node.receives(m)))
    })?;
    let origin = monotonic();
    let mut clock = StallClock::new(shortest_cycle_us(node));
    let mut out = Outbox::new();
    let mut c = Counts::default();
    let mut readable = [false; MAX_WATCHED];
    loop {
        let held = StdDuration::from_micros(clock.held_us());
        let deadline = origin + held + StdDuration::from_micros(node.poll_at().as_micros());
        let socks = port_fds(&ports);
        let reopen = ports.iter().any(|p| p.sock.is_none());
        let woke = waiter.wait(&socks, reopen, Some(deadline), true, &mut readable)?;
        c.polls.wakeups += 1;
        let wall = woke.wall;
        let elapsed = wall.saturating_sub(origin).as_micros() as u64;
        let (t, stalled_us) = clock.now(elapsed, node.poll_at(), &mut c.polls);
        runtime::logtime::set(t);
        if let Some(sig) = woke.signal {
            runtime::logtime::set_shutdown();
            tracing::info!(node = name, "{sig}");
            return Ok(stop_report(node, &ports, &c, sig, t, origin));
        }
        for (i, p) in ports.iter_mut().enumerate() {
            if p.sock.is_none() {
                p.try_reopen(name, wall)?;
            } else if readable[i] {
                drain(name, p, &mut c.stats, wall, |network, f| {
                    node.handle_frame(t, network, f)
                })?;
            }
        }
        let due = node.poll_at();
        if t >= due {
            // A stall held over is still a poll that late.
            c.polls
                .poll(due, t.saturating_since(due).as_micros() + stalled_us);
            node.poll(t, &mut out);
        }
        send_all(name, &mut ports, &mut out, &mut c.stats, wall)?;
        if done(node) {
            return Ok(stop_report(node, &ports, &c, "done", t, origin));
        }
    }
}

/// The cycle of the fastest task `node` runs: the shortest cycle time of the messages it
/// sends (µs; 0 when it sends none cyclically: its clock is never held).
fn shortest_cycle_us<N: Node + ?Sized>(node: &N) -> u64 {
    dbc::ALL_MESSAGES
        .iter()
        .filter(|m| !m.lockstep_only && m.is_cyclic() && node.transmits(m))
        .map(|m| m.cycle_time_us())
        .min()
        .unwrap_or(0)
}

/// How long a lockstep write waits for room in a full transmit queue before it fails.
const LOCKSTEP_WRITE_PATIENCE: StdDuration = StdDuration::from_secs(2);

/// A lockstep port's doorbell: a second socket on the interface that takes only the
/// clock messages that can let the participant go on (`Lockstep::wakes_on`), so that
/// the loop sleeps through the data frames and takes them, in order, from the port's
/// own socket when a clock message rings.
struct Bell {
    sock: Option<RawCan>,
    ids: Vec<(u32, bool)>,
    /// Clock frames the doorbell took, and those the port's socket took: while the
    /// doorbell is ahead (the port's copy not yet queued, on another CPU), the port's
    /// socket is watched too.
    rung: u64,
    seen: u64,
}

impl Bell {
    fn open(p: &Port, ids: Vec<(u32, bool)>) -> Result<Bell, CanioError> {
        let sock = if ids.is_empty() {
            None
        } else {
            Some(
                RawCan::open(&p.iface, Some(&ids)).map_err(|source| CanioError::Open {
                    iface: p.iface.clone(),
                    source,
                })?,
            )
        };
        Ok(Bell {
            sock,
            ids,
            rung: 0,
            seen: 0,
        })
    }

    fn ahead(&self) -> bool {
        self.rung > self.seen
    }
}

/// Run a lockstep participant (`runtime::lockstep`) until the run ends, `done(l)` is
/// true, or SIGINT/SIGTERM. The same loop as [`run_until`], but every frame of every
/// network is taken (a participant counts the others' frames to assign them to ticks),
/// a full transmit queue is waited out rather than dropped (a lost frame would stop the
/// clock), and an interface that fails ends the run. Between ticks it sleeps on the
/// clock messages alone (`Bell`): a wake-up per tick, not one per frame.
pub fn run_lockstep_until<L: Lockstep + ?Sized>(
    l: &mut L,
    attach: &[Attach],
    done: impl Fn(&L) -> bool,
) -> Result<DriverStats, CanioError> {
    let name = l.name();
    let mut waiter = Waiter::new()?;
    let mut ports = open_ports(name, attach, |_| None)?;
    let mut bells = ports
        .iter()
        .map(|p| Bell::open(p, l.wakes_on(p.network)))
        .collect::<Result<Vec<_>, _>>()?;
    let origin = monotonic();
    let wall_time =
        |wall: StdDuration| Instant::from_micros(wall.saturating_sub(origin).as_micros() as u64);
    let mut out = Outbox::new();
    let mut stats = DriverStats::default();
    let mut readable = [false; MAX_WATCHED];
    let mut wall = origin;
    loop {
        let drive = l.drive(wall_time(wall), &mut out);
        send_waiting(&mut ports, &mut out, &mut stats)?;
        if drive == Drive::Ended || done(l) {
            tracing::info!(
                node = name,
                received = stats.received,
                sent = stats.sent,
                wakeups = stats.wakeups,
                "lockstep run over"
            );
            return Ok(stats);
        }
        let deadline = l
            .wake_at()
            .map(|t| origin + StdDuration::from_micros(t.as_micros()));
        let mut socks = [None; MAX_WATCHED];
        let every = l.waits_for_frames() || bells.iter().any(Bell::ahead);
        for (i, (p, b)) in ports.iter().zip(&bells).enumerate() {
            if every {
                socks[i] = p.sock.as_ref().map(RawCan::fd);
            }
            socks[MAX_PORTS + i] = b.sock.as_ref().map(RawCan::fd);
        }
        // The wall clock matters only to a participant with a wall-clock deadline (start,
        // answer timeout, Ready beacon): a follower in a run reads it not at all.
        let read_clock = deadline.is_some();
        let woke = waiter.wait(&socks, false, deadline, read_clock, &mut readable)?;
        stats.wakeups += 1;
        if read_clock {
            wall = woke.wall;
        }
        if let Some(sig) = woke.signal {
            tracing::info!(
                node = name,
                received = stats.received,
                sent = stats.sent,
                "{sig}: stopping"
            );
            return Ok(stats);
        }
        for (i, (p, b)) in ports.iter_mut().zip(&mut bells).enumerate() {
            if readable[MAX_PORTS + i] {
                if let Some(sock) = b.sock.as_mut() {
                    loop {
                        match sock.recv(|_| {}) {
                            Ok(r) => {
                                b.rung += r.frames as u64;
                                if r.frames + r.ignored < raw::BATCH {
                                    break;
                                }
                            }
                            Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                            Err(source) => {
                                return Err(CanioError::Io {
                                    iface: p.iface.clone(),
                                    source,
                                })
                            }
                        }
                    }
                }
            }
            // Every port is taken at every wake-up: a doorbell rings for frames queued
            // on its port, and the other port may hold frames of the same tick.
            let ids = &b.ids;
            let seen = &mut b.seen;
            drain(name, p, &mut stats, wall, |network, f| {
                if ids.contains(&(f.raw_id(), f.is_extended())) {
                    *seen += 1;
                }
                l.handle_frame(network, f)
            })?;
            if p.sock.is_none() {
                return Err(CanioError::Io {
                    iface: p.iface.clone(),
                    source: io::Error::from_raw_os_error(ENETDOWN),
                });
            }
        }
    }
}

/// Write the outbox for a lockstep participant: what the transmit queue cannot take now
/// is retried every 200 µs, for at most [`LOCKSTEP_WRITE_PATIENCE`].
fn send_waiting(
    ports: &mut [Port],
    out: &mut Outbox,
    stats: &mut DriverStats,
) -> Result<(), CanioError> {
    // A SYNC opens its tick: its interface is written first, so that no frame of the
    // tick is on the bus before it. An acknowledgement closes it: its interface is
    // written last, so the frames it announces are queued before it on every receiver.
    let frames = out.frames();
    let is_sync = |f: &(Network, dbc::Frame)| {
        let sync = runtime::lockstep::sync_message();
        f.0 == sync.network && f.1.raw_id() == sync.id
    };
    let order: [Option<Network>; 2] = match (frames.first(), frames.last()) {
        (Some(first), _) if is_sync(first) => [Some(first.0), None],
        (_, Some(last)) => [None, Some(last.0)],
        _ => [None, None],
    };
    let rank = |p: &Port| match order {
        [Some(n), _] if p.network == n => 0,
        [_, Some(n)] if p.network == n => 2,
        _ => 1,
    };
    // At most two ports: their order without allocating at every tick.
    let mut order = [0usize, 1];
    let order = &mut order[..ports.len().min(MAX_PORTS)];
    order.sort_by_key(|&i| rank(&ports[i]));
    for &i in order.iter() {
        let p = &mut ports[i];
        let network = p.network;
        let frames: &[(Network, dbc::Frame)] = out.frames();
        let mut it = frames.iter().filter(|(n, _)| *n == network).map(|(_, f)| f);
        let Some(first) = it.next() else {
            continue;
        };
        let mut batch = [first; raw::BATCH];
        let mut n = 1;
        let mut more = true;
        while more {
            for f in it.by_ref() {
                batch[n] = f;
                n += 1;
                if n == raw::BATCH {
                    break;
                }
            }
            let give_up = monotonic() + LOCKSTEP_WRITE_PATIENCE;
            let mut done = 0;
            while done < n {
                let Some(sock) = p.sock.as_mut() else {
                    return Err(CanioError::Io {
                        iface: p.iface.clone(),
                        source: io::Error::from_raw_os_error(ENETDOWN),
                    });
                };
                let sent = sock
                    .send(&batch[done..n])
                    .map_err(|source| CanioError::Io {
                        iface: p.iface.clone(),
                        source,
                    })?;
                done += sent;
                stats.sent += sent as u64;
                if done < n {
                    if monotonic() >= give_up {
                        return Err(CanioError::Io {
                            iface: p.iface.clone(),
                            source: io::Error::from_raw_os_error(nix::errno::Errno::ENOBUFS as i32),
                        });
                    }
                    std::thread::sleep(StdDuration::from_micros(200));
                }
            }
            match it.next() {
                Some(f) => {
                    batch[0] = f;
                    n = 1;
                }
                None => more = false,
            }
        }
    }
    out.clear();
    Ok(())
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

/// The node's stop report, logged once at the end: the traffic, the late polls with their
/// times, each interface, what each received message went through, its fall-backs.
fn stop_report<N: Node + ?Sized>(
    node: &mut N,
    ports: &[Port],
    c: &Counts,
    stopped_by: &str,
    now: Instant,
    origin: StdDuration,
) -> runtime::report::StopReport {
    use runtime::report::{InterfaceReport, StopReport};
    let name = node.id().name();
    let s = &c.stats;
    let p = &c.polls;
    tracing::info!(
        node = name,
        received = s.received,
        sent = s.sent,
        dropped = s.send_dropped,
        wakeups = p.wakeups,
        polls = p.count,
        late_1ms = p.late_1ms,
        late_5ms = p.late_5ms,
        max_late_us = p.max_late_us,
        stalls = p.stalls,
        stalled_ms = p.stalled_us / 1000,
        "{}",
        if stopped_by == "done" {
            "done"
        } else {
            "stopping"
        }
    );
    if !p.late.is_empty() {
        let list: Vec<String> = p
            .late
            .iter()
            .map(|l| {
                format!(
                    "{:.3}s+{:.1}ms",
                    l.due_us as f64 * 1e-6,
                    l.late_us as f64 * 1e-3
                )
            })
            .collect();
        tracing::info!(
            node = name,
            listed = p.late.len(),
            "polls late by more than 1 ms (due+late): {}",
            list.join(" ")
        );
    }
    for p in ports {
        tracing::info!(
            node = name,
            iface = %p.iface,
            rx_queue_overflow = p.overflow,
            down = p.downs,
            "interface counts"
        );
    }
    let mut report = StopReport {
        format: runtime::report::FORMAT,
        node: name.to_string(),
        clock: crate::Clock::Realtime.to_string(),
        stopped_by: stopped_by.to_string(),
        origin_unix_us: unix_us_of(origin),
        stopped_at_us: now.as_micros(),
        inputs: crate::input_reports(node),
        polls: c.polls.clone(),
        interfaces: ports
            .iter()
            .map(|p| InterfaceReport {
                iface: p.iface.clone(),
                downs: p.downs,
                rx_queue_overflow: p.overflow,
            })
            .collect(),
        ..StopReport::default()
    };
    node.account(now, &mut report);
    for f in &report.fallbacks {
        if f.count > 0 {
            tracing::info!(node = name, what = %f.what, count = f.count, first_s = f.first_us.map(|t| t as f64 * 1e-6), total_ms = f.total_us / 1000, "fall-back counts");
        }
    }
    crate::log::flush_suppressed();
    report
}

/// A monotonic time on the wall clock (CLOCK_REALTIME), µs since 1970.
fn unix_us_of(mono: StdDuration) -> u64 {
    let real = nix::time::clock_gettime(nix::time::ClockId::CLOCK_REALTIME)
        .map_or(StdDuration::ZERO, StdDuration::from);
    let back = monotonic().saturating_sub(mono);
    real.saturating_sub(back).as_micros() as u64
}
