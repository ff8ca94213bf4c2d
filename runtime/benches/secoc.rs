//! What SecOC costs a node: one MAC (AES-128-CMAC over a data ID, an 8-byte payload and
//! the freshness value), and an authenticated command and its authenticator through a
//! sender's and a receiver's `Secured` wrapper (docs/performance.md).

use criterion::{criterion_group, criterion_main, Criterion};
use dbc::CanMessage;
use runtime::secoc::{authenticator_of, mac, Freshness, Secured};
use runtime::uds::Keys;
use runtime::{Instant, Node, Outbox, Restbus};

fn bench(c: &mut Criterion) {
    let key = runtime::uds::security::MacKey::new(&[0x2B; 16]);
    let payload = [0xDD, 0x03, 0, 0, 0, 0, 0, 0];
    let mut fv = Freshness {
        epoch: 0x0001_2345,
        counter: 0,
    };
    c.bench_function("secoc_mac_8_bytes", |b| {
        b.iter(|| {
            fv.counter = fv.counter.wrapping_add(1);
            mac(&key, 0x0301, &[&payload], fv)
        })
    });
    // The VCU's restbus with SecOC (the sync's master) sends; a receiver (the HCU's
    // stand-in) proves every authenticated frame: the frames of 10 ms of the VCU.
    let keys = Keys::dev();
    let mut tx =
        Secured::new(Restbus::new(Instant::ZERO, &[dbc::NodeId::Vcu]), &keys, 0).expect("keys");
    let mut rx =
        Secured::new(Restbus::new(Instant::ZERO, &[dbc::NodeId::Hcu]), &keys, 0).expect("keys");
    let mut out = Outbox::new();
    let mut t = Instant::ZERO;
    let cmd = <dbc::vehicle::VcuBrakeCmd as CanMessage>::INFO;
    assert!(authenticator_of(cmd).is_some());
    c.bench_function("secoc_vcu_10ms_sent_and_proven", |b| {
        b.iter(|| {
            tx.poll(t, &mut out);
            for (net, f) in out.drain() {
                rx.handle_frame(t, net, &f);
            }
            t += runtime::Duration::from_millis(10);
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
