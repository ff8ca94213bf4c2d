//! An ECU under test: a recorded bus replayed into one ECU, open loop, and what it sends
//! compared with what the recording says its node sent (`plant replay`); the comparison
//! itself is `runtime::compare`.
//!
//! The ECU gets every frame of the log that another node sent on its networks, at the
//! log's times (the log's first frame is time zero), on virtual time as the memory bus
//! would give them: at an instant it polls first, then takes that instant's frames.

use dbc::NodeId;
use runtime::{Duration, Instant, Node, Outbox};

pub use runtime::compare::{
    compare, compare_realtime, interface_map, load, parse_tolerances, text, LogError, MessageDiff,
    Player, Report, SignalDiff, Timed, Tolerances,
};

use crate::scenario::EcuParams;

/// Why a replay cannot start.
#[derive(Debug, Clone, PartialEq)]
pub enum ReplayError {
    /// The log cannot be read.
    Log(LogError),
    /// The log has no frame the node sends: nothing to compare with.
    NodeNotInLog(NodeId),
    /// The node is not an ECU this tool emulates.
    NotAnEcu(NodeId),
}

impl From<LogError> for ReplayError {
    fn from(e: LogError) -> ReplayError {
        ReplayError::Log(e)
    }
}

impl std::fmt::Display for ReplayError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ReplayError::Log(e) => e.fmt(f),
            ReplayError::NodeNotInLog(n) => write!(
                f,
                "the log has no frame {} sends: nothing to compare its answer with",
                n.name()
            ),
            ReplayError::NotAnEcu(n) => {
                write!(
                    f,
                    "{} is not an ECU this tool emulates (VCU, HCU, MCU)",
                    n.name()
                )
            }
        }
    }
}

/// The emulated ECU `node` with its calibration, wrapped in SecOC when `secoc`.
pub fn ecu(node: NodeId, params: &EcuParams, secoc: bool) -> Result<Box<dyn Node>, ReplayError> {
    fn boxed<N: Node + 'static>(secoc: bool, n: N) -> Box<dyn Node> {
        // The development keys have every key (runtime::secoc's tests).
        let keys = runtime::uds::Keys::dev();
        match runtime::secoc::Secured::new_if(secoc, n, &keys, 0) {
            Ok(n) => Box::new(n),
            Err(e) => panic!("the development keys: {e}"),
        }
    }
    Ok(match node {
        NodeId::Vcu => boxed(
            secoc,
            vcu::Vcu::with_params(Instant::ZERO, params.vcu.clone()),
        ),
        NodeId::Hcu => boxed(secoc, hcu::Hcu::with_params(Instant::ZERO, params.hcu)),
        NodeId::Mcu => boxed(secoc, mcu::Mcu::with_params(Instant::ZERO, params.mcu)),
        other => return Err(ReplayError::NotAnEcu(other)),
    })
}

/// Run `node` on the log's other frames until the log's last frame; what it sent, on
/// virtual time.
pub fn run(node: &mut dyn Node, log: &[Timed]) -> Vec<Timed> {
    let me = node.id();
    let nets = node.networks();
    let inputs: Vec<&Timed> = log
        .iter()
        .filter(|t| t.message.transmitter != me && nets.contains(&t.network))
        .collect();
    let end = log.last().map_or(Instant::ZERO, |t| t.at);
    let mut sent = Vec::new();
    let mut out = Outbox::default();
    let mut k = 0;
    loop {
        let next_in = inputs.get(k).map(|t| t.at);
        let poll = node.poll_at();
        let now = match next_in {
            Some(t) => t.min(poll),
            None => poll,
        };
        if now > end {
            break;
        }
        // At an instant the ECU polls first, then takes the instant's frames, and polls
        // again while it is due (the memory bus's rounds).
        let mut rounds = 0;
        while node.poll_at() <= now && rounds < 64 {
            node.poll(now, &mut out);
            for (network, frame) in out.drain() {
                if let Some(message) = dbc::lookup(network, frame.id()) {
                    sent.push(Timed {
                        at: now,
                        network,
                        message,
                        frame,
                    });
                }
            }
            rounds += 1;
            while inputs.get(k).is_some_and(|t| t.at == now) {
                node.handle_frame(now, inputs[k].network, &inputs[k].frame);
                k += 1;
            }
        }
        while inputs.get(k).is_some_and(|t| t.at <= now) {
            node.handle_frame(now, inputs[k].network, &inputs[k].frame);
            k += 1;
        }
    }
    sent
}

/// A figure per differing signal: recorded and replayed over time.
pub fn figures(r: &Report) -> Vec<(String, crate::plot::Figure<'static>)> {
    use crate::plot::{Figure, Panel, Series};
    let mut out = Vec::new();
    for m in &r.messages {
        for d in &m.signals {
            let rec: Vec<(f64, f64)> = d.series.iter().map(|&(t, x, _)| (t, x)).collect();
            let rep: Vec<(f64, f64)> = d.series.iter().map(|&(t, _, y)| (t, y)).collect();
            out.push((
                format!("{}.{}", m.message, d.signal),
                Figure {
                    title: format!(
                        "{} {}.{}: recorded and replayed",
                        r.node, m.message, d.signal
                    ),
                    x_label: "time (s)".into(),
                    panels: vec![Panel {
                        y_label: if d.unit.is_empty() {
                            d.signal.to_string()
                        } else {
                            format!("{} ({})", d.signal, d.unit)
                        },
                        series: vec![
                            Series::styled("recorded", rec, 0),
                            Series::styled("replayed", rep, 1),
                        ],
                        ..Panel::default()
                    }],
                    width: crate::report::SIZE.0,
                    height: crate::report::SIZE.1,
                },
            ));
        }
    }
    out
}

/// Replay the log into `node` (the emulated ECU with `params`) and compare; SecOC when the
/// log carries authenticators.
pub fn replay(
    node: NodeId,
    log: &[Timed],
    params: &EcuParams,
    tolerances: &Tolerances,
    timing: Duration,
) -> Result<Report, ReplayError> {
    if !log.iter().any(|t| t.message.transmitter == node) {
        return Err(ReplayError::NodeNotInLog(node));
    }
    let secoc = log.iter().any(|t| t.message.secoc.is_some());
    let mut ecu = ecu(node, params, secoc)?;
    let sent = run(ecu.as_mut(), log);
    Ok(compare(node, log, &sent, tolerances, timing))
}
