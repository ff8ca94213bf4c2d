//! The fault table: every §5 scenario run with each of a set of scripted faults
//! (`runtime::fault`), in process, and judged against the required
//! outcomes (docs/faults.md).
//!
//! - The car stops, always.
//! - A fault that takes a node's messages away (a crash, dropped frames,
//!   corrupt CRCs, a frozen counter) puts the receivers in their safe state
//!   (README, "Safe states") within 50 ms of the last valid frame, seen on the
//!   bus; the car then stops within 10 % of the distance of the same scenario
//!   in conventional mode (the file with the SOC above the VCU's 0.9 limit,
//!   which is the VCU's conventional-mode rule; nothing else changes). One
//!   exception, stated in the row: with the HCU dead on μ 0.15 there is no
//!   ABS, and the reference is the car whose HCU is dead from the start.
//! - A node restarted after a crash is accepted again: `VCU_Status` reports
//!   its inputs valid within 5 of its 10 ms frames plus one `VCU_Status`
//!   period (100 ms), and the car stops within 10 % of the fault-free run.
//! - A fault the receivers ride through (babble, a delay, a lying value)
//!   leaves the car within 10 % of the fault-free distance.

use dbc::vehicle::{hcu_status, mcu_status, vcu_brake_cmd, vcu_motor_cmd, vcu_status};
use dbc::vehicle::{
    HcuStatus, McuRegenAvail, McuStatus, SnsSpeed, VcuBrakeCmd, VcuMotorCmd, VcuStatus,
};
use dbc::{CanMessage, Frame, MessageInfo, Network, NodeId};
use runtime::fault::{Action, Fault};
use runtime::{Duration, Instant, Node, Outbox};

use crate::scenario::{Kind, RunError, Scenario};

/// When the faults begin: every §5 scenario brakes then.
pub const FAULT_AT: Instant = Instant::from_millis(2000);
/// Required: the safe state within 50 ms of the last valid frame.
pub const SAFE_WITHIN: Duration = Duration::from_millis(50);
/// Required: stopping distance within 10 % of the reference.
pub const DISTANCE_TOLERANCE: f64 = 0.10;
/// Required: accepted again within 5 valid frames (10 ms each), plus one `VCU_Status`
/// period (100 ms) to see it on the bus.
pub const REJOIN_WITHIN: Duration = Duration::from_millis(5 * 10 + 100);

/// A listener on the vehicle network: every frame with its time.
#[derive(Debug, Default)]
pub struct Tap {
    frames: Vec<(Instant, Frame)>,
}

impl Tap {
    fn decoded<M: CanMessage>(&self) -> impl Iterator<Item = (Instant, M)> + '_ {
        self.frames
            .iter()
            .filter(|(_, f)| f.id() == M::INFO.can_id())
            .filter_map(|(t, f)| M::decode(f.data()).ok().map(|m| (*t, m)))
    }

    fn times_of(&self, m: &MessageInfo) -> impl Iterator<Item = Instant> + '_ {
        let id = m.can_id();
        self.frames
            .iter()
            .filter(move |(_, f)| f.id() == id)
            .map(|(t, _)| *t)
    }

    fn first<M: CanMessage>(&self, after: Instant, ok: impl Fn(&M) -> bool) -> Option<Instant> {
        self.decoded::<M>()
            .find(|(t, m)| *t > after && ok(m))
            .map(|(t, _)| t)
    }
}

impl Node for Tap {
    fn id(&self) -> NodeId {
        NodeId::Sim
    }
    fn networks(&self) -> &'static [Network] {
        &[Network::Vehicle]
    }
    fn handle_frame(&mut self, now: Instant, _: Network, frame: &Frame) {
        self.frames.push((now, *frame));
    }
    fn poll(&mut self, _: Instant, _: &mut Outbox) {}
    fn poll_at(&self) -> Instant {
        Instant::from_micros(u64::MAX)
    }
}

/// What a fault should lead to.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Expect {
    /// The receivers of `lost`'s messages reach their safe state.
    SafeState { lost: NodeId },
    /// The node comes back and is accepted.
    Rejoin,
    /// Control rides through it.
    RideThrough,
}

/// One fault of the table.
#[derive(Clone, Copy, Debug)]
pub struct Case {
    /// Short name.
    pub name: &'static str,
    fault: Fault,
    expect: Expect,
}

fn fault(
    node: NodeId,
    message: Option<&'static MessageInfo>,
    action: Action,
    until_ms: Option<u64>,
) -> Fault {
    Fault {
        node,
        message,
        action,
        from: FAULT_AT,
        until: until_ms.map(Instant::from_millis),
        probability: 1.0,
    }
}

/// The faults of the table.
pub fn cases() -> Vec<Case> {
    use Action::*;
    use NodeId::{Hcu, Mcu, Vcu};
    let crash = Crash {
        restart_after: None,
    };
    let regen_max = McuRegenAvail::INFO.signal("FrontRegenTrqMax");
    let mut v = vec![
        Case {
            name: "VCU crashes",
            fault: fault(Vcu, None, crash, None),
            expect: Expect::SafeState { lost: Vcu },
        },
        Case {
            name: "HCU crashes",
            fault: fault(Hcu, None, crash, None),
            expect: Expect::SafeState { lost: Hcu },
        },
        Case {
            name: "MCU crashes",
            fault: fault(Mcu, None, crash, None),
            expect: Expect::SafeState { lost: Mcu },
        },
        Case {
            name: "HCU crashes, restarts 0.5 s later",
            fault: fault(
                Hcu,
                None,
                Crash {
                    restart_after: Some(Duration::from_millis(500)),
                },
                None,
            ),
            expect: Expect::Rejoin,
        },
        Case {
            name: "VCU_BrakeCmd dropped",
            fault: fault(Vcu, Some(VcuBrakeCmd::INFO), Drop, None),
            expect: Expect::SafeState { lost: Vcu },
        },
        Case {
            name: "HCU_Status CRC corrupt",
            fault: fault(Hcu, Some(HcuStatus::INFO), CorruptCrc, None),
            expect: Expect::SafeState { lost: Hcu },
        },
        Case {
            name: "MCU_RegenAvail counter frozen",
            fault: fault(Mcu, Some(McuRegenAvail::INFO), FreezeCounter, None),
            expect: Expect::SafeState { lost: Mcu },
        },
        Case {
            name: "VCU_BrakeCmd babbles 1 s",
            fault: fault(
                Vcu,
                Some(VcuBrakeCmd::INFO),
                Babble { per_tick: 20 },
                Some(3000),
            ),
            expect: Expect::RideThrough,
        },
        Case {
            name: "VCU_BrakeCmd 20 ms late",
            fault: fault(
                Vcu,
                Some(VcuBrakeCmd::INFO),
                Delay(Duration::from_millis(20)),
                None,
            ),
            expect: Expect::RideThrough,
        },
    ];
    v.push(Case {
        name: "HCU hears no SNS_Speed",
        fault: fault(Hcu, Some(SnsSpeed::INFO), Unheard, None),
        expect: Expect::RideThrough,
    });
    if let Some(signal) = regen_max {
        v.push(Case {
            name: "MCU_RegenAvail front max stuck at 0",
            fault: fault(
                Mcu,
                Some(McuRegenAvail::INFO),
                Stuck { signal, raw: 0 },
                None,
            ),
            expect: Expect::RideThrough,
        });
    }
    v
}

/// One row of the table.
#[derive(Clone, Debug)]
pub struct Row {
    /// Scenario name.
    pub scenario: String,
    /// Fault.
    pub fault: &'static str,
    /// What happened, in words.
    pub outcome: String,
    /// Time from the last valid frame to the safe state (or from the restart to
    /// acceptance), ms.
    pub time_ms: Option<f64>,
    /// Stopping distance, m.
    pub distance_m: f64,
    /// The same scenario in conventional mode, m.
    pub conventional_m: f64,
    /// The reference the distance is judged against, m, and what it is.
    pub reference: (f64, &'static str),
    /// Every required outcome met.
    pub pass: bool,
    /// The DTCs the ECUs stored (`VCU U0129-87`): what a tester reads after the run.
    pub dtcs: Vec<String>,
}

fn with_soc(s: &Scenario, soc: f64) -> Scenario {
    let mut s = s.clone();
    if let Kind::Vehicle { initial, .. } = &mut s.kind {
        initial.soc = soc;
    }
    s
}

fn with_faults(s: &Scenario, faults: Vec<Fault>) -> Scenario {
    let mut s = s.clone();
    s.faults = faults;
    s
}

struct Run {
    distance_m: f64,
    stopped: bool,
    tap: Tap,
    dtcs: Vec<String>,
}

fn run(s: &Scenario) -> Result<Run, RunError> {
    let mut tap = Tap::default();
    let out = crate::scenario::run_tapped(s, &mut tap)?;
    Ok(Run {
        distance_m: out.summary.braking_distance_m,
        stopped: out.summary.stopped,
        tap,
        dtcs: out.dtcs,
    })
}

/// The last valid frame of what the fault takes away.
fn last_valid(case: &Case, tap: &Tap) -> Option<Instant> {
    let f = case.fault;
    let from_node = |t: &Instant| *t <= f.from;
    match (f.action, f.message) {
        (Action::Crash { .. }, _) | (_, None) => f
            .node
            .tx_messages()
            .filter(|m| m.network == Network::Vehicle)
            .flat_map(|m| tap.times_of(m).filter(from_node).collect::<Vec<_>>())
            .max(),
        // The first frozen frame still carries a new counter value.
        (Action::FreezeCounter, Some(m)) => tap.times_of(m).find(|t| *t >= f.from),
        (_, Some(m)) => tap.times_of(m).filter(|t| *t < f.from).max(),
    }
}

/// When each receiver of `lost`'s messages is in its safe state, seen on the bus.
fn safe_states(
    lost: NodeId,
    crash: bool,
    tap: &Tap,
    after: Instant,
) -> Vec<(&'static str, Option<Instant>)> {
    match lost {
        NodeId::Vcu => {
            let mut v = vec![(
                "HCU conventional",
                tap.first::<HcuStatus>(after, |m| {
                    m.hcu_mode == hcu_status::HcuMode::Conventional
                        && m.vcu_cmd_valid == hcu_status::VcuCmdValid::Invalid
                }),
            )];
            if crash {
                v.push((
                    "MCU torque to zero",
                    tap.first::<McuStatus>(after, |m| {
                        m.vcu_cmd_valid == mcu_status::VcuCmdValid::Invalid
                    }),
                ));
            }
            v
        }
        NodeId::Hcu => vec![
            (
                "VCU conventional",
                tap.first::<VcuBrakeCmd>(after, |m| {
                    m.brake_mode == vcu_brake_cmd::BrakeMode::Conventional
                        && m.mode_valve_cmd == vcu_brake_cmd::ModeValveCmd::MasterCylinder
                }),
            ),
            (
                "VCU regeneration off",
                tap.first::<VcuMotorCmd>(after, |m| {
                    m.regen_enable == vcu_motor_cmd::RegenEnable::Disabled
                }),
            ),
        ],
        _ => vec![(
            "VCU zero motor torque",
            tap.first::<VcuMotorCmd>(after, |m| {
                m.front_motor_trq_tgt_nm == 0.0 && m.rear_motor_trq_tgt_nm == 0.0
            }),
        )],
    }
}

/// A crashed node sent nothing on the vehicle network until its restart, if any, and
/// something after it.
fn crashed(case: &Case, tap: &Tap, restart_after: Option<Duration>) -> Result<(), String> {
    let f = case.fault;
    let end = restart_after.map_or(Instant::from_micros(u64::MAX), |d| f.from + d);
    let sent = f
        .node
        .tx_messages()
        .filter(|m| m.network == Network::Vehicle)
        .flat_map(|m| tap.times_of(m).collect::<Vec<_>>())
        .filter(|t| *t >= f.from && *t < end)
        .count();
    if sent > 0 {
        return Err(format!("{sent} frames while crashed"));
    }
    if restart_after.is_some()
        && f.node
            .tx_messages()
            .all(|m| tap.times_of(m).all(|t| t < end))
    {
        return Err("nothing sent after the restart".into());
    }
    Ok(())
}

/// True when frame `fr` carries the CRC its data and counter should have.
fn good_crc(cfg: &dbc::e2e::E2eConfig, fr: &Frame) -> bool {
    let mut d = fr.data().to_vec();
    let c = dbc::e2e::counter_of(&d).unwrap_or(0);
    dbc::e2e::protect(cfg, &mut d, c);
    d == fr.data()
}

/// Evidence on the bus (or, for a message the node did not hear, in its fault memory)
/// that the fault acted as scripted; an error says how it did not.
fn acted(case: &Case, run: &Run) -> Result<(), String> {
    let f = case.fault;
    let tap = &run.tap;
    let after = |m: &'static MessageInfo| -> Vec<(Instant, Frame)> {
        let id = m.can_id();
        tap.frames
            .iter()
            .filter(|(t, fr)| fr.id() == id && *t >= f.from && f.until.is_none_or(|u| *t < u))
            .copied()
            .collect()
    };
    match (f.action, f.message) {
        (Action::Crash { restart_after }, _) => crashed(case, tap, restart_after),
        (Action::Drop, Some(m)) => match after(m).len() {
            0 => Ok(()),
            n => Err(format!("{n} frames got through")),
        },
        (Action::CorruptCrc, Some(m)) => {
            let cfg = m.e2e.ok_or("no E2E")?;
            let frames = after(m);
            let good = frames.iter().filter(|(_, fr)| good_crc(&cfg, fr)).count();
            if frames.is_empty() || good > 0 {
                return Err(format!("{good} of {} frames with a good CRC", frames.len()));
            }
            Ok(())
        }
        (Action::FreezeCounter, Some(m)) => {
            let c: std::collections::BTreeSet<Option<u8>> = after(m)
                .iter()
                .map(|(_, fr)| dbc::e2e::counter_of(fr.data()))
                .collect();
            if c.len() == 1 {
                Ok(())
            } else {
                Err(format!("{} counter values", c.len()))
            }
        }
        (Action::Babble { per_tick }, Some(m)) => {
            let n = after(m).len() as u64;
            let ticks = f
                .until
                .map_or(0, |u| u.saturating_since(f.from).as_micros())
                / runtime::lockstep::tick_period().as_micros();
            if n >= u64::from(per_tick) * ticks {
                Ok(())
            } else {
                Err(format!("{n} frames in {ticks} ticks"))
            }
        }
        (Action::Delay(d), Some(m)) => {
            let before = tap.times_of(m).filter(|t| *t < f.from).max();
            let next = tap.times_of(m).find(|t| *t >= f.from);
            match (before, next) {
                (Some(b), Some(n))
                    if n.saturating_since(b).as_micros() == d.as_micros() + m.cycle_time_us() =>
                {
                    Ok(())
                }
                other => Err(format!("no {} ms gap: {other:?}", d.as_micros() / 1000)),
            }
        }
        (Action::Stuck { signal, raw }, Some(m)) => {
            let frames = after(m);
            if !frames.is_empty()
                && frames
                    .iter()
                    .all(|(_, fr)| signal.extract_raw(fr.data()) == raw)
            {
                Ok(())
            } else {
                Err(format!("{} not held", signal.name))
            }
        }
        (Action::Unheard, Some(m)) => {
            // The node lost its input: the lost-communication DTC naming the sender.
            let dtc = format!(
                "{} U{:04X}-{:02X}",
                f.node.name(),
                runtime::uds::peer_code(m.transmitter),
                runtime::uds::ftb::MISSING
            );
            if run.dtcs.contains(&dtc) {
                Ok(())
            } else {
                Err(format!("no {dtc} among {:?}", run.dtcs))
            }
        }
        (_, None) => Err("a message fault without a message".into()),
    }
}

fn ms(d: Duration) -> f64 {
    d.as_micros() as f64 / 1000.0
}

/// Distances of a scenario's references, m.
#[derive(Clone, Copy, Debug)]
pub struct References {
    clean: f64,
    conventional: f64,
    hcu_dead: f64,
}

/// Distances of the references of one scenario: fault-free, conventional mode, HCU dead
/// from the start.
pub fn references(s: &Scenario) -> Result<References, String> {
    let err = |e: RunError| format!("{}: {e}", s.name);
    let clean = run(s).map_err(err)?.distance_m;
    let conventional = run(&with_soc(s, 0.95)).map_err(err)?.distance_m;
    let dead = Fault {
        from: Instant::ZERO,
        ..fault(
            NodeId::Hcu,
            None,
            Action::Crash {
                restart_after: None,
            },
            None,
        )
    };
    let hcu_dead = run(&with_faults(s, vec![dead])).map_err(err)?.distance_m;
    Ok(References {
        clean,
        conventional,
        hcu_dead,
    })
}

/// Run every case on every scenario, one after the other (`plant faults` runs the same
/// [`references`] and [`judge`] on several threads).
pub fn table(scenarios: &[Scenario]) -> Result<Vec<Row>, String> {
    let mut rows = Vec::new();
    for s in scenarios {
        let r = references(s)?;
        for c in cases() {
            rows.push(judge(s, &c, r)?);
        }
    }
    Ok(rows)
}

/// Run one case on one scenario and judge it.
pub fn judge(s: &Scenario, case: &Case, refs: References) -> Result<Row, String> {
    let References {
        clean,
        conventional,
        hcu_dead,
    } = refs;
    let o = run(&with_faults(s, vec![case.fault])).map_err(|e| format!("{}: {e}", s.name))?;
    let mut pass = o.stopped;
    let mut outcome = if o.stopped {
        "stops".to_string()
    } else {
        "DOES NOT STOP".to_string()
    };
    let mut time_ms = None;
    let mut reference = (clean, "fault-free");
    match case.expect {
        Expect::SafeState { lost } => {
            let crash = matches!(case.fault.action, Action::Crash { .. });
            let no_abs = lost == NodeId::Hcu && crash && s.name == "abs";
            reference = if no_abs {
                (hcu_dead, "HCU dead from the start (no ABS)")
            } else {
                (conventional, "conventional")
            };
            match last_valid(case, &o.tap) {
                None => {
                    pass = false;
                    outcome.push_str("; no valid frame before the fault");
                }
                Some(last) => {
                    let (ok, said, worst) = safe_state_reached(lost, crash, &o, last);
                    pass &= ok;
                    outcome.push_str(&said);
                    time_ms = Some(worst);
                }
            }
        }
        Expect::Rejoin => {
            let (ok, said, t) = rejoined(case, &o.tap);
            pass &= ok;
            outcome.push_str(&said);
            time_ms = t;
        }
        Expect::RideThrough => outcome.push_str("; control rides through"),
    }
    if let Err(e) = acted(case, &o) {
        pass = false;
        outcome.push_str(&format!("; THE FAULT DID NOT ACT: {e}"));
    }
    let off = (o.distance_m / reference.0 - 1.0).abs();
    if off > DISTANCE_TOLERANCE {
        pass = false;
    }
    Ok(Row {
        scenario: s.name.clone(),
        fault: case.name,
        outcome,
        time_ms,
        distance_m: o.distance_m,
        conventional_m: conventional,
        reference,
        pass,
        dtcs: o.dtcs,
    })
}

/// After `lost`'s last valid frame at `last`: did every receiver reach its safe state
/// within [`SAFE_WITHIN`] and store a DTC naming it? The verdict, what to add to the
/// outcome, and the slowest safe state, ms.
fn safe_state_reached(lost: NodeId, crash: bool, o: &Run, last: Instant) -> (bool, String, f64) {
    let mut ok = true;
    let mut said = String::new();
    let mut worst = Duration::ZERO;
    for (what, t) in safe_states(lost, crash, &o.tap, last) {
        match t {
            Some(t) => worst = worst.max(t.saturating_since(last)),
            None => {
                ok = false;
                said.push_str(&format!("; never {what}"));
            }
        }
    }
    ok &= worst <= SAFE_WITHIN;
    // A receiver's fault memory says whom it lost (docs/diagnostics.md).
    let peer = format!(" U{:04X}-", runtime::uds::peer_code(lost));
    if !o.dtcs.iter().any(|d| d.contains(&peer)) {
        ok = false;
        said.push_str(&format!("; no receiver stored a DTC of{peer}.."));
    }
    said.push_str(&format!(
        "; safe state {} ms after the last valid frame",
        ms(worst)
    ));
    (ok, said, ms(worst))
}

/// After a restart: did the VCU hold the restarted node's inputs valid again within
/// [`REJOIN_WITHIN`]? The verdict, what to add to the outcome, and when, ms.
fn rejoined(case: &Case, tap: &Tap) -> (bool, String, Option<f64>) {
    let back = FAULT_AT
        + match case.fault.action {
            Action::Crash {
                restart_after: Some(d),
            } => d,
            _ => Duration::ZERO,
        };
    let seen = tap.first::<VcuStatus>(back, |m| {
        m.hcu_inputs_valid == vcu_status::HcuInputsValid::Valid
    });
    match seen {
        Some(t) => {
            let d = t.saturating_since(back);
            (
                d <= REJOIN_WITHIN,
                format!("; accepted again {} ms after the restart", ms(d)),
                Some(ms(d)),
            )
        }
        None => (false, "; never accepted again".into(), None),
    }
}

/// The table as text, one row per run, and a last line with the verdict.
pub fn render(rows: &[Row]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<20} {:<38} {:>9} {:>10} {:>11} {:>9}  {:<6} outcome",
        "scenario", "fault", "t_safe ms", "distance m", "reference m", "vs ref", "verdict"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<20} {:<38} {:>9} {:>10.1} {:>11.1} {:>+8.1}%  {:<6} {} (reference: {})",
            r.scenario,
            r.fault,
            r.time_ms.map_or("-".to_string(), |t| format!("{t:.0}")),
            r.distance_m,
            r.reference.0,
            (r.distance_m / r.reference.0 - 1.0) * 100.0,
            if r.pass { "pass" } else { "FAIL" },
            r.outcome,
            r.reference.1
        );
        if !r.dtcs.is_empty() {
            let _ = writeln!(s, "{:<20} DTC stored: {}", "", r.dtcs.join(", "));
        }
    }
    let failed = rows.iter().filter(|r| !r.pass).count();
    let _ = writeln!(s, "{} runs, {failed} failed", rows.len());
    s
}

#[cfg(test)]
mod tests {
    #[test]
    fn eleven_faults_every_action_covered() {
        let c = super::cases();
        assert_eq!(
            c.len(),
            11,
            "the stuck-value case needs MCU_RegenAvail.FrontRegenTrqMax"
        );
        let mut names: Vec<&str> = c.iter().map(|c| c.fault.action.name()).collect();
        names.sort();
        names.dedup();
        assert_eq!(
            names,
            [
                "babble",
                "corrupt_crc",
                "crash",
                "delay",
                "drop",
                "freeze_counter",
                "stuck",
                "unheard"
            ]
        );
    }
}
