//! Static descriptions of networks, messages and signals, generated from the DBCs.
//!
//! The typed structs are the fast path; this metadata serves tools that work
//! on any message: the bus-load report, log decoding, the restbus sender and
//! the hostile-bus tests.

use crate::e2e::E2eConfig;
use crate::{Network, NodeId};
use embedded_can::{ExtendedId, Id, StandardId};

/// A message's part in SecOC authentication (`SecOcRole`, `SecOcAuthFor`, `SecOcDataId`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SecOc {
    /// The authenticator (the cryptographic PDU: freshness value and MAC) of the messages
    /// with identifiers `of` on the same network (one, or two sent together in one cycle),
    /// sent after each of their frames.
    Auth {
        /// The authenticated messages' identifiers, in the order the MAC covers them.
        of: &'static [u32],
        /// `SecOcDataId`: the first bytes the MAC covers.
        data_id: u16,
    },
    /// The freshness synchronisation: the epoch every freshness value starts from.
    Sync {
        /// `SecOcDataId`.
        data_id: u16,
    },
}

/// Byte order of a signal.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ByteOrder {
    /// Intel, `@1`.
    LittleEndian,
    /// Motorola, `@0`; the start bit is the MSB.
    BigEndian,
}

/// The part a signal plays in E2E protection.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum E2eRole {
    /// The CRC-8 byte.
    Crc,
    /// The 4-bit alive counter.
    Counter,
}

/// The part a diagnostic message plays (Vector's `DiagRequest` / `DiagResponse`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DiagRole {
    /// From the tester to one ECU (physical) or to several (functional: more than one
    /// receiver).
    Request,
    /// From an ECU to the tester.
    Response,
}

/// A CAN network (one DBC file).
#[derive(Debug)]
pub struct NetworkInfo {
    /// Which network.
    pub network: Network,
    /// `DBName` attribute.
    pub name: &'static str,
    /// The DBC file name in `dbc/`.
    pub file: &'static str,
    /// `Baudrate` attribute, bit/s.
    pub bitrate: u32,
    /// `EhbDefaultInterface` attribute: the SocketCAN interface used unless told otherwise.
    pub default_interface: &'static str,
    /// Messages in DBC order.
    pub messages: &'static [&'static MessageInfo],
}

/// A message as the DBC defines it.
#[derive(Debug)]
pub struct MessageInfo {
    /// Name.
    pub name: &'static str,
    /// Identifier without the extended flag.
    pub id: u32,
    /// 29-bit identifier.
    pub extended: bool,
    /// Data length code, bytes.
    pub dlc: u8,
    /// `GenMsgCycleTime`, ms.
    pub cycle_time_ms: u32,
    /// `EhbJitterP99MaxUs`: the bound on the 99th percentile of the period's deviation from
    /// `GenMsgCycleTime` a sender must hold, µs (conformance checks it).
    pub jitter_p99_max_us: u32,
    /// `EhbLockstepOnly` attribute: sent only by the lockstep clock (virtual time), never
    /// by a node's application nor on a real car.
    pub lockstep_only: bool,
    /// `DiagRequest` / `DiagResponse`: the ISO-TP frames of a diagnostic tester and an
    /// ECU's answers, sent when there is something to say, never cyclic
    /// (`cycle_time_ms` 0).
    pub diag: Option<DiagRole>,
    /// `SecOcRole`: the SecOC authenticator of another message, or the freshness sync.
    pub secoc: Option<SecOc>,
    /// The network it is on.
    pub network: Network,
    /// The one node that transmits it.
    pub transmitter: NodeId,
    /// Nodes that receive at least one of its signals.
    pub receivers: &'static [NodeId],
    /// E2E Profile 11 protection, if any.
    pub e2e: Option<E2eConfig>,
    /// `CM_ BO_` comment.
    pub comment: &'static str,
    /// Signals in DBC order.
    pub signals: &'static [SignalInfo],
}

impl MessageInfo {
    /// The identifier as an `embedded_can::Id`.
    pub fn can_id(&self) -> Id {
        if self.extended {
            Id::Extended(ExtendedId::new(self.id).unwrap_or(ExtendedId::MAX))
        } else {
            Id::Standard(StandardId::new(self.id as u16).unwrap_or(StandardId::MAX))
        }
    }

    /// True when `id` is this message's identifier (its number and its kind), without
    /// building an `Id` from the table (every frame of every node asks).
    #[inline]
    pub fn has_id(&self, id: Id) -> bool {
        match id {
            Id::Standard(s) => !self.extended && u32::from(s.as_raw()) == self.id,
            Id::Extended(e) => self.extended && e.as_raw() == self.id,
        }
    }

    /// True for the messages an application sends at its cycle time: neither the lockstep
    /// clock's nor a diagnostic message.
    pub fn is_cyclic(&self) -> bool {
        self.cycle_time_ms > 0 && !self.lockstep_only && self.diag.is_none()
    }

    /// Cycle time in microseconds.
    pub fn cycle_time_us(&self) -> u64 {
        u64::from(self.cycle_time_ms) * 1000
    }

    /// Look a signal up by name.
    pub fn signal(&self, name: &str) -> Option<&'static SignalInfo> {
        self.signals.iter().find(|s| s.name == name)
    }

    /// Payload with every signal at its `GenSigStartValue` (E2E fields zero).
    pub fn initial_payload(&self) -> [u8; 8] {
        let mut data = [0u8; 8];
        for s in self.signals.iter().filter(|s| s.e2e_role.is_none()) {
            s.insert_raw(&mut data, s.initial_raw);
        }
        data
    }
}

/// A signal as the DBC defines it.
#[derive(Debug)]
pub struct SignalInfo {
    /// Name.
    pub name: &'static str,
    /// DBC start bit (LSB for Intel, MSB for Motorola).
    pub start_bit: u16,
    /// Length, bits.
    pub len: u8,
    /// Byte order.
    pub byte_order: ByteOrder,
    /// Two's complement.
    pub signed: bool,
    /// physical = raw * factor + offset.
    pub factor: f64,
    /// physical = raw * factor + offset.
    pub offset: f64,
    /// DBC minimum, physical.
    pub min: f64,
    /// DBC maximum, physical.
    pub max: f64,
    /// Smallest raw value inside `[min|max]`.
    pub raw_min: i64,
    /// Largest raw value inside `[min|max]`.
    pub raw_max: i64,
    /// Unit.
    pub unit: &'static str,
    /// `GenSigStartValue`, raw.
    pub initial_raw: i64,
    /// `CM_ SG_` comment.
    pub comment: &'static str,
    /// `VAL_` table.
    pub values: &'static [(i64, &'static str)],
    /// Receiving nodes.
    pub receivers: &'static [NodeId],
    /// CRC or counter of E2E protection.
    pub e2e_role: Option<E2eRole>,
}

impl SignalInfo {
    fn shift_and_mask(&self) -> (u32, u64) {
        let len = u32::from(self.len);
        let mask = if len >= 64 {
            u64::MAX
        } else {
            (1u64 << len) - 1
        };
        let shift = match self.byte_order {
            ByteOrder::LittleEndian => u32::from(self.start_bit),
            ByteOrder::BigEndian => {
                let b = u32::from(self.start_bit);
                ((7 - b / 8) * 8 + b % 8 + 1).saturating_sub(len)
            }
        };
        (shift, mask)
    }

    /// Extract the raw value from a payload (padded with zeros to 8 bytes).
    pub fn extract_raw(&self, data: &[u8]) -> i64 {
        let mut b = [0u8; 8];
        let n = data.len().min(8);
        b[..n].copy_from_slice(&data[..n]);
        let word = match self.byte_order {
            ByteOrder::LittleEndian => u64::from_le_bytes(b),
            ByteOrder::BigEndian => u64::from_be_bytes(b),
        };
        let (shift, mask) = self.shift_and_mask();
        let raw = (word >> shift) & mask;
        if self.signed && self.len < 64 {
            let sh = 64 - u32::from(self.len);
            ((raw << sh) as i64) >> sh
        } else {
            raw as i64
        }
    }

    /// Write a raw value into an 8-byte payload.
    pub fn insert_raw(&self, data: &mut [u8; 8], raw: i64) {
        let (shift, mask) = self.shift_and_mask();
        let bits = ((raw as u64) & mask) << shift;
        let clear = !(mask << shift);
        match self.byte_order {
            ByteOrder::LittleEndian => {
                let w = (u64::from_le_bytes(*data) & clear) | bits;
                *data = w.to_le_bytes();
            }
            ByteOrder::BigEndian => {
                let w = (u64::from_be_bytes(*data) & clear) | bits;
                *data = w.to_be_bytes();
            }
        }
    }

    /// Physical value of a raw value.
    pub fn to_physical(&self, raw: i64) -> f64 {
        raw as f64 * self.factor + self.offset
    }

    /// The `VAL_` label of a raw value.
    pub fn label(&self, raw: i64) -> Option<&'static str> {
        self.values.iter().find(|(v, _)| *v == raw).map(|(_, l)| *l)
    }

    /// True when the raw value is inside `[min|max]` (and in the `VAL_` table, if it has one).
    pub fn raw_is_valid(&self, raw: i64) -> bool {
        raw >= self.raw_min
            && raw <= self.raw_max
            && (self.values.is_empty() || self.label(raw).is_some())
    }
}
