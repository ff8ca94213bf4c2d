//! The DBC's receivers are what the ECUs read: a message lists an ECU as a receiver
//! exactly when that ECU has an input for it (`Node::input_counters` names each input by
//! its message). The DBC is the contract a third party implements (docs/interface.md):
//! a receiver listed there that reads nothing would be a promise nobody keeps.

use std::collections::BTreeSet;

use dbc::{NodeId, ALL_MESSAGES};
use runtime::{Instant, Node};

fn listed(node: NodeId) -> BTreeSet<&'static str> {
    ALL_MESSAGES
        .iter()
        .filter(|m| m.is_cyclic() && m.receivers.contains(&node))
        .map(|m| m.name)
        .collect()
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
}
