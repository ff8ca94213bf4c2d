//! The conformance report on logs with known content: a restbus of every node
//! (every message at its period, valid E2E) passes; a corrupted CRC, a missing
//! message and a foreign ID are each reported and make the exit status 1.

use std::process::Command;

use dbc::{Network, NodeId};
use runtime::{Instant, MemoryBus, Node, Restbus};

fn restbus_log(ms: u64, nodes: &[NodeId]) -> String {
    // With SecOC, as the binaries send: the authenticators and the sync are on the bus too.
    let keys = runtime::uds::Keys::dev();
    let mut all = runtime::secoc::Secured::new(Restbus::new(Instant::ZERO, nodes), &keys, 0)
        .expect("the development keys");
    let log = runtime::candump::MemoryLog::new();
    let mut bus = MemoryBus::new();
    bus.record_to(Box::new(log.clone()));
    let mut nodes: [&mut dyn Node; 1] = [&mut all];
    bus.run_until(&mut nodes, Instant::from_millis(ms))
        .expect("runs");
    bus.finish().expect("flush");
    log.text()
}

fn conformance(log: &str, tag: &str) -> (Option<i32>, String) {
    let dir = std::env::temp_dir().join(format!("ehb-conf-{}-{tag}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let f = dir.join("bus.log");
    std::fs::write(&f, log).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_conformance"))
        .arg(&f)
        .output()
        .expect("runs");
    let _ = std::fs::remove_dir_all(&dir);
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
    )
}

/// Every DBC node but the lockstep clock's.
fn all() -> Vec<NodeId> {
    NodeId::ALL
        .iter()
        .copied()
        .filter(|n| *n != NodeId::Sim)
        .collect()
}

#[test]
fn a_restbus_of_every_node_conforms() {
    let log = restbus_log(2000, &all());
    let (code, report) = conformance(&log, "ok");
    assert_eq!(code, Some(0), "{report}");
    assert!(
        report.trim_end().ends_with("conformance: 0 problems"),
        "{report}"
    );
    // A real-time log: the lockstep clock's messages are not expected.
    assert!(!report.contains("SIM_Sync"), "{report}");
    let row = report
        .lines()
        .find(|l| l.trim_start().starts_with("VCU_BrakeCmd"))
        .expect("row");
    assert!(
        row.contains("10.00ms") && row.trim_end().ends_with("ok"),
        "{row}"
    );
}

#[test]
fn diagnostic_frames_are_counted_apart_and_never_missing() {
    // Without a tester: no row for the diagnostic messages, no MISSING.
    let log = restbus_log(1000, &all());
    let (code, report) = conformance(&log, "nodiag");
    assert_eq!(code, Some(0), "{report}");
    assert!(!report.contains("Diag"), "{report}");
    // A tester's exchange (some frames unpadded): counted, not judged, no problem.
    let mut text = log;
    let t = text
        .lines()
        .last()
        .and_then(|l| l.split(')').next())
        .map(|s| s.trim_start_matches('(').to_string())
        .expect("a line");
    for frame in [
        "7E1#0322F190",
        "7E9#100B62F1904C4548",
        "7E1#30000000CCCCCCCC",
        "7E9#2132303138504845",
        "7DF#023E00",
    ] {
        text.push_str(&format!("({t}) vcan0 {frame}\n"));
    }
    let (code, report) = conformance(&text, "diag");
    assert_eq!(code, Some(0), "{report}");
    let row = report
        .lines()
        .find(|l| l.trim_start().starts_with("TESTER_DiagHcu"))
        .expect("a row for the tester's requests");
    assert!(
        row.contains(" 2 ") && row.contains("counted, not judged"),
        "{row}"
    );
    assert!(
        report.trim_end().ends_with("conformance: 0 problems"),
        "{report}"
    );
}

#[test]
fn corrupt_missing_and_foreign_frames_are_reported() {
    let log = restbus_log(1000, &all());
    // Flip the CRC byte of the 10th VCU_BrakeCmd frame.
    let id = format!(
        "{:03X}#",
        <dbc::vehicle::VcuBrakeCmd as dbc::CanMessage>::INFO.id
    );
    let mut n = 0;
    let bad: Vec<String> = log
        .lines()
        .map(|l| {
            if l.contains(&format!(" {id}")) {
                n += 1;
                if n == 10 {
                    let (head, data) = l.split_once('#').expect("frame");
                    let crc = u8::from_str_radix(&data[..2], 16).expect("hex") ^ 0xFF;
                    return format!("{head}#{crc:02X}{}", &data[2..]);
                }
            }
            l.to_string()
        })
        .collect();
    let (code, report) = conformance(&(bad.join("\n") + "\n"), "crc");
    assert_eq!(code, Some(1));
    let row = report
        .lines()
        .find(|l| l.trim_start().starts_with("VCU_BrakeCmd"))
        .expect("row");
    assert!(row.contains("E2E/DLC/value errors"), "{row}");
    // Without the MCU: its messages are missing.
    let no_mcu: Vec<NodeId> = all().into_iter().filter(|n| *n != NodeId::Mcu).collect();
    let (code, report) = conformance(&restbus_log(1000, &no_mcu), "missing");
    assert_eq!(code, Some(1));
    assert!(
        report.contains("MCU_Status") && report.contains("MISSING (from MCU)"),
        "{report}"
    );
    // A foreign ID on the vehicle network.
    let iface = Network::Vehicle.info().default_interface;
    let foreign = format!("{log}(1.000000) {iface} 7AB#00\n");
    let (code, report) = conformance(&foreign, "foreign");
    assert_eq!(code, Some(1));
    assert!(report.contains("FOREIGN: 1 frames on vcan0"), "{report}");
}

#[test]
fn fd_remote_error_and_endless_lines_are_reported_not_refused() {
    // A clean restbus log with the lines candump itself writes for CAN FD, remote and
    // error frames, a line that is not candump -L, and one of a million characters.
    let mut log = restbus_log(500, &all());
    log.push_str("(0.501000) vcan0 123##0112233445566778899AABBCCDDEEFF\n");
    log.push_str("(0.502000) vcan0 123#R\n");
    log.push_str("(0.503000) vcan0 20000080#0000000000000000\n");
    log.push_str("this is not a candump line\n");
    log.push_str(&"0".repeat(1_000_000));
    log.push('\n');
    let (code, out) = conformance(&log, "odd");
    assert_eq!(code, Some(1), "{out}");
    for want in [
        "NOT CLASSIC CAN DATA: 1 CAN FD frames",
        "NOT CLASSIC CAN DATA: 1 remote frames",
        "NOT CLASSIC CAN DATA: 1 error frames",
        "NOT CLASSIC CAN DATA: 1 lines longer than 256 characters",
        "UNREADABLE: 1 lines that are not candump -L (the first, line",
        "conformance: 5 problems",
    ] {
        assert!(out.contains(want), "{want}\n{out}");
    }
    // A line that runs past 1 MiB without an end (`/dev/zero`) is no log: one line, exit 2.
    let dir = std::env::temp_dir().join(format!("ehb-conf-{}-endless", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let f = dir.join("zero.log");
    std::fs::write(&f, vec![0u8; 3 << 20]).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_conformance"))
        .arg(&f)
        .output()
        .expect("runs");
    let _ = std::fs::remove_dir_all(&dir);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("runs past 1 MiB without an end"));
}

#[test]
fn a_log_streams_from_standard_input_and_quiet_prints_only_problems() {
    use std::io::Write as _;
    let log = restbus_log(1000, &all());
    // Drop one message entirely: one MISSING problem.
    let id = format!(
        " {:03X}#",
        <dbc::vehicle::VcuBrakeCmd as dbc::CanMessage>::INFO.id
    );
    let without: String = log
        .lines()
        .filter(|l| !l.contains(&id))
        .map(|l| format!("{l}\n"))
        .collect();
    for (quiet, tag) in [(false, "loud"), (true, "quiet")] {
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_conformance"));
        cmd.arg("-");
        if quiet {
            cmd.arg("-q");
        }
        let mut child = cmd
            .stdin(std::process::Stdio::piped())
            .stdout(std::process::Stdio::piped())
            .spawn()
            .expect("runs");
        child
            .stdin
            .take()
            .expect("stdin")
            .write_all(without.as_bytes())
            .expect("write");
        let out = child.wait_with_output().expect("waits");
        let report = String::from_utf8_lossy(&out.stdout);
        assert_eq!(out.status.code(), Some(1), "{tag}: {report}");
        assert!(
            report.contains("VCU_BrakeCmd") && report.contains("MISSING"),
            "{tag}: {report}"
        );
        assert!(
            report.trim_end().ends_with("conformance: 1 problems"),
            "{tag}: {report}"
        );
        // Quiet: the problem and the count, no table of good messages.
        assert_eq!(report.contains("HCU_Status"), !quiet, "{tag}: {report}");
    }
}

#[test]
fn usage_errors_exit_2_and_help_exits_0() {
    let run = |args: &[&str]| {
        Command::new(env!("CARGO_BIN_EXE_conformance"))
            .args(args)
            .output()
            .expect("runs")
    };
    let help = run(&["--help"]);
    assert_eq!(help.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&help.stdout).contains("Exit codes"));
    for bad in [
        &["x.log", "--map", "can0"][..],
        &["x.log", "--map", "can0=chassis"],
        &["x.log", "--tolerance", "2"],
        &[],
    ] {
        let out = run(bad);
        assert_eq!(out.status.code(), Some(2), "{bad:?}");
        assert!(!out.stderr.is_empty(), "{bad:?}: says why");
    }
    let missing = run(&["/nonexistent/bus.log"]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("cannot read"));
}

/// Lines of a log with their time field changed by `f` (seconds in, seconds out), in the
/// order of their new times when `sort` (as a recorder writes a late frame: later).
fn retimed(log: &str, sort: bool, mut f: impl FnMut(usize, &str, f64) -> f64) -> String {
    let mut lines: Vec<(f64, String)> = log
        .lines()
        .enumerate()
        .map(|(k, l)| {
            let (t, rest) = l
                .trim_start_matches('(')
                .split_once(')')
                .expect("a candump -L line");
            let t: f64 = t.parse().expect("time");
            let t = f(k, rest, t);
            (t, format!("({t:.6}){rest}\n"))
        })
        .collect();
    if sort {
        lines.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    lines.into_iter().map(|(_, l)| l).collect()
}

/// The time of a log's `k`-th line, s.
fn time_of(log: &str, k: usize) -> f64 {
    let l = log.lines().nth(k).expect("line");
    l.trim_start_matches('(')
        .split_once(')')
        .and_then(|(t, _)| t.parse().ok())
        .expect("time")
}

#[test]
fn one_stray_sim_sync_is_one_problem_not_a_lockstep_log() {
    let log = restbus_log(2000, &all());
    let (code, clean) = conformance(&log, "stray0");
    assert_eq!(code, Some(0), "{clean}");
    let at = time_of(&log, log.lines().count() - 1);
    let stray = format!("{log}({at:.6}) vcan0 7F0#0000000000000000\n");
    let (code, report) = conformance(&stray, "stray");
    assert_eq!(code, Some(1), "{report}");
    assert!(report.contains("frames over 2.00 s"), "{report}");
    assert!(
        report.contains("SIM_Sync") && report.contains("UNEXPECTED: a lockstep-only message"),
        "{report}"
    );
    assert!(
        report.trim_end().ends_with("conformance: 1 problems"),
        "{report}"
    );
}

#[test]
fn frames_out_of_time_order_are_reported_per_interface() {
    let log = restbus_log(3000, &all());
    // 1,000 lines from the middle moved 2 s back: sorting them would hide it.
    let moved = retimed(&log, false, |k, _, t| {
        if (2000..3000).contains(&k) {
            t - 2.0
        } else {
            t
        }
    });
    let (code, report) = conformance(&moved, "order");
    assert_eq!(code, Some(1), "{report}");
    assert!(report.contains("OUT OF ORDER: "), "{report}");
    assert!(
        report.contains("on vcan0") || report.contains("on vcan1"),
        "{report}"
    );
}

#[test]
fn a_p99_jitter_above_the_dbc_bound_is_a_problem() {
    let log = restbus_log(4000, &all());
    let id = format!(
        " {:03X}#",
        <dbc::vehicle::VcuBrakeCmd as dbc::CanMessage>::INFO.id
    );
    let bound_ms =
        f64::from(<dbc::vehicle::VcuBrakeCmd as dbc::CanMessage>::INFO.jitter_p99_max_us) * 1e-3;
    // Every 20th frame of VCU_BrakeCmd (5 %, above the 1 % the p99 leaves out) late by
    // the bound and a half: the median period stays 10 ms, the p99 is above the bound.
    let mut n = 0;
    let jittery = retimed(&log, true, |_, rest, t| {
        if rest.contains(&id) {
            n += 1;
            if n % 20 == 0 {
                return t + 1.5 * bound_ms * 1e-3;
            }
        }
        t
    });
    let (code, report) = conformance(&jittery, "jitter");
    assert_eq!(code, Some(1), "{report}");
    let row = report
        .lines()
        .find(|l| l.trim_start().starts_with("VCU_BrakeCmd"))
        .expect("row");
    assert!(
        row.contains("JITTER p99 above its bound 2.00ms") && row.contains("10.00ms"),
        "{row}"
    );
    // Late by half the bound: within it.
    let mut n = 0;
    let fine = retimed(&log, true, |_, rest, t| {
        if rest.contains(&id) {
            n += 1;
            if n % 20 == 0 {
                return t + 0.5 * bound_ms * 1e-3;
            }
        }
        t
    });
    let (code, report) = conformance(&fine, "jitter-ok");
    assert_eq!(code, Some(0), "{report}");
}

/// Hostile logs in the debug build (overflow checks on): random bytes, random IDs, times
/// and interfaces, SIM_Sync frames with random ticks. Never a panic (exit 101), always a
/// report or a one-line refusal; the report stays short whatever the number of distinct
/// IDs and interfaces (what is tracked one by one is capped).
#[test]
fn hostile_logs_never_panic_and_stay_bounded() {
    let mut seed = 0x2545_F491_4F6C_DD1Du64;
    let mut next = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        seed
    };
    for case in 0..6 {
        let mut log = String::new();
        for _ in 0..20_000 {
            let r = next();
            let t = match case % 3 {
                0 => (r % 1_000_000) as f64 * 1e-3,
                1 => (r >> 20) as f64 * 1e-6,
                _ => 4_294_967_295.0 - (r % 1000) as f64,
            };
            let iface = if r & 3 == 0 {
                format!("can{}", r % 5000)
            } else {
                format!("vcan{}", r & 1)
            };
            let id = match r % 4 {
                0 => format!("{:08X}", (r >> 8) as u32 & 0x1FFF_FFFF),
                1 => "7F0".to_string(),
                _ => format!("{:03X}", (r >> 8) as u32 & 0x7FF),
            };
            let len = (r >> 40) % 9;
            let data: String = (0..len)
                .map(|k| format!("{:02X}", (r >> (k * 7)) as u8))
                .collect();
            if case >= 3 && r % 7 == 0 {
                log.push_str(&format!(
                    "{}\n",
                    "(\u{0}garbage) #".repeat((r % 5) as usize)
                ));
            }
            log.push_str(&format!("({t:.6}) {iface} {id}#{data}\n"));
        }
        let (code, report) = conformance(&log, &format!("fuzz{case}"));
        assert!(
            matches!(code, Some(0..=2)),
            "case {case}: exit {code:?}\n{report}"
        );
        assert!(
            report.lines().count() < 200,
            "case {case}: {} lines",
            report.lines().count()
        );
    }
}

/// A lockstep log: the restbus of every node on virtual time, each 5 ms tick opened by
/// `SIM_Sync(k)` and closed by the three acknowledgements, in time order.
fn lockstep_log(ms: u64) -> String {
    use runtime::lockstep::{ack_message, sync_message, tick_period, Clock};
    let restbus = restbus_log(ms, &all());
    let tick_us = tick_period().as_micros();
    let mut lines: Vec<(u64, u8, String)> = Vec::new();
    for l in restbus.lines() {
        let t = time_of(&format!("{l}\n"), 0);
        lines.push(((t * 1e6).round() as u64, 1, format!("{l}\n")));
    }
    let first = lines.first().map_or(0, |l| l.0);
    let hex = |f: &dbc::Frame| {
        f.data()
            .iter()
            .map(|b| format!("{b:02X}"))
            .collect::<String>()
    };
    for k in 0..=(ms * 1000 / tick_us) {
        let at = first + k * tick_us;
        let clock = |acks| Clock {
            tick: k as u32,
            flag: false,
            acks,
            frames: [0, 0],
        };
        let sync = clock(3).encode(sync_message()).expect("encodes");
        let line = |f: &dbc::Frame, id: u32| {
            format!(
                "({}.{:06}) vcan0 {id:03X}#{}\n",
                at / 1_000_000,
                at % 1_000_000,
                hex(f)
            )
        };
        lines.push((at, 0, line(&sync, sync_message().id)));
        for n in [NodeId::Vcu, NodeId::Hcu, NodeId::Mcu] {
            let ack = ack_message(n).expect("an acknowledgement");
            let f = Clock {
                flag: true,
                ..clock(0)
            }
            .encode(ack)
            .expect("encodes");
            lines.push((at, 2, line(&f, ack.id)));
        }
    }
    lines.sort_by_key(|l| (l.0, l.1));
    lines.into_iter().map(|l| l.2).collect()
}

#[test]
fn a_lockstep_log_whose_interfaces_run_apart_is_read_in_time_order() {
    let log = lockstep_log(2000);
    let (code, report) = conformance(&log, "ls-in-order");
    assert_eq!(code, Some(0), "{report}");
    assert!(report.contains("a lockstep log"), "{report}");
    // As candump writes when it falls behind: it reads its sockets in turn, so one
    // interface's lines run ahead of the other's (here by 150 lines, some 20 ms),
    // each interface's own order kept. Timed by the SYNC lines before them in the file,
    // vcan1's frames would land on ticks up to 20 ms early.
    let (v0, v1): (Vec<&str>, Vec<&str>) = log.lines().partition(|l| l.contains(" vcan0 "));
    let mut apart = String::new();
    for k in (0..v0.len().max(v1.len())).step_by(150) {
        for l in v1
            .iter()
            .skip(k)
            .take(150)
            .chain(v0.iter().skip(k).take(150))
        {
            apart.push_str(l);
            apart.push('\n');
        }
    }
    let (code, report) = conformance(&apart, "ls-apart");
    assert_eq!(code, Some(0), "{report}");
    assert!(report.contains("a lockstep log"), "{report}");
}

/// `--diff A B`: a log against itself 3.3 ms later agrees; against a copy with one signal
/// changed from 0.5 s on, that signal is the one difference, from 0.5 s; a missing second
/// log is a usage error.
#[test]
fn two_logs_are_compared_message_by_message() {
    let a = restbus_log(1_000, &all());
    let dir = std::env::temp_dir().join(format!("ehb-conf-diff-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let later = retimed(&a, false, |_, _, t| t + 0.0033);
    // SNS_Speed (0x0C8): VehicleSpeed (bytes 2-3, 0.01 km/h) set to 50 km/h from 0.5 s.
    let t0 = time_of(&a, 0);
    let changed: String = a
        .lines()
        .map(|l| {
            let t: f64 = l[1..l.find(')').expect("time")].parse().expect("time");
            match l.find(" 0C8#") {
                Some(k) if t - t0 >= 0.5 => {
                    let data = &l[k + 5..];
                    format!("{}{}{}{}", &l[..k + 5], &data[..4], "8813", &data[8..])
                }
                _ => l.to_string(),
            }
        })
        .map(|l| l + "\n")
        .collect();
    let run = |b: &str, tag: &str| {
        let (fa, fb) = (dir.join("a.log"), dir.join(format!("{tag}.log")));
        std::fs::write(&fa, &a).expect("write");
        std::fs::write(&fb, b).expect("write");
        let o = Command::new(env!("CARGO_BIN_EXE_conformance"))
            .arg("--diff")
            .args([&fa, &fb])
            .output()
            .expect("runs");
        (
            o.status.code(),
            String::from_utf8_lossy(&o.stdout).into_owned(),
        )
    };
    let (code, text) = run(&later, "later");
    assert_eq!(code, Some(0), "{text}");
    assert!(
        text.contains("the logs agree") && text.contains("SNS_Speed"),
        "{text}"
    );
    let (code, text) = run(&changed, "changed");
    assert_eq!(code, Some(1), "{text}");
    let diffs: Vec<&str> = text.lines().filter(|l| l.starts_with("     ")).collect();
    assert_eq!(diffs.len(), 1, "{text}");
    assert!(
        diffs[0].contains("VehicleSpeed") && diffs[0].contains("first at 0.50"),
        "{}",
        diffs[0]
    );
    let o = Command::new(env!("CARGO_BIN_EXE_conformance"))
        .args(["--diff", "only-one.log"])
        .output()
        .expect("runs");
    assert_eq!(o.status.code(), Some(2));
    let _ = std::fs::remove_dir_all(&dir);
}
