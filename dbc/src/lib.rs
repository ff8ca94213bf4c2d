//! The CAN networks of ehb-emu, and their codec.
//!
//! The DBC files beside this crate (`vehicle.dbc`, `io.dbc`) are the one
//! source of truth for IDs, layouts, scales, ranges, cycle times, transmitters
//! and E2E protection. `build.rs` parses them and generates, per network, a
//! module with one typed struct per message ([`CanMessage`]), an enum per
//! value table, and static metadata ([`MessageInfo`], [`SignalInfo`]).
//!
//! Architecture invariants:
//! - No ID, bit position, scale or cycle time is written by hand anywhere in
//!   the project: everything comes from the generated code.
//! - This crate does no IO and reads no clock.
//! - Decoding never panics: a frame is checked for its length once, then every
//!   signal is extracted with shifts and masks; values outside the DBC's
//!   `[min|max]` and raw values without a `VAL_` entry are errors.
//! - Encoding rounds half to even, exactly as cantools does, and rejects values
//!   outside `[min|max]` (with cantools' tolerance of `|factor| * 1e-6`).

#![cfg_attr(not(test), warn(clippy::unwrap_used))]

mod codec;
pub mod doc;
pub mod e2e;
mod frame;
pub mod load;
mod meta;

pub use codec::{phys_to_raw, CanMessage, DecodeError, EncodeError, Payload};
pub use e2e::{E2eConfig, E2eStatus};
pub use frame::Frame;
pub use meta::{ByteOrder, DiagRole, E2eRole, MessageInfo, NetworkInfo, SecOc, SignalInfo};

/// Re-exported so that users name one `Id` type.
pub use embedded_can::{ExtendedId, Id, StandardId};

/// One value per wheel, in the order every array of four in this project uses:
/// front left, front right, rear left, rear right. Per-wheel messages convert to
/// and from it (`HcuWheelPressure::pressure_per_wheel_mpa`, ...).
pub type Wheels<T> = [T; 4];

include!(concat!(env!("OUT_DIR"), "/generated.rs"));

impl NodeId {
    /// Look a node up by its DBC name (case-insensitive).
    pub fn from_name(name: &str) -> Option<NodeId> {
        NodeId::ALL
            .iter()
            .copied()
            .find(|n| n.name().eq_ignore_ascii_case(name))
    }

    /// Messages this node's application transmits, on every network (not the
    /// lockstep clock's messages, which the driver sends: [`MessageInfo::lockstep_only`]).
    pub fn tx_messages(self) -> impl Iterator<Item = &'static MessageInfo> {
        ALL_MESSAGES
            .iter()
            .copied()
            .filter(move |m| m.transmitter == self && !m.lockstep_only)
    }

    /// Messages with at least one signal this node's application receives, on every
    /// network (not the lockstep clock's messages).
    pub fn rx_messages(self) -> impl Iterator<Item = &'static MessageInfo> {
        ALL_MESSAGES
            .iter()
            .copied()
            .filter(move |m| m.receivers.contains(&self) && !m.lockstep_only)
    }
}

impl Network {
    /// Look a network up by its DBC name (`DBName`).
    pub fn from_name(name: &str) -> Option<Network> {
        Network::ALL
            .iter()
            .copied()
            .find(|n| n.info().name.eq_ignore_ascii_case(name))
    }
}

/// Find a message by network and CAN ID.
pub fn lookup(network: Network, id: Id) -> Option<&'static MessageInfo> {
    match id {
        Id::Standard(s) => network.message(u32::from(s.as_raw()), false),
        Id::Extended(e) => network.message(e.as_raw(), true),
    }
}
