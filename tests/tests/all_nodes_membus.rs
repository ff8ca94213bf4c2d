//! Every node on the memory bus: VCU, HCU, MCU and the plant.

use dbc::vehicle::{HcuStatus, HcuWheelPressure, McuRegenAvail};
use dbc::ALL_MESSAGES;
use runtime::membus::MemoryBus;
use runtime::secoc::Secured;
use runtime::Instant;
use system_tests::{Probe, Shared};

fn run(ms: u64, record: Option<Shared>) -> (Probe, runtime::membus::BusStats, vcu::Vcu) {
    // Every node with SecOC, as the binaries run them.
    let k = runtime::uds::Keys::dev();
    let sec = |n| Secured::new(n, &k, 0).expect("keys");
    let mut vcu = Secured::new(vcu::Vcu::new(Instant::ZERO), &k, 0).expect("keys");
    let mut hcu = Secured::new(
        hcu::Hcu::with_params(Instant::ZERO, hcu::HcuParams::default()),
        &k,
        0,
    )
    .expect("keys");
    let mut mcu = Secured::new(mcu::Mcu::new(Instant::ZERO), &k, 0).expect("keys");
    let mut plant = sec(plant::stand_in(Instant::ZERO));
    let mut probe = Probe::default();
    let mut bus = MemoryBus::new();
    if let Some(buf) = record {
        bus.record_to(Box::new(buf));
    }
    bus.run_until(
        &mut [&mut vcu, &mut hcu, &mut mcu, &mut plant, &mut probe],
        Instant::from_millis(ms),
    )
    .expect("runs");
    bus.finish().expect("flush");
    (probe, bus.stats(), vcu.into_inner())
}

#[test]
fn every_dbc_message_is_on_the_bus_from_its_transmitter_only() {
    let (probe, stats, vcu) = run(1000, None);
    assert_eq!(
        stats.foreign, 0,
        "a node sent a message the DBC does not assign to it"
    );
    // The lockstep clock's messages are the drivers' (tests/tests/lockstep.rs); diagnostic
    // ones are sent only when a tester asks (tests/tests/diag.rs).
    for m in ALL_MESSAGES.iter().filter(|m| m.is_cyclic()) {
        let times = probe.times_of(m);
        let full = 1000 / u64::from(m.cycle_time_ms) + 1;
        // Messages that forward a sensor start once their source is valid (two source frames).
        let n = times.len() as u64;
        assert!(
            n <= full && full - n <= 2,
            "{} ({:?}): {n} of {full}",
            m.name,
            m.transmitter
        );
        for w in times.windows(2) {
            assert_eq!((w[1] - w[0]).as_micros(), m.cycle_time_us(), "{}", m.name);
        }
    }
    // Everything the VCU receives is valid.
    for (name, v, c) in vcu.input_health() {
        assert_eq!(v, runtime::Validity::Valid, "{name}");
        assert_eq!(c.rejected(), 0, "{name}");
    }
    // The HCU and MCU report their safe state.
    let hs = probe.decoded::<HcuStatus>();
    // Fault (drivers off) until its pressure sensors are valid, then conventional: the
    // VCU's safe state asks for no decoupling.
    let settled = Instant::from_millis(50);
    assert!(hs
        .iter()
        .filter(|(t, _)| *t >= settled)
        .all(|(_, s)| s.hcu_mode == dbc::vehicle::hcu_status::HcuMode::Conventional));
    assert!(hs
        .iter()
        .take(1)
        .all(|(_, s)| s.hcu_mode == dbc::vehicle::hcu_status::HcuMode::Fault));
    let r = probe.decoded::<McuRegenAvail>();
    assert!(r.iter().all(|(_, s)| s.front_regen_trq_max_nm == 0.0));
    assert!(!probe.decoded::<HcuWheelPressure>().is_empty());
}

#[test]
fn runs_are_deterministic_to_the_byte() {
    let (a, b) = (Shared::new(), Shared::new());
    run(500, Some(a.clone()));
    run(500, Some(b.clone()));
    let (a, b) = (a.take(), b.take());
    assert!(a.len() > 10_000);
    assert_eq!(a, b);
    // And the recording is a valid candump -L log.
    let text = String::from_utf8(a).expect("utf8");
    let lines = runtime::candump::parse(&text).expect("parses");
    assert!(lines
        .iter()
        .all(|l| l.iface == "vcan0" || l.iface == "vcan1"));
}
