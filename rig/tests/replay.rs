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
