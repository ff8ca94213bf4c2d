//! The VCU on the memory bus, its inputs from a restbus.

use dbc::e2e::{Checker, E2eStatus};
use dbc::vehicle::{vcu_status::VcuState, VcuBrakeCmd, VcuStatus};
use dbc::{CanMessage, NodeId};
use runtime::health::Validity;
use runtime::membus::MemoryBus;
use runtime::{Instant, Restbus};
use system_tests::Probe;
use vcu::Vcu;

const OTHERS: &[NodeId] = &[
    NodeId::Hcu,
    NodeId::Mcu,
    NodeId::Bcu,
    NodeId::Tcu,
    NodeId::Sns,
];

#[test]
fn vcu_sends_every_message_at_its_dbc_period_with_valid_e2e() {
    // With SecOC, as the binaries run: the VCU is the sync's master.
    let k = runtime::uds::Keys::dev();
    let mut vcu = runtime::secoc::Secured::new(Vcu::new(Instant::ZERO), &k, 0).expect("keys");
    let mut rest =
        runtime::secoc::Secured::new(Restbus::new(Instant::ZERO, OTHERS), &k, 0).expect("keys");
    let mut probe = Probe::default();
    let mut bus = MemoryBus::new();
    bus.run_until(
        &mut [&mut vcu, &mut rest, &mut probe],
        Instant::from_millis(2000),
    )
    .expect("runs");
    assert_eq!(bus.stats().foreign, 0);
    for m in NodeId::Vcu.tx_messages().filter(|m| m.is_cyclic()) {
        // SEC_Sync from 0; every authenticated command and its authenticator from 0 too
        // (the master has its epoch from the start).
        let times = probe.times_of(m);
        // From 0 to 2000 ms inclusive at the DBC period, exactly (virtual time).
        assert_eq!(
            times.len() as u64,
            2000 / u64::from(m.cycle_time_ms) + 1,
            "{}",
            m.name
        );
        for w in times.windows(2) {
            assert_eq!((w[1] - w[0]).as_micros(), m.cycle_time_us(), "{}", m.name);
        }
        if let Some(cfg) = m.e2e {
            let mut chk = Checker::default();
            for (k, (_, _, f)) in probe
                .frames
                .iter()
                .filter(|(_, _, f)| f.id() == m.can_id())
                .enumerate()
            {
                let s = chk.check(&cfg, f.data());
                assert_eq!(
                    s,
                    if k == 0 {
                        E2eStatus::Initial
                    } else {
                        E2eStatus::Ok
                    },
                    "{} frame {k}",
                    m.name
                );
            }
        }
    }
    // Safe defaults until the control strategy: conventional, nothing requested.
    let cmds = probe.decoded::<VcuBrakeCmd>();
    assert!(cmds.iter().all(|(_, c)| c.front_hyd_force_tgt_n == 0.0));
    // With every input present the VCU reports Run.
    let status = probe.decoded::<VcuStatus>();
    assert_eq!(status.last().expect("status").1.vcu_state, VcuState::Run);
    assert_eq!(vcu.inner().counters().rejected, 0);
    for (name, v, _) in vcu.inner().input_health() {
        assert_eq!(v, Validity::Valid, "{name}");
    }
}

#[test]
fn input_loss_is_detected_within_three_periods_and_recovery_within_two_frames() {
    let mut vcu = Vcu::new(Instant::ZERO);
    let mut rest = Restbus::new(
        Instant::ZERO,
        &[NodeId::Mcu, NodeId::Bcu, NodeId::Tcu, NodeId::Sns],
    );
    let mut hcu = Restbus::new(Instant::ZERO, &[NodeId::Hcu]);
    let mut bus = MemoryBus::new();
    bus.run_until(
        &mut [&mut vcu, &mut rest, &mut hcu],
        Instant::from_millis(500),
    )
    .expect("runs");
    assert!(vcu.inputs().hcu.is_some());
    // The HCU falls silent after its frame at 500 ms.
    bus.run_until(&mut [&mut vcu, &mut rest], Instant::from_millis(529))
        .expect("runs");
    assert!(vcu.inputs().hcu.is_some(), "not yet three 10 ms periods");
    bus.run_until(&mut [&mut vcu, &mut rest], Instant::from_millis(540))
        .expect("runs");
    assert!(
        vcu.inputs().hcu.is_none(),
        "timed out after 3 periods (+ one 10 ms VCU tick)"
    );
    let timeouts: u64 = vcu
        .input_health()
        .iter()
        .filter(|(n, _, _)| n.starts_with("HCU_"))
        .map(|(_, _, c)| c.timeouts)
        .sum();
    assert_eq!(timeouts, 3, "each of the three HCU messages timed out once");
    // It comes back (a new HCU: counters restart, Initial then Ok).
    let mut hcu = Restbus::new(Instant::from_millis(600), &[NodeId::Hcu]);
    bus.run_until(
        &mut [&mut vcu, &mut rest, &mut hcu],
        Instant::from_millis(620),
    )
    .expect("runs");
    assert!(vcu.inputs().hcu.is_some(), "valid again after two frames");
}

#[test]
fn bad_frames_never_change_state_and_are_counted() {
    let mut vcu = Vcu::new(Instant::ZERO);
    let mut rest = Restbus::new(Instant::ZERO, OTHERS);
    let mut bus = MemoryBus::new();
    bus.run_until(&mut [&mut vcu, &mut rest], Instant::from_millis(100))
        .expect("runs");
    let before = vcu.inputs().pedal.expect("valid");
    // Wrong length, bad CRC, replayed frame of SNS_Pedal.
    let good = dbc::vehicle::SnsPedal {
        pedal_travel_mm: 80.0,
        ..Default::default()
    }
    .to_frame(5)
    .expect("encodes");
    let short = dbc::Frame::new(good.id(), &good.data()[..3]).expect("frame");
    let mut corrupt = [0u8; 4];
    corrupt.copy_from_slice(good.data());
    corrupt[2] ^= 0x40;
    let corrupt = dbc::Frame::new(good.id(), &corrupt).expect("frame");
    use runtime::Node;
    let t = Instant::from_millis(101);
    vcu.handle_frame(t, dbc::Network::Vehicle, &short);
    vcu.handle_frame(t, dbc::Network::Vehicle, &corrupt);
    let unknown =
        dbc::Frame::new(dbc::StandardId::new(0x7FF).expect("id"), &[1, 2, 3]).expect("frame");
    vcu.handle_frame(t, dbc::Network::Vehicle, &unknown);
    assert_eq!(vcu.inputs().pedal.expect("still valid"), before);
    assert_eq!(vcu.counters().rejected, 2);
    assert_eq!(vcu.counters().unknown, 1);
}
