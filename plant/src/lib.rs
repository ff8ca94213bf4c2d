//! The plant: everything that is not an ECU.
//!
//! The plant stands in, on the networks, for the DBC nodes that are hardware
//! or other units of the car: BCU (battery), TCU (transmission), SNS (pedal
//! and speed sensors) on the vehicle network; HU (hydraulic unit), WSS
//! (wheel-speed sensors) and INV (inverters) on the hardware I/O network.
//!
//! Architecture invariants:
//! - No IO and no clock: the plant is a [`runtime::Node`] like the ECUs.
//! - It transmits exactly the messages the DBCs assign to the nodes it stands in for.
//!
//! State of this crate: the physical model (hydraulic unit, car, powertrain,
//! battery, driver; paper §3) is not built yet. Until it is, the plant is a
//! restbus ([`stand_in`]): every message of its nodes at its DBC cycle time,
//! carrying the DBC's start values, with correct E2E counters and CRCs. That
//! is enough for the ECUs to see valid inputs; it models nothing.

pub mod bench;
pub mod conductor;
pub mod hydraulic_node;
pub mod hydraulics;
pub mod params;
pub mod plot;
pub mod report;
pub mod scenario;
pub mod sweep;
pub mod vehicle;
pub mod world;

use dbc::NodeId;
use runtime::{Instant, Restbus};

/// The DBC nodes the plant stands in for.
pub const PLANT_NODES: &[NodeId] = &[
    NodeId::Bcu,
    NodeId::Tcu,
    NodeId::Sns,
    NodeId::Hu,
    NodeId::Wss,
    NodeId::Inv,
];

/// A restbus for every plant node, first frames at `start`.
pub fn stand_in(start: Instant) -> Restbus {
    Restbus::new(start, PLANT_NODES)
}
