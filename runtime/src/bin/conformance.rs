//! `conformance`: check a `candump -L` log against the DBCs.
//!
//!     conformance BUS.LOG [--map IFACE=NETWORK]... [--tolerance 0.05] [-q]
//!     candump -L vcan0 vcan1 | conformance -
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
use dbc::e2e::{Checker, E2eStatus};
use dbc::{Frame, MessageInfo, Network};
use runtime::candump;

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Check a candump -L log against dbc/*.dbc: periods, jitter, E2E counters and CRCs, \
             foreign and missing messages, bus load.",
    after_help = "Examples:\n  conformance runs/integrated/bus.log\n  candump -L vcan0 vcan1 | conformance -\n  \
                  conformance can.log --map can0=vehicle --map can1=io\n\n\
                  Exit codes: 0 no problem, 1 problems found, 2 bad usage or a log that cannot be read."
)]
struct Args {
    /// The log (`candump -L` format); `-` reads standard input.
    log: PathBuf,
    /// Which network an interface carries, e.g. can0=vehicle [default: the DBCs' interfaces,
    /// vcan0=vehicle vcan1=io].
    #[arg(long, value_name = "IFACE=NETWORK", value_parser = parse_map)]
    map: Vec<(String, Network)>,
    /// How far a median period may be from the DBC's cycle time, as a fraction.
    #[arg(long, default_value_t = 0.05, value_parser = parse_tolerance)]
    tolerance: f64,
    /// Print only the problems and the count.
    #[arg(short, long)]
    quiet: bool,
}

fn parse_map(s: &str) -> Result<(String, Network), String> {
    let (iface, net) = s
        .split_once('=')
        .ok_or("takes IFACE=NETWORK, e.g. can0=vehicle")?;
    let n = Network::from_name(net).ok_or_else(|| {
        format!(
            "no network {net:?}; the networks are {}",
            Network::ALL
                .iter()
                .map(|n| n.info().name)
                .collect::<Vec<_>>()
                .join(", ")
        )
    })?;
    Ok((iface.to_string(), n))
}

fn parse_tolerance(s: &str) -> Result<f64, String> {
    s.parse::<f64>()
        .ok()
        .filter(|t| *t > 0.0 && *t < 1.0)
        .ok_or_else(|| "takes a fraction between 0 and 1".to_string())
}

/// What one message did in the log.
#[derive(Default)]
struct Stats {
    times_us: Vec<u64>,
    checker: Checker,
    counter_errors: u64,
    crc_errors: u64,
    dlc_errors: u64,
    value_errors: u64,
}

/// Lines of the log that are not classic CAN data frames, by kind.
#[derive(Default)]
struct Odd {
    fd: u64,
    remote: u64,
    error: u64,
    overlong: u64,
    unreadable: u64,
    first_unreadable: Option<(u64, String)>,
}

/// The longest line read, bytes; longer ones are skipped (a log of `/dev/zero` is one
/// endless line). candump -L writes at most about 160 for a 64-byte CAN FD frame.
const MAX_LINE: usize = 256;
/// A line that runs this long without a newline ends the reading (`/dev/zero`).
const GIVE_UP: usize = 1 << 20;

/// Everything the report needs, gathered frame by frame.
struct Tally {
    map: BTreeMap<String, Network>,
    stats: BTreeMap<(Network, &'static str), Stats>,
    foreign: BTreeMap<(String, String), u64>,
    bits: BTreeMap<Network, u64>,
    /// `SIM_Sync` frames: (timestamp, tick).
    syncs: Vec<(u64, u64)>,
    frames: u64,
    span: Option<(u64, u64)>,
    odd: Odd,
}

impl Tally {
    fn new(map: BTreeMap<String, Network>) -> Tally {
        Tally {
            map,
            stats: BTreeMap::new(),
            foreign: BTreeMap::new(),
            bits: BTreeMap::new(),
            syncs: Vec::new(),
            frames: 0,
            span: None,
            odd: Odd::default(),
        }
    }

    /// One classic data frame of the log.
    fn frame(&mut self, time_us: u64, iface: &str, frame: &Frame) {
        self.frames += 1;
        self.span = Some(match self.span {
            None => (time_us, time_us),
            Some((a, b)) => (a.min(time_us), b.max(time_us)),
        });
        let Some(net) = self.map.get(iface).copied() else {
            *self
                .foreign
                .entry((
                    iface.to_string(),
                    "interface of no network (use --map)".into(),
                ))
                .or_default() += 1;
            return;
        };
        *self.bits.entry(net).or_default() += u64::from(dbc::load::frame_bits_worst_case(
            frame.is_extended(),
            frame.len() as u8,
        ));
        let Some(m) = dbc::lookup(net, frame.id()) else {
            let id = format!("{frame:?}");
            let id = id.split('#').next().unwrap_or("").to_string();
            *self.foreign.entry((iface.to_string(), id)).or_default() += 1;
            return;
        };
        let sync = runtime::lockstep::sync_message();
        if m.id == sync.id && net == sync.network {
            if let Some(c) = runtime::lockstep::Clock::decode(sync, frame) {
                self.syncs.push((time_us, u64::from(c.tick)));
            }
        }
        let s = self.stats.entry((net, m.name)).or_default();
        s.times_us.push(time_us);
        let data = frame.data();
        if data.len() != usize::from(m.dlc) {
            s.dlc_errors += 1;
            return;
        }
        if let Some(cfg) = m.e2e {
            match s.checker.check(&cfg, data) {
                E2eStatus::WrongCrc => s.crc_errors += 1,
                E2eStatus::Repeated | E2eStatus::WrongSequence | E2eStatus::OkSomeLost => {
                    s.counter_errors += 1
                }
                E2eStatus::Ok | E2eStatus::Initial => {}
            }
        }
        if m.signals
            .iter()
            .any(|sig| !sig.raw_is_valid(sig.extract_raw(data)))
        {
            s.value_errors += 1;
        }
    }

    /// One line that is not a classic data frame: what kind it is.
    fn odd_line(&mut self, number: u64, line: &str, reason: &'static str) {
        let body = line.split_whitespace().nth(2).unwrap_or("");
        let odd = &mut self.odd;
        if body.contains("##") {
            odd.fd += 1;
        } else if body
            .split_once('#')
            .is_some_and(|(_, d)| d.starts_with('R'))
        {
            odd.remote += 1;
        } else if body.split_once('#').is_some_and(|(id, _)| {
            id.len() == 8 && u32::from_str_radix(id, 16).is_ok_and(|v| v & 0x2000_0000 != 0)
        }) {
            odd.error += 1;
        } else {
            odd.unreadable += 1;
            if odd.first_unreadable.is_none() {
                odd.first_unreadable = Some((number, reason.to_string()));
            }
        }
    }

    /// A lockstep log: it holds the clock's SYNC frames.
    fn lockstep(&self) -> bool {
        !self.syncs.is_empty()
    }

    /// Each message's times in time order: on virtual time (tick × period of the last
    /// SYNC at or before each frame; frames before the first SYNC dropped) in a lockstep
    /// log, the timestamps otherwise.
    fn times(&self, s: &Stats) -> Vec<u64> {
        let mut t = s.times_us.clone();
        t.sort_unstable();
        if !self.lockstep() {
            return t;
        }
        let mut syncs = self.syncs.clone();
        syncs.sort_by_key(|x| x.0);
        let tick_us = runtime::lockstep::tick_period().as_micros();
        t.iter()
            .filter_map(|&at| {
                let k = syncs.partition_point(|x| x.0 <= at);
                k.checked_sub(1).map(|i| syncs[i].1 * tick_us)
            })
            .collect()
    }
}

/// Read a `candump -L` log line by line, each line bounded, into `tally`.
fn read_log(mut r: impl BufRead, tally: &mut Tally) -> std::io::Result<()> {
    let mut buf = Vec::with_capacity(MAX_LINE);
    let mut number = 0u64;
    loop {
        // One line, keeping at most MAX_LINE bytes of it.
        buf.clear();
        let mut len = 0usize;
        let mut ended = false;
        loop {
            let chunk = r.fill_buf()?;
            if chunk.is_empty() {
                break;
            }
            let (take, newline) = match chunk.iter().position(|&b| b == b'\n') {
                Some(k) => (k + 1, true),
                None => (chunk.len(), false),
            };
            let room = MAX_LINE.saturating_sub(buf.len()).min(take);
            buf.extend_from_slice(&chunk[..room]);
            len += take;
            r.consume(take);
            if len > GIVE_UP {
                return Err(std::io::Error::new(
                    std::io::ErrorKind::InvalidData,
                    format!(
                        "line {} runs past 1 MiB without an end: not a candump -L log",
                        number + 1
                    ),
                ));
            }
            if newline {
                ended = true;
                break;
            }
        }
        if len == 0 {
            return Ok(());
        }
        number += 1;
        if len > MAX_LINE + 1 || (!ended && len > MAX_LINE) {
            tally.odd.overlong += 1;
            continue;
        }
        let text = String::from_utf8_lossy(&buf);
        let line = text.trim();
        if line.is_empty() {
            continue;
        }
        match candump::parse_line(line) {
            Ok(l) => tally.frame(l.time_us, &l.iface, &l.frame),
            Err(e) => tally.odd_line(number, line, e.reason),
        }
    }
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = ((v.len() - 1) as f64 * p).round() as usize;
    v[k]
}

/// The report's text and its number of problems.
struct Report {
    text: String,
    problems: usize,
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
        self.problems += 1;
        self.text.push_str(&s);
        self.text.push('\n');
    }
}

fn report_network(r: &mut Report, t: &Tally, net: Network, tolerance: f64) {
    let lockstep = t.lockstep();
    let info = net.info();
    let span_s = t.span.map_or(0, |(a, b)| b - a) as f64 * 1e-6;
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
        if m.lockstep_only && !lockstep {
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
        let times = t.times(s);
        let mut periods: Vec<f64> = times
            .windows(2)
            .map(|w| (w[1] - w[0]) as f64 * 1e-3)
            .collect();
        let median = percentile(&mut periods.clone(), 0.5);
        let cycle = f64::from(m.cycle_time_ms);
        let mut dev: Vec<f64> = periods.iter_mut().map(|p| (*p - cycle).abs()).collect();
        let p99 = percentile(&mut dev, 0.99);
        let p50 = percentile(&mut dev, 0.5);
        let period_ok = (median - cycle).abs() <= tolerance * cycle;
        let ok = period_ok
            && s.crc_errors == 0
            && s.counter_errors == 0
            && s.dlc_errors == 0
            && s.value_errors == 0;
        let row = format!(
            "  {:<22} {:>6} {:>5}ms {:>7.2}ms {:>8.2}ms {:>8.2}ms {:>5} {:>5} {:>5}  {}",
            m.name,
            times.len(),
            m.cycle_time_ms,
            median,
            p50,
            p99,
            s.counter_errors,
            s.crc_errors,
            s.dlc_errors,
            if ok {
                "ok".to_string()
            } else if !period_ok {
                format!("PERIOD off by more than {:.0} %", tolerance * 100.0)
            } else {
                "E2E/DLC/value errors".to_string()
            }
        );
        if ok {
            r.line(row);
        } else {
            r.problem(row);
        }
    }
}

fn report(t: &Tally, file: &str, tolerance: f64, quiet: bool) -> Report {
    let mut r = Report {
        text: String::new(),
        problems: 0,
        quiet,
    };
    if t.lockstep() {
        let ticks = t.syncs.iter().map(|s| s.1).max().unwrap_or(0);
        let tick_ms = runtime::lockstep::tick_period().as_micros() / 1000;
        r.line(format!(
            "conformance of {file}: {} frames over {ticks} ticks of {tick_ms} ms (a lockstep log: periods on virtual time)",
            t.frames
        ));
    } else {
        let span_s = t.span.map_or(0, |(a, b)| b - a) as f64 * 1e-6;
        r.line(format!(
            "conformance of {file}: {} frames over {span_s:.2} s",
            t.frames
        ));
    }
    for &net in Network::ALL {
        report_network(&mut r, t, net, tolerance);
    }
    for ((iface, what), n) in &t.foreign {
        r.problem(format!("FOREIGN: {n} frames on {iface}: {what}"));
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
    let mut tally = Tally::new(map);
    let file = args.log.display().to_string();
    let read = if file == "-" {
        read_log(std::io::stdin().lock(), &mut tally)
    } else {
        std::fs::File::open(&args.log)
            .and_then(|f| read_log(std::io::BufReader::with_capacity(1 << 16, f), &mut tally))
    };
    if let Err(e) = read {
        eprintln!("error: cannot read {file}: {e}");
        return ExitCode::from(2);
    }
    let r = report(&tally, &file, args.tolerance, args.quiet);
    print!("{}", r.text);
    println!("\nconformance: {} problems", r.problems);
    if r.problems > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}
