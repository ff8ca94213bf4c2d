//! The conductor: what starts the scenario clock, and its part of the plant's stop report.

use dbc::{CanMessage, Frame, Network, NodeId};
use rig::conductor::Conductor;
use runtime::{Duration, Instant, Node, Outbox};

use dbc::vehicle::VcuBrakeCmd;

fn conductor() -> Conductor {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/integrated.toml"
    ))
    .expect("scenario");
    let s = rig::scenario::Scenario::parse(&text, "integrated.toml").expect("parses");
    Conductor::new(
        s.world().expect("a car"),
        &[NodeId::Vcu],
        Duration::from_millis(1_000),
        Duration::from_millis(60_000),
    )
}

fn brake_cmd(counter: u8) -> Frame {
    VcuBrakeCmd::default().to_frame(counter).expect("encodes")
}

#[test]
fn only_a_valid_frame_of_a_node_starts_the_clock() {
    let mut c = conductor();
    let mut out = Outbox::new();
    let good = brake_cmd(0);
    let mut data = good.data().to_vec();
    data[0] ^= 0x5A;
    let bad = Frame::new(good.id(), &data).expect("frame");
    let t = Instant::from_millis(10);
    c.handle_frame(t, Network::Vehicle, &bad);
    c.poll(t, &mut out);
    assert_eq!(
        c.started(),
        None,
        "a frame with a bad CRC is not the VCU heard"
    );
    let short = Frame::new(good.id(), &good.data()[..4]).expect("frame");
    c.handle_frame(t, Network::Vehicle, &short);
    c.poll(t, &mut out);
    assert_eq!(c.started(), None, "nor one of the wrong length");
    let t = Instant::from_millis(20);
    c.handle_frame(t, Network::Vehicle, &good);
    c.poll(t, &mut out);
    assert_eq!(c.started(), Some(t));
    let mut r = runtime::report::StopReport::default();
    c.account(t, &mut r);
    assert!(r.not_heard.is_empty());
    assert_eq!(r.run.map(|w| w.start_us), Some(20_000));
}

#[test]
fn a_node_never_heard_is_in_the_report() {
    let mut c = conductor();
    let mut out = Outbox::new();
    let t = Instant::from_millis(1_000);
    c.poll(t, &mut out);
    assert_eq!(c.started(), Some(t), "started at the start timeout");
    let mut r = runtime::report::StopReport::default();
    c.account(t, &mut r);
    assert_eq!(r.not_heard, ["VCU"]);
    assert_eq!(r.node, runtime::verdict::PLANT);
}
