//! A restbus: sends every message of some DBC nodes at its cycle time.
//!
//! Each message carries its signals' `GenSigStartValue`s until a value is set
//! with [`Restbus::set`], and a correct E2E counter and CRC. It stands in for
//! nodes that are not there (as CANoe's restbus simulation does), and
//! receives nothing.

use dbc::e2e::Protector;
use dbc::{Frame, MessageInfo, Network, NodeId, ALL_MESSAGES};

use crate::cyclic::Ticker;
use crate::node::{Node, Outbox};
use crate::time::{Duration, Instant};

#[derive(Debug)]
struct Entry {
    info: &'static MessageInfo,
    ticker: Ticker,
    protector: Protector,
    payload: [u8; 8],
}

/// Sends the messages of the nodes it stands in for.
#[derive(Debug)]
pub struct Restbus {
    nodes: Vec<NodeId>,
    entries: Vec<Entry>,
}

/// Why [`Restbus::set`] refused a value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SetError {
    /// No such message among this restbus's.
    UnknownMessage,
    /// No such signal in the message, or it is an E2E field.
    UnknownSignal,
    /// The value is outside the signal's `[min|max]` or value table.
    OutOfRange,
}

impl Restbus {
    /// Stand in for `nodes`, first transmissions at `start`.
    pub fn new(start: Instant, nodes: &[NodeId]) -> Restbus {
        let entries = ALL_MESSAGES
            .iter()
            // SecOC's authenticators are a `secoc::Secured` wrapper's to send.
            .filter(|m| nodes.contains(&m.transmitter) && m.is_cyclic() && m.secoc.is_none())
            .map(|&info| Entry {
                info,
                ticker: Ticker::new(start, Duration::from_micros(info.cycle_time_us())),
                protector: Protector::default(),
                payload: info.initial_payload(),
            })
            .collect();
        Restbus {
            nodes: nodes.to_vec(),
            entries,
        }
    }

    /// Set a signal to a physical value (enums: their raw value).
    pub fn set(&mut self, message: &str, signal: &str, value: f64) -> Result<(), SetError> {
        let e = self
            .entries
            .iter_mut()
            .find(|e| e.info.name == message)
            .ok_or(SetError::UnknownMessage)?;
        let s = e
            .info
            .signal(signal)
            .filter(|s| s.e2e_role.is_none())
            .ok_or(SetError::UnknownSignal)?;
        let raw = ((value - s.offset) / s.factor).round_ties_even();
        if !raw.is_finite() || !s.raw_is_valid(raw as i64) {
            return Err(SetError::OutOfRange);
        }
        s.insert_raw(&mut e.payload, raw as i64);
        Ok(())
    }

    /// The messages sent.
    pub fn messages(&self) -> impl Iterator<Item = &'static MessageInfo> + '_ {
        self.entries.iter().map(|e| e.info)
    }
}

impl Node for Restbus {
    fn id(&self) -> NodeId {
        self.nodes.first().copied().unwrap_or(NodeId::ALL[0])
    }

    fn networks(&self) -> &'static [Network] {
        Network::ALL
    }

    fn handle_frame(&mut self, _now: Instant, _network: Network, _frame: &Frame) {}

    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        for e in &mut self.entries {
            if e.ticker.poll(now) {
                let n = usize::from(e.info.dlc);
                let mut p = e.payload;
                if let Some(cfg) = e.info.e2e {
                    e.protector.protect(&cfg, &mut p[..n]);
                }
                if let Some(f) = Frame::new(e.info.can_id(), &p[..n]) {
                    out.push(e.info.network, f);
                }
            }
        }
    }

    fn poll_at(&self) -> Instant {
        self.entries
            .iter()
            .map(|e| e.ticker.next())
            .min()
            .unwrap_or(Instant::from_micros(u64::MAX))
    }

    fn transmits(&self, message: &MessageInfo) -> bool {
        self.nodes.contains(&message.transmitter)
    }
}
