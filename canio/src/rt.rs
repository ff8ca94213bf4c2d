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
use crate::{Attach, CanioError, DriverStats};
use nix::errno::Errno;

mod lockstep;
pub use lockstep::run_lockstep_until;

/// How often a node tries to reopen an interface that went down.
pub const REOPEN_EVERY: StdDuration = StdDuration::from_millis(100);
/// How long an interface may be missing altogether before the node gives up.
pub const GONE_AFTER: StdDuration = StdDuration::from_secs(10);

/// A node is on at most both networks.
const MAX_PORTS: usize = 2;
/// Sockets one wait watches: a lockstep party's ports and their doorbells.
const MAX_WATCHED: usize = 2 * MAX_PORTS;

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
    matches!(
        e.raw_os_error().map(Errno::from_raw),
        Some(Errno::ENETDOWN | Errno::ENODEV | Errno::ENXIO)
    )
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

/// Hand the frames of `network` among `frames` to `send` in their order, in batches of
/// at most [`raw::BATCH`] (one `sendmmsg` each); stops at `send`'s first error.
fn batches<'a>(
    frames: &'a [(Network, dbc::Frame)],
    network: Network,
    mut send: impl FnMut(&[&'a dbc::Frame]) -> Result<(), CanioError>,
) -> Result<(), CanioError> {
    let mut it = frames
        .iter()
        .filter(|(n, _)| *n == network)
        .map(|(_, f)| f)
        .peekable();
    let Some(&first) = it.peek() else {
        return Ok(());
    };
    let mut batch = [first; raw::BATCH];
    while it.peek().is_some() {
        let mut n = 0;
        for f in it.by_ref().take(raw::BATCH) {
            batch[n] = f;
            n += 1;
        }
        send(&batch[..n])?;
    }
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
        batches(out.frames(), p.network, |batch| {
            let n = batch.len();
            match p.sock.as_mut().map(|s| s.send(batch)) {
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
            Ok(())
        })?;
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

#[cfg(test)]
mod tests {
    use super::*;

    fn frame(id: u16) -> dbc::Frame {
        let id = dbc::StandardId::new(id).expect("an 11-bit id");
        dbc::Frame::new(dbc::Id::Standard(id), &[0; 8]).expect("a frame")
    }

    /// A port whose interface never existed, with no socket (down since `since`).
    fn down_port(since: StdDuration) -> Port {
        Port {
            network: Network::Vehicle,
            iface: "ehb-test-none0".into(),
            ids: None,
            sock: None,
            down_since: Some(since),
            next_reopen: since + REOPEN_EVERY,
            downs: 1,
            overflow_seen: 0,
            overflow: 0,
        }
    }

    #[test]
    fn frames_go_out_per_network_in_order_in_batches_of_the_sendmmsg_size() {
        let mut frames = Vec::new();
        for k in 0..70u16 {
            frames.push((Network::Vehicle, frame(0x100 + k)));
            if k % 30 == 0 {
                frames.push((Network::Io, frame(0x600 + k)));
            }
        }
        let mut seen: Vec<Vec<u32>> = Vec::new();
        batches(&frames, Network::Vehicle, |b| {
            seen.push(b.iter().map(|f| f.raw_id()).collect());
            Ok(())
        })
        .expect("sent");
        assert_eq!(
            seen.iter().map(Vec::len).collect::<Vec<_>>(),
            [raw::BATCH, raw::BATCH, 70 - 2 * raw::BATCH]
        );
        let all: Vec<u32> = seen.concat();
        assert_eq!(all, (0..70).map(|k| 0x100 + k).collect::<Vec<u32>>());
        let mut io = Vec::new();
        batches(&frames, Network::Io, |b| {
            io.extend(b.iter().map(|f| f.raw_id()));
            Ok(())
        })
        .expect("sent");
        assert_eq!(io, [0x600, 0x600 + 30, 0x600 + 60]);
        // Nothing for a network: no call; the first error stops the rest.
        let only_io = [(Network::Io, frame(1))];
        batches(&only_io, Network::Vehicle, |_| panic!("nothing to send")).expect("none");
        let mut calls = 0;
        let r = batches(&frames, Network::Vehicle, |_| {
            calls += 1;
            Err(CanioError::Io {
                iface: "x".into(),
                source: io::Error::from(Errno::EIO),
            })
        });
        assert!(r.is_err() && calls == 1);
    }

    #[test]
    fn a_lockstep_tick_writes_the_sync_first_and_the_acknowledgement_last() {
        let sync = runtime::lockstep::sync_message();
        let sync_frame = dbc::Frame::new(
            dbc::Id::Standard(dbc::StandardId::new(sync.id as u16).expect("11 bits")),
            &[0; 8],
        )
        .expect("a frame");
        let opening = [(sync.network, sync_frame), (Network::Io, frame(0x601))];
        let other = if sync.network == Network::Vehicle {
            Network::Io
        } else {
            Network::Vehicle
        };
        assert_eq!(lockstep::write_rank(&opening, sync.network), 0);
        assert_eq!(lockstep::write_rank(&opening, other), 1);
        // A follower's frames, its acknowledgement last on the vehicle network.
        let closing = [
            (Network::Io, frame(0x601)),
            (Network::Vehicle, frame(0x7F0)),
        ];
        assert_eq!(lockstep::write_rank(&closing, Network::Vehicle), 2);
        assert_eq!(lockstep::write_rank(&closing, Network::Io), 1);
        assert_eq!(lockstep::write_rank(&[], Network::Io), 1);
    }

    #[test]
    fn an_interface_down_is_run_through_a_hard_error_is_not() {
        let mut p = down_port(StdDuration::ZERO);
        p.down_since = None;
        p.downs = 0;
        let at = StdDuration::from_secs(5);
        for e in [Errno::ENETDOWN, Errno::ENODEV, Errno::ENXIO] {
            p.failed("TEST", io::Error::from(e), at)
                .expect("down: runs on");
            assert_eq!((p.down_since, p.next_reopen), (Some(at), at + REOPEN_EVERY));
        }
        assert_eq!(p.downs, 3);
        let e = p
            .failed("TEST", io::Error::from(Errno::EACCES), at)
            .expect_err("a hard error");
        assert!(matches!(e, CanioError::Io { .. }), "{e}");
    }

    #[test]
    fn a_down_interface_is_retried_every_reopen_period_and_given_up_when_gone() {
        let since = StdDuration::from_secs(1);
        let mut p = down_port(since);
        // Before the next try: nothing, the next try unchanged.
        p.try_reopen("TEST", since + REOPEN_EVERY / 2)
            .expect("waits");
        assert_eq!(p.next_reopen, since + REOPEN_EVERY);
        // A try: the interface is not there, not for long yet: the next one a period on.
        let t = since + REOPEN_EVERY;
        p.try_reopen("TEST", t).expect("not gone yet");
        assert_eq!(p.next_reopen, t + REOPEN_EVERY);
        assert!(p.sock.is_none());
        // Missing for GONE_AFTER: the run ends.
        let t = since + GONE_AFTER;
        let e = p.try_reopen("TEST", t).expect_err("gone");
        assert!(
            matches!(e, CanioError::Gone { after, .. } if after == GONE_AFTER),
            "{e}"
        );
        // A port that is up is not retried.
        let mut up = down_port(since);
        up.down_since = None;
        up.try_reopen("TEST", since + GONE_AFTER * 2).expect("up");
    }

    #[test]
    fn the_kernels_drop_count_is_added_up_across_reopened_sockets() {
        let mut p = down_port(StdDuration::ZERO);
        p.overflowed("TEST", 5);
        p.overflowed("TEST", 5);
        p.overflowed("TEST", 7);
        assert_eq!(p.overflow, 7);
        // A new socket counts from zero again.
        p.failed("TEST", io::Error::from(Errno::ENETDOWN), StdDuration::ZERO)
            .expect("down");
        p.overflowed("TEST", 2);
        assert_eq!((p.overflow, p.overflow_seen), (9, 2));
    }

    #[test]
    fn the_wait_ends_at_its_deadline_and_not_before() {
        let mut w = Waiter::new().expect("a waiter");
        let socks = [None; MAX_WATCHED];
        let mut readable = [false; MAX_WATCHED];
        // A deadline already past: at once, the clock read.
        let now = monotonic();
        let woke = w
            .wait(&socks, false, Some(now), true, &mut readable)
            .expect("waits");
        assert!(woke.signal.is_none() && woke.wall >= now);
        // 20 ms ahead: not before it (the timer is absolute on the monotonic clock).
        let at = monotonic() + StdDuration::from_millis(20);
        let woke = w
            .wait(&socks, false, Some(at), true, &mut readable)
            .expect("waits");
        assert!(woke.wall >= at, "{:?} before {at:?}", woke.wall);
        assert_eq!(readable, [false; MAX_WATCHED]);
        // A later deadline keeps a timer armed for an earlier one: the wait ends at the
        // earlier (once; the loop then re-arms).
        let early = monotonic() + StdDuration::from_millis(10);
        w.armed = Some(Some(early));
        w.timer
            .set(
                Expiration::OneShot(TimeSpec::from_duration(early)),
                TimerSetTimeFlags::TFD_TIMER_ABSTIME,
            )
            .expect("armed");
        let late = early + StdDuration::from_secs(30);
        let woke = w
            .wait(&socks, false, Some(late), true, &mut readable)
            .expect("waits");
        assert!(woke.wall >= early && woke.wall < late, "{:?}", woke.wall);
        assert_eq!(w.armed, None, "fired: the next wait re-arms");
    }

    #[test]
    fn a_terminating_signal_ends_the_wait_and_is_named() {
        let mut w = Waiter::new().expect("a waiter");
        // Blocked in this thread by the waiter: pending, read from the signalfd.
        nix::sys::signal::raise(Signal::SIGTERM).expect("raised");
        let mut readable = [false; MAX_WATCHED];
        let woke = w
            .wait(&[None; MAX_WATCHED], false, None, false, &mut readable)
            .expect("waits");
        assert_eq!(woke.signal, Some("SIGTERM"));
        assert_eq!(woke.wall, StdDuration::ZERO, "no clock read asked for");
    }
}
