//! The DBC's receivers are what the ECUs read: a message lists an ECU as a receiver
//! exactly when that ECU has an input for it (`Node::input_counters` names each input by
//! its message). The DBC is the contract a third party implements (docs/interface.md):
//! a receiver listed there that reads nothing would be a promise nobody keeps.

use std::collections::BTreeSet;

use dbc::{NodeId, ALL_MESSAGES};
use runtime::secoc::Secured;
use runtime::{Instant, Node};

/// The application messages the DBC lists `node` as a receiver of (SecOC's authenticators
/// and sync are its [`Secured`] wrapper's, checked apart).
fn listed(node: NodeId) -> BTreeSet<&'static str> {
    ALL_MESSAGES
        .iter()
        .filter(|m| m.is_cyclic() && m.secoc.is_none() && m.receivers.contains(&node))
        .map(|m| m.name)
        .collect()
}

/// The SecOC messages the DBC lists `node` as a receiver of, and those the node with SecOC
/// takes from the bus.
fn secoc(node: NodeId, n: impl Node) -> (BTreeSet<&'static str>, BTreeSet<&'static str>) {
    let n = Secured::new(n, &runtime::uds::Keys::dev(), 0).expect("keys");
    let of = |f: &dyn Fn(&dbc::MessageInfo) -> bool| {
        ALL_MESSAGES
            .iter()
            .filter(|m| m.secoc.is_some() && f(m))
            .map(|m| m.name)
            .collect()
    };
    (of(&|m| m.receivers.contains(&node)), of(&|m| n.receives(m)))
}

fn read(mut n: impl Node) -> BTreeSet<&'static str> {
    n.input_counters()
        .into_iter()
        .map(|(name, _)| name)
        .collect()
}

#[test]
fn every_listed_receiver_reads_the_message_and_every_input_is_listed() {
    let t = Instant::ZERO;
    for (node, inputs) in [
        (NodeId::Vcu, read(vcu::Vcu::new(t))),
        (
            NodeId::Hcu,
            read(hcu::Hcu::with_params(t, Default::default())),
        ),
        (NodeId::Mcu, read(mcu::Mcu::new(t))),
    ] {
        assert!(!inputs.is_empty(), "{node:?} names its inputs");
        assert_eq!(
            listed(node),
            inputs,
            "{node:?}: DBC receivers (left) vs inputs (right)"
        );
    }
    for (node, (dbc, taken)) in [
        (NodeId::Vcu, secoc(NodeId::Vcu, vcu::Vcu::new(t))),
        (
            NodeId::Hcu,
            secoc(NodeId::Hcu, hcu::Hcu::with_params(t, Default::default())),
        ),
        (NodeId::Mcu, secoc(NodeId::Mcu, mcu::Mcu::new(t))),
    ] {
        assert_eq!(
            dbc, taken,
            "{node:?}: DBC receivers (left) vs SecOC taken (right)"
        );
    }
}
