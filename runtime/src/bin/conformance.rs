//! `conformance`: check a `candump -L` log against the DBCs.
//!
//!     conformance BUS.LOG [--map IFACE=NETWORK]... [--tolerance 0.05]
//!
//! Per network and message: frames, median period against `GenMsgCycleTime`,
//! p50 and p99 of the period's deviation (jitter), E2E counter and CRC errors, DLC
//! and value errors; frames with IDs the network's DBC does not define
//! (foreign); messages of the DBC never seen (missing); the measured bus load.
//! Interfaces map to networks by the DBCs' default interfaces (vcan0, vcan1)
//! unless `--map` says otherwise (e.g. `--map can0=vehicle`).
//!
//! A log of a lockstep run (it holds `SIM_Sync` frames) is read on virtual
//! time: lines are put in timestamp order (the kernel's receive times), and
//! each frame is timed by the tick of the last `SIM_Sync` before it; frames
//! before the first SYNC (Ready beacons) are not timed; bus load has no
//! meaning there and is not given. In a real-time log, the lockstep-only
//! messages are not expected.
//!
//! The log is read line by line, each line bounded (256 characters); CAN FD,
//! remote and error frames, overlong and unreadable lines are counted and
//! reported as problems, not refused.
//!
//! Exit codes: 0 no problem, 1 problems found (listed), 2 bad usage or a log
//! that cannot be opened.

use std::collections::BTreeMap;
use std::process::ExitCode;

use dbc::e2e::{Checker, E2eStatus};
use dbc::{MessageInfo, Network};
use runtime::candump;

const USAGE: &str =
    "usage: conformance BUS.LOG [--map IFACE=NETWORK]... [--tolerance FRACTION]\n\n\
Checks a candump -L log against dbc/*.dbc: periods, jitter, E2E counters and CRCs,\n\
foreign and missing messages, bus load.\n\n\
Example:\n  conformance runs/integrated/bus.log\n\n\
Exit codes: 0 no problem, 1 problems found, 2 bad usage or a log that cannot be opened.";

#[derive(Default)]
struct Stats {
    times_us: Vec<u64>,
    checker: Checker,
    counter_errors: u64,
    crc_errors: u64,
    dlc_errors: u64,
    value_errors: u64,
}

/// One frame of the log, its interface by index.
struct Line {
    time_us: u64,
    iface: u16,
    frame: dbc::Frame,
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

/// Read a `candump -L` log line by line, each line bounded: the frames (interfaces
/// interned), the interface names, and what was not a classic data frame.
fn read_log(mut r: impl std::io::BufRead) -> std::io::Result<(Vec<Line>, Vec<String>, Odd)> {
    let mut lines = Vec::new();
    let mut ifaces: Vec<String> = Vec::new();
    let mut odd = Odd::default();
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
            break;
        }
        number += 1;
        if len > MAX_LINE + 1 || (!ended && len > MAX_LINE) {
            odd.overlong += 1;
            continue;
        }
        let text = String::from_utf8_lossy(&buf);
        let line = text.trim();
        if line.is_empty() {
            continue;
        }
        let body = line.split_whitespace().nth(2).unwrap_or("");
        match candump::parse_line(line) {
            Ok(l) => {
                let k = match ifaces.iter().position(|i| *i == l.iface) {
                    Some(k) => k,
                    None => {
                        ifaces.push(l.iface);
                        ifaces.len() - 1
                    }
                };
                lines.push(Line {
                    time_us: l.time_us,
                    iface: k as u16,
                    frame: l.frame,
                });
            }
            Err(_) if body.contains("##") => odd.fd += 1,
            Err(_)
                if body
                    .split_once('#')
                    .is_some_and(|(_, d)| d.starts_with('R')) =>
            {
                odd.remote += 1
            }
            Err(_)
                if body.split_once('#').is_some_and(|(id, _)| {
                    id.len() == 8 && u32::from_str_radix(id, 16).is_ok_and(|v| v & 0x2000_0000 != 0)
                }) =>
            {
                odd.error += 1
            }
            Err(e) => {
                odd.unreadable += 1;
                if odd.first_unreadable.is_none() {
                    odd.first_unreadable = Some((number, e.reason.to_string()));
                }
            }
        }
    }
    Ok((lines, ifaces, odd))
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let k = ((v.len() - 1) as f64 * p).round() as usize;
    v[k]
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if args.is_empty() || args.iter().any(|a| a == "-h" || a == "--help") {
        println!("{USAGE}");
        return if args.is_empty() {
            ExitCode::from(2)
        } else {
            ExitCode::SUCCESS
        };
    }
    if args.iter().any(|a| a == "-V" || a == "--version") {
        println!("conformance {}", env!("CARGO_PKG_VERSION"));
        return ExitCode::SUCCESS;
    }
    let mut map: BTreeMap<String, Network> = Network::ALL
        .iter()
        .map(|&n| (n.info().default_interface.to_string(), n))
        .collect();
    let mut tolerance = 0.05;
    let mut file = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--map" => {
                let Some((iface, net)) = it.next().and_then(|v| v.split_once('=')) else {
                    eprintln!("error: --map takes IFACE=NETWORK, e.g. can0=vehicle");
                    return ExitCode::from(2);
                };
                let Some(n) = Network::from_name(net) else {
                    eprintln!(
                        "error: no network {net:?}; the networks are {}",
                        Network::ALL
                            .iter()
                            .map(|n| n.info().name)
                            .collect::<Vec<_>>()
                            .join(", ")
                    );
                    return ExitCode::from(2);
                };
                map.insert(iface.to_string(), n);
            }
            "--tolerance" => match it
                .next()
                .and_then(|v| v.parse::<f64>().ok())
                .filter(|t| *t > 0.0 && *t < 1.0)
            {
                Some(t) => tolerance = t,
                None => {
                    eprintln!("error: --tolerance takes a fraction between 0 and 1");
                    return ExitCode::from(2);
                }
            },
            other if file.is_none() && !other.starts_with('-') => file = Some(other.to_string()),
            other => {
                eprintln!("error: unexpected argument {other:?} (try --help)");
                return ExitCode::from(2);
            }
        }
    }
    let Some(file) = file else {
        eprintln!("error: give the log file (try --help)");
        return ExitCode::from(2);
    };
    let f = match std::fs::File::open(&file) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: cannot read {file}: {e}");
            return ExitCode::from(2);
        }
    };
    let (mut lines, ifaces, odd) = match read_log(std::io::BufReader::new(f)) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: cannot read {file}: {e}");
            return ExitCode::from(2);
        }
    };
    let sync = runtime::lockstep::sync_message();
    let net_of = |l: &Line| map.get(&ifaces[usize::from(l.iface)]).copied();
    let lockstep = lines
        .iter()
        .any(|l| net_of(l) == Some(sync.network) && l.frame.id() == sync.can_id());
    if lockstep {
        lines.sort_by_key(|l| l.time_us);
    }
    let tick_us = runtime::lockstep::tick_period().as_micros();
    let mut tick: Option<u64> = None;
    let mut stats: BTreeMap<(Network, &'static str), Stats> = BTreeMap::new();
    let mut foreign: BTreeMap<(String, String), u64> = BTreeMap::new();
    let mut bits: BTreeMap<Network, u64> = BTreeMap::new();
    let (t_first, t_last) = (
        lines.first().map_or(0, |l| l.time_us),
        lines.last().map_or(0, |l| l.time_us),
    );
    for l in &lines {
        let iface = &ifaces[usize::from(l.iface)];
        let Some(net) = net_of(l) else {
            *foreign
                .entry((iface.clone(), "interface of no network (use --map)".into()))
                .or_default() += 1;
            continue;
        };
        *bits.entry(net).or_default() += u64::from(dbc::load::frame_bits_worst_case(
            l.frame.is_extended(),
            l.frame.len() as u8,
        ));
        let Some(m) = dbc::lookup(net, l.frame.id()) else {
            *foreign
                .entry((
                    iface.clone(),
                    format!("{:?}", l.frame)
                        .split('#')
                        .next()
                        .unwrap_or("")
                        .to_string(),
                ))
                .or_default() += 1;
            continue;
        };
        let s = stats.entry((net, m.name)).or_default();
        if lockstep {
            if m.id == sync.id && net == sync.network {
                tick = runtime::lockstep::Clock::decode(sync, &l.frame).map(|c| u64::from(c.tick));
            }
            if let Some(t) = tick {
                s.times_us.push(t * tick_us);
            }
        } else {
            s.times_us.push(l.time_us);
        }
        let data = l.frame.data();
        if data.len() != usize::from(m.dlc) {
            s.dlc_errors += 1;
            continue;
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
    let mut problems = 0;
    let span_s = (t_last.saturating_sub(t_first)) as f64 * 1e-6;
    if lockstep {
        println!(
            "conformance of {file}: {} frames over {} ticks of {} ms (a lockstep log: periods on virtual time)",
            lines.len(),
            tick.unwrap_or(0),
            tick_us / 1000
        );
    } else {
        println!(
            "conformance of {file}: {} frames over {span_s:.2} s",
            lines.len()
        );
    }
    for &net in Network::ALL {
        let info = net.info();
        let load = bits.get(&net).map_or(0.0, |b| {
            *b as f64 / span_s.max(1e-9) / f64::from(info.bitrate)
        });
        if lockstep {
            println!("\nnetwork {} (bus load: none on virtual time)", info.name);
        } else {
            println!(
                "\nnetwork {} (measured worst-case load {:.1} % of {} bit/s)",
                info.name,
                load * 100.0,
                info.bitrate
            );
        }
        println!(
            "  {:<22} {:>6} {:>7} {:>9} {:>10} {:>10} {:>5} {:>5} {:>5}  verdict",
            "message", "frames", "cycle", "median", "p50 jitter", "p99 jitter", "ctr", "crc", "dlc"
        );
        for m in info.messages {
            let m: &MessageInfo = m;
            if m.lockstep_only && !lockstep {
                continue;
            }
            let Some(s) = stats.get(&(net, m.name)) else {
                println!(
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
                );
                problems += 1;
                continue;
            };
            let mut periods: Vec<f64> = s
                .times_us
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
            if !ok {
                problems += 1;
            }
            println!(
                "  {:<22} {:>6} {:>5}ms {:>7.2}ms {:>8.2}ms {:>8.2}ms {:>5} {:>5} {:>5}  {}",
                m.name,
                s.times_us.len(),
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
        }
    }
    for ((iface, what), n) in &foreign {
        println!("FOREIGN: {n} frames on {iface}: {what}");
        problems += 1;
    }
    // Lines that are not classic CAN data frames: reported, not refused.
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
            println!("NOT CLASSIC CAN DATA: {n} {what}");
            problems += 1;
        }
    }
    if let Some((line, reason)) = &odd.first_unreadable {
        println!(
            "UNREADABLE: {} lines that are not candump -L (the first, line {line}: {reason})",
            odd.unreadable
        );
        problems += 1;
    }
    println!("\nconformance: {problems} problems");
    if problems > 0 {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}
