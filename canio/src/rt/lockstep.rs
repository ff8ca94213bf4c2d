//! A lockstep party on real interfaces: the virtual clock's ticks from the bus, the
//! party woken by its doorbell, each tick's frames written in order and in full.

use super::*;

/// How long a lockstep write waits for room in a full transmit queue before it fails.
pub(super) const LOCKSTEP_WRITE_PATIENCE: StdDuration = StdDuration::from_secs(2);

/// A lockstep port's doorbell: a second socket on the interface that takes only the
/// clock messages that can let the participant go on (`Lockstep::wakes_on`), so that
/// the loop sleeps through the data frames and takes them, in order, from the port's
/// own socket when a clock message rings.
pub(super) struct Bell {
    sock: Option<RawCan>,
    ids: Vec<(u32, bool)>,
    /// Clock frames the doorbell took, and those the port's socket took: while the
    /// doorbell is ahead (the port's copy not yet queued, on another CPU), the port's
    /// socket is watched too.
    rung: u64,
    seen: u64,
}

impl Bell {
    /// Count what rang the doorbell since the last wake-up (the frames themselves are
    /// read from the port).
    fn count_rings(&mut self, p: &Port) -> Result<(), CanioError> {
        let Some(sock) = self.sock.as_mut() else {
            return Ok(());
        };
        loop {
            match sock.recv(|_| {}) {
                Ok(r) => {
                    self.rung += r.frames as u64;
                    if r.frames + r.ignored < raw::BATCH {
                        return Ok(());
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
                b.count_rings(p)?;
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
                    source: io::Error::from(Errno::ENETDOWN),
                });
            }
        }
    }
}

/// Where `network`'s frames go in a tick's writes: 0 first (it carries the SYNC that
/// opens the tick), 2 last (it carries the acknowledgement that closes it), else 1.
pub(super) fn write_rank(frames: &[(Network, dbc::Frame)], network: Network) -> u8 {
    let sync = runtime::lockstep::sync_message();
    let is_sync = |f: &(Network, dbc::Frame)| f.0 == sync.network && f.1.raw_id() == sync.id;
    match (frames.first(), frames.last()) {
        (Some(first), _) if is_sync(first) && first.0 == network => 0,
        (Some(first), _) if is_sync(first) => 1,
        (_, Some(last)) if last.0 == network => 2,
        _ => 1,
    }
}

/// Write the outbox for a lockstep participant: what the transmit queue cannot take now
/// is retried every 200 µs, for at most [`LOCKSTEP_WRITE_PATIENCE`].
pub(super) fn send_waiting(
    ports: &mut [Port],
    out: &mut Outbox,
    stats: &mut DriverStats,
) -> Result<(), CanioError> {
    // A SYNC opens its tick: its interface is written first, so that no frame of the
    // tick is on the bus before it. An acknowledgement closes it: its interface is
    // written last, so the frames it announces are queued before it on every receiver.
    let frames = out.frames();
    let rank = |p: &Port| write_rank(frames, p.network);
    // At most two ports: their order without allocating at every tick.
    let mut order = [0usize, 1];
    let order = &mut order[..ports.len().min(MAX_PORTS)];
    order.sort_by_key(|&i| rank(&ports[i]));
    for &i in order.iter() {
        let p = &mut ports[i];
        batches(out.frames(), p.network, |batch| {
            let give_up = monotonic() + LOCKSTEP_WRITE_PATIENCE;
            let mut done = 0;
            while done < batch.len() {
                let Some(sock) = p.sock.as_mut() else {
                    return Err(CanioError::Io {
                        iface: p.iface.clone(),
                        source: io::Error::from(Errno::ENETDOWN),
                    });
                };
                let sent = sock.send(&batch[done..]).map_err(|source| CanioError::Io {
                    iface: p.iface.clone(),
                    source,
                })?;
                done += sent;
                stats.sent += sent as u64;
                if done < batch.len() {
                    if monotonic() >= give_up {
                        return Err(CanioError::Io {
                            iface: p.iface.clone(),
                            source: io::Error::from(Errno::ENOBUFS),
                        });
                    }
                    std::thread::sleep(StdDuration::from_micros(200));
                }
            }
            Ok(())
        })?;
    }
    out.clear();
    Ok(())
}
