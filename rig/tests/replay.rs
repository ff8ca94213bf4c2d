//! `plant replay` in process: each emulated ECU replayed against its own recording of
//! each §5 scenario gives no difference at all; a changed calibration gives exactly the
//! signals it moves, with the time of their first difference.

use dbc::NodeId;
use rig::replay::{self, Tolerances};
use rig::scenario::{Kind, Scenario};
use runtime::Duration;

fn recorded(name: &str) -> (Scenario, Vec<replay::Timed>) {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let path = root.join("scenarios").join(format!("{name}.toml"));
    let text = std::fs::read_to_string(&path).expect("scenario");
    let s = Scenario::parse(&text, name).expect("parses");
    let log = runtime::candump::MemoryLog::new();
    rig::scenario::run_logged(&s, Box::new(log.clone())).expect("runs");
    let frames = replay::load(&log.text(), &replay::interface_map(&[])).expect("loads");
    (s, frames)
}

fn params(s: &Scenario) -> rig::scenario::EcuParams {
    match &s.kind {
        Kind::Vehicle { ecus, .. } => (**ecus).clone(),
        Kind::Bench(_) => panic!("a car scenario"),
    }
}

#[test]
fn every_ecu_replayed_against_its_own_recording_differs_in_nothing() {
    for name in rig::scenario::PAPER_SCENARIOS {
        let (s, log) = recorded(name);
        for node in [NodeId::Vcu, NodeId::Hcu, NodeId::Mcu] {
            let r = replay::replay(node, &log, &params(&s), &Tolerances::new(), Duration::ZERO)
                .expect("replays");
            assert!(r.within(), "{name} {}:\n{}", node.name(), replay::text(&r));
            assert!(
                r.messages.len() >= 3,
                "{name} {}: {:?}",
                node.name(),
                r.messages.len()
            );
        }
    }
}

/// The differing (message, signal) pairs of a report.
fn differing(r: &replay::Report) -> Vec<(&'static str, &'static str, f64)> {
    r.messages
        .iter()
        .flat_map(|m| {
            m.signals
                .iter()
                .map(move |d| (m.message, d.signal, d.first_s))
        })
        .collect()
}

#[test]
fn a_changed_calibration_reports_exactly_the_signals_it_moves() {
    let (s, log) = recorded("integrated");
    let mut p = params(&s);
    // The CVT target's motor speed (eq. 33) moves only VCU_CvtCmd's target: nothing else the
    // VCU sends depends on it (its split uses the ratio the TCU reports), and its
    // authenticator's MAC is not compared.
    p.vcu.cvt_motor_speed_rpm *= 1.2;
    let r =
        replay::replay(NodeId::Vcu, &log, &p, &Tolerances::new(), Duration::ZERO).expect("replays");
    assert!(!r.within());
    let d = differing(&r);
    assert_eq!(
        d.iter().map(|&(m, s, _)| (m, s)).collect::<Vec<_>>(),
        vec![("VCU_CvtCmd", "CvtRatioTgt")],
        "{}",
        replay::text(&r)
    );
    // From the first command on (the car rolls at 60 km/h from the start).
    assert!(d[0].2 <= 0.1, "{}", d[0].2);
    // Timing and frame counts unchanged.
    assert!(r
        .messages
        .iter()
        .all(|m| m.recorded == m.replayed && m.first_late_s.is_none()));
    // A tolerance as wide as the change hides it.
    let max = r
        .messages
        .iter()
        .flat_map(|m| &m.signals)
        .map(|d| d.max_abs)
        .fold(0.0, f64::max);
    let wide: Tolerances = [("VCU_CvtCmd.CvtRatioTgt".to_string(), max)].into();
    let r = replay::replay(NodeId::Vcu, &log, &p, &wide, Duration::ZERO).expect("replays");
    assert!(r.within(), "{}", replay::text(&r));

    // A higher ABS slip threshold moves nothing before ABS first acted in the recording, and
    // differs there (the recorded slip passed the old threshold, not yet the new one).
    let abs_on = log
        .iter()
        .find(|t| {
            t.message.name == "HCU_Status" && {
                let s = t.message.signal("AbsActive").expect("signal");
                let mut d = [0u8; 8];
                d[..t.frame.len()].copy_from_slice(t.frame.data());
                s.extract_raw(&d) == 1
            }
        })
        .map(|t| t.at.as_micros() as f64 * 1e-6)
        .expect("ABS acts in the integrated scenario");
    let mut p = params(&s);
    p.hcu.abs.slip_dump *= 1.2;
    let r =
        replay::replay(NodeId::Hcu, &log, &p, &Tolerances::new(), Duration::ZERO).expect("replays");
    let d = differing(&r);
    assert!(!d.is_empty());
    let first = d.iter().map(|x| x.2).fold(f64::INFINITY, f64::min);
    println!("slip threshold changed: {} signals differ, the first at {first:.3} s; ABS on at {abs_on:.3} s", d.len());
    // ABS's decision is in the valve drive (5 ms) before the status (10 ms) reports it.
    assert!(
        (first - abs_on).abs() <= 0.01,
        "first {first}, ABS {abs_on}"
    );
}

/// A bad log is one line naming what is wrong, exit 2, and no output folder.
#[test]
fn a_bad_log_is_one_line_and_exit_2_with_nothing_written() {
    let dir = std::env::temp_dir().join(format!("ehb-replay-bad-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp");
    let good = "(0.000000) vcan0 0C0#00000000\n";
    let cases: [(&str, &str, &str); 5] = [
        ("empty.log", "", "no frame"),
        (
            "unknown.log",
            "(0.000000) vcan0 7FF#00\n",
            "no message of that network's DBC",
        ),
        (
            "truncated.log",
            "(0.000000) vcan0 0C0#000000\n(0.010000) vcan0 0C",
            "line 2",
        ),
        (
            "iface.log",
            "(0.000000) can9 0C0#00000000\n",
            "interface can9 is on no network",
        ),
        ("nohcu.log", good, "no frame HCU sends"),
    ];
    for (file, text, says) in cases {
        let log = dir.join(file);
        std::fs::write(&log, text).expect("write");
        let out = dir.join(format!("{file}.out"));
        let o = std::process::Command::new(env!("CARGO_BIN_EXE_plant"))
            .args([
                "replay",
                log.to_str().expect("utf-8"),
                "--ecu",
                "hcu",
                "--out",
            ])
            .arg(&out)
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{file}: {err}");
        assert_eq!(err.lines().count(), 1, "{file}: {err}");
        assert!(err.contains(says), "{file}: {err}");
        assert!(!out.exists(), "{file}: wrote {}", out.display());
    }
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_plant"))
        .args(["replay", "x.log", "--ecu", "tcu"])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The real-time comparison on a made-up unit: the recording's own HCU frames sent 3.3 ms
/// later (its own cycle: a 5 ms message's then pairs 1.7 ms early, with the value of the
/// frame before), ±0.4 ms of jitter: within. One signal off: named, from when.
#[test]
fn a_unit_on_its_own_cycle_with_jitter_compares_within_and_a_value_off_does_not() {
    let (_, log) = recorded("integrated");
    let ours: Vec<_> = log
        .iter()
        .filter(|t| t.message.transmitter == NodeId::Hcu)
        .collect();
    let shifted = |f: &dyn Fn(usize, &replay::Timed) -> dbc::Frame| -> Vec<replay::Timed> {
        ours.iter()
            .enumerate()
            .map(|(k, t)| {
                let jitter = [0i64, 400, -400, 150][k % 4];
                replay::Timed {
                    at: runtime::Instant::from_micros(
                        (t.at.as_micros() as i64 + 3_300 + jitter) as u64,
                    ),
                    frame: f(k, t),
                    ..**t
                }
            })
            .collect()
    };
    let late = shifted(&|_, t| t.frame);
    let from = runtime::Instant::from_millis(100);
    let r = replay::compare_realtime(NodeId::Hcu, &log, &late, &Tolerances::new(), from);
    assert!(r.within(), "{}", replay::text(&r));
    let m = r
        .messages
        .iter()
        .find(|m| m.message == "HCU_Status")
        .expect("status");
    assert!(
        (m.phase_mean_us - 3_300.0).abs() <= 400.0,
        "{}",
        m.phase_mean_us
    );

    // HCU_Status.FrontHydForceAct 100 N high from 2 s on.
    let info = <dbc::vehicle::HcuStatus as dbc::CanMessage>::INFO;
    let sig = info.signal("FrontHydForceAct").expect("signal");
    let off = shifted(&|_, t| {
        if std::ptr::eq(t.message, info) && t.at >= runtime::Instant::from_millis(2_000) {
            let mut d = [0u8; 8];
            d[..t.frame.len()].copy_from_slice(t.frame.data());
            let raw = sig.extract_raw(&d);
            sig.insert_raw(&mut d, raw + 200);
            dbc::Frame::new(t.frame.id(), &d[..t.frame.len()]).expect("frame")
        } else {
            t.frame
        }
    });
    let r = replay::compare_realtime(NodeId::Hcu, &log, &off, &Tolerances::new(), from);
    let d: Vec<_> = r
        .messages
        .iter()
        .flat_map(|m| {
            m.signals
                .iter()
                .map(move |d| (m.message, d.signal, d.first_s))
        })
        .collect();
    assert_eq!(d.len(), 1, "{}", replay::text(&r));
    assert_eq!((d[0].0, d[0].1), ("HCU_Status", "FrontHydForceAct"));
    assert!((d[0].2 - 2.0).abs() < 0.015, "{}", d[0].2);
}

/// How the simulated bus treats a real-time replay: the unit's clock `ahead_us` ahead of
/// the player's (it started earlier, at its own phase); each frame's time in flight, µs,
/// by direction (true: to the unit); the unit's clock held at times, (from, for how long)
/// on the player's clock, µs, in order (a stall: `canio::rt`'s clock stands still).
struct Bus<'l> {
    ahead_us: u64,
    latency_us: &'l mut dyn FnMut(bool) -> u64,
    holds: &'l [(u64, u64)],
}

/// The emulated HCU (the recording's calibration, SecOC) replayed in real time on
/// virtual time by `player` over `bus`, compared from 0.1 s on.
fn realtime_hcu(
    s: &Scenario,
    log: &[replay::Timed],
    player: &mut replay::Player,
    bus: Bus<'_>,
) -> replay::Report {
    let mut unit = replay::ecu(NodeId::Hcu, &params(s), true).expect("the HCU");
    simulated_realtime(player, unit.as_mut(), bus);
    let from = runtime::Instant::from_millis(100);
    replay::compare_realtime(
        NodeId::Hcu,
        log,
        player.received(),
        &Tolerances::new(),
        from,
    )
}

/// The signals' largest count of differing frames in a report.
fn worst_frames(r: &replay::Report) -> usize {
    r.messages
        .iter()
        .flat_map(|m| m.signals.iter().map(|d| d.frames))
        .max()
        .unwrap_or(0)
}

/// A real-time replay on virtual time: the player and a unit on its own clock, as `bus`
/// says; the unit, as `canio::rt` runs it, takes what has reached it before it polls.
/// What the unit sent, as the player received it.
fn simulated_realtime(player: &mut replay::Player, unit: &mut dyn runtime::Node, bus: Bus<'_>) {
    let Bus {
        ahead_us,
        latency_us,
        holds,
    } = bus;
    use runtime::{Instant, Node, Outbox};
    // In flight: (arrival on the player's clock, to the unit?, network, frame).
    let mut flight: Vec<(u64, bool, dbc::Network, dbc::Frame)> = Vec::new();
    let mut out = Outbox::default();
    let local = |real: u64| {
        let held: u64 = holds
            .iter()
            .map(|&(at, h)| real.saturating_sub(at).min(h))
            .sum();
        Instant::from_micros(real + ahead_us - held)
    };
    let unit_at = |u: &dyn Node| {
        let mut r = u.poll_at().as_micros().saturating_sub(ahead_us);
        for &(at, h) in holds {
            if r >= at {
                r += h;
            }
        }
        r
    };
    // A bus keeps each sender's order: a frame never overtakes the one before it.
    let mut last = [0u64; 2];
    while !player.finished() {
        let next_flight = flight.iter().map(|f| f.0).min().unwrap_or(u64::MAX);
        let now = player
            .poll_at()
            .as_micros()
            .min(unit_at(unit))
            .min(next_flight);
        assert!(now < 60_000_000, "the replay never finishes");
        let (due, later): (Vec<_>, Vec<_>) = flight.into_iter().partition(|f| f.0 <= now);
        flight = later;
        for (_, to_unit, network, frame) in due {
            if to_unit {
                unit.handle_frame(local(now), network, &frame);
            } else {
                player.handle_frame(Instant::from_micros(now), network, &frame);
            }
        }
        if player.poll_at().as_micros() <= now {
            player.poll(Instant::from_micros(now), &mut out);
            for (network, frame) in out.drain() {
                last[0] = last[0].max(now + latency_us(true));
                flight.push((last[0], true, network, frame));
            }
        }
        if unit_at(unit) <= now {
            unit.poll(local(now), &mut out);
            for (network, frame) in out.drain() {
                last[1] = last[1].max(now + latency_us(false));
                flight.push((last[1], false, network, frame));
            }
        }
    }
}

/// The player locks to the unit's phase, so a unit stepping at any phase of its 5 ms
/// cycle takes each step's inputs as the recorded HCU did: the emulated HCU, replayed on
/// its recording of the integrated scenario (ABS entry and exit included) at phases across
/// its cycle with 150 µs from sender to receiver (vcan's order in User-Mode Linux), gives
/// the same replay at every phase. What differs from the recording is what the player's
/// own delay makes, not the phase: it plays each instant's frames 0.5 ms after the unit's
/// step, so at the next step every input is 0.65 ms younger than the recorded HCU had it
/// (the in-process bus hands it over at the very instant), and the reference, which
/// carries SNS_Speed forward over its age, reads 6 mm/s less at 9 m/s². Measured: that
/// flips the front inlets' pulse for 2 frames at 4.71 s and an outlet's for 1 at 4.83 s
/// (the HCU's reference without the age term: no difference at all), so the bound is 3
/// frames of any signal. Played at the log's times instead, a unit stepping 0.7 ms after
/// them takes an input a step sooner and differs besides (the rear wheels at 5.35 s): the
/// lock is what makes the phase not matter.
#[test]
fn the_player_locks_to_the_units_phase_and_a_unit_at_any_phase_matches() {
    let (s, log) = recorded("integrated");
    let mut locked_diffs = None;
    let mut log_times_differ_more = false;
    for phase_us in [0u64, 700, 1_700, 2_600, 4_100, 4_900] {
        // The unit's steps land `phase_us` after the player's 5 ms grid.
        let ahead_us = 300_000 + (5_000 - phase_us) % 5_000;
        let mut steady = |_| 150;
        let mut player = replay::Player::new(NodeId::Hcu, &log);
        let r = realtime_hcu(
            &s,
            &log,
            &mut player,
            Bus {
                ahead_us,
                latency_us: &mut steady,
                holds: &[],
            },
        );
        let sent = r.messages.iter().map(|m| m.recorded).min().unwrap_or(0);
        assert!(sent > 600, "phase {phase_us} µs: {}", replay::text(&r));
        assert!(
            worst_frames(&r) <= 3,
            "phase {phase_us} µs: {}",
            replay::text(&r)
        );
        let d = differing(&r);
        let first = locked_diffs.get_or_insert_with(|| d.clone());
        assert_eq!(*first, d, "phase {phase_us} µs: {}", replay::text(&r));
        let locked = player.phase_us().expect("locked");
        assert!(
            (locked - (phase_us as i64 + 150)).rem_euclid(5_000) < 50,
            "phase {phase_us} µs: locked at {locked} µs"
        );
        let mut player = replay::Player::at_log_times(NodeId::Hcu, &log);
        let r = realtime_hcu(
            &s,
            &log,
            &mut player,
            Bus {
                ahead_us,
                latency_us: &mut steady,
                holds: &[],
            },
        );
        log_times_differ_more |= differing(&r).len() > d.len();
    }
    assert!(
        log_times_differ_more,
        "played at the log's times, no phase differed beyond the locked replay"
    );
}

/// The same replay with the machine's jitter: each frame 150-450 µs from sender to
/// receiver and 1 % of them 1-3 ms late (in order: a bus keeps each sender's order), ten
/// replays at phases across the unit's 10 ms. A late input reaches the unit a step after
/// the recorded HCU had it, and inside the ABS one such step can put the unit's cycle a
/// step off the recording's for one cycle (0.1-0.2 s): a replay then differs in up to tens
/// of frames, and the real-time test in User-Mode Linux (tests/py/test_vcan.py) holds 5 %
/// of a message's. Measured: these ten, the worst signal 0-17 frames of 1379 (2 in most: the
/// player's own delay, as at a steady latency); sixty, the same ten and fifty on, at most
/// 21 (1.5 %).
#[test]
fn under_the_machines_jitter_a_replay_differs_only_in_a_few_frames() {
    let (s, log) = recorded("integrated");
    let mut seed: u64 = 0x9e37_79b9_7f4a_7c15;
    let mut uniform = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed % 1_000_000) as f64 / 1e6
    };
    let mut worst = Vec::new();
    for k in 0..10u64 {
        let phase_us = (k * 2_357) % 10_000;
        let ahead_us = 300_000 + (10_000 - phase_us) % 10_000;
        let mut player = replay::Player::new(NodeId::Hcu, &log);
        let mut latency = |_| {
            let u = uniform();
            if u < 0.01 {
                1_000 + (u * 200_000.0) as u64
            } else {
                (150.0 + 300.0 * u) as u64
            }
        };
        let bus = Bus {
            ahead_us,
            latency_us: &mut latency,
            holds: &[],
        };
        let r = realtime_hcu(&s, &log, &mut player, bus);
        for m in &r.messages {
            assert!(
                m.replayed * 50 >= m.recorded * 49,
                "replay {k}:\n{}",
                replay::text(&r)
            );
            for d in &m.signals {
                assert!(
                    d.frames * 20 <= m.recorded,
                    "replay {k}:\n{}",
                    replay::text(&r)
                );
            }
        }
        worst.push(worst_frames(&r));
    }
    worst.sort_unstable();
    println!("the worst signal's differing frames, per replay: {worst:?}");
    // Most replays: a few frames at most (the median; 1 % of 1379 is 13).
    assert!(worst[worst.len() / 2] <= 13, "{worst:?}");
}

/// A unit whose clock a stall holds (3.8 ms at 0.3 s, 4.6 ms at 2 s: its steps after each
/// come later for good): the player follows its phase, the comparison pairs at the phase
/// in force and names where it moved; the held steps' frames are missing, the rest pair.
#[test]
fn a_stall_that_holds_the_units_clock_moves_its_phase_and_the_replay_follows() {
    let (s, log) = recorded("integrated");
    let mut player = replay::Player::new(NodeId::Hcu, &log);
    let lead = 40_000;
    let bus = Bus {
        ahead_us: 300_000 + 3_300,
        latency_us: &mut |_| 150,
        holds: &[(lead + 300_000, 3_800), (lead + 2_000_000, 4_600)],
    };
    let r = realtime_hcu(&s, &log, &mut player, bus);
    println!("{}", replay::text(&r));
    assert_eq!(r.phase_moves.len(), 2, "{}", replay::text(&r));
    for m in &r.messages {
        assert!(m.recorded - m.replayed <= 2, "{}", replay::text(&r));
        assert!(m.first_late_s.is_none(), "{}", replay::text(&r));
    }
    assert!(worst_frames(&r) <= 13, "{}", replay::text(&r));
}

/// `conformance --diff` pairs a sender's messages at one phase too: the recording against
/// itself with the HCU's frames 4 ms later (its 5 ms messages nearest a step off, its 10 ms
/// ones not) agrees, every message paired with the frame of its own instant.
#[test]
fn two_logs_pair_a_senders_messages_at_one_phase() {
    let (_, log) = recorded("integrated");
    let later: Vec<replay::Timed> = log
        .iter()
        .map(|t| {
            let mut t = *t;
            if t.message.transmitter == NodeId::Hcu {
                t.at += Duration::from_micros(4_000);
            }
            t
        })
        .collect();
    let mut later = later;
    later.sort_by_key(|t| t.at);
    let d = runtime::compare::diff_logs(&log, &later, &Tolerances::new());
    assert!(
        runtime::compare::logs_agree(&d),
        "{}",
        runtime::compare::diff_text(&d, "recorded", "HCU 4 ms later")
    );
    let front = d
        .iter()
        .find(|m| m.compared.message == "HCU_ValveDriveFront")
        .expect("the front valves");
    assert!(
        (front.compared.phase_mean_us - 4_000.0).abs() < 1.0,
        "{}",
        front.compared.phase_mean_us
    );
}
