//! Judging a distributed run: from the nodes' stop reports ([`crate::report`]), the
//! conformance report of the recorded bus and the recorder's own account, the list of
//! every fault seen while the scenario ran, each naming the node, the message and what.
//!
//! The scenario's run is the window the plant's report gives (its clock's start to the
//! car's stop), on the wall clock; what happened before it (nodes waiting for each
//! other) or after it (the shutdown) is not a fault of the run. Within it, each of these
//! is a fault:
//! - an input never received, or timed out after it had been received;
//! - a frame rejected (wrong length, CRC, a repeated or jumping counter, a bad value):
//!   a faulty sender, or a second sender of the same message (a spoof);
//! - a safe state or fall-back entered;
//! - a poll later than the node's shortest cycle time (a cyclic task skipped a tick);
//! - an interface that went down, frames the kernel dropped from a receive queue;
//! - an expected node the plant never heard;
//! - a conformance problem of the log, a gap in the recording, a log that ends before
//!   the run or begins after it.

use serde::{Deserialize, Serialize};

use crate::report::StopReport;

/// What the recorder and the conformance check said of the log.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogAccount {
    /// The conformance problems (one line each).
    pub problems: Vec<String>,
    /// Per interface: its first and last frame, µs since 1970 (a real-time log).
    pub interfaces: Vec<LogSpan>,
    /// True for a lockstep log (virtual time: its span says nothing of the wall clock).
    pub lockstep: bool,
}

/// One interface's frames in the log.
#[derive(Clone, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LogSpan {
    /// The interface.
    pub iface: String,
    /// Frames.
    pub frames: u64,
    /// The first frame's time, µs since 1970.
    pub first_us: u64,
    /// The last frame's time.
    pub last_us: u64,
}

/// A stop of the recorder while the run went on (it was restarted).
#[derive(Clone, Debug, PartialEq)]
pub struct RecorderGap {
    /// When it stopped, µs since 1970.
    pub at_us: u64,
    /// What it said.
    pub why: String,
}

/// One fault, said in one line.
#[derive(Clone, Debug, PartialEq)]
pub struct Fault {
    /// Who saw it (VCU, HCU, MCU, PLANT, recorder, conformance).
    pub node: String,
    /// The line.
    pub what: String,
}

/// The verdict: every fault of the run, in the order of the reports.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Verdict {
    /// The faults; none for a clean run.
    pub faults: Vec<Fault>,
    /// The run's window on the wall clock, µs since 1970, when a plant report gave it.
    pub window: Option<(u64, u64)>,
}

/// How far a log's ends may lie inside the run's window, µs (the recorder starts before the
/// nodes and stops after them; this is slack for the wall clocks' read-outs, not a gap).
pub const LOG_END_SLACK_US: u64 = 50_000;

impl Verdict {
    /// True when no fault was seen.
    pub fn clean(&self) -> bool {
        self.faults.is_empty()
    }
}

/// The shortest cycle time of the messages `node` sends, µs (a poll later than this has
/// skipped a tick of its fastest task); `None` for a node the DBCs do not know.
pub fn shortest_cycle_us(node: &str) -> Option<u64> {
    let ids: Vec<dbc::NodeId> = if node == PLANT {
        dbc::NodeId::ALL
            .iter()
            .copied()
            .filter(|n| !matches!(n.name(), "VCU" | "HCU" | "MCU" | "SIM"))
            .collect()
    } else {
        vec![dbc::NodeId::from_name(node)?]
    };
    ids.iter()
        .flat_map(|n| n.tx_messages())
        .filter(|m| m.cycle_time_ms > 0)
        .map(|m| u64::from(m.cycle_time_ms) * 1000)
        .min()
}

/// The name the plant's report goes by (it stands in for every node but the ECUs).
pub const PLANT: &str = "PLANT";

/// The line of `r`'s polls later than its shortest cycle within the run (`within`, times
/// told by `at`), with the stalls its clock was held over; `None` when there were none.
fn late_polls(
    r: &StopReport,
    within: &dyn Fn(u64) -> bool,
    at: &dyn Fn(u64) -> String,
) -> Option<String> {
    let cycle = shortest_cycle_us(&r.node)?;
    let late: Vec<_> = r
        .polls
        .late
        .iter()
        .filter(|l| l.late_us > cycle && within(r.unix_us(l.due_us)))
        .collect();
    let worst = late.iter().max_by_key(|l| l.late_us)?;
    let (n, us) = r
        .polls
        .stalled
        .iter()
        .filter(|s| within(r.unix_us(s.at_us)))
        .fold((0, 0), |(n, us), s| (n + 1, us + s.for_us));
    let held = if n > 0 {
        format!(
            "; its clock held over {n} stall(s), {:.1} ms in all",
            us as f64 * 1e-3
        )
    } else {
        String::new()
    };
    Some(format!(
        "{} poll(s) later than its {} ms cycle (a tick skipped), the worst {:.1} ms late at {}{held}",
        late.len(),
        cycle / 1000,
        worst.late_us as f64 * 1e-3,
        at(r.unix_us(worst.due_us))
    ))
}

/// The run's window on the wall clock (µs since the epoch; `None`: unknown, no plant
/// report), and how a fault tells a time.
struct RunWindow(Option<(u64, u64)>);

impl RunWindow {
    fn at(&self, t: u64) -> String {
        match self.0 {
            Some((s, _)) if t >= s => format!("{:.3} s into the run", (t - s) as f64 * 1e-6),
            Some((s, _)) => format!("{:.3} s before the run", (s - t) as f64 * 1e-6),
            None => format!("{:.3} s after the node started", t as f64 * 1e-6),
        }
    }

    /// Within the run: when no window is known (no plant report), everything counts.
    fn within(&self, t: u64) -> bool {
        self.0.is_none_or(|(s, e)| t >= s && t <= e)
    }

    /// Up to the run's end (a rejected frame before the run is still a faulty sender).
    fn until_end(&self, t: u64) -> bool {
        self.0.is_none_or(|(_, e)| t <= e)
    }
}

/// Judge a run.
pub fn judge(reports: &[StopReport], log: Option<&LogAccount>, gaps: &[RecorderGap]) -> Verdict {
    let window = reports
        .iter()
        .find_map(|r| r.run.map(|w| (r.unix_us(w.start_us), r.unix_us(w.end_us))));
    let w = RunWindow(window);
    let mut v = Verdict {
        faults: Vec::new(),
        window,
    };
    // Reports without the plant's cannot be laid on the run; a log alone (a lockstep run,
    // on virtual time, has no reports) is judged by itself.
    if window.is_none() && !reports.is_empty() {
        v.faults.push(Fault {
            node: PLANT.into(),
            what: "no plant stop report with the scenario's run: the run cannot be judged".into(),
        });
    }
    for r in reports {
        v.faults
            .extend(node_faults(r, &w).into_iter().map(|what| Fault {
                node: r.node.clone(),
                what,
            }));
    }
    recorder_faults(&mut v.faults, gaps, log, &w);
    v
}

/// What one node's stop report shows went wrong within the run.
fn node_faults(r: &StopReport, w: &RunWindow) -> Vec<String> {
    let mut out = Vec::new();
    for n in &r.not_heard {
        out.push(format!(
            "never heard {n} before its start timeout: the run went on without it"
        ));
    }
    for i in &r.inputs {
        input_faults(r, i, w, &mut out);
    }
    for f in &r.fallbacks {
        if let Some(t) = in_run(r, w, f.first_us, f.last_us) {
            out.push(format!(
                "fell back to {} {} time(s), the first at {}",
                f.what,
                f.count,
                w.at(t)
            ));
        }
    }
    if let Some(line) = late_polls(r, &|t| w.within(t), &|t| w.at(t)) {
        out.push(line);
    }
    for i in &r.interfaces {
        if i.downs > 0 {
            out.push(format!("{} went down {} time(s)", i.iface, i.downs));
        }
        if i.rx_queue_overflow > 0 {
            out.push(format!(
                "{}: the kernel dropped {} frame(s) from the receive queue",
                i.iface, i.rx_queue_overflow
            ));
        }
    }
    out
}

/// Of a first and a latest event (node time), the one to name when either falls within
/// the run (wall clock): the first if it does, else the latest.
fn in_run(r: &StopReport, w: &RunWindow, first: Option<u64>, last: Option<u64>) -> Option<u64> {
    let (first, last) = (first.map(|t| r.unix_us(t)), last.map(|t| r.unix_us(t)));
    first
        .filter(|&t| w.within(t))
        .or(last.filter(|&t| w.within(t)))
}

/// One received message's faults: never received, timed out within the run, rejected.
fn input_faults(
    r: &StopReport,
    i: &crate::report::InputReport,
    w: &RunWindow,
    out: &mut Vec<String>,
) {
    if i.never_received {
        let rejected = if i.rejected() > 0 {
            format!(
                ": {} frame(s) rejected ({})",
                i.rejected(),
                i.reject_reasons()
            )
        } else {
            String::new()
        };
        out.push(format!(
            "{} (from {}) never received{rejected}",
            i.message, i.from
        ));
        return;
    }
    if let Some(t) = in_run(r, w, i.first_stale_us, i.last_stale_us) {
        out.push(format!(
            "{} (from {}) timed out {} time(s), the first at {}",
            i.message,
            i.from,
            i.stale,
            w.at(t)
        ));
    }
    let first_reject = i.first_reject_us.map(|t| r.unix_us(t));
    if i.rejected() > 0 && first_reject.is_some_and(|t| w.until_end(t)) {
        out.push(format!(
            "{} (from {}): {} frame(s) rejected ({}), the first at {}",
            i.message,
            i.from,
            i.rejected(),
            i.reject_reasons(),
            w.at(first_reject.unwrap_or(0))
        ));
    }
}

/// The recorder's and the log's faults: candump's restarts within the run, the log's
/// problems, a log that begins after the run or ends before it.
fn recorder_faults(
    faults: &mut Vec<Fault>,
    gaps: &[RecorderGap],
    log: Option<&LogAccount>,
    w: &RunWindow,
) {
    let mut push = |node: &str, what: String| {
        faults.push(Fault {
            node: node.into(),
            what,
        })
    };
    for g in gaps {
        if w.until_end(g.at_us) {
            push(
                "recorder",
                format!(
                    "candump stopped at {} ({}) and was restarted: the log has a gap",
                    w.at(g.at_us),
                    g.why
                ),
            );
        }
    }
    let Some(log) = log else {
        return;
    };
    if let Some(p) = log.problems.first() {
        push(
            "conformance",
            format!(
                "{} problem(s) in the log, the first: {}",
                log.problems.len(),
                p.trim()
            ),
        );
    }
    let (Some((s, e)), false) = (w.0, log.lockstep) else {
        return;
    };
    for i in &log.interfaces {
        if i.last_us + LOG_END_SLACK_US < e {
            push(
                "recorder",
                format!(
                    "the log of {} ends {:.3} s before the run does (at {})",
                    i.iface,
                    (e - i.last_us) as f64 * 1e-6,
                    w.at(i.last_us)
                ),
            );
        }
        if i.first_us > s + LOG_END_SLACK_US {
            push(
                "recorder",
                format!("the log of {} begins {}", i.iface, w.at(i.first_us)),
            );
        }
    }
}

/// Read the recorder's account written by `scripts/run.sh`: one line per stop of
/// candump, `UNIX_SECONDS REASON...`.
pub fn parse_gaps(text: &str) -> Result<Vec<RecorderGap>, String> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(k, l)| {
            let (t, why) = l.trim().split_once(' ').unwrap_or((l.trim(), ""));
            let s: f64 = t
                .parse()
                .ok()
                .filter(|s: &f64| s.is_finite() && *s >= 0.0)
                .ok_or_else(|| format!("line {}: {t:?} is not a time in seconds", k + 1))?;
            Ok(RecorderGap {
                at_us: (s * 1e6) as u64,
                why: why.to_string(),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::{FallbackReport, InputReport, LatePoll, StopReport, Window};

    const T0: u64 = 1_800_000_000_000_000;

    fn plant() -> StopReport {
        StopReport {
            node: "PLANT".into(),
            origin_unix_us: T0,
            run: Some(Window {
                start_us: 2_000_000,
                end_us: 9_000_000,
            }),
            ..StopReport::default()
        }
    }

    fn ecu(name: &str) -> StopReport {
        StopReport {
            node: name.into(),
            origin_unix_us: T0 + 500_000,
            ..StopReport::default()
        }
    }

    fn input(message: &str) -> InputReport {
        InputReport {
            message: message.into(),
            from: "X".into(),
            accepted: 100,
            ..InputReport::default()
        }
    }

    #[test]
    fn a_clean_run_is_clean() {
        let mut h = ecu("HCU");
        h.inputs.push(input("VCU_BrakeCmd"));
        // Fall-backs before the run (waiting for the plant) are not the run's.
        h.fallbacks.push(FallbackReport {
            what: "HcuMode Fault".into(),
            count: 1,
            first_us: Some(0),
            last_us: Some(0),
            total_us: 1_600_000,
        });
        // A stale input after the run's end is the shutdown's.
        h.inputs.push(InputReport {
            stale: 1,
            first_stale_us: Some(9_600_000),
            last_stale_us: Some(9_600_000),
            ..input("SNS_Speed")
        });
        let v = judge(&[plant(), h], None, &[]);
        assert!(v.clean(), "{:?}", v.faults);
        assert_eq!(v.window, Some((T0 + 2_000_000, T0 + 9_000_000)));
    }

    #[test]
    fn each_fault_within_the_run_is_named() {
        let mut h = ecu("HCU");
        h.inputs.push(InputReport {
            repeated: 3022,
            first_reject_us: Some(4_000_000),
            last_reject_us: Some(8_000_000),
            ..input("VCU_BrakeCmd")
        });
        h.inputs.push(InputReport {
            accepted: 0,
            never_received: true,
            ..input("SNS_Inertial")
        });
        h.inputs.push(InputReport {
            stale: 2,
            first_stale_us: Some(3_000_000),
            last_stale_us: Some(5_000_000),
            ..input("HU_WheelPressure")
        });
        h.fallbacks.push(FallbackReport {
            what: "HcuMode Fault".into(),
            count: 2,
            first_us: Some(0),
            last_us: Some(3_000_000),
            total_us: 0,
        });
        h.polls.late = vec![
            LatePoll {
                due_us: 4_000_000,
                late_us: 7_300,
            },
            LatePoll {
                due_us: 4_100_000,
                late_us: 4_000,
            },
        ];
        h.interfaces.push(crate::report::InterfaceReport {
            iface: "vcan1".into(),
            downs: 1,
            rx_queue_overflow: 5,
        });
        let v = judge(&[plant(), h], None, &[]);
        let lines: Vec<&str> = v.faults.iter().map(|f| f.what.as_str()).collect();
        assert_eq!(
            lines,
            [
                "VCU_BrakeCmd (from X): 3022 frame(s) rejected (3022 repeated counter), the first at 2.500 s into the run",
                "SNS_Inertial (from X) never received",
                "HU_WheelPressure (from X) timed out 2 time(s), the first at 1.500 s into the run",
                "fell back to HcuMode Fault 2 time(s), the first at 1.500 s into the run",
                "1 poll(s) later than its 5 ms cycle (a tick skipped), the worst 7.3 ms late at 2.500 s into the run",
                "vcan1 went down 1 time(s)",
                "vcan1: the kernel dropped 5 frame(s) from the receive queue",
            ]
        );
        assert!(v.faults.iter().all(|f| f.node == "HCU"));
    }

    #[test]
    fn a_stall_within_the_run_is_named_and_later_times_lie_after_it() {
        let mut h = ecu("HCU");
        // Held 50 ms at node time 1.6 s (2.1 s on the plant's clock: 0.1 s into the run),
        // 300 ms at 0.1 s, before the run.
        h.polls.stalls = 2;
        h.polls.stalled_us = 350_000;
        h.polls.stalled = vec![
            crate::report::Stall {
                at_us: 100_000,
                for_us: 300_000,
            },
            crate::report::Stall {
                at_us: 1_600_000,
                for_us: 50_000,
            },
        ];
        h.polls.late = vec![LatePoll {
            due_us: 1_600_000,
            late_us: 50_000,
        }];
        h.inputs.push(InputReport {
            stale: 1,
            first_stale_us: Some(2_000_000),
            last_stale_us: Some(2_000_000),
            ..input("HU_WheelPressure")
        });
        let v = judge(&[plant(), h], None, &[]);
        let lines: Vec<&str> = v.faults.iter().map(|f| f.what.as_str()).collect();
        assert_eq!(
            lines,
            [
                // 0.5 + 2.0 + 0.35 s of stalls on the wall clock: 0.85 s into the run.
                "HU_WheelPressure (from X) timed out 1 time(s), the first at 0.850 s into the run",
                // The held poll ran at its deadline on the node's clock: after the stall.
                "1 poll(s) later than its 5 ms cycle (a tick skipped), the worst 50.0 ms late at 0.450 s into the run; its clock held over 1 stall(s), 50.0 ms in all",
            ]
        );
    }

    #[test]
    fn the_log_and_the_recorder_are_judged_against_the_run() {
        let log = LogAccount {
            problems: vec!["  HCU_Status  ... PERIOD off".into()],
            interfaces: vec![
                LogSpan {
                    iface: "vcan0".into(),
                    frames: 10,
                    first_us: T0,
                    last_us: T0 + 9_500_000,
                },
                LogSpan {
                    iface: "vcan1".into(),
                    frames: 10,
                    first_us: T0,
                    last_us: T0 + 5_190_000,
                },
            ],
            lockstep: false,
        };
        let gaps = [RecorderGap {
            at_us: T0 + 5_200_000,
            why: "read: Network is down".into(),
        }];
        let v = judge(&[plant()], Some(&log), &gaps);
        let lines: Vec<&str> = v.faults.iter().map(|f| f.what.as_str()).collect();
        assert_eq!(
            lines,
            [
                "candump stopped at 3.200 s into the run (read: Network is down) and was restarted: the log has a gap",
                "1 problem(s) in the log, the first: HCU_Status  ... PERIOD off",
                "the log of vcan1 ends 3.810 s before the run does (at 3.190 s into the run)",
            ]
        );
    }

    #[test]
    fn without_a_plant_report_the_run_is_not_judged_clean() {
        let v = judge(&[ecu("VCU")], None, &[]);
        assert!(!v.clean());
        assert_eq!(v.faults[0].node, "PLANT");
    }

    #[test]
    fn shortest_cycles_come_from_the_dbc() {
        assert_eq!(shortest_cycle_us("HCU"), Some(5_000));
        assert_eq!(shortest_cycle_us("PLANT"), Some(5_000));
        assert_eq!(shortest_cycle_us("VCU"), Some(10_000));
        assert_eq!(shortest_cycle_us("nobody"), None);
    }

    #[test]
    fn recorder_lines_parse_or_say_where_not() {
        let g = parse_gaps("1800000005.25 read: Network is down\n\n").expect("parses");
        assert_eq!(g[0].at_us, 1_800_000_005_250_000);
        assert_eq!(g[0].why, "read: Network is down");
        assert!(parse_gaps("soon oops").unwrap_err().starts_with("line 1:"));
    }
}
