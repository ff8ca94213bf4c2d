//! `verdict`: judge a distributed run from its nodes' stop reports, the conformance
//! report of its bus log and the recorder's account (`runtime::verdict` says what is a
//! fault). scripts/run.sh calls it; it can be run on any run's folder by hand.
//!
//!     verdict [--log conformance.json] [--recorder recorder.txt] [--allow-degraded] REPORT.json...

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use runtime::report::StopReport;
use runtime::verdict::{judge, parse_gaps, LogAccount};

#[derive(Debug, Parser)]
#[command(
    version,
    about = "Judge a run of the car as separate processes: every fault its nodes, its log and its \
             recorder saw while the scenario ran, each in one line naming the node, the message and what.",
    after_help = "Examples:\n  verdict runs/x/*.report.json --log runs/x/conformance.json --recorder runs/x/recorder.txt\n  \
                  verdict runs/x/hcu.report.json runs/x/plant.report.json\n\n\
                  A fault: an input never received or timed out, a frame rejected (bad CRC, a repeated or \
                  jumping counter: a faulty sender or a spoof), a fall-back or safe state entered, a poll \
                  later than the node's shortest cycle, an interface down, frames the kernel dropped, a \
                  conformance problem, a gap in the log or a log that ends before the run. Only what falls \
                  within the scenario's run counts (the plant's report gives it).\n\n\
                  Exit codes: 0 a clean run (or degraded, with --allow-degraded), 1 faults seen, 2 bad \
                  usage or a report that cannot be read."
)]
struct Args {
    /// The nodes' stop reports (each binary's --report FILE); the plant's gives the run.
    /// None: the log alone is judged (a lockstep run, on virtual time).
    #[arg(required_unless_present = "log")]
    reports: Vec<PathBuf>,
    /// The log's conformance account (conformance --json FILE).
    #[arg(long, value_name = "FILE")]
    log: Option<PathBuf>,
    /// The recorder's account: one line per stop of candump, `UNIX_SECONDS WHY`.
    #[arg(long, value_name = "FILE")]
    recorder: Option<PathBuf>,
    /// Report the faults but exit 0 (a run with scripted faults is meant to degrade).
    #[arg(long)]
    allow_degraded: bool,
}

/// The largest file read, bytes (a stop report is a few kB).
const MAX_FILE: u64 = 16 << 20;

fn read(path: &std::path::Path) -> Result<String, String> {
    std::fs::File::open(path)
        .map_err(|e| e.to_string())
        .and_then(|f| runtime::toml_read::read_capped(f, MAX_FILE))
        .map_err(|e| format!("{}: cannot read it: {e}", path.display()))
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
    let mut reports = Vec::new();
    for p in &args.reports {
        let r = read(p).and_then(|t| {
            serde_json::from_str::<StopReport>(&t)
                .map_err(|e| format!("{}: not a stop report: {e}", p.display()))
        });
        match r {
            Ok(r) if r.format == runtime::report::FORMAT => reports.push(r),
            Ok(r) => {
                eprintln!(
                    "error: {}: report format {} (this verdict reads {})",
                    p.display(),
                    r.format,
                    runtime::report::FORMAT
                );
                return ExitCode::from(2);
            }
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let log = match &args.log {
        None => None,
        Some(p) => match read(p).and_then(|t| {
            serde_json::from_str::<LogAccount>(&t)
                .map_err(|e| format!("{}: not a conformance account: {e}", p.display()))
        }) {
            Ok(l) => Some(l),
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        },
    };
    let gaps = match &args.recorder {
        None => Vec::new(),
        Some(p) => match read(p)
            .and_then(|t| parse_gaps(&t).map_err(|e| format!("{}: {e}", p.display())))
        {
            Ok(g) => g,
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(2);
            }
        },
    };
    let v = judge(&reports, log.as_ref(), &gaps);
    let nodes: Vec<&str> = reports.iter().map(|r| r.node.as_str()).collect();
    let run = v.window.map_or(String::new(), |(s, e)| {
        format!(", the run {:.2} s", (e - s) as f64 * 1e-6)
    });
    match v.faults.first() {
        None if nodes.is_empty() => println!("verdict: a clean run (judged by its log alone)"),
        None => println!(
            "verdict: a clean run ({}{run}): no input lost, no frame rejected, no fall-back, no overrun",
            nodes.join(", ")
        ),
        Some(f) => {
            let more = v.faults.len() - 1;
            println!(
                "verdict: {}: {}: {}{}",
                if args.allow_degraded {
                    "degraded (as allowed)"
                } else {
                    "NOT A CLEAN RUN"
                },
                f.node,
                f.what,
                if more > 0 {
                    format!(" (and {more} more, below)")
                } else {
                    String::new()
                }
            );
            for f in &v.faults {
                println!("  {:<11} {}", f.node, f.what);
            }
        }
    }
    if v.clean() || args.allow_degraded {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
