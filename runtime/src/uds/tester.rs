//! A diagnostic tester as a sans-IO node: requests at given times to one ECU (or to all,
//! functionally), each answer kept with its time. The same node runs on the memory bus
//! (tests, a scenario's `[[diag]]`) and, through `canio`, on a real bus (the `diag`
//! command).

use std::collections::VecDeque;

use dbc::{DiagRole, Frame, MessageInfo, Network, NodeId, ALL_MESSAGES};

use crate::isotp::{self, Channel, Event};
use crate::node::{Node, Outbox};
use crate::time::{Duration, Instant};

/// How long the tester waits for an answer: P2client (P2server 50 ms and the bus), and
/// P2*client after a responsePending (0x78).
pub const P2_CLIENT: Duration = Duration::from_millis(150);
/// See [`P2_CLIENT`].
pub const P2_STAR_CLIENT: Duration = Duration::from_millis(5_500);

/// One request and what came of it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Exchange {
    /// When the request was sent.
    pub at: Instant,
    /// The request's bytes.
    pub request: Vec<u8>,
    /// Sent to the functional address.
    pub functional: bool,
    /// The final answer (a 0x78 responsePending is not one) and when it came; None: no
    /// answer within P2 (or P2* after 0x78), as after a suppressed positive response.
    pub response: Option<(Instant, Vec<u8>)>,
}

/// The tester of one ECU.
#[derive(Debug)]
pub struct Tester {
    request: &'static MessageInfo,
    functional: Option<&'static MessageInfo>,
    response: &'static MessageInfo,
    channel: Channel,
    queue: VecDeque<(Instant, Vec<u8>, bool)>,
    done: Vec<Exchange>,
    current: Option<(Exchange, Instant)>,
    /// The time of the last poll (requests are sent no earlier than asked).
    now: Instant,
    /// A flow control owed to the ECU since a frame came in.
    flush_at: Option<Instant>,
}

fn message(role: DiagRole, pred: impl Fn(&MessageInfo) -> bool) -> Option<&'static MessageInfo> {
    ALL_MESSAGES
        .iter()
        .copied()
        .find(|m| m.diag == Some(role) && pred(m))
}

impl Tester {
    /// A tester of `ecu` (its physical request and response messages in the DBC); None
    /// when the DBC gives it none.
    pub fn new(ecu: NodeId) -> Option<Tester> {
        let request = message(DiagRole::Request, |m| m.receivers == [ecu])?;
        let response = message(DiagRole::Response, |m| m.transmitter == ecu)?;
        let functional = message(DiagRole::Request, |m| {
            m.receivers.len() > 1 && m.receivers.contains(&ecu)
        });
        Some(Tester {
            request,
            functional,
            response,
            channel: Channel::new(isotp::Config::default()),
            queue: VecDeque::new(),
            done: Vec::new(),
            current: None,
            now: Instant::ZERO,
            flush_at: None,
        })
    }

    /// Send `request` at `at` (after the exchanges before it).
    pub fn ask(&mut self, at: Instant, request: &[u8]) {
        self.queue.push_back((at, request.to_vec(), false));
    }

    /// Send `request` (a single frame: at most 7 bytes) to every ECU's functional address
    /// at `at`; this tester keeps the answer of its ECU.
    pub fn ask_all(&mut self, at: Instant, request: &[u8]) {
        self.queue.push_back((at, request.to_vec(), true));
    }

    /// The exchanges finished so far, in order.
    pub fn exchanges(&self) -> &[Exchange] {
        &self.done
    }

    /// True when every request is sent and answered (or given up).
    pub fn idle(&self) -> bool {
        self.queue.is_empty() && self.current.is_none()
    }

    /// Take the finished exchanges.
    pub fn take(&mut self) -> Vec<Exchange> {
        core::mem::take(&mut self.done)
    }

    fn finish(&mut self, response: Option<(Instant, Vec<u8>)>) {
        if let Some((mut x, _)) = self.current.take() {
            x.response = response;
            self.done.push(x);
        }
    }
}

impl Node for Tester {
    fn id(&self) -> NodeId {
        NodeId::Tester
    }

    fn networks(&self) -> &'static [Network] {
        &[Network::Vehicle]
    }

    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        if network != self.response.network
            || frame.is_extended()
            || frame.id() != self.response.can_id()
        {
            return;
        }
        self.channel.on_frame(now, frame.data());
        if self.channel.has_frames() {
            self.flush_at = Some(now);
        }
        while let Some(e) = self.channel.take_event() {
            if let Event::Received(bytes) = e {
                let pending = bytes.len() == 3 && bytes[0] == 0x7F && bytes[2] == 0x78;
                match (&mut self.current, pending) {
                    (Some((_, deadline)), true) => *deadline = now + P2_STAR_CLIENT,
                    (Some(_), false) => self.finish(Some((now, bytes))),
                    (None, _) => {}
                }
            }
        }
    }

    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        self.now = now;
        self.flush_at = None;
        self.channel.poll(now);
        while self.channel.take_event().is_some() {}
        if self
            .current
            .as_ref()
            .is_some_and(|(_, deadline)| now >= *deadline)
        {
            self.finish(None);
        }
        if self.current.is_none() && self.queue.front().is_some_and(|q| q.0 <= now) {
            if let Some((_, req, functional)) = self.queue.pop_front() {
                let sent = if functional {
                    match (self.functional, req.len()) {
                        (Some(m), 1..=7) => {
                            let mut b = [0xCCu8; 8];
                            b[0] = req.len() as u8;
                            b[1..=req.len()].copy_from_slice(&req);
                            Frame::new(m.can_id(), &b).map(|f| out.push(m.network, f))
                        }
                        _ => None,
                    }
                    .is_some()
                } else {
                    self.channel.send(now, &req).is_ok()
                };
                let x = Exchange {
                    at: now,
                    request: req,
                    functional,
                    response: None,
                };
                if sent {
                    self.current = Some((x, now + P2_CLIENT));
                } else {
                    self.done.push(x);
                }
            }
        }
        while let Some(pdu) = self.channel.take_frame() {
            if let Some(f) = Frame::new(self.request.can_id(), pdu.bytes()) {
                out.push(self.request.network, f);
            }
        }
    }

    fn poll_at(&self) -> Instant {
        let mut at = self.flush_at.unwrap_or(Instant::MAX);
        if let Some(t) = self.channel.poll_at() {
            at = at.min(t);
        }
        match &self.current {
            Some((_, deadline)) => at = at.min(*deadline),
            None => {
                if let Some(q) = self.queue.front() {
                    at = at.min(q.0.max(self.now));
                }
            }
        }
        at
    }

    fn receives(&self, message: &MessageInfo) -> bool {
        core::ptr::eq(message, self.response)
    }
}
