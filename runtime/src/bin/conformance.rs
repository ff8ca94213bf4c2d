//! `conformance`: check a `candump -L` log against the DBCs.
//!
//!     conformance BUS.LOG [--map IFACE=NETWORK]... [--tolerance 0.05] [-q]
//!     candump -L vcan0 vcan1 | conformance -
//!     conformance --diff A.LOG B.LOG [--map IFACE=NETWORK]...
//!
//! With `--diff`, two recordings (each from its first frame) compared per message and
//! signal instead (`runtime::compare::diff_logs`): frames, median periods, p99 jitter, each
//! signal's range, and each signal's first difference beyond one step of its resolution,
//! frames paired at B's phase (a value may match A's a frame before or after). Exit 0 when
//! they agree, 1 when not, 2 bad usage or a log that cannot be read (one line).
//!
//! Per network and message: frames, median period against `GenMsgCycleTime`,
//! p50 and p99 of the period's deviation (jitter), E2E counter and CRC errors, DLC
//! and value errors; frames with IDs the network's DBC does not define
//! (foreign); messages of the DBC never seen (missing); the measured bus load.
//! Interfaces map to networks by the DBCs' default interfaces (vcan0, vcan1)
//! unless `--map` says otherwise (e.g. `--map can0=vehicle`).
//!
//! A log of a lockstep run (it holds `SIM_Sync` frames) is read on virtual
//! time: each frame is timed by the tick of the last `SIM_Sync` at or before its
//! timestamp (the kernel's receive time); frames before the first SYNC (Ready
//! beacons) are not timed; bus load has no meaning there and is not given. In a
//! real-time log, the lockstep-only messages are not expected.
//!
//! The frames are taken in time order over the interfaces: a recorder of several
//! interfaces (candump, canlog) keeps each one's order but not the order between them, so
//! a frame is held until every interface has reached its timestamp (at most 65,536 held).
//!
//! The log streams through: it is read line by line, each line bounded (256
//! characters), and only each message's timestamps are kept (8 bytes a frame, for
//! the period's median and percentiles). CAN FD, remote and error frames, overlong
//! and unreadable lines are counted and reported as problems, not refused.
//!
//! Exit codes: 0 no problem, 1 problems found (listed), 2 bad usage or a log
//! that cannot be opened.

use std::collections::BTreeMap;
use std::io::BufRead;
use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;

#[path = "conformance/tally.rs"]
mod tally;
use dbc::e2e::{Checker, E2eStatus};
use dbc::{Frame, MessageInfo, Network};
use runtime::candump;
use tally::*;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Check a candump -L log against dbc/*.dbc: periods, jitter, E2E counters and CRCs, \
             foreign and missing messages, bus load.",
    after_help = "Examples:\n  conformance runs/integrated/bus.log\n  candump -L vcan0 vcan1 | conformance -\n  \
                  conformance can.log --map can0=vehicle --map can1=io\n  \
                  conformance --diff runs/real-hcu/bus.log runs/emulated/bus.log   two runs, message by message\n\n\
                  Exit codes: 0 no problem, 1 problems found, 2 bad usage or a log that cannot be read."
)]
struct Args {
    /// The log (`candump -L` format); `-` reads standard input.
    #[arg(required_unless_present = "diff")]
    log: Option<PathBuf>,
    /// Compare two logs per message and signal instead (periods, jitter, value ranges, first
    /// difference); exit 0 when they agree, 1 when not.
    #[arg(long, num_args = 2, value_names = ["A", "B"], conflicts_with = "log")]
    diff: Option<Vec<PathBuf>>,
    /// Which network an interface carries, e.g. can0=vehicle [default: the DBCs' interfaces,
    /// vcan0=vehicle vcan1=io].
    #[arg(long, value_name = "IFACE=NETWORK", value_parser = runtime::compare::parse_map)]
    map: Vec<(String, Network)>,
    /// How far a median period may be from the DBC's cycle time, as a fraction.
    #[arg(long, default_value_t = 0.05, value_parser = parse_tolerance)]
    tolerance: f64,
    /// Print only the problems and the count.
    #[arg(short, long)]
    quiet: bool,
    /// Also write the problems and each interface's first and last frame as JSON to FILE
    /// (what `verdict` reads).
    #[arg(long, value_name = "FILE")]
    json: Option<PathBuf>,
}

fn parse_tolerance(s: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .ok()
        .filter(|t| *t > 0.0 && *t < 1.0)
        .ok_or_else(|| "takes a fraction between 0 and 1".to_string())
}

/// The report's text and its problems.
struct Report {
    text: String,
    problems: Vec<String>,
    quiet: bool,
}

impl Report {
    /// A line every reader gets.
    fn line(&mut self, s: String) {
        if !self.quiet {
            self.text.push_str(&s);
            self.text.push('\n');
        }
    }
    /// A line that names a problem (printed also with --quiet).
    fn problem(&mut self, s: String) {
        self.text.push_str(&s);
        self.text.push('\n');
        self.problems.push(s);
    }
}

fn report_network(r: &mut Report, t: &Tally, net: Network, tolerance: f64) {
    let lockstep = t.lockstep();
    let info = net.info();
    let span_s = t.span.map_or(0, |(a, b)| b.saturating_sub(a)) as f64 * 1e-6;
    if lockstep {
        r.line(format!(
            "\nnetwork {} (bus load: none on virtual time)",
            info.name
        ));
    } else {
        let load = t.bits.get(&net).map_or(0.0, |b| {
            *b as f64 / span_s.max(1e-9) / f64::from(info.bitrate)
        });
        r.line(format!(
            "\nnetwork {} (measured worst-case load {:.1} % of {} bit/s)",
            info.name,
            load * 100.0,
            info.bitrate
        ));
    }
    r.line(format!(
        "  {:<22} {:>6} {:>7} {:>9} {:>10} {:>10} {:>5} {:>5} {:>5}  verdict",
        "message", "frames", "cycle", "median", "p50 jitter", "p99 jitter", "ctr", "crc", "dlc"
    ));
    for m in info.messages {
        let m: &MessageInfo = m;
        if m.diag.is_some() {
            if let Some(n) = t.diag.get(&(net, m.name)) {
                r.line(format!(
                    "  {:<22} {:>6} {:>7}  diagnostic (ISO-TP, sent when asked): counted, not judged",
                    m.name, n, "-"
                ));
            }
            continue;
        }
        if m.lockstep_only && !lockstep {
            if let Some(s) = t.stats.get(&(net, m.name)) {
                r.problem(format!(
                    "  {:<22} {:>6}  UNEXPECTED: a lockstep-only message in a real-time log (not a time master's clock: {} SIM_Sync in sequence of {})",
                    m.name,
                    s.frames,
                    t.sync_count.saturating_sub(t.sync_out_of_sequence),
                    t.sync_count
                ));
            }
            continue;
        }
        let Some(s) = t.stats.get(&(net, m.name)) else {
            r.problem(format!(
                "  {:<22} {:>6} {:>5}ms {:>9} {:>10} {:>10} {:>5} {:>5} {:>5}  MISSING (from {})",
                m.name,
                0,
                m.cycle_time_ms,
                "-",
                "-",
                "-",
                "-",
                "-",
                "-",
                m.transmitter.name()
            ));
            continue;
        };
        message_row(r, t, m, s, tolerance);
    }
}

/// One message's row: its period, jitter and E2E counts against the DBC's, and its verdict.
fn message_row(r: &mut Report, t: &Tally, m: &MessageInfo, s: &Stats, tolerance: f64) {
    let lockstep = t.lockstep();
    let periods = t.periods(s);
    let median = periods.period_ms(0.5);
    let cycle = f64::from(m.cycle_time_ms);
    let p99 = periods.jitter_ms(0.99);
    let p50 = periods.jitter_ms(0.5);
    let bound_ms = f64::from(m.jitter_p99_max_us) * 1e-3;
    let period_ok = (median - cycle).abs() <= tolerance * cycle;
    // NaN (a single frame): no period to judge, and the median check already failed.
    // On virtual time a frame is on its tick: jitter there is only the mapping of
    // timestamps to ticks, not a sender's, and is not judged.
    let jitter_ok = lockstep || p99.is_nan() || p99 <= bound_ms;
    let e2e_ok =
        s.crc_errors == 0 && s.counter_errors == 0 && s.dlc_errors == 0 && s.value_errors == 0;
    let row = format!(
        "  {:<22} {:>6} {:>5}ms {:>7.2}ms {:>8.2}ms {:>8.2}ms {:>5} {:>5} {:>5}  {}",
        m.name,
        s.frames,
        m.cycle_time_ms,
        median,
        p50,
        p99,
        s.counter_errors,
        s.crc_errors,
        s.dlc_errors,
        if !period_ok {
            format!("PERIOD off by more than {:.0} %", tolerance * 100.0)
        } else if !e2e_ok {
            "E2E/DLC/value errors".to_string()
        } else if !jitter_ok {
            format!("JITTER p99 above its bound {bound_ms:.2}ms")
        } else {
            "ok".to_string()
        }
    );
    if period_ok && e2e_ok && jitter_ok {
        r.line(row);
    } else {
        r.problem(row);
    }
}

fn report(t: &Tally, file: &str, tolerance: f64, quiet: bool) -> Report {
    let mut r = Report {
        text: String::new(),
        problems: Vec::new(),
        quiet,
    };
    if t.lockstep() {
        let tick_ms = runtime::lockstep::tick_period().as_micros() / 1000;
        r.line(format!(
            "conformance of {file}: {} frames over {} ticks of {tick_ms} ms (a lockstep log: periods on virtual time)",
            t.frames, t.max_tick
        ));
        if t.sync_out_of_sequence > 0 {
            r.problem(format!(
                "CLOCK: {} of {} SIM_Sync frames do not follow the tick before (a second time master, or frames lost)",
                t.sync_out_of_sequence, t.sync_count
            ));
        }
    } else {
        let span_s = t.span.map_or(0, |(a, b)| b.saturating_sub(a)) as f64 * 1e-6;
        r.line(format!(
            "conformance of {file}: {} frames over {span_s:.2} s",
            t.frames
        ));
    }
    for &net in Network::ALL {
        report_network(&mut r, t, net, tolerance);
    }
    for (iface, i) in &t.ifaces {
        if let Some((line, at, before)) = i.first_out_of_order {
            r.problem(format!(
                "OUT OF ORDER: {} frames on {iface} stamped earlier than the frame before them (the first: line {line}, {:.6} after {:.6})",
                i.out_of_order,
                at as f64 * 1e-6,
                before as f64 * 1e-6
            ));
        }
    }
    if t.ifaces_more > 0 {
        r.problem(format!(
            "FOREIGN: {} frames on more than {MAX_IFACES} interfaces (not tracked one by one)",
            t.ifaces_more
        ));
    }
    for ((iface, what), n) in &t.foreign {
        r.problem(format!("FOREIGN: {n} frames on {iface}: {what}"));
    }
    if t.foreign_more > 0 {
        r.problem(format!(
            "FOREIGN: and {} more frames of other foreign IDs or interfaces (past the {MAX_FOREIGN} tracked)",
            t.foreign_more
        ));
    }
    // Lines that are not classic CAN data frames: reported, not refused.
    let odd = &t.odd;
    for (n, what) in [
        (odd.fd, "CAN FD frames (the DBCs' networks are classic CAN)"),
        (
            odd.remote,
            "remote frames (no message of the DBCs is requested)",
        ),
        (odd.error, "error frames (the bus reported errors)"),
        (odd.overlong, "lines longer than 256 characters (skipped)"),
    ] {
        if n > 0 {
            r.problem(format!("NOT CLASSIC CAN DATA: {n} {what}"));
        }
    }
    if let Some((line, reason)) = &odd.first_unreadable {
        r.problem(format!(
            "UNREADABLE: {} lines that are not candump -L (the first, line {line}: {reason})",
            odd.unreadable
        ));
    }
    r
}

/// What `verdict` reads of this report (`--json`).
fn account(t: &Tally, r: &Report) -> runtime::verdict::LogAccount {
    runtime::verdict::LogAccount {
        problems: r.problems.clone(),
        interfaces: t
            .ifaces
            .iter()
            .map(|(iface, i)| runtime::verdict::LogSpan {
                iface: iface.clone(),
                frames: i.frames,
                first_us: i.first_us,
                last_us: i.last_us,
            })
            .collect(),
        lockstep: t.lockstep(),
    }
}

fn main() -> ExitCode {
    let args = match Args::try_parse() {
        Ok(a) => a,
        Err(e) => {
            let _ = e.print();
            return if e.use_stderr() {
                ExitCode::from(2)
            } else {
                ExitCode::SUCCESS
            };
        }
    };
    let mut map: BTreeMap<String, Network> = Network::ALL
        .iter()
        .map(|&n| (n.info().default_interface.to_string(), n))
        .collect();
    map.extend(args.map.iter().cloned());
    if let Some(pair) = &args.diff {
        return diff(pair, &map);
    }
    let Some(log) = &args.log else {
        eprintln!("error: a log to check, or --diff A B");
        return ExitCode::from(2);
    };
    let mut tally = Tally::new(map);
    let file = log.display().to_string();
    let read = if file == "-" {
        read_log(std::io::stdin().lock(), &mut tally)
    } else {
        std::fs::File::open(log)
            .and_then(|f| read_log(std::io::BufReader::with_capacity(1 << 16, f), &mut tally))
    };
    if let Err(e) = read {
        eprintln!("error: cannot read {file}: {e}");
        return ExitCode::from(2);
    }
    let r = report(&tally, &file, args.tolerance, args.quiet);
    print!("{}", r.text);
    println!("\nconformance: {} problems", r.problems.len());
    if let Some(path) = &args.json {
        let text = serde_json::to_string_pretty(&account(&tally, &r)).unwrap_or_default();
        if let Err(e) = std::fs::write(path, text + "\n") {
            eprintln!("error: cannot write {}: {e}", path.display());
            return ExitCode::from(2);
        }
    }
    if !r.problems.is_empty() {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

/// `--diff A B`: two recordings compared per message and signal.
fn diff(pair: &[PathBuf], map: &BTreeMap<String, Network>) -> ExitCode {
    let mut logs = Vec::new();
    for p in pair {
        let name = p.display().to_string();
        let text = match std::fs::read_to_string(p) {
            Ok(t) => t,
            Err(e) => {
                eprintln!("error: cannot read {name}: {e}");
                return ExitCode::from(2);
            }
        };
        match runtime::compare::load(&text, map) {
            Ok(l) => logs.push(l),
            Err(e) => {
                eprintln!("error: {name}: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let d = runtime::compare::diff_logs(&logs[0], &logs[1], &runtime::compare::Tolerances::new());
    print!(
        "{}",
        runtime::compare::diff_text(
            &d,
            &pair[0].display().to_string(),
            &pair[1].display().to_string()
        )
    );
    if runtime::compare::logs_agree(&d) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
