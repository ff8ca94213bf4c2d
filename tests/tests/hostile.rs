//! A hostile bus: frames the DBC does not define, or defines with another
//! length, or with a corrupt CRC, change nothing but the receivers' reject
//! counters.
//!
//! Two identical cars brake on the memory bus. Into one of them a node injects,
//! during the braking, every 11-bit identifier with every DLC 0–8 on both
//! networks, a set of 29-bit identifiers (the DBC's own IDs as extended frames
//! among them), and for each E2E-protected message the right length with a
//! corrupt CRC. Every frame the ECUs and the plant send must then be the same
//! byte for byte in both runs; only `VCU_Status.RxRejectCount` may differ.

use dbc::{e2e, lookup, CanMessage, ExtendedId, Frame, Id, Network, StandardId, ALL_MESSAGES};
use rig::scenario::{Car, Scenario};
use runtime::{Instant, Node, Outbox};
use std::collections::BTreeMap;

/// SplitMix64: a fixed-seed generator, so the test is the same on every run.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn bytes(&mut self, n: usize) -> Vec<u8> {
        (0..n).map(|_| self.next() as u8).collect()
    }
}

/// Records every frame it receives and sends `script` (time-ordered).
struct Injector {
    script: Vec<(Instant, Network, Frame)>,
    next: usize,
    seen: Vec<(Instant, Network, Frame)>,
}

impl Node for Injector {
    fn id(&self) -> dbc::NodeId {
        // Only used in log lines; the bus counts its frames as foreign.
        dbc::NodeId::Sns
    }
    fn networks(&self) -> &'static [Network] {
        Network::ALL
    }
    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        self.seen.push((now, network, *frame));
    }
    fn transmits(&self, _message: &dbc::MessageInfo) -> bool {
        false // every frame it sends is foreign, also those with SNS's IDs
    }
    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        while let Some((t, net, f)) = self.script.get(self.next) {
            if *t > now {
                break;
            }
            out.push(*net, *f);
            self.next += 1;
        }
    }
    fn poll_at(&self) -> Instant {
        self.script
            .get(self.next)
            .map_or(Instant::from_micros(u64::MAX), |(t, _, _)| *t)
    }
}

/// A frame of `id` and `len` random bytes; for a message the DBC defines with
/// this length and E2E protection, the CRC is made wrong on purpose.
fn hostile_frame(rng: &mut Rng, net: Network, id: Id, len: usize) -> Option<Frame> {
    let mut data = rng.bytes(len);
    if let Some(m) = lookup(net, id) {
        if len == usize::from(m.dlc) {
            let cfg = m.e2e?; // an unprotected message with its own length is a valid frame
            let good = e2e::crc_p11(cfg.data_id, &data);
            data[0] = good ^ ((rng.next() % 255) as u8 + 1);
        }
    }
    Frame::new(id, &data)
}

/// The injection: every identifier × DLC, from `start`, one frame every 10 µs.
fn script(start: Instant) -> Vec<(Instant, Network, Frame)> {
    let mut rng = Rng(0x00C0_FFEE);
    let mut ids: Vec<Id> = (0..=0x7FF)
        .filter_map(StandardId::new)
        .map(Id::Standard)
        .collect();
    // 29-bit: the DBC's own identifiers as extended frames, then 500 random ones.
    for m in ALL_MESSAGES {
        ids.extend(ExtendedId::new(m.id).map(Id::Extended));
    }
    for _ in 0..500 {
        ids.extend(ExtendedId::new((rng.next() as u32) & 0x1FFF_FFFF).map(Id::Extended));
    }
    let mut out = Vec::new();
    let mut t = start;
    for net in Network::ALL {
        for &id in &ids {
            for len in 0..=8 {
                if let Some(f) = hostile_frame(&mut rng, *net, id, len) {
                    out.push((t, *net, f));
                    t += runtime::Duration::from_micros(10);
                }
            }
        }
    }
    out
}

struct Run {
    seen: Vec<(Instant, Network, Frame)>,
    injected: usize,
    vcu_rejects: BTreeMap<&'static str, u64>,
    stats: runtime::membus::BusStats,
    distance_m: f64,
}

fn brake(script: Vec<(Instant, Network, Frame)>, end_ms: u64) -> Run {
    let injected = script.len();
    // From 60 km/h on μ 0.8, the pedal from 0.2 s to z = 0.3 at 0.7 s: coordinated
    // braking, both motors and the HCU active. Without SecOC: the E2E checks are the ones
    // under test (tests/tests/secoc.rs attacks the authenticated bus).
    let text = format!(
        "name = \"hostile\"\n[initial]\nspeed_kmh = 60.0\nsoc = 0.70\ncvt_ratio = 1.55\n\
         [road]\nmu = 0.8\n[driver]\nstrength = [[0.0, 0.0], [0.2, 0.0], [0.7, 0.3]]\n\
         [run]\nmax_time_s = {}\nuntil = \"max_time\"\n",
        end_ms as f64 * 1e-3
    );
    let s = Scenario::parse(&text, "hostile.toml").expect("parses");
    let mut inj = Injector {
        script,
        next: 0,
        seen: Vec::new(),
    };
    let mut car = Car::builder(&s)
        .secoc(false)
        .tap(&mut inj)
        .build()
        .expect("a car");
    car.run().expect("runs");
    let vcu_rejects = car
        .vcu()
        .expect("runs")
        .input_health()
        .into_iter()
        .map(|(n, _, c)| (n, c.rejected()))
        .collect();
    let (stats, distance_m) = (car.bus_stats(), car.world().car().distance_m);
    drop(car);
    assert_eq!(inj.next, injected, "the whole script was sent");
    Run {
        seen: inj.seen,
        injected,
        vcu_rejects,
        stats,
        distance_m,
    }
}

/// `VCU_Status` with its `RxRejectCount` (bits 40..56, bytes 5 and 6) masked.
fn comparable(net: Network, f: &Frame) -> (u32, Vec<u8>) {
    let mut d = f.data().to_vec();
    if net == Network::Vehicle && f.id() == dbc::vehicle::VcuStatus::INFO.can_id() {
        d[5] = 0;
        d[6] = 0;
    }
    (f.raw_id(), d)
}

#[test]
fn frames_outside_the_dbc_change_nothing_but_reject_counters() {
    const START_MS: u64 = 1000;
    let clean = brake(Vec::new(), 2000);
    let attack = script(Instant::from_millis(START_MS));
    let hostile = brake(attack.clone(), 2000);
    // The injection ran inside the braking: 2 networks × (2048 + extended) IDs × 9 DLCs, 10 µs apart.
    assert!(hostile.injected > 2 * 2048 * 9);
    let last = attack.last().expect("non-empty").0;
    assert!(
        last < Instant::from_millis(2000),
        "injection ends at {last:?}"
    );
    assert_eq!(clean.stats.foreign, 0);
    assert_eq!(hostile.stats.foreign, hostile.injected as u64);
    assert!(
        clean.distance_m > 1.0,
        "the car moved: {} m",
        clean.distance_m
    );

    // Every frame the nodes sent is the same, at the same time, in the same order.
    let a: Vec<_> = clean
        .seen
        .iter()
        .map(|(t, n, f)| (*t, *n, comparable(*n, f)))
        .collect();
    let b: Vec<_> = hostile
        .seen
        .iter()
        .map(|(t, n, f)| (*t, *n, comparable(*n, f)))
        .collect();
    assert_eq!(a.len(), b.len(), "frame counts differ");
    if let Some(i) = (0..a.len()).find(|&i| a[i] != b[i]) {
        panic!("first difference at frame {i}: {:?} vs {:?}", a[i], b[i]);
    }
    assert_eq!(clean.distance_m.to_bits(), hostile.distance_m.to_bits());

    // The VCU counted exactly the frames that carried one of its inputs' IDs on the
    // vehicle network: the 8 wrong lengths, plus the corrupt CRC if it is protected.
    for (name, n) in &clean.vcu_rejects {
        assert_eq!(*n, 0, "{name} rejected in the clean run");
    }
    for (name, n) in &hostile.vcu_rejects {
        let info = ALL_MESSAGES
            .iter()
            .find(|m| m.name == *name)
            .expect("a DBC message");
        let expected = attack
            .iter()
            .filter(|(_, net, f)| *net == info.network && f.id() == info.can_id())
            .count() as u64;
        let want = if info.e2e.is_some() { 9 } else { 8 };
        assert_eq!(expected, want, "{name}: frames injected");
        assert_eq!(*n, expected, "{name}: rejected");
    }
    // And it reports the sum in VCU_Status.RxRejectCount.
    let reported = hostile
        .seen
        .iter()
        .rev()
        .find(|(_, n, f)| {
            *n == Network::Vehicle && f.id() == dbc::vehicle::VcuStatus::INFO.can_id()
        })
        .and_then(|(_, _, f)| dbc::vehicle::VcuStatus::decode(f.data()).ok())
        .expect("VCU_Status");
    // Decoded signals are f64; a 16-bit count is exact in f64.
    let sum = hostile.vcu_rejects.values().sum::<u64>().min(65_535);
    assert_eq!(reported.rx_reject_count, sum as f64);
}

/// Undetected bit errors in protected frames, counted exhaustively.
///
/// The CRC is linear, so whether an error pattern passes does not depend on the
/// payload: every pattern is tried on two payloads per message and both must give
/// the same verdict. Every 1- and 2-bit error must fail the CRC. 3-bit errors can
/// pass: CRC-8 poly 0x1D (SAE J1850, Profile 11's) has Hamming distance 3 at
/// these lengths (bits 0, 1 and 41 of an 8-byte frame pass). How many 3-bit
/// patterns pass the CRC per frame length is the count of an independent Python reading
/// of the CRC (`tests/py/test_e2e.py::test_crc8_undetected_3_bit_errors`, which
/// asserts the same numbers): 18 of 4960 for 4 bytes, 87 of 17296 for 6, 198 of
/// 41664 for 8, 0.36–0.50 %, about the 1/256 of a random 8-bit check.
#[test]
fn every_one_and_two_bit_error_is_caught_and_three_bit_errors_as_counted() {
    use dbc::e2e::Checker;
    use dbc::E2eStatus;
    let mut rng = Rng(7);
    let mut tried = [0u64; 4];
    let mut passed = [0u64; 4];
    for m in ALL_MESSAGES.iter().filter(|m| m.e2e.is_some()) {
        let passed_before = passed[3];
        let cfg = m.e2e.expect("protected");
        let len = usize::from(m.dlc);
        // Counter 0: no 3 flips reach 15, the value Profile 11 never sends and
        // autosar-e2e's check refuses before its CRC, so both count the CRC alone.
        let counter = 0;
        // Two payloads with the same counter; a receiver that has just seen the
        // previous counter accepts both.
        let frames: Vec<Vec<u8>> = (0..2)
            .map(|_| {
                let mut f = rng.bytes(len);
                e2e::protect(&cfg, &mut f, counter);
                f
            })
            .collect();
        let mut prev = rng.bytes(len);
        e2e::protect(&cfg, &mut prev, (counter + 14) % 15);
        let mut checker = Checker::default();
        assert!(checker.check(&cfg, &prev).is_usable());
        for f in &frames {
            assert_eq!(checker.clone().check(&cfg, f), E2eStatus::Ok);
        }
        let bits = len * 8;
        for a in 0..bits {
            for b in a..bits {
                for c in b..bits {
                    // (a, a, a) is one flip, (a, b, b) two, (a, b, c) three; (a, a, c)
                    // would repeat the pairs.
                    if a == b && b < c {
                        continue;
                    }
                    let flips = 1 + usize::from(b != a) + usize::from(c != b);
                    let verdicts: Vec<bool> = frames
                        .iter()
                        .map(|good| {
                            let mut bad = good.clone();
                            bad[a / 8] ^= 1 << (a % 8);
                            if b != a {
                                bad[b / 8] ^= 1 << (b % 8);
                            }
                            if c != b {
                                bad[c / 8] ^= 1 << (c % 8);
                            }
                            checker.clone().check(&cfg, &bad) != E2eStatus::WrongCrc
                        })
                        .collect();
                    assert_eq!(
                        verdicts[0], verdicts[1],
                        "{}: bits {a}, {b}, {c}: the verdict depends on the payload",
                        m.name
                    );
                    assert!(
                        flips == 3 || !verdicts[0],
                        "{}: {flips}-bit error (bits {a}, {b}, {c}) accepted",
                        m.name
                    );
                    tried[flips] += 1;
                    passed[flips] += u64::from(verdicts[0]);
                }
            }
        }
        let want = match len {
            4 => 18,
            6 => 87,
            8 => 198,
            _ => panic!("{}: no reference count for {len} bytes", m.name),
        };
        assert_eq!(
            passed[3] - passed_before,
            want,
            "{}: 3-bit errors passing the CRC",
            m.name
        );
    }
    assert!(tried[3] > 100_000, "{tried:?}");
    let share = passed[3] as f64 / tried[3] as f64;
    eprintln!(
        "3-bit errors passing the CRC: {} of {} ({:.4} %)",
        passed[3],
        tried[3],
        share * 100.0
    );
}

/// Counts of one message's trials, by number of flipped bits (index 1..=3).
#[derive(Default)]
struct FlipCounts {
    tried: [u64; 4],
    accepted: [u64; 4],
}

/// `n` trials on recorded frames of `M`: a receiver takes frame i−1, then frame i
/// with 1–3 random bits flipped. Accepted means its value reached the consumer.
fn flip_trials<M: CanMessage>(
    traffic: &[(Instant, Network, Frame)],
    n: u64,
    rng: &mut Rng,
    counts: &mut FlipCounts,
) {
    let frames: Vec<Frame> = traffic
        .iter()
        .filter(|(_, net, f)| *net == M::INFO.network && f.id() == M::INFO.can_id())
        .map(|(_, _, f)| *f)
        .collect();
    assert!(
        frames.len() > 10,
        "{}: {} frames",
        M::INFO.name,
        frames.len()
    );
    let bits = frames[0].len() * 8;
    for _ in 0..n {
        let i = 1 + (rng.next() as usize) % (frames.len() - 1);
        let mut rx = runtime::Rx::<M>::new(Instant::ZERO);
        rx.handle(Instant::ZERO, &frames[i - 1])
            .expect("a recorded frame is accepted");
        let flips = 1 + (rng.next() % 3) as usize;
        let mut data = frames[i].data().to_vec();
        let mut chosen = [usize::MAX; 3];
        for k in 0..flips {
            let b = loop {
                let b = (rng.next() as usize) % bits;
                if !chosen.contains(&b) {
                    break b;
                }
            };
            chosen[k] = b;
            data[b / 8] ^= 1 << (b % 8);
        }
        let bad = Frame::new(frames[i].id(), &data).expect("same length");
        counts.tried[flips] += 1;
        counts.accepted[flips] += u64::from(rx.handle(Instant::ZERO, &bad).is_ok());
    }
}

/// 10⁶ recorded frames of every protected message with 1–3 random bit
/// flips, through the receivers' full check (length, CRC, counter, range). No
/// 1- or 2-bit error is accepted. Some 3-bit errors are: no more than pass the CRC
/// alone (at most 0.50 % of patterns, counted exhaustively above) plus 5 binomial
/// standard deviations of the sample.
#[test]
fn a_million_bit_flipped_frames() {
    use dbc::io::*;
    use dbc::vehicle::*;
    let traffic = brake(Vec::new(), 1500).seen;
    let mut rng = Rng(0xB17F_11B5);
    let mut c = FlipCounts::default();
    const N: u64 = 50_000; // × 21 protected messages ≈ 10⁶ frames
    flip_trials::<VcuBrakeCmd>(&traffic, N, &mut rng, &mut c);
    flip_trials::<VcuMotorCmd>(&traffic, N, &mut rng, &mut c);
    flip_trials::<VcuCvtCmd>(&traffic, N, &mut rng, &mut c);
    flip_trials::<HcuStatus>(&traffic, N, &mut rng, &mut c);
    flip_trials::<HcuWheelPressure>(&traffic, N, &mut rng, &mut c);
    flip_trials::<HcuWheelSpeed>(&traffic, N, &mut rng, &mut c);
    flip_trials::<McuStatus>(&traffic, N, &mut rng, &mut c);
    flip_trials::<McuRegenAvail>(&traffic, N, &mut rng, &mut c);
    flip_trials::<BcuStatus>(&traffic, N, &mut rng, &mut c);
    flip_trials::<TcuStatus>(&traffic, N, &mut rng, &mut c);
    flip_trials::<SnsPedal>(&traffic, N, &mut rng, &mut c);
    flip_trials::<SnsSpeed>(&traffic, N, &mut rng, &mut c);
    flip_trials::<SnsInertial>(&traffic, N, &mut rng, &mut c);
    flip_trials::<HcuValveDriveFront>(&traffic, N, &mut rng, &mut c);
    flip_trials::<HcuValveDriveRear>(&traffic, N, &mut rng, &mut c);
    flip_trials::<HuWheelPressure>(&traffic, N, &mut rng, &mut c);
    flip_trials::<WssWheelSpeed>(&traffic, N, &mut rng, &mut c);
    flip_trials::<HuStatus>(&traffic, N, &mut rng, &mut c);
    flip_trials::<McuInverterCmd>(&traffic, N, &mut rng, &mut c);
    flip_trials::<InvStatus>(&traffic, N, &mut rng, &mut c);
    flip_trials::<InvSpeed>(&traffic, N, &mut rng, &mut c);
    let protected = ALL_MESSAGES.iter().filter(|m| m.e2e.is_some()).count() as u64;
    assert_eq!(
        c.tried.iter().sum::<u64>(),
        N * protected,
        "every protected message"
    );
    for k in 1..=3 {
        eprintln!(
            "{k}-bit errors: {} tried, {} caught, {} accepted",
            c.tried[k],
            c.tried[k] - c.accepted[k],
            c.accepted[k]
        );
    }
    assert_eq!(c.accepted[1], 0);
    assert_eq!(c.accepted[2], 0);
    let n3 = c.tried[3] as f64;
    // The largest share of 3-bit patterns that pass the CRC, of the 4-, 6- and 8-byte frames.
    let p = [18.0 / 4960.0, 87.0 / 17_296.0, 198.0 / 41_664.0]
        .into_iter()
        .fold(0.0, f64::max);
    let bound = p + 5.0 * (p * (1.0 - p) / n3).sqrt();
    assert!(
        (c.accepted[3] as f64) / n3 <= bound,
        "3-bit: {} of {n3} accepted",
        c.accepted[3]
    );
}
