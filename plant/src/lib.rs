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
//! - It depends on no ECU: it meets them only as frames of the DBCs.
//!
//! The physical model is [`world::World`] (hydraulic unit of paper §3, car,
//! powertrain, battery, driver); [`hydraulic_node::HydraulicNode`] is the hydraulic
//! unit alone (the §3.6 bench). The `rig` crate runs them with the ECUs.
//! [`stand_in`] is a restbus for when only the ECUs matter: every message of
//! the plant's nodes at its DBC cycle time, with the DBC's start values.

pub mod hydraulic_node;
pub mod hydraulics;
pub mod params;
pub mod valve_drive;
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
