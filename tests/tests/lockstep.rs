//! The lockstep clock without sockets: the plant as master and the three ECUs
//! as followers exchange frames through per-sender, per-network FIFO queues
//! (what SocketCAN guarantees and no more), delivered in a seeded random
//! interleaving. The result must be the in-process run's, bit for bit: the
//! summary and, per message, the exact sequence of payloads.

use std::collections::{BTreeMap, VecDeque};

use dbc::{Frame, Network};
use rig::conductor::Conductor;
use rig::scenario::{Scenario, Summary};
use runtime::lockstep::{Drive, Follower, Lockstep, Master};
use runtime::secoc::Secured;
use runtime::{Duration, Instant, Outbox};
use system_tests::{Rng, Shared};

fn scenario(name: &str) -> Scenario {
    let path = format!("{}/../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("scenario file");
    Scenario::parse(&text, &path).expect("scenario parses")
}

/// Per message (network, ID), the payloads in the order sent.
type Sequences = BTreeMap<(String, u32), Vec<Vec<u8>>>;

fn add(seq: &mut Sequences, net: Network, f: &Frame) {
    seq.entry((net.info().name.to_string(), f.raw_id()))
        .or_default()
        .push(f.data().to_vec());
}

fn in_process(s: &Scenario) -> (Summary, Sequences) {
    let log = Shared::default();
    let out = rig::scenario::run_logged(s, Box::new(log.clone())).expect("runs");
    let mut seq = Sequences::new();
    for l in runtime::candump::parse(&log.text()).expect("log parses") {
        let net = *Network::ALL
            .iter()
            .find(|n| n.info().default_interface == l.iface)
            .expect("known interface");
        add(&mut seq, net, &l.frame);
    }
    (out.summary, seq)
}

struct Run {
    master: Master<Secured<Conductor>>,
    followers: Vec<Box<dyn Lockstep>>,
    /// queues[sender][receiver]: frames in flight, FIFO per (sender, receiver, network).
    queues: Vec<Vec<[VecDeque<Frame>; 2]>>,
    sent: Sequences,
    out: Outbox,
}

impl Run {
    fn party(&mut self, i: usize) -> &mut dyn Lockstep {
        if i == 0 {
            &mut self.master
        } else {
            self.followers[i - 1].as_mut()
        }
    }

    fn drive(&mut self, i: usize) -> Drive {
        let mut out = std::mem::take(&mut self.out);
        let d = self.party(i).drive(Instant::ZERO, &mut out);
        for (net, f) in out.drain() {
            if !dbc::lookup(net, f.id()).is_some_and(|m| m.lockstep_only) {
                add(&mut self.sent, net, &f);
            }
            let k = Network::ALL
                .iter()
                .position(|&n| n == net)
                .expect("network");
            for j in 0..self.queues.len() {
                if j != i && self.party(j).networks().contains(&net) {
                    self.queues[i][j][k].push_back(f);
                }
            }
        }
        self.out = out;
        d
    }
}

/// How a party's driver is woken in [`lockstep`].
#[derive(Clone, Copy, PartialEq, Eq)]
enum Wake {
    /// After most frames, and whenever nothing is left in flight to it.
    Often,
    /// As `canio`'s driver: only by a frame of its `wakes_on`, or by any frame while it
    /// `waits_for_frames` (the kernel queues the rest until then).
    Doorbell,
}

fn lockstep(s: &Scenario, seed: u64, wake: Wake) -> (Summary, Sequences, u64) {
    let ecus = [dbc::NodeId::Vcu, dbc::NodeId::Hcu, dbc::NodeId::Mcu];
    let conductor = s.conductor().expect("a car scenario");
    let master = Master::new(
        Secured::new(conductor, &runtime::uds::Keys::dev(), 0).expect("keys"),
        &ecus,
        |c: &Secured<Conductor>| c.inner().finished(),
        Duration::from_millis(10_000),
        Duration::from_millis(10_000),
    );
    // The ECUs as their binaries build them: with the scenario's scripted faults.
    let followers: Vec<Box<dyn Lockstep>> =
        rig::scenario::ecus_with_faults(&s.faults, s.seed, &s.ecu_params().expect("a car"), true)
            .into_iter()
            .map(|n| Box::new(Follower::new(n).expect("an ECU follows")) as Box<dyn Lockstep>)
            .collect();
    let n = 1 + followers.len();
    let mut run = Run {
        master,
        followers,
        queues: (0..n)
            .map(|_| (0..n).map(|_| [VecDeque::new(), VecDeque::new()]).collect())
            .collect(),
        sent: Sequences::new(),
        out: Outbox::new(),
    };
    let mut rng = Rng(seed | 1);
    // Followers first: their Ready beacons start the master.
    for i in (0..n).rev() {
        run.drive(i);
    }
    let mut ended = vec![false; n];
    let mut busy = Vec::with_capacity(n * n * 2);
    loop {
        busy.clear();
        for a in 0..n {
            for b in 0..n {
                for k in 0..2 {
                    if !run.queues[a][b][k].is_empty() {
                        busy.push((a, b, k));
                    }
                }
            }
        }
        if busy.is_empty() {
            assert!(
                ended.iter().all(|&e| e),
                "deadlock: {ended:?} at master tick {}",
                run.master.ticks()
            );
            break;
        }
        let (a, b, k) = busy[(rng.next_u64() % busy.len() as u64) as usize];
        let f = run.queues[a][b][k].pop_front().expect("non-empty");
        let net = Network::ALL[k];
        let waiting = run.party(b).waits_for_frames();
        let bell = run
            .party(b)
            .wakes_on(net)
            .contains(&(f.raw_id(), f.is_extended()));
        run.party(b).handle_frame(net, &f);
        let drive = match wake {
            // Not every frame is followed by a drive: frames pile up as on a loaded machine.
            Wake::Often => {
                !rng.next_u64().is_multiple_of(3)
                    || run
                        .queues
                        .iter()
                        .all(|q| q[b].iter().all(VecDeque::is_empty))
            }
            Wake::Doorbell => bell || waiting,
        };
        if drive && !ended[b] {
            ended[b] = run.drive(b) == Drive::Ended;
        }
    }
    let ticks = run.master.ticks();
    assert!(
        run.master.dropped().is_empty(),
        "no follower may be dropped"
    );
    let cond = run.master.node_mut().inner_mut();
    let ecu = cond.take_ecu();
    let out = rig::scenario::summarize(s, cond.world_mut(), ecu);
    (out.summary, run.sent, ticks)
}

#[test]
fn lockstep_over_fifo_queues_is_the_in_process_run_bit_for_bit() {
    for (name, seed) in [
        ("variable-strength", 1),
        ("abs", 2),
        ("integrated", 3),
        ("faults/integrated-faults", 4),
        ("faults/variable-strength-hcu-crash", 5),
    ] {
        let s = scenario(name);
        let (want, want_seq) = in_process(&s);
        let (got, got_seq, ticks) = lockstep(&s, seed, Wake::Often);
        // Exact: Summary's PartialEq compares every f64 bit for bit (no NaN in a finished run).
        assert_eq!(got, want, "{name}: summary differs");
        assert_eq!(
            serde_json::to_string(&got).expect("json"),
            serde_json::to_string(&want).expect("json"),
            "{name}"
        );
        assert_eq!(
            got_seq.keys().collect::<Vec<_>>(),
            want_seq.keys().collect::<Vec<_>>(),
            "{name}: messages on the bus"
        );
        for (k, v) in &want_seq {
            assert!(got_seq[k] == *v, "{name}: payloads of {k:?} differ");
        }
        let expected_ticks = (want.stop_time_s / 0.005).round() as u64 + 1;
        assert_eq!(
            ticks, expected_ticks,
            "{name}: one tick per 5 ms from 0 to the stop"
        );
    }
}

#[test]
fn a_driver_woken_only_by_its_doorbell_never_stalls_the_clock() {
    // canio's lockstep driver sleeps through data frames and wakes on `wakes_on` frames
    // (or on any while `waits_for_frames`): no tick may then wait for a frame that wakes
    // nobody. A stall ends the loop with frames left undriven (the deadlock assertion).
    for (name, seed) in [("integrated", 11), ("faults/integrated-faults", 12)] {
        let s = scenario(name);
        let (want, want_seq) = in_process(&s);
        let (got, got_seq, _) = lockstep(&s, seed, Wake::Doorbell);
        assert_eq!(got, want, "{name}: summary differs");
        assert!(got_seq == want_seq, "{name}: frame sequences differ");
    }
}
