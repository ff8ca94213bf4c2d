//! SecOC-style authentication of the command messages: only the holder of a key can make
//! a receiver act on the messages it protects.
//!
//! E2E (counter and CRC) tells a faulty bus from a good one; it does not tell a forger from
//! the sender, since anyone can follow a counter and compute a CRC. Here the messages the
//! DBCs give an authenticator (`SecOcRole` Auth; `SecOcAuthFor`, and `SecOcAuthFor2` for a
//! second message sent in the same cycle) are followed on the bus, by the same sender, by
//! that authenticator frame — AUTOSAR SecOC's secured PDU with a separate cryptographic
//! PDU — carrying the freshness value's low byte and a MAC:
//!
//! - MAC = the 32 most significant bits of AES-128-CMAC (RFC 4493) under the
//!   authenticator's key over `SecOcDataId` (2 bytes, big-endian) ‖ each authenticated
//!   frame's payload, in `SecOcAuthFor` order ‖ the freshness value: epoch (4 bytes) ‖
//!   counter (2 bytes), big-endian ([`mac`]);
//! - the freshness value is (epoch, counter): the epoch from the sync message `SEC_Sync`,
//!   which its master (the VCU) sends every cycle, the epoch one higher each time, with a
//!   MAC of its own ([`sync_mac`]); the counter counts the authenticator's frames since the
//!   sender took that epoch. On the wire: the counter's low 8 bits. A receiver takes the
//!   epoch from its own (or one either side: the sync reaches sender and receiver at
//!   slightly different times) and the counter's high bits from the last it accepted;
//! - a receiver holds each authenticated data frame until its authenticator comes, and
//!   hands it to the node only when the MAC is right and the freshness value is newer than
//!   the last it accepted (a replay, even of the latest frame, is not). What fails is
//!   counted (`RxCounters::unauthentic`) and changes nothing: the node's own health sees
//!   no frame, so a message that keeps failing times out into the node's safe state;
//! - a sender that has no epoch yet (it has not heard the master) does not send the
//!   messages at all; a restarted sender starts its counters from 0 and is accepted from
//!   the next epoch on, within one sync cycle. The master counts its epochs from a base its
//!   driver gives: 0 on virtual time (runs are reproducible), the wall clock in sync cycles
//!   in real time (a later run, or a restarted master, starts above every epoch before it).
//!
//! [`Secured`] does all of it around any node, sans-IO: the node itself is unchanged.

use dbc::{CanMessage, Frame, MessageInfo, Network, NodeId, SecOc, ALL_MESSAGES};

use crate::health::RxCounters;
use crate::node::{Node, Outbox};
use crate::time::{Duration, Instant};
use crate::uds::security::MacKey;
use crate::uds::Keys;

/// The sync message (`SecOcRole` Sync).
pub fn sync_message() -> &'static MessageInfo {
    <dbc::vehicle::SecSync as CanMessage>::INFO
}

/// The authenticator of `message`, if it is authenticated.
pub fn authenticator_of(message: &MessageInfo) -> Option<&'static MessageInfo> {
    ALL_MESSAGES.iter().copied().find(|a| {
        a.network == message.network
            && !message.extended
            && matches!(a.secoc, Some(SecOc::Auth { of, .. }) if of.contains(&message.id))
    })
}

/// The messages `auth` authenticates, in the order its MAC covers them (empty for a
/// message that is no authenticator).
pub fn authenticated_by(auth: &MessageInfo) -> Vec<&'static MessageInfo> {
    let Some(SecOc::Auth { of, .. }) = auth.secoc else {
        return Vec::new();
    };
    of.iter()
        .filter_map(|&id| {
            auth.network
                .info()
                .messages
                .iter()
                .copied()
                .find(|m| !m.extended && m.id == id)
        })
        .collect()
}

fn data_id(m: &MessageInfo) -> u16 {
    match m.secoc {
        Some(SecOc::Auth { data_id, .. } | SecOc::Sync { data_id }) => data_id,
        None => 0,
    }
}

/// A full freshness value: the epoch, and the authenticators sent in it before.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Freshness {
    /// From `SEC_Sync`.
    pub epoch: u32,
    /// Authenticators of the message sent in this epoch before this one.
    pub counter: u16,
}

/// The truncated MAC of the authenticated frames' `payloads` (authenticator `data_id`).
pub fn mac(key: &MacKey, data_id: u16, payloads: &[&[u8]], fv: Freshness) -> u32 {
    let mut buf = [0u8; 2 + 16 + 6];
    let mut n = 2;
    buf[..2].copy_from_slice(&data_id.to_be_bytes());
    for p in payloads.iter().take(2) {
        let k = p.len().min(8);
        buf[n..n + k].copy_from_slice(&p[..k]);
        n += k;
    }
    buf[n..n + 4].copy_from_slice(&fv.epoch.to_be_bytes());
    buf[n + 4..n + 6].copy_from_slice(&fv.counter.to_be_bytes());
    let full = key.mac(&buf[..n + 6]);
    u32::from_be_bytes([full[0], full[1], full[2], full[3]])
}

/// The truncated MAC of a sync message's `epoch`.
pub fn sync_mac(key: &MacKey, data_id: u16, epoch: u32) -> u32 {
    let mut buf = [0u8; 6];
    buf[..2].copy_from_slice(&data_id.to_be_bytes());
    buf[2..].copy_from_slice(&epoch.to_be_bytes());
    let full = key.mac(&buf);
    u32::from_be_bytes([full[0], full[1], full[2], full[3]])
}

fn put(info: &MessageInfo, data: &mut [u8; 8], name: &str, raw: u64) {
    if let Some(s) = info.signal(name) {
        s.insert_raw(data, raw as i64);
    }
}

fn get(info: &MessageInfo, data: &[u8], name: &str) -> u64 {
    info.signal(name).map_or(0, |s| s.extract_raw(data) as u64)
}

/// The authenticator frame (message `auth`) of the frames whose `payloads` it covers,
/// with freshness `fv`.
pub fn authenticator(
    auth: &'static MessageInfo,
    key: &MacKey,
    payloads: &[&[u8]],
    fv: Freshness,
) -> Option<Frame> {
    let mut d = [0u8; 8];
    put(auth, &mut d, "FvCounter", u64::from(fv.counter & 0xFF));
    put(
        auth,
        &mut d,
        "Mac",
        u64::from(mac(key, data_id(auth), payloads, fv)),
    );
    Frame::new(auth.can_id(), &d[..usize::from(auth.dlc)])
}

/// The sync frame of `epoch`.
pub fn sync_frame(key: &MacKey, epoch: u32) -> Option<Frame> {
    let m = sync_message();
    let mut d = [0u8; 8];
    put(m, &mut d, "Epoch", u64::from(epoch));
    put(
        m,
        &mut d,
        "Mac",
        u64::from(sync_mac(key, data_id(m), epoch)),
    );
    Frame::new(m.can_id(), &d[..usize::from(m.dlc)])
}

/// The freshness values a received authenticator with counter low byte `low` may carry,
/// most likely first, each newer than `latest`: the receiver's epoch, the next, the one
/// before; the counter's high bits from `latest` within its epoch, else 0.
fn candidates(current: u32, latest: Option<Freshness>, low: u8) -> impl Iterator<Item = Freshness> {
    [current, current.wrapping_add(1), current.wrapping_sub(1)]
        .into_iter()
        .filter_map(move |epoch| {
            let counter = match latest {
                Some(l) if l.epoch == epoch => {
                    let c = (l.counter & !0xFF) | u16::from(low);
                    if c > l.counter {
                        c
                    } else {
                        c.checked_add(0x100)?
                    }
                }
                _ => u16::from(low),
            };
            let fv = Freshness { epoch, counter };
            latest.is_none_or(|l| fv > l).then_some(fv)
        })
}

/// An authenticator this node sends, and the messages it covers.
#[derive(Debug)]
struct Tx {
    auth: &'static MessageInfo,
    members: Vec<&'static MessageInfo>,
    key: MacKey,
    /// This poll's frames of each member.
    batch: [Option<Frame>; 2],
    /// The epoch its counter counts in, and the counter.
    epoch: Option<u32>,
    counter: u16,
}

/// Why frames of an authenticated message were not handed on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Failure {
    /// Its authenticator never came (another data frame, or nothing, came first).
    NoAuthenticator,
    /// An authenticator without the data frames before it.
    NoData,
    /// The MAC is wrong for every freshness value newer than the last accepted: not from
    /// the key's holder, changed, or a replay.
    Mac,
}

/// An authenticator this node receives, and what it holds of the messages it covers.
#[derive(Debug)]
struct Rx {
    auth: &'static MessageInfo,
    members: Vec<&'static MessageInfo>,
    key: MacKey,
    /// Per member, the latest data frames not yet authenticated, newest first: two, so
    /// that a frame slipped in between a data frame and its authenticator does not take
    /// the real one's place.
    pending: [[Option<Frame>; 2]; 2],
    latest: Option<Freshness>,
    /// Authenticators that came before the first epoch (dropped, not judged).
    unjudged: u64,
    /// The node counts the failures as its inputs' rejections (an ECU): the wrapper's own
    /// counts are not added to its inputs again.
    node_counts: bool,
    failed: u64,
    first_failed: Option<Instant>,
    last_failed: Option<Instant>,
    last_failure: Option<Failure>,
}

/// The sync master's state.
#[derive(Debug)]
struct Master {
    key: MacKey,
    base: u32,
    next: Instant,
}

/// A node whose authenticated messages are authenticated: see the module.
#[derive(Debug)]
pub struct Secured<N> {
    inner: N,
    tx: Vec<Tx>,
    rx: Vec<Rx>,
    master: Option<Master>,
    /// The sync key, for a node that takes the epoch from the bus.
    sync_key: Option<MacKey>,
    epoch: Option<u32>,
    scratch: Outbox,
}

fn is(m: &MessageInfo, network: Network, id: dbc::Id) -> bool {
    m.network == network && m.has_id(id)
}

impl<N: Node> Secured<N> {
    /// Wrap `inner` with the keys of the authenticators it sends and receives (an error
    /// names the first missing one); `epoch_base` is the master's first epoch.
    pub fn new(inner: N, keys: &Keys, epoch_base: u32) -> Result<Secured<N>, String> {
        let key = |m: &MessageInfo| {
            keys.secoc(m).map(|k| MacKey::new(&k)).ok_or_else(|| {
                format!(
                    "the key file has no SecOC key for {} ([secoc] {} = \"32 hex digits\")",
                    m.name, m.name
                )
            })
        };
        let mut tx = Vec::new();
        let mut rx = Vec::new();
        for &auth in ALL_MESSAGES {
            let members = authenticated_by(auth);
            if members.is_empty() {
                continue;
            }
            if members.iter().all(|m| inner.transmits(m)) {
                tx.push(Tx {
                    auth,
                    key: key(auth)?,
                    members,
                    batch: [None; 2],
                    epoch: None,
                    counter: 0,
                });
            } else if members.iter().any(|m| inner.receives(m)) {
                rx.push(Rx {
                    auth,
                    key: key(auth)?,
                    members,
                    pending: [[None; 2]; 2],
                    latest: None,
                    unjudged: 0,
                    node_counts: false,
                    failed: 0,
                    first_failed: None,
                    last_failed: None,
                    last_failure: None,
                });
            }
        }
        let s = sync_message();
        let master = if inner.transmits(s) {
            Some(Master {
                key: key(s)?,
                base: epoch_base,
                next: Instant::ZERO,
            })
        } else {
            None
        };
        let sync_key = if master.is_none() && !(tx.is_empty() && rx.is_empty()) {
            Some(key(s)?)
        } else {
            None
        };
        Ok(Secured {
            inner,
            tx,
            rx,
            master,
            sync_key,
            epoch: None,
            scratch: Outbox::new(),
        })
    }

    /// `inner` without authentication: every frame passes as it is (a bus without SecOC,
    /// to compare against).
    pub fn plain(inner: N) -> Secured<N> {
        Secured {
            inner,
            tx: Vec::new(),
            rx: Vec::new(),
            master: None,
            sync_key: None,
            epoch: None,
            scratch: Outbox::new(),
        }
    }

    /// `new` when `on`, else [`plain`](Secured::plain).
    pub fn new_if(on: bool, inner: N, keys: &Keys, epoch_base: u32) -> Result<Secured<N>, String> {
        if on {
            Secured::new(inner, keys, epoch_base)
        } else {
            Ok(Secured::plain(inner))
        }
    }

    /// The node inside.
    pub fn inner(&self) -> &N {
        &self.inner
    }

    /// The node inside, mutable.
    pub fn inner_mut(&mut self) -> &mut N {
        &mut self.inner
    }

    /// The node inside, unwrapped.
    pub fn into_inner(self) -> N {
        self.inner
    }

    /// The epoch held (taken from the sync, or the master's own).
    pub fn epoch(&self) -> Option<u32> {
        self.epoch
    }

    /// Authenticators covering `message` that came before the first epoch (not judged).
    pub fn unjudged(&self, message: &str) -> u64 {
        self.rx_of(message).map_or(0, |r| r.unjudged)
    }

    /// Authenticators covering `message` that failed, and the latest reason.
    pub fn failures(&self, message: &str) -> (u64, Option<Failure>) {
        self.rx_of(message)
            .map_or((0, None), |r| (r.failed, r.last_failure))
    }

    /// The authenticator received that covers `message`.
    fn rx_of(&self, message: &str) -> Option<&Rx> {
        self.rx
            .iter()
            .find(|r| r.members.iter().any(|m| m.name == message))
    }

    /// Frames of the authenticator `i`'s members failed (`members`: which ones) for `why`.
    fn fail(&mut self, i: usize, now: Instant, why: Failure, members: [bool; 2]) {
        let r = &mut self.rx[i];
        r.failed += 1;
        r.first_failed.get_or_insert(now);
        r.last_failed = Some(now);
        for (k, m) in r.members.iter().enumerate() {
            if members[k] {
                r.node_counts |= self.inner.unauthentic(now, m);
            }
        }
        if r.last_failure != Some(why) {
            tracing::warn!(
                node = self.inner.id().name(),
                message = r.auth.name,
                why = ?why,
                failed = r.failed,
                "SecOC: frames failed authentication"
            );
        }
        r.last_failure = Some(why);
    }

    fn take_sync(&mut self, frame: &Frame) {
        let s = sync_message();
        let Some(key) = &self.sync_key else {
            return;
        };
        let epoch = get(s, frame.data(), "Epoch") as u32;
        let ok = frame.len() == usize::from(s.dlc)
            && get(s, frame.data(), "Mac") as u32 == sync_mac(key, data_id(s), epoch)
            && self.epoch.is_none_or(|e| epoch > e);
        if ok {
            if self.epoch.is_none() {
                tracing::info!(
                    node = self.inner.id().name(),
                    epoch,
                    "SecOC: epoch taken from SEC_Sync"
                );
            }
            self.epoch = Some(epoch);
        }
    }

    fn take_data(&mut self, i: usize, k: usize, now: Instant, frame: &Frame) {
        let p = &mut self.rx[i].pending[k];
        let dropped = p[1].take();
        p[1] = p[0].replace(*frame);
        if dropped.is_some() {
            let mut members = [false; 2];
            members[k] = true;
            self.fail(i, now, Failure::NoAuthenticator, members);
        }
    }

    fn take_authenticator(&mut self, i: usize, now: Instant, network: Network, frame: &Frame) {
        let pending = std::mem::take(&mut self.rx[i].pending);
        let r = &self.rx[i];
        let n = r.members.len();
        let held = [pending[0][0].is_some(), pending[1][0].is_some()];
        if pending[..n].iter().any(|p| p[0].is_none()) {
            return self.fail(i, now, Failure::NoData, held);
        }
        // Before its first epoch a receiver cannot judge anything (it started after the
        // master's last sync): the frames are dropped unjudged, as before a message's first
        // frame, not counted as failed.
        let Some(current) = self.epoch else {
            self.rx[i].unjudged += 1;
            return;
        };
        let d = frame.data();
        let tag = get(r.auth, d, "Mac") as u32;
        let low = get(r.auth, d, "FvCounter") as u8;
        // Each member's frame: the newest, or the one before (a frame slipped in between).
        let choices: &[[usize; 2]] = if n == 1 {
            &[[0, 0], [1, 0]]
        } else {
            &[[0, 0], [1, 0], [0, 1], [1, 1]]
        };
        let mut found = None;
        if frame.len() == usize::from(r.auth.dlc) {
            'search: for fv in candidates(current, r.latest, low) {
                for c in choices {
                    let mut payloads: [&[u8]; 2] = [&[], &[]];
                    let mut all = true;
                    for (k, p) in payloads.iter_mut().enumerate().take(n) {
                        match &pending[k][c[k]] {
                            Some(f) => *p = f.data(),
                            None => all = false,
                        }
                    }
                    if all && mac(&r.key, data_id(r.auth), &payloads[..n], fv) == tag {
                        found = Some((fv, *c));
                        break 'search;
                    }
                }
            }
        }
        let Some((fv, c)) = found else {
            return self.fail(i, now, Failure::Mac, held);
        };
        // A frame held beside the authenticated one (slipped in, or its authenticator lost).
        let beside = [
            pending[0][1 - c[0]].is_some(),
            n > 1 && pending[1][1 - c[1]].is_some(),
        ];
        if beside.iter().any(|&b| b) {
            self.fail(i, now, Failure::NoAuthenticator, beside);
        }
        self.rx[i].latest = Some(fv);
        for (k, p) in pending.iter().enumerate().take(n) {
            if let Some(f) = p[c[k]] {
                self.inner.handle_frame(now, network, &f);
            }
        }
    }
}

impl<N: Node> Node for Secured<N> {
    fn id(&self) -> NodeId {
        self.inner.id()
    }

    fn networks(&self) -> &'static [Network] {
        self.inner.networks()
    }

    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        let id = frame.id();
        for i in 0..self.rx.len() {
            if let Some(k) = self.rx[i].members.iter().position(|m| is(m, network, id)) {
                // A frame of the wrong length is the node's to reject (E2E); held, it would
                // shift the bytes the MAC covers.
                if frame.len() != usize::from(self.rx[i].members[k].dlc) {
                    return self.inner.handle_frame(now, network, frame);
                }
                return self.take_data(i, k, now, frame);
            }
            if is(self.rx[i].auth, network, id) {
                return self.take_authenticator(i, now, network, frame);
            }
        }
        if is(sync_message(), network, id) {
            self.take_sync(frame);
        } else {
            self.inner.handle_frame(now, network, frame);
        }
    }

    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        if let Some(m) = &mut self.master {
            if now >= m.next {
                let period = Duration::from_micros(sync_message().cycle_time_us());
                let k = (now.as_micros() / period.as_micros()) as u32;
                let epoch = m.base.wrapping_add(k);
                if let Some(f) = sync_frame(&m.key, epoch) {
                    out.push(sync_message().network, f);
                }
                self.epoch = Some(epoch);
                m.next = Instant::from_micros((u64::from(k) + 1) * period.as_micros());
            }
        }
        if self.inner.poll_at() > now {
            return;
        }
        self.scratch.clear();
        self.inner.poll(now, &mut self.scratch);
        for (net, f) in self.scratch.drain() {
            let held = self.tx.iter_mut().find_map(|t| {
                let k = t.members.iter().position(|m| is(m, net, f.id()))?;
                Some((t, k))
            });
            match held {
                Some((t, k)) => t.batch[k] = Some(f),
                None => out.push(net, f),
            }
        }
        for t in &mut self.tx {
            let n = t.members.len();
            if t.batch[..n].iter().all(Option::is_none) {
                continue;
            }
            let batch = std::mem::take(&mut t.batch);
            // No epoch yet (or a member missing): the frames are not sent.
            let (Some(epoch), true) = (self.epoch, batch[..n].iter().all(Option::is_some)) else {
                continue;
            };
            if t.epoch != Some(epoch) {
                t.epoch = Some(epoch);
                t.counter = 0;
            }
            let fv = Freshness {
                epoch,
                counter: t.counter,
            };
            let Some(next) = t.counter.checked_add(1) else {
                continue;
            };
            t.counter = next;
            let mut payloads: [&[u8]; 2] = [&[], &[]];
            for (p, f) in payloads.iter_mut().zip(batch[..n].iter().flatten()) {
                *p = f.data();
            }
            if let Some(a) = authenticator(t.auth, &t.key, &payloads[..n], fv) {
                for (m, f) in t.members.iter().zip(batch[..n].iter().flatten()) {
                    out.push(m.network, *f);
                }
                out.push(t.auth.network, a);
            }
        }
    }

    fn poll_at(&self) -> Instant {
        let inner = self.inner.poll_at();
        self.master.as_ref().map_or(inner, |m| inner.min(m.next))
    }

    fn transmits(&self, message: &MessageInfo) -> bool {
        self.inner.transmits(message)
            || self
                .tx
                .iter()
                .any(|t| is(t.auth, message.network, message.can_id()))
            || (self.master.is_some() && is(sync_message(), message.network, message.can_id()))
    }

    fn receives(&self, message: &MessageInfo) -> bool {
        self.inner.receives(message)
            || self
                .rx
                .iter()
                .any(|r| is(r.auth, message.network, message.can_id()))
            || (self.sync_key.is_some() && is(sync_message(), message.network, message.can_id()))
    }

    fn input_counters(&mut self) -> Vec<(&'static str, RxCounters)> {
        let mut inputs = self.inner.input_counters();
        for r in self.rx.iter().filter(|r| !r.node_counts) {
            for m in &r.members {
                if let Some((_, c)) = inputs.iter_mut().find(|(n, _)| *n == m.name) {
                    c.unauthentic += r.failed;
                    c.first_reject_at = match (c.first_reject_at, r.first_failed) {
                        (Some(a), Some(b)) => Some(a.min(b)),
                        (a, b) => a.or(b),
                    };
                    c.last_reject_at = c.last_reject_at.max(r.last_failed);
                }
            }
        }
        inputs
    }

    fn account(&self, now: Instant, report: &mut crate::report::StopReport) {
        self.inner.account(now, report);
    }

    fn as_any(&self) -> Option<&dyn core::any::Any> {
        self.inner.as_any()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::membus::MemoryBus;
    use dbc::vehicle::VcuBrakeCmd;

    /// A node of the vehicle network: as `id` it sends `VCU_BrakeCmd` every 10 ms (a VCU) or
    /// nothing; it keeps every frame handed to it and each authentication failure told; and
    /// it sends the frames of `inject` at their times (as any node may, keys or not).
    struct Probe {
        id: dbc::NodeId,
        sends: bool,
        next: Instant,
        counter: u8,
        got: Vec<(Instant, Frame)>,
        told: Vec<&'static str>,
        inject: Vec<(Instant, Frame)>,
        /// It counts a failure it is told of as its input's rejection.
        counts: bool,
        /// Times it was polled.
        polls: u64,
    }

    impl Probe {
        fn new(id: dbc::NodeId, sends: bool) -> Probe {
            Probe {
                id,
                sends,
                next: Instant::ZERO,
                counter: 0,
                got: Vec::new(),
                told: Vec::new(),
                inject: Vec::new(),
                counts: true,
                polls: 0,
            }
        }

        fn commands(&self) -> usize {
            self.got
                .iter()
                .filter(|(_, f)| f.id() == <VcuBrakeCmd as CanMessage>::INFO.can_id())
                .count()
        }
    }

    impl Node for Probe {
        fn id(&self) -> dbc::NodeId {
            self.id
        }
        fn networks(&self) -> &'static [Network] {
            Network::ALL
        }
        fn handle_frame(&mut self, now: Instant, _: Network, f: &Frame) {
            self.got.push((now, *f));
        }
        fn poll(&mut self, now: Instant, out: &mut Outbox) {
            self.polls += 1;
            if self.sends && now >= self.next {
                let m = VcuBrakeCmd {
                    brake_strength_req: 0.25,
                    ..VcuBrakeCmd::default()
                };
                out.push(Network::Vehicle, m.to_frame(self.counter).expect("encodes"));
                self.counter = dbc::e2e::next_counter(self.counter);
                self.next = now + crate::Duration::from_millis(10);
            }
            let mut k = 0;
            while k < self.inject.len() {
                if self.inject[k].0 <= now {
                    let f = self.inject.remove(k).1;
                    let net = if dbc::lookup(Network::Io, f.id()).is_some() {
                        Network::Io
                    } else {
                        Network::Vehicle
                    };
                    out.push(net, f);
                } else {
                    k += 1;
                }
            }
        }
        fn poll_at(&self) -> Instant {
            let inject = self.inject.iter().map(|(t, _)| *t).min();
            let own = self.sends.then_some(self.next);
            inject
                .into_iter()
                .chain(own)
                .min()
                .unwrap_or(Instant::from_micros(u64::MAX))
        }
        fn transmits(&self, m: &MessageInfo) -> bool {
            m.transmitter == self.id
        }
        fn unauthentic(&mut self, _: Instant, m: &'static MessageInfo) -> bool {
            self.told.push(m.name);
            self.counts
        }
        fn input_counters(&mut self) -> Vec<(&'static str, RxCounters)> {
            vec![("VCU_BrakeCmd", RxCounters::default())]
        }
        fn account(&self, _: Instant, report: &mut crate::report::StopReport) {
            report.node = "probe".into();
        }
        fn as_any(&self) -> Option<&dyn core::any::Any> {
            Some(self)
        }
    }

    /// The wrapper's count of `VCU_BrakeCmd`'s failures in the node's input counters.
    fn unauthentic_counted<N: Node>(n: &mut Secured<N>) -> u64 {
        n.input_counters()
            .into_iter()
            .find(|(m, _)| *m == "VCU_BrakeCmd")
            .map_or(0, |(_, c)| c.unauthentic)
    }

    fn run(nodes: &mut [&mut dyn Node], bus: &mut MemoryBus, ms: u64) {
        bus.run_until(nodes, Instant::from_millis(ms))
            .expect("runs");
    }

    #[test]
    fn a_receiver_takes_what_the_key_holder_sends_and_nothing_else() {
        let keys = Keys::dev();
        let mut vcu = Secured::new(Probe::new(dbc::NodeId::Vcu, true), &keys, 40).expect("keys");
        let mut hcu = Secured::new(Probe::new(dbc::NodeId::Hcu, false), &keys, 0).expect("keys");
        let mut bus = MemoryBus::new();
        let mut rec = Vec::new();
        // 0 to 0.3 s: every command taken; the epoch from the master's first sync (40) on,
        // one more every 100 ms.
        run(&mut [&mut vcu, &mut hcu], &mut bus, 300);
        assert_eq!(hcu.inner().commands(), 31);
        assert_eq!(hcu.epoch(), Some(43));
        assert_eq!(vcu.epoch(), Some(43));
        assert_eq!(hcu.failures("VCU_BrakeCmd"), (0, None));
        assert_eq!(hcu.unjudged("VCU_BrakeCmd"), 0);
        // The pairs on the bus: each command, then its authenticator.
        let cmd = <VcuBrakeCmd as CanMessage>::INFO;
        let auth = authenticator_of(cmd).expect("authenticated");
        for (_, f) in &hcu.inner().got {
            if f.id() == cmd.can_id() || f.id() == auth.can_id() {
                rec.push(*f);
            }
        }
        assert_eq!(rec.len(), 31, "the wrapper hands on the data frames only");

        // A node without the key: a command with its authenticator's MAC changed, then a
        // recorded pair again (its freshness is spent), then a sync of a later epoch with a
        // made-up MAC.
        let mut probe = Probe::new(dbc::NodeId::Sns, false);
        let mut last_auth = None;
        let mut sniff = Secured::plain(Probe::new(dbc::NodeId::Tcu, false));
        run(&mut [&mut vcu, &mut hcu, &mut sniff], &mut bus, 310);
        for (_, f) in &sniff.inner().got {
            if f.id() == auth.can_id() {
                last_auth = Some(*f);
            }
        }
        let genuine_auth = last_auth.expect("an authenticator on the bus");
        let genuine_cmd = VcuBrakeCmd {
            brake_strength_req: 0.25,
            ..VcuBrakeCmd::default()
        }
        .to_frame(dbc::e2e::next_counter(
            dbc::e2e::counter_of(rec[30].data()).expect("counter"),
        ))
        .expect("encodes");
        let mut forged = [0u8; 8];
        forged[..genuine_auth.len()].copy_from_slice(genuine_auth.data());
        forged[2] ^= 0x10;
        let forged = Frame::new(auth.can_id(), &forged[..genuine_auth.len()]).expect("frame");
        let t = |ms: u64| Instant::from_micros(ms * 1000 + 500);
        probe.inject = vec![(t(312), genuine_cmd), (t(312), forged)];
        let before = hcu.inner().commands();
        run(&mut [&mut vcu, &mut hcu, &mut probe], &mut bus, 330);
        assert_eq!(
            hcu.inner().commands(),
            before + 2,
            "the two real ones since, not the forged"
        );
        assert_eq!(hcu.failures("VCU_BrakeCmd"), (1, Some(Failure::Mac)));
        assert_eq!(hcu.inner().told, vec!["VCU_BrakeCmd"]);
        assert_eq!(
            unauthentic_counted(&mut hcu),
            0,
            "the node counted it itself"
        );

        // The genuine pair of 0.31 s again at 0.335 s: refused, the freshness is spent.
        probe.inject = vec![(t(335), rec[30]), (t(335), genuine_auth)];
        let before = hcu.inner().commands();
        run(&mut [&mut vcu, &mut hcu, &mut probe], &mut bus, 339);
        assert_eq!(
            hcu.inner().commands(),
            before,
            "{:?}",
            hcu.failures("VCU_BrakeCmd")
        );
        assert_eq!(hcu.failures("VCU_BrakeCmd").0, 2);

        // The newest genuine pair (of 0.33 s) again at once: its freshness is the last
        // accepted one.
        run(&mut [&mut vcu, &mut hcu, &mut sniff], &mut bus, 339);
        let newest = |id| {
            sniff
                .inner()
                .got
                .iter()
                .rev()
                .find(|(_, f)| f.id() == id)
                .map(|(_, f)| *f)
                .expect("on the bus")
        };
        let (d, a) = (newest(cmd.can_id()), newest(auth.can_id()));
        probe.inject = vec![(t(339), d), (t(339), a)];
        let (before, failed) = (hcu.inner().commands(), hcu.failures("VCU_BrakeCmd").0);
        bus.run_until(
            &mut [&mut vcu, &mut hcu, &mut probe],
            Instant::from_micros(339_900),
        )
        .expect("runs");
        assert_eq!(
            hcu.inner().commands(),
            before,
            "the pair of 0.33 s again: refused"
        );
        assert_eq!(hcu.failures("VCU_BrakeCmd").0, failed + 1);

        // A later epoch with a made-up MAC moves nobody's epoch.
        let mut fake = sync_frame(&MacKey::new(&[0u8; 16]), 1_000).expect("frame");
        let epoch = hcu.epoch();
        probe.inject = vec![(t(345), fake)];
        run(&mut [&mut vcu, &mut hcu, &mut probe], &mut bus, 350);
        assert_eq!(hcu.epoch(), epoch);
        // The master's key makes it count.
        fake = sync_frame(
            &MacKey::new(&keys.secoc(sync_message()).expect("key")),
            1_000,
        )
        .expect("frame");
        probe.inject = vec![(t(355), fake)];
        run(&mut [&mut hcu, &mut probe], &mut bus, 360);
        assert_eq!(hcu.epoch(), Some(1_000));
    }

    /// An HCU's valve drive: both messages every 5 ms, under one authenticator.
    struct Valves {
        next: Instant,
        counter: u8,
    }

    impl Node for Valves {
        fn id(&self) -> dbc::NodeId {
            dbc::NodeId::Hcu
        }
        fn networks(&self) -> &'static [Network] {
            Network::ALL
        }
        fn handle_frame(&mut self, _: Instant, _: Network, _: &Frame) {}
        fn poll(&mut self, now: Instant, out: &mut Outbox) {
            if now >= self.next {
                let f = dbc::io::HcuValveDriveFront::default().to_frame(self.counter);
                let r = dbc::io::HcuValveDriveRear::default().to_frame(self.counter);
                out.push(Network::Io, f.expect("encodes"));
                out.push(Network::Io, r.expect("encodes"));
                self.counter = dbc::e2e::next_counter(self.counter);
                self.next = now + crate::Duration::from_millis(5);
            }
        }
        fn poll_at(&self) -> Instant {
            self.next
        }
    }

    #[test]
    fn two_frames_under_one_authenticator_pass_and_one_slipped_in_between_does_not() {
        let keys = Keys::dev();
        let mut vcu = Secured::new(Probe::new(dbc::NodeId::Vcu, false), &keys, 0).expect("keys");
        let valves = Valves {
            next: Instant::ZERO,
            counter: 0,
        };
        let mut hcu = Secured::new(valves, &keys, 0).expect("keys");
        let mut hu = Secured::new(Probe::new(dbc::NodeId::Hu, false), &keys, 0).expect("keys");
        let mut bus = MemoryBus::new();
        let front = <dbc::io::HcuValveDriveFront as CanMessage>::INFO;
        let rear = <dbc::io::HcuValveDriveRear as CanMessage>::INFO;
        let count = |p: &Probe, id| p.got.iter().filter(|(_, f)| f.id() == id).count();
        run(&mut [&mut vcu, &mut hcu, &mut hu], &mut bus, 100);
        // Every pair from 5 ms on: the pair of 0 ms went out in the instant of the master's
        // first sync, before the sender had an epoch to authenticate it in.
        assert_eq!(count(hu.inner(), front.can_id()), 20);
        assert_eq!(count(hu.inner(), rear.can_id()), 20);
        assert_eq!(hu.failures("HCU_ValveDriveRear"), (0, None));
        // A master with nothing of its own to send: its node is never polled for the syncs.
        assert_eq!(vcu.inner().polls, 0);
        // A rear drive slipped in after the real one at 102.5 ms, before its authenticator
        // (the bus orders one instant's frames by ID): the real pair is taken, the slipped
        // frame fails as one without its authenticator.
        let forged = dbc::io::HcuValveDriveRear {
            pump_cmd: dbc::io::hcu_valve_drive_rear::PumpCmd::On,
            ..Default::default()
        };
        let mut probe = Probe::new(dbc::NodeId::Sns, false);
        probe.inject = vec![(
            Instant::from_micros(105_000),
            forged.to_frame(1).expect("encodes"),
        )];
        run(
            &mut [&mut vcu, &mut hcu, &mut hu, &mut probe],
            &mut bus,
            105,
        );
        assert_eq!(count(hu.inner(), rear.can_id()), 21);
        assert_eq!(count(hu.inner(), front.can_id()), 21);
        assert_eq!(
            hu.failures("HCU_ValveDriveRear"),
            (1, Some(Failure::NoAuthenticator))
        );
        let last_rear = hu
            .inner()
            .got
            .iter()
            .rev()
            .find(|(_, f)| f.id() == rear.can_id());
        let pump = rear.signal("PumpCmd").expect("signal");
        let mut d = [0u8; 8];
        let f = last_rear.expect("a rear drive").1;
        d[..f.len()].copy_from_slice(f.data());
        assert_eq!(pump.extract_raw(&d), 0, "the real one, not the slipped one");
        // A front drive slipped in likewise at 110 ms.
        let forged = dbc::io::HcuValveDriveFront {
            inlet_duty_fl_pct: 50.0,
            ..Default::default()
        };
        probe.inject = vec![(
            Instant::from_micros(110_000),
            forged.to_frame(2).expect("encodes"),
        )];
        run(
            &mut [&mut vcu, &mut hcu, &mut hu, &mut probe],
            &mut bus,
            110,
        );
        assert_eq!(count(hu.inner(), front.can_id()), 22);
        assert_eq!(
            hu.failures("HCU_ValveDriveFront"),
            (2, Some(Failure::NoAuthenticator))
        );
        // 1.5 s: 300 pairs, more than the counter's low byte, and each epoch's counter
        // starts from 0 again (a receiver takes the high bits as 0 in a new epoch).
        run(&mut [&mut vcu, &mut hcu, &mut hu], &mut bus, 1_500);
        assert_eq!(count(hu.inner(), front.can_id()), 300);
        assert_eq!(hu.failures("HCU_ValveDriveRear").0, 2);
    }

    #[test]
    fn the_wrapper_sends_and_takes_its_authenticators_and_the_sync_besides_the_nodes_own() {
        let keys = Keys::dev();
        let name = |n: &str| {
            ALL_MESSAGES
                .iter()
                .copied()
                .find(|m| m.name == n)
                .expect("in the DBC")
        };
        let vcu = Secured::new(Probe::new(dbc::NodeId::Vcu, false), &keys, 0).expect("keys");
        let hcu = Secured::new(Probe::new(dbc::NodeId::Hcu, false), &keys, 0).expect("keys");
        for (m, tx, rx) in [
            ("VCU_BrakeCmd", true, false),
            ("VCU_BrakeCmdAuth", true, false),
            ("SEC_Sync", true, false),
            ("HCU_ValveDriveAuth", false, false),
            ("SNS_PedalAuth", false, true),
        ] {
            assert_eq!(vcu.transmits(name(m)), tx, "VCU transmits {m}");
            assert_eq!(vcu.receives(name(m)), rx, "VCU receives {m}");
        }
        for (m, tx, rx) in [
            ("HCU_ValveDriveAuth", true, false),
            ("VCU_BrakeCmd", false, true),
            ("VCU_BrakeCmdAuth", false, true),
            ("SEC_Sync", false, true),
            ("MCU_InverterCmdAuth", false, false),
        ] {
            assert_eq!(hcu.transmits(name(m)), tx, "HCU transmits {m}");
            assert_eq!(hcu.receives(name(m)), rx, "HCU receives {m}");
        }
        // A node the DBC names no receiver of the sync, taking an authenticator: the wrapper
        // takes the sync for it.
        let hu = Secured::new(Probe::new(dbc::NodeId::Hu, false), &keys, 0).expect("keys");
        assert!(!hu.inner().receives(sync_message()));
        assert!(hu.receives(sync_message()) && hu.receives(name("HCU_ValveDriveAuth")));
        let mut report = crate::report::StopReport::default();
        hcu.account(Instant::ZERO, &mut report);
        assert_eq!(report.node, "probe", "the node's own report");
        // A harness reads the node through the wrapper.
        let inner = hcu.as_any().and_then(|a| a.downcast_ref::<Probe>());
        assert_eq!(inner.map(|p| p.id), Some(dbc::NodeId::Hcu));
    }

    #[test]
    fn before_its_first_sync_a_receiver_judges_nothing_and_then_takes_all() {
        let keys = Keys::dev();
        let mut vcu = Secured::new(Probe::new(dbc::NodeId::Vcu, true), &keys, 0).expect("keys");
        let mut bus = MemoryBus::new();
        run(&mut [&mut vcu], &mut bus, 55);
        // An HCU that starts after the master's sync at 0 ms: the commands of 60-90 ms are
        // dropped unjudged (no epoch to judge them in), none failed; from the sync at 100 ms
        // on, every one is taken.
        let mut hcu = Secured::new(Probe::new(dbc::NodeId::Hcu, false), &keys, 0).expect("keys");
        run(&mut [&mut vcu, &mut hcu], &mut bus, 200);
        assert_eq!(hcu.unjudged("VCU_BrakeCmd"), 4);
        assert_eq!(hcu.failures("VCU_BrakeCmd"), (0, None));
        assert_eq!(hcu.inner().commands(), 11);
        assert!(hcu.inner().told.is_empty());
    }

    #[test]
    fn a_sender_without_secoc_is_refused_frame_by_frame() {
        let keys = Keys::dev();
        let mut quiet = Probe::new(dbc::NodeId::Hcu, false);
        quiet.counts = false;
        let mut hcu = Secured::new(quiet, &keys, 0).expect("keys");
        let mut vcu = Probe::new(dbc::NodeId::Vcu, true);
        let mut bus = MemoryBus::new();
        // Its commands come without authenticators: each fails when the next one comes
        // (0-90 ms; the 100 ms one is still waiting for its authenticator).
        run(&mut [&mut vcu, &mut hcu], &mut bus, 100);
        assert_eq!(hcu.inner().commands(), 0);
        assert_eq!(
            hcu.failures("VCU_BrakeCmd"),
            (9, Some(Failure::NoAuthenticator))
        );
        assert_eq!(hcu.inner().told.len(), 9);
        // A node that does not count them itself: the wrapper adds them to its counters.
        assert_eq!(unauthentic_counted(&mut hcu), 9);
    }

    #[test]
    fn every_command_has_its_authenticator_and_key() {
        let keys = Keys::parse(crate::uds::security::DEV_KEYS, "keys/dev.toml").expect("parses");
        for name in [
            "VCU_BrakeCmd",
            "VCU_MotorCmd",
            "VCU_CvtCmd",
            "SNS_Pedal",
            "HCU_ValveDriveFront",
            "HCU_ValveDriveRear",
            "MCU_InverterCmd",
        ] {
            let m = ALL_MESSAGES
                .iter()
                .find(|m| m.name == name)
                .expect("in the DBC");
            let a = authenticator_of(m).unwrap_or_else(|| panic!("{name} is authenticated"));
            assert!(authenticated_by(a).iter().any(|x| x.name == name));
            assert!(keys.secoc(a).is_some(), "a development key for {}", a.name);
        }
        assert!(keys.secoc(sync_message()).is_some());
    }

    #[test]
    fn the_worked_example_of_the_interface_document() {
        // docs/interface.md "Authentication (SecOC)", computed with pycryptodome's CMAC.
        let keys = Keys::dev();
        let cmd = <dbc::vehicle::VcuBrakeCmd as CanMessage>::INFO;
        let auth = authenticator_of(cmd).expect("authenticated");
        let data = Frame::new(cmd.can_id(), &[0xDD, 0x03, 0, 0, 0, 0, 0, 0]).expect("frame");
        let fv = Freshness {
            epoch: 0x0001_2345,
            counter: 7,
        };
        let key = MacKey::new(&keys.secoc(auth).expect("key"));
        assert_eq!(mac(&key, 0x0301, &[data.data()], fv), 0x21BA_BB6B);
        let a = authenticator(auth, &key, &[data.data()], fv).expect("frame");
        assert_eq!(
            (a.raw_id(), a.data()),
            (0x081, &[0x07, 0x6B, 0xBB, 0xBA, 0x21][..])
        );
        let sync = sync_frame(
            &MacKey::new(&keys.secoc(sync_message()).expect("key")),
            0x0001_2345,
        )
        .expect("frame");
        assert_eq!(
            (sync.raw_id(), sync.data()),
            (0x070, &[0x45, 0x23, 0x01, 0x00, 0xED, 0x64, 0x8A, 0x06][..])
        );
    }

    #[test]
    fn two_frames_under_one_authenticator_across_the_counters_low_byte() {
        // Computed with pycryptodome: HCU_ValveDriveAuth over frames 00..07 and 08..0F, the
        // last epoch there is, the counter before and after its low byte wraps.
        let keys = Keys::dev();
        let auth = dbc::io::NETWORK
            .messages
            .iter()
            .copied()
            .find(|m| m.name == "HCU_ValveDriveAuth")
            .expect("in the DBC");
        let key = MacKey::new(&keys.secoc(auth).expect("key"));
        let (f, r): ([u8; 8], [u8; 8]) = ([0, 1, 2, 3, 4, 5, 6, 7], [8, 9, 10, 11, 12, 13, 14, 15]);
        let at = |counter| Freshness {
            epoch: u32::MAX,
            counter,
        };
        assert_eq!(mac(&key, 0x0311, &[&f, &r], at(0x00FF)), 0xC00C_FBF9);
        assert_eq!(mac(&key, 0x0311, &[&f, &r], at(0x0100)), 0x772E_D0C1);
        // And a receiver that last took 0x00FF rebuilds 0x0100 from the wire's 0x00.
        assert_eq!(
            candidates(u32::MAX, Some(at(0x00FF)), 0x00).next(),
            Some(at(0x0100))
        );
    }

    #[test]
    fn freshness_is_rebuilt_from_the_receivers_epoch_and_last_value() {
        let fv = |epoch, counter| Freshness { epoch, counter };
        let all = |c, l, low| candidates(c, l, low).collect::<Vec<_>>();
        // Nothing accepted yet: the receiver's epoch first, then either side.
        assert_eq!(all(10, None, 3), [fv(10, 3), fv(11, 3), fv(9, 3)]);
        // Within the epoch of the last accepted: the next counter with these low bits,
        // across a wrap of the low byte; never the last one or an older epoch.
        assert_eq!(
            all(10, Some(fv(10, 0x1FE)), 0x01),
            [fv(10, 0x201), fv(11, 1)]
        );
        assert_eq!(all(10, Some(fv(10, 5)), 5), [fv(10, 0x105), fv(11, 5)]);
        // Past the last accepted, one epoch ahead: the next with these low bits.
        assert_eq!(all(10, Some(fv(11, 0)), 0), [fv(11, 0x100)]);
        assert_eq!(all(10, Some(fv(12, 0)), 0), Vec::<Freshness>::new());
    }

    #[test]
    fn a_mac_changes_with_every_input() {
        let key = MacKey::new(&[7u8; 16]);
        let fv = Freshness {
            epoch: 5,
            counter: 9,
        };
        let p: &[&[u8]] = &[&[1, 2, 3, 4]];
        let m = mac(&key, 0x301, p, fv);
        assert_ne!(m, mac(&key, 0x302, p, fv));
        assert_ne!(m, mac(&key, 0x301, &[&[1, 2, 3, 5]], fv));
        assert_ne!(m, mac(&key, 0x301, p, Freshness { counter: 10, ..fv }));
        assert_ne!(m, mac(&key, 0x301, p, Freshness { epoch: 6, ..fv }));
        assert_ne!(m, mac(&MacKey::new(&[8u8; 16]), 0x301, p, fv));
    }
}
