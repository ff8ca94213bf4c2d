//! Diagnostics on the memory bus: a tester ([`runtime::uds::Tester`]) against the three
//! ECUs and the plant's stand-in, deterministic. The same server answers over vcan
//! (tests/py/test_diag.py, udsoncan).

use dbc::{NodeId, ALL_MESSAGES};
use runtime::membus::MemoryBus;
use runtime::uds::tester::Exchange;
use runtime::uds::{status, Dtc, Tester, VIN};
use runtime::{Instant, Node};
use system_tests::{Probe, Rng};

const MS: u64 = 1_000;

fn at(ms: u64) -> Instant {
    Instant::from_micros(ms * MS)
}

/// The car's ECUs with the plant standing in for the sensors, the battery and the
/// transmission (a car at rest, nobody braking).
struct Car {
    vcu: vcu::Vcu,
    hcu: hcu::Hcu,
    mcu: mcu::Mcu,
    plant: runtime::Restbus,
    probe: Probe,
    bus: MemoryBus,
}

impl Car {
    fn new() -> Car {
        Car {
            vcu: vcu::Vcu::new(Instant::ZERO),
            hcu: hcu::Hcu::new(Instant::ZERO),
            mcu: mcu::Mcu::new(Instant::ZERO),
            plant: plant::stand_in(Instant::ZERO),
            probe: Probe::default(),
            bus: MemoryBus::new(),
        }
    }

    /// Run until `ms` with `testers`; `without_mcu`: the MCU is off the bus (killed).
    fn run(&mut self, ms: u64, testers: &mut [&mut Tester], without_mcu: bool) {
        let mut nodes: Vec<&mut dyn Node> = vec![
            &mut self.vcu,
            &mut self.hcu,
            &mut self.plant,
            &mut self.probe,
        ];
        if !without_mcu {
            nodes.push(&mut self.mcu);
        }
        for t in testers.iter_mut() {
            nodes.push(&mut **t);
        }
        self.bus.run_until(&mut nodes, at(ms)).expect("runs");
    }
}

/// The one answer to `request`, sent at `t` ms.
fn ask(car: &mut Car, ecu: NodeId, t: u64, request: &[u8]) -> Option<Vec<u8>> {
    let mut tester = Tester::new(ecu).expect("a tester address");
    tester.ask(at(t), request);
    car.run(t + 200, &mut [&mut tester], false);
    assert!(tester.idle());
    tester.take().pop().and_then(|x| x.response.map(|r| r.1))
}

#[test]
fn each_ecu_identifies_itself_and_reads_several_dids_in_one_request() {
    let mut car = Car::new();
    car.run(500, &mut [], false);
    let mut t = 500;
    for ecu in [NodeId::Vcu, NodeId::Hcu, NodeId::Mcu] {
        // More than 7 bytes: a first frame, flow control, consecutive frames.
        let r = ask(&mut car, ecu, t, &[0x22, 0xF1, 0x90, 0xF1, 0x86]).expect("an answer");
        let mut want = vec![0x62, 0xF1, 0x90];
        want.extend_from_slice(VIN.as_bytes());
        want.extend_from_slice(&[0xF1, 0x86, 0x01]);
        assert_eq!(r, want, "{ecu:?}");
        let r = ask(&mut car, ecu, t + 200, &[0x22, 0xF1, 0x8C]).expect("an answer");
        assert_eq!(&r[..3], &[0x62, 0xF1, 0x8C]);
        assert_eq!(
            String::from_utf8_lossy(&r[3..]),
            format!("EHB-{}-0001", ecu.name())
        );
        t += 400;
    }
    // Live values: the HCU's four wheel pressures, the plant's stand-in sends 0 MPa.
    let r = ask(&mut car, NodeId::Hcu, t, &[0x22, 0x02, 0x01]).expect("an answer");
    assert_eq!(r, vec![0x62, 0x02, 0x01, 0, 0, 0, 0, 0, 0, 0, 0]);
    // An unknown DID among known ones is left out; only unknown ones: 0x31.
    let r = ask(
        &mut car,
        NodeId::Mcu,
        t + 200,
        &[0x22, 0x12, 0x34, 0xF1, 0x86],
    )
    .expect("an answer");
    assert_eq!(r, vec![0x62, 0xF1, 0x86, 0x01]);
    let r = ask(&mut car, NodeId::Mcu, t + 400, &[0x22, 0x12, 0x34]).expect("an answer");
    assert_eq!(r, vec![0x7F, 0x22, 0x31]);
}

#[test]
fn sessions_their_timing_and_their_end_after_s3() {
    let mut car = Car::new();
    let r = ask(&mut car, NodeId::Hcu, 100, &[0x10, 0x03]).expect("an answer");
    // P2 50 ms, P2* 500 × 10 ms.
    assert_eq!(r, vec![0x50, 0x03, 0x00, 0x32, 0x01, 0xF4]);
    assert_eq!(
        ask(&mut car, NodeId::Hcu, 300, &[0x22, 0xF1, 0x86]),
        Some(vec![0x62, 0xF1, 0x86, 0x03])
    );
    // Tester present keeps the session: 4 s, twice, then silent for 5 s.
    assert_eq!(
        ask(&mut car, NodeId::Hcu, 4_300, &[0x3E, 0x00]),
        Some(vec![0x7E, 0x00])
    );
    assert_eq!(
        ask(&mut car, NodeId::Hcu, 8_300, &[0x3E, 0x80]),
        None,
        "suppressPosRsp"
    );
    assert_eq!(
        ask(&mut car, NodeId::Hcu, 12_300, &[0x22, 0xF1, 0x86]),
        Some(vec![0x62, 0xF1, 0x86, 0x03])
    );
    assert_eq!(
        ask(&mut car, NodeId::Hcu, 17_400, &[0x22, 0xF1, 0x86]),
        Some(vec![0x62, 0xF1, 0x86, 0x01]),
        "S3 (5 s) ended the extended session"
    );
    // Programming is refused; an unknown session too.
    assert_eq!(
        ask(&mut car, NodeId::Hcu, 17_600, &[0x10, 0x02]),
        Some(vec![0x7F, 0x10, 0x12])
    );
    assert_eq!(
        ask(&mut car, NodeId::Hcu, 17_800, &[0x10]),
        Some(vec![0x7F, 0x10, 0x13])
    );
}

#[test]
fn each_refusal_has_its_nrc_and_functional_requests_suppress_the_standards_ones() {
    let mut car = Car::new();
    let cases: &[(&[u8], &[u8])] = &[
        (&[0x3D, 0x00], &[0x7F, 0x3D, 0x11]), // not a service of ours
        (&[0x3E, 0x01], &[0x7F, 0x3E, 0x12]), // unknown sub-function
        (&[0x3E], &[0x7F, 0x3E, 0x13]),       // too short
        (&[0x22, 0xF1], &[0x7F, 0x22, 0x13]), // half an identifier
        (&[0x28, 0x03, 0x01], &[0x7F, 0x28, 0x7F]), // not in the default session
        (&[0x85, 0x02], &[0x7F, 0x85, 0x7F]), // not in the default session
        (&[0x14, 0x12, 0x34, 0x56], &[0x7F, 0x14, 0x31]), // no such group or DTC
        (&[0x19, 0x42], &[0x7F, 0x19, 0x12]), // unsupported report
        (&[0x19, 0x02], &[0x7F, 0x19, 0x13]),
        (&[0x11, 0x02], &[0x7F, 0x11, 0x12]), // key-off-on reset not supported
    ];
    let mut t = 100;
    for (req, want) in cases {
        assert_eq!(
            ask(&mut car, NodeId::Vcu, t, req).as_deref(),
            Some(*want),
            "{req:02X?}"
        );
        t += 200;
    }
    // Functional: the supported request is answered, the unsupported one is silent.
    let mut tester = Tester::new(NodeId::Mcu).expect("tester");
    tester.ask_all(at(t), &[0x3E, 0x00]);
    tester.ask_all(at(t + 200), &[0x3D, 0x00]);
    tester.ask_all(at(t + 400), &[0x22, 0x12, 0x34]);
    car.run(t + 800, &mut [&mut tester], false);
    let got: Vec<_> = tester
        .take()
        .into_iter()
        .map(|x| x.response.map(|r| r.1))
        .collect();
    assert_eq!(got, vec![Some(vec![0x7E, 0x00]), None, None]);
}

/// The status byte of `dtc` as 0x19 0x02 reports it (None: not reported with mask 0xFF).
fn dtc_status(car: &mut Car, ecu: NodeId, t: u64, dtc: Dtc, without_mcu: bool) -> Option<u8> {
    let mut tester = Tester::new(ecu).expect("tester");
    tester.ask(at(t), &[0x19, 0x02, 0xFF]);
    car.run(t + 200, &mut [&mut tester], without_mcu);
    let r = tester.take().pop()?.response?.1;
    assert_eq!(&r[..3], &[0x59, 0x02, 0x7F]);
    r[3..]
        .chunks_exact(4)
        .find(|c| Dtc::from_bytes([c[0], c[1], c[2]]) == dtc)
        .map(|c| c[3])
}

#[test]
fn an_mcu_lost_mid_run_is_a_dtc_the_vcu_keeps_confirms_clears_and_detects_again() {
    let mut car = Car::new();
    let lost = Dtc::new('U', 0x0110, 0x87);
    assert_eq!(lost.text(), "U0110-87");
    assert_eq!(
        dtc_status(&mut car, NodeId::Vcu, 500, lost, false),
        None,
        "all well: no DTC has a status bit set"
    );
    // Reported with the mask of every bit: its status is "passed, completed".
    let mut tester = Tester::new(NodeId::Vcu).expect("tester");
    tester.ask(at(800), &[0x19, 0x0A]);
    car.run(1_000, &mut [&mut tester], false);
    let r = tester
        .take()
        .pop()
        .and_then(|x| x.response)
        .expect("answer")
        .1;
    let supported: Vec<(Dtc, u8)> = r[3..]
        .chunks_exact(4)
        .map(|c| (Dtc::from_bytes([c[0], c[1], c[2]]), c[3]))
        .collect();
    assert!(supported.contains(&(lost, 0x00)), "{supported:02X?}");
    // The MCU is killed at 1 s: its messages time out after 30 ms.
    let failed = dtc_status(&mut car, NodeId::Vcu, 1_100, lost, true).expect("stored");
    use status::*;
    assert_eq!(failed, TF | TFTOC | PDTC | TFSLC, "{failed:02X}");
    // Failing for 1 s confirms it.
    let confirmed = dtc_status(&mut car, NodeId::Vcu, 2_200, lost, true).expect("stored");
    assert_eq!(
        confirmed,
        TF | TFTOC | PDTC | CDTC | TFSLC,
        "{confirmed:02X}"
    );
    // The snapshot: the time it first failed (about 1.03 s), speed 0, no pedal.
    let mut tester = Tester::new(NodeId::Vcu).expect("tester");
    let b = lost.bytes();
    tester.ask(at(2_500), &[0x19, 0x04, b[0], b[1], b[2], 0x01]);
    tester.ask(at(2_600), &[0x19, 0x06, b[0], b[1], b[2], 0xFF]);
    car.run(2_800, &mut [&mut tester], true);
    let x = tester.take();
    let snap = x[0].response.clone().expect("snapshot").1;
    assert_eq!(
        &snap[..8],
        &[0x59, 0x04, b[0], b[1], b[2], confirmed, 0x01, 3]
    );
    let t_first = u16::from_be_bytes([snap[10], snap[11]]);
    // Timeout 30 ms after the last MCU frame (at 1.00 s), seen at the VCU's next 10 ms step.
    assert!((103..=105).contains(&t_first), "{t_first} × 10 ms");
    let ext = x[1].response.clone().expect("extended data").1;
    assert_eq!(&ext[6..], &[0x01, 1, 0x02, 0], "one occurrence, not ageing");
    // Cleared while the MCU is still gone: back to "not completed", then failed again.
    assert_eq!(
        ask_without_mcu(&mut car, 3_000, &[0x14, 0xFF, 0xFF, 0xFF]),
        Some(vec![0x54])
    );
    let again = dtc_status(&mut car, NodeId::Vcu, 3_300, lost, true).expect("stored");
    assert_eq!(again, TF | TFTOC | PDTC | TFSLC, "{again:02X}");
    // The HCU does not read the MCU: its memory has no such DTC.
    assert_eq!(dtc_status(&mut car, NodeId::Hcu, 3_600, lost, true), None);
}

fn ask_without_mcu(car: &mut Car, t: u64, request: &[u8]) -> Option<Vec<u8>> {
    let mut tester = Tester::new(NodeId::Vcu).expect("tester");
    tester.ask(at(t), request);
    car.run(t + 200, &mut [&mut tester], true);
    tester.take().pop().and_then(|x| x.response.map(|r| r.1))
}

#[test]
fn communication_control_really_silences_the_ecu_and_its_receivers_see_it() {
    let mut car = Car::new();
    car.run(500, &mut [], false);
    let mut tester = Tester::new(NodeId::Mcu).expect("tester");
    tester.ask(at(500), &[0x10, 0x03]);
    tester.ask(at(600), &[0x28, 0x01, 0x01]); // enable Rx, disable Tx, normal messages
    tester.ask(at(900), &[0x28, 0x00, 0x01]);
    car.run(1_200, &mut [&mut tester], false);
    let got: Vec<_> = tester
        .take()
        .into_iter()
        .map(|x| x.response.map(|r| r.1))
        .collect();
    assert_eq!(got[1], Some(vec![0x68, 0x01]));
    assert_eq!(got[2], Some(vec![0x68, 0x00]));
    let status = &dbc::vehicle::mcu_status::INFO;
    let times = car.probe.times_of(status);
    let silent: Vec<_> = times
        .windows(2)
        .filter(|w| (w[1] - w[0]).as_micros() > 100 * MS)
        .collect();
    assert_eq!(silent.len(), 1, "one silence");
    let (a, b) = (silent[0][0], silent[0][1]);
    assert!(
        a >= at(590) && a <= at(610) && b >= at(890) && b <= at(910),
        "{a:?} .. {b:?}"
    );
    // The VCU saw MCU_Status time out, and valid again.
    let health = car.vcu.input_health();
    let (_, v, c) = health
        .iter()
        .find(|h| h.0 == "MCU_Status")
        .expect("MCU_Status");
    assert_eq!(*v, runtime::Validity::Valid);
    assert_eq!(c.stale, 1);
}

#[test]
fn a_hard_reset_restarts_the_application_and_keeps_the_fault_memory() {
    let mut car = Car::new();
    car.run(500, &mut [], false);
    let mut tester = Tester::new(NodeId::Hcu).expect("tester");
    tester.ask(at(500), &[0x11, 0x01]);
    car.run(800, &mut [&mut tester], false);
    let x = tester.take();
    assert_eq!(
        x[0].response.as_ref().map(|r| r.1.clone()),
        Some(vec![0x51, 0x01])
    );
    // The restarted HCU's status frames start again with counter 0 (E2E), after the reset.
    let frames: Vec<_> = car
        .probe
        .frames
        .iter()
        .filter(|(t, n, f)| {
            *n == dbc::Network::Vehicle
                && f.id() == dbc::vehicle::hcu_status::INFO.can_id()
                && *t >= at(500)
        })
        .map(|(t, _, f)| (*t, f.data()[1] & 0x0F))
        .collect();
    // At 500 ms the old application's frame, then the new one's counter 0, then 1.
    assert_eq!(frames[1..3], [(at(500), 0), (at(510), 1)], "{frames:?}");
    assert!(car.hcu.diagnostics().memory().is_some());
}

#[test]
fn a_tester_reading_as_fast_as_it_can_changes_no_application_frame() {
    let mut quiet = Car::new();
    quiet.run(2_000, &mut [], false);
    let mut busy = Car::new();
    let mut testers: Vec<Tester> = [NodeId::Vcu, NodeId::Hcu, NodeId::Mcu]
        .into_iter()
        .map(|e| Tester::new(e).expect("tester"))
        .collect();
    for t in &mut testers {
        for k in 0..2_000 {
            t.ask(at(k), &[0x22, 0xF1, 0x90, 0xF1, 0x86]);
        }
    }
    let mut refs: Vec<&mut Tester> = testers.iter_mut().collect();
    busy.run(2_000, &mut refs, false);
    let answered: usize = testers
        .iter()
        .map(|t| {
            t.exchanges()
                .iter()
                .filter(|x| x.response.is_some())
                .count()
        })
        .sum();
    assert!(answered > 300, "{answered} answers");
    let app = |p: &Probe| -> Vec<_> {
        p.frames
            .iter()
            .filter(|(_, n, f)| dbc::lookup(*n, f.id()).is_some_and(|m| m.is_cyclic()))
            .cloned()
            .collect()
    };
    assert_eq!(app(&quiet.probe), app(&busy.probe));
}

#[test]
fn random_bytes_at_every_diagnostic_address_neither_panic_nor_stop_the_ecus() {
    let mut car = Car::new();
    let mut rng = Rng(0x5EED_D1A6);
    let ids: Vec<_> = ALL_MESSAGES
        .iter()
        .filter(|m| m.diag == Some(dbc::DiagRole::Request))
        .collect();
    struct Fuzz {
        frames: Vec<(Instant, dbc::Network, dbc::Frame)>,
        next: usize,
    }
    impl Node for Fuzz {
        fn id(&self) -> NodeId {
            NodeId::Tester
        }
        fn networks(&self) -> &'static [dbc::Network] {
            &[dbc::Network::Vehicle]
        }
        fn handle_frame(&mut self, _: Instant, _: dbc::Network, _: &dbc::Frame) {}
        fn poll(&mut self, now: Instant, out: &mut runtime::Outbox) {
            while self.frames.get(self.next).is_some_and(|f| f.0 <= now) {
                out.push(self.frames[self.next].1, self.frames[self.next].2);
                self.next += 1;
            }
        }
        fn poll_at(&self) -> Instant {
            self.frames.get(self.next).map_or(Instant::MAX, |f| f.0)
        }
    }
    let mut frames = Vec::new();
    for k in 0..20_000u64 {
        let m = ids[rng.below(ids.len())];
        let len = 1 + rng.below(8);
        let mut d = [0u8; 8];
        for b in d.iter_mut().take(len) {
            // Mostly plausible PCI bytes, so that every ISO-TP path is reached.
            *b = rng.next_u64() as u8;
        }
        if rng.below(2) == 0 {
            d[0] = [0x02, 0x03, 0x10, 0x21, 0x30, 0x06][rng.below(6)] | (d[0] & 0x01);
        }
        frames.push((
            Instant::from_micros(100 * MS + k * 100),
            dbc::Network::Vehicle,
            dbc::Frame::new(m.can_id(), &d[..len]).expect("frame"),
        ));
    }
    let mut fuzz = Fuzz { frames, next: 0 };
    let mut nodes: Vec<&mut dyn Node> = vec![
        &mut car.vcu,
        &mut car.hcu,
        &mut car.mcu,
        &mut car.plant,
        &mut car.probe,
        &mut fuzz,
    ];
    car.bus.run_until(&mut nodes, at(2_500)).expect("runs");
    // Every ECU still sends every cyclic message to the end (these ECUs run without SecOC:
    // its authenticators are tests/tests/secoc.rs's).
    for m in ALL_MESSAGES.iter().filter(|m| {
        m.is_cyclic()
            && m.secoc.is_none()
            && [NodeId::Vcu, NodeId::Hcu, NodeId::Mcu].contains(&m.transmitter)
    }) {
        let t = car.probe.times_of(m);
        assert!(t.last().is_some_and(|t| *t >= at(2_400)), "{}", m.name);
    }
    // And still answers a well-formed request, in the default session once S3 has passed
    // since the last random request (2.1 s).
    assert_eq!(
        ask(&mut car, NodeId::Vcu, 7_500, &[0x22, 0xF1, 0x86]),
        Some(vec![0x62, 0xF1, 0x86, 0x01])
    );
}

/// The key for the seed in a 0x67 0x01 response, with the ECU's development key.
fn key_for(ecu: NodeId, seed_response: &[u8]) -> Vec<u8> {
    let k = runtime::uds::Keys::dev()
        .security_access(ecu)
        .expect("a development key");
    let seed: [u8; 16] = seed_response[2..18].try_into().expect("16 bytes of seed");
    runtime::uds::security::key_for(&k, &seed).to_vec()
}

#[test]
fn security_access_then_a_calibration_write_checked_as_a_parameter_file_is() {
    use runtime::Application;
    let mut car = Car::new();
    let ecu = NodeId::Mcu;
    let k = mcu::limits::McuParams::FIELDS
        .iter()
        .position(|f| f.name == "front_peak_torque_nm")
        .expect("field") as u16;
    let did = (runtime::uds::CALIBRATION_DIDS + k).to_be_bytes();
    let write = |v: f32| -> Vec<u8> {
        let mut r = vec![0x2E, did[0], did[1]];
        r.extend_from_slice(&v.to_be_bytes());
        r
    };
    // Outside the extended session: neither service.
    assert_eq!(
        ask(&mut car, ecu, 100, &[0x27, 0x01]),
        Some(vec![0x7F, 0x27, 0x7F])
    );
    assert_eq!(
        ask(&mut car, ecu, 300, &write(100.0)),
        Some(vec![0x7F, 0x2E, 0x7F])
    );
    assert_eq!(
        ask(&mut car, ecu, 500, &[0x10, 0x03]).map(|r| r[0]),
        Some(0x50)
    );
    // Locked: 0x33; a key without a seed: 0x24; a wrong key: 0x35.
    assert_eq!(
        ask(&mut car, ecu, 700, &write(100.0)),
        Some(vec![0x7F, 0x2E, 0x33])
    );
    let mut key = vec![0x27, 0x02];
    key.extend_from_slice(&[0u8; 16]);
    assert_eq!(ask(&mut car, ecu, 900, &key), Some(vec![0x7F, 0x27, 0x24]));
    let seed = ask(&mut car, ecu, 1_100, &[0x27, 0x01]).expect("a seed");
    assert_eq!((seed[0], seed.len()), (0x67, 18));
    assert_eq!(
        ask(&mut car, ecu, 1_300, &key),
        Some(vec![0x7F, 0x27, 0x35])
    );
    // The right key.
    let seed = ask(&mut car, ecu, 1_500, &[0x27, 0x01]).expect("a seed");
    let mut key = vec![0x27, 0x02];
    key.extend_from_slice(&key_for(ecu, &seed));
    assert_eq!(ask(&mut car, ecu, 1_700, &key), Some(vec![0x67, 0x02]));
    // Out of range, NaN, the wrong length: refused, nothing written.
    let before = car.mcu.params();
    assert_eq!(
        ask(&mut car, ecu, 1_900, &write(-5.0)),
        Some(vec![0x7F, 0x2E, 0x31])
    );
    assert_eq!(
        ask(&mut car, ecu, 2_100, &write(f32::NAN)),
        Some(vec![0x7F, 0x2E, 0x31])
    );
    assert_eq!(
        ask(&mut car, ecu, 2_300, &[0x2E, did[0], did[1], 0x42]),
        Some(vec![0x7F, 0x2E, 0x13])
    );
    assert_eq!(car.mcu.params(), before);
    // In range: written, read back, kept through a reset.
    assert_eq!(
        ask(&mut car, ecu, 2_500, &write(100.0)),
        Some(vec![0x6E, did[0], did[1]])
    );
    assert_eq!(car.mcu.params().front_peak_torque_nm, 100.0);
    let mut read = vec![0x62, did[0], did[1]];
    read.extend_from_slice(&100f32.to_be_bytes());
    assert_eq!(
        ask(&mut car, ecu, 2_700, &[0x22, did[0], did[1]]),
        Some(read)
    );
    assert_eq!(
        ask(&mut car, ecu, 2_900, &[0x11, 0x01]),
        Some(vec![0x51, 0x01])
    );
    assert_eq!(car.mcu.params().front_peak_torque_nm, 100.0);
    // After the reset: default session, locked again.
    assert_eq!(
        ask(&mut car, ecu, 3_100, &[0x10, 0x03]).map(|r| r[0]),
        Some(0x50)
    );
    assert_eq!(
        ask(&mut car, ecu, 3_300, &write(90.0)),
        Some(vec![0x7F, 0x2E, 0x33])
    );
}

#[test]
fn a_calibration_that_breaks_the_hcus_own_rule_is_refused() {
    let mut car = Car::new();
    let ecu = NodeId::Hcu;
    let k = hcu::HcuParams::FIELDS
        .iter()
        .position(|f| f.name == "slip_dump")
        .expect("field") as u16;
    let did = (runtime::uds::CALIBRATION_DIDS + k).to_be_bytes();
    assert_eq!(
        ask(&mut car, ecu, 100, &[0x10, 0x03]).map(|r| r[0]),
        Some(0x50)
    );
    let seed = ask(&mut car, ecu, 300, &[0x27, 0x01]).expect("a seed");
    let mut key = vec![0x27, 0x02];
    key.extend_from_slice(&key_for(ecu, &seed));
    assert_eq!(ask(&mut car, ecu, 500, &key), Some(vec![0x67, 0x02]));
    // λ1 above λmax (0.28): in the field's range, against the calibration's rule.
    let mut w = vec![0x2E, did[0], did[1]];
    w.extend_from_slice(&0.5f32.to_be_bytes());
    assert_eq!(ask(&mut car, ecu, 700, &w), Some(vec![0x7F, 0x2E, 0x31]));
}

#[test]
fn three_wrong_keys_lock_security_access_for_ten_seconds() {
    let mut car = Car::new();
    let ecu = NodeId::Vcu;
    let mut t = 100;
    let mut at_ms = |car: &mut Car, req: &[u8]| {
        let r = ask(car, ecu, t, req);
        t += 200;
        r
    };
    assert_eq!(at_ms(&mut car, &[0x10, 0x03]).map(|r| r[0]), Some(0x50));
    let mut wrong = vec![0x27, 0x02];
    wrong.extend_from_slice(&[1u8; 16]);
    for nrc in [0x35, 0x35, 0x36] {
        assert!(at_ms(&mut car, &[0x27, 0x01]).is_some_and(|r| r[0] == 0x67));
        assert_eq!(at_ms(&mut car, &wrong), Some(vec![0x7F, 0x27, nrc]));
    }
    assert_eq!(at_ms(&mut car, &[0x27, 0x01]), Some(vec![0x7F, 0x27, 0x37]));
    // Tester present holds the session through the delay.
    for _ in 0..50 {
        assert_eq!(at_ms(&mut car, &[0x3E, 0x00]), Some(vec![0x7E, 0x00]));
    }
    assert!(
        at_ms(&mut car, &[0x27, 0x01]).is_some_and(|r| r[0] == 0x67),
        "the delay has passed"
    );
}

/// The ECUs with the plant's physics (its hydraulics), the car starting at `speed_kmh` with
/// the driver holding braking strength `z`, and a tester.
struct PlantCar {
    world: plant::world::World,
    vcu: vcu::Vcu,
    hcu: hcu::Hcu,
    mcu: mcu::Mcu,
    bus: MemoryBus,
}

impl PlantCar {
    fn new(speed_kmh: f64, z: f64) -> PlantCar {
        use plant::vehicle::{Initial, Road};
        use plant::world::{Driver, PlantParams, World};
        let world = World::new(
            Instant::ZERO,
            PlantParams::paper(),
            Initial {
                speed_mps: speed_kmh / 3.6,
                soc: 0.7,
                cvt_ratio: 1.55,
            },
            Road::uniform(0.8),
            Driver {
                points: vec![(0.0, z)],
                ..Driver::default()
            },
            0,
            60.0,
        );
        PlantCar {
            world,
            vcu: vcu::Vcu::new(Instant::ZERO),
            hcu: hcu::Hcu::new(Instant::ZERO),
            mcu: mcu::Mcu::new(Instant::ZERO),
            bus: MemoryBus::new(),
        }
    }

    /// Run until `ms` with `tester`; the answers it got since the last call.
    fn run(&mut self, tester: &mut Tester, ms: u64) -> Vec<Exchange> {
        self.bus
            .run_until(
                &mut [
                    &mut self.vcu,
                    &mut self.hcu,
                    &mut self.mcu,
                    &mut self.world,
                    tester,
                ],
                at(ms),
            )
            .expect("runs");
        tester.take()
    }
}

/// The car standing still with the plant's hydraulics and the ECUs, and a tester of the
/// HCU: the valve and pump test as a workshop runs it.
#[test]
fn the_hcus_valve_and_pump_test_runs_on_the_plants_hydraulics_at_standstill_only() {
    let mut car = PlantCar::new(0.0, 0.0);
    let mut tester = Tester::new(NodeId::Hcu).expect("tester");
    let start = [0x31, 0x01, 0x02, 0x01];
    tester.ask(at(500), &start); // default session: not here
    tester.ask(at(700), &[0x10, 0x03]);
    tester.ask(at(900), &start);
    tester.ask(at(5_000), &[0x31, 0x03, 0x02, 0x01]);
    tester.ask(at(5_200), &[0x31, 0x01, 0x12, 0x34]);
    let x = car.run(&mut tester, 5_500);
    let answer = |k: usize| x[k].response.clone().map(|r| r.1);
    assert_eq!(answer(0), Some(vec![0x7F, 0x31, 0x7E]));
    // Answered with 0x78 at once, the result after the ~2.8 s test (the tester waits P2*).
    let done = x[2].response.clone().expect("the result");
    let took = (done.0 - x[2].at).as_micros() as f64 * 1e-6;
    assert!((2.7..3.0).contains(&took), "{took} s");
    let r = done.1;
    assert_eq!(&r[..4], &[0x71, 0x01, 0x02, 0x01]);
    let rec = &r[4..];
    assert_eq!(rec.len(), 21);
    for w in 0..4 {
        let built = f64::from(u16::from_be_bytes([rec[5 * w], rec[5 * w + 1]])) * 0.01;
        let dumped = f64::from(u16::from_be_bytes([rec[5 * w + 2], rec[5 * w + 3]])) * 0.01;
        // The plant's unit builds towards the 3 MPa target and dumps to the reservoir.
        println!("wheel {w}: built {built:.2} MPa, dumped to {dumped:.2} MPa");
        assert!((2.0..=3.5).contains(&built), "wheel {w}: built {built} MPa");
        assert!(dumped <= 0.3, "wheel {w}: dumped to {dumped} MPa");
        assert_eq!(rec[5 * w + 4], 0, "wheel {w} passed");
    }
    assert_eq!(rec[20], 0, "all passed");
    assert_eq!(
        answer(3).map(|b| b[..4].to_vec()),
        Some(vec![0x71, 0x03, 0x02, 0x01])
    );
    assert_eq!(answer(4), Some(vec![0x7F, 0x31, 0x31]), "no such routine");
}

#[test]
fn the_valve_test_is_refused_while_the_car_moves() {
    let mut car = PlantCar::new(30.0, 0.0);
    let mut tester = Tester::new(NodeId::Hcu).expect("tester");
    tester.ask(at(500), &[0x10, 0x03]);
    tester.ask(at(700), &[0x31, 0x01, 0x02, 0x01]);
    let x = car.run(&mut tester, 1_000);
    assert_eq!(
        x[1].response.clone().map(|r| r.1),
        Some(vec![0x7F, 0x31, 0x22])
    );
}

/// Every §5 car scenario, fault-free, in process: no ECU stores a DTC. The monitors judge
/// ABS stops, split μ and mode changes without a false alarm (a plausibility threshold too
/// tight would show here first).
#[test]
fn no_fault_free_scenario_leaves_a_dtc() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut paths: Vec<_> = std::fs::read_dir(&dir)
        .expect("scenarios/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    paths.sort();
    let mut cars = 0;
    for path in paths {
        let text = std::fs::read_to_string(&path).expect("read");
        let s = rig::scenario::Scenario::parse(&text, &path.display().to_string()).expect("parses");
        if s.world().is_none() {
            continue;
        }
        cars += 1;
        let mut car = rig::scenario::Car::builder(&s).build().expect("a car");
        car.run().expect("runs");
        let (vcu, hcu, mcu) = (
            car.vcu().expect("runs"),
            car.hcu().expect("runs"),
            car.mcu().expect("runs"),
        );
        let stored = |name: &str, mem: Option<&runtime::uds::FaultMemory>| -> Vec<String> {
            mem.expect("a fault memory")
                .dtcs()
                .filter(|(_, s)| s & status::TFSLC != 0)
                .map(|(d, s)| format!("{name} {} ({s:02X}): {}", d.dtc.text(), d.what))
                .collect()
        };
        let mut all = stored("VCU", vcu.diagnostics().memory());
        all.extend(stored("HCU", hcu.diagnostics().memory()));
        all.extend(stored("MCU", mcu.diagnostics().memory()));
        assert!(all.is_empty(), "{}: {all:#?}", s.name);
    }
    assert!(cars >= 6, "{cars} car scenarios");
}

#[test]
fn a_short_term_valve_adjustment_dumps_one_held_wheel_and_is_released() {
    // Standing, the driver holding the brake (z 0.3): the master cylinder's pressure in
    // every wheel.
    let mut car = PlantCar::new(0.0, 0.3);
    let mut tester = Tester::new(NodeId::Hcu).expect("tester");
    let mut step = |tester: &mut Tester, until: u64| {
        car.run(tester, until)
            .into_iter()
            .map(|x| x.response.map(|r| r.1))
            .collect::<Vec<_>>()
    };
    let dump_fl = [0x2F, 0x02, 0x80, 0x03, 100, 100];
    tester.ask(at(500), &dump_fl);
    tester.ask(at(600), &[0x10, 0x03]);
    tester.ask(at(700), &dump_fl);
    tester.ask(at(800), &[0x27, 0x01]);
    let r = step(&mut tester, 1_000);
    assert_eq!(r[0], Some(vec![0x7F, 0x2F, 0x7F]), "default session");
    assert_eq!(r[2], Some(vec![0x7F, 0x2F, 0x33]), "locked");
    let mut key = vec![0x27, 0x02];
    key.extend_from_slice(&key_for(NodeId::Hcu, r[3].as_ref().expect("seed")));
    tester.ask(at(1_000), &key);
    tester.ask(at(1_100), &[0x22, 0x02, 0x01]);
    tester.ask(at(1_200), &[0x2F, 0x02, 0x80, 0x03, 101, 0]);
    tester.ask(at(1_300), &dump_fl);
    tester.ask(at(1_900), &[0x22, 0x02, 0x01]);
    tester.ask(at(2_000), &[0x2F, 0x02, 0x80, 0x00]);
    tester.ask(at(2_600), &[0x22, 0x02, 0x01]);
    let r = step(&mut tester, 2_800);
    let pressures = |r: &Option<Vec<u8>>| -> [f64; 4] {
        let b = r.as_ref().expect("pressures");
        core::array::from_fn(|k| f64::from(u16::from_be_bytes([b[3 + 2 * k], b[4 + 2 * k]])) * 0.01)
    };
    assert_eq!(r[0], Some(vec![0x67, 0x02]));
    let held = pressures(&r[1]);
    assert!(
        held.iter().all(|&p| p > 1.0),
        "held by the master cylinder: {held:?}"
    );
    assert_eq!(r[2], Some(vec![0x7F, 0x2F, 0x31]), "101 %");
    assert_eq!(r[3], Some(vec![0x6F, 0x02, 0x80, 0x03, 100, 100]));
    let adjusted = pressures(&r[4]);
    assert!(adjusted[0] < 0.3, "FL dumped: {adjusted:?}");
    assert!(
        adjusted[1..].iter().all(|&p| p > 1.0),
        "the others held: {adjusted:?}"
    );
    assert_eq!(r[5], Some(vec![0x6F, 0x02, 0x80, 0x00, 0, 0]));
    let released = pressures(&r[6]);
    assert!(
        released[0] > 1.0,
        "FL back on the master cylinder: {released:?}"
    );
    // Adjusted again, then the session ends (S3 after 5 s): released.
    tester.ask(at(2_800), &dump_fl);
    tester.ask(at(8_500), &[0x22, 0x02, 0x01, 0xF1, 0x86]);
    let r = step(&mut tester, 8_800);
    assert_eq!(r[0].as_ref().map(|b| b[0]), Some(0x6F));
    let after_s3 = pressures(&r[1]);
    assert!(after_s3[0] > 1.0, "released with the session: {after_s3:?}");
}
