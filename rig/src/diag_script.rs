//! A scenario's scripted tester requests (`[[diag]]`): each at a time, to one ECU (or to
//! all, functionally), its answer into the summary. The tester is
//! [`runtime::uds::Tester`], the node the `diag` command runs on a real bus, so a scenario
//! tests diagnostics deterministically on the memory bus.
//!
//! ```toml
//! [[diag]]
//! at_s = 3.0            # when, s of scenario time
//! ecu = "hcu"           # vcu, hcu or mcu
//! request = "22 F1 90"  # hex bytes
//! functional = false    # to 0x7DF (single frame, at most 7 bytes); default false
//! ```

use dbc::{Frame, MessageInfo, Network, NodeId};
use runtime::toml_read::Doc;
use runtime::uds::Tester;
use runtime::{Instant, Node, Outbox};
use serde::{Deserialize, Serialize};
use toml::Spanned;

/// One `[[diag]]` entry as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct DiagFile {
    at_s: Spanned<f64>,
    ecu: Spanned<String>,
    request: Spanned<String>,
    #[serde(default)]
    functional: bool,
}

/// One scripted request.
#[derive(Clone, Debug, PartialEq)]
pub struct DiagRequest {
    /// When, s of scenario time.
    pub at_s: f64,
    /// To which ECU (whose answer is kept).
    pub ecu: NodeId,
    /// The request's bytes.
    pub request: Vec<u8>,
    /// To the functional address.
    pub functional: bool,
}

/// One request and its answer, for the summary.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct DiagExchange {
    /// When it was sent, s.
    pub at_s: f64,
    /// The ECU.
    pub ecu: String,
    /// The request, hex.
    pub request: String,
    /// The final answer, hex (none within P2, or P2* after 0x78: null).
    pub response: Option<String>,
    /// When the answer came, s.
    pub answered_s: Option<f64>,
}

fn hex(b: &[u8]) -> String {
    b.iter()
        .map(|x| format!("{x:02X}"))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The `[[diag]]` entries of a scenario file, checked: errors name the file, the line and
/// the field.
pub(crate) fn parse(
    doc: &Doc<'_>,
    entries: &[Spanned<DiagFile>],
) -> Result<Vec<DiagRequest>, runtime::params::ParamError> {
    let mut v = Vec::new();
    for (k, e) in entries.iter().enumerate() {
        let e = e.get_ref();
        let field = |f: &str| format!("diag[{k}].{f}");
        let at_s = *e.at_s.get_ref();
        if !at_s.is_finite() || at_s < 0.0 {
            return Err(doc.err_at(&e.at_s, &field("at_s"), "a time in seconds, 0 or later"));
        }
        let ecu = match e.ecu.get_ref().to_ascii_lowercase().as_str() {
            "vcu" => NodeId::Vcu,
            "hcu" => NodeId::Hcu,
            "mcu" => NodeId::Mcu,
            _ => return Err(doc.err_at(&e.ecu, &field("ecu"), "vcu, hcu or mcu")),
        };
        let digits: String = e
            .request
            .get_ref()
            .chars()
            .filter(|c| !c.is_whitespace())
            .collect();
        let bytes: Option<Vec<u8>> = (digits.len().is_multiple_of(2) && !digits.is_empty())
            .then(|| {
                (0..digits.len())
                    .step_by(2)
                    .map(|i| u8::from_str_radix(&digits[i..i + 2], 16).ok())
                    .collect()
            })
            .flatten();
        let Some(request) = bytes.filter(|b| b.len() <= runtime::isotp::MAX_LEN) else {
            return Err(doc.err_at(
                &e.request,
                &field("request"),
                "hex bytes (an even number of digits, spaces allowed), 1 to 4095 of them",
            ));
        };
        if e.functional && request.len() > 7 {
            return Err(doc.err_at(
                &e.request,
                &field("request"),
                "a functional request is one single frame: at most 7 bytes",
            ));
        }
        v.push(DiagRequest {
            at_s,
            ecu,
            request,
            functional: e.functional,
        });
    }
    Ok(v)
}

/// The scripted testers as one node on the bus: one [`Tester`] per ECU addressed.
#[derive(Debug)]
pub(crate) struct Script {
    testers: Vec<(NodeId, Tester)>,
}

impl Script {
    pub(crate) fn new(requests: &[DiagRequest]) -> Script {
        let mut testers: Vec<(NodeId, Tester)> = Vec::new();
        let mut sorted: Vec<&DiagRequest> = requests.iter().collect();
        sorted.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        for r in sorted {
            if !testers.iter().any(|(n, _)| *n == r.ecu) {
                if let Some(t) = Tester::new(r.ecu) {
                    testers.push((r.ecu, t));
                }
            }
            if let Some((_, t)) = testers.iter_mut().find(|(n, _)| *n == r.ecu) {
                let at = Instant::from_micros((r.at_s * 1e6).round() as u64);
                if r.functional {
                    t.ask_all(at, &r.request);
                } else {
                    t.ask(at, &r.request);
                }
            }
        }
        Script { testers }
    }

    /// Every exchange, in time order; times moved back by `origin_s` (the scenario clock's
    /// start on the bus).
    pub(crate) fn exchanges(&self, origin_s: f64) -> Vec<DiagExchange> {
        let s = |t: Instant| t.as_micros() as f64 * 1e-6 - origin_s;
        let mut v: Vec<DiagExchange> = self
            .testers
            .iter()
            .flat_map(|(n, t)| {
                t.exchanges().iter().map(move |x| DiagExchange {
                    at_s: s(x.at),
                    ecu: n.name().to_string(),
                    request: hex(&x.request),
                    response: x.response.as_ref().map(|r| hex(&r.1)),
                    answered_s: x.response.as_ref().map(|r| s(r.0)),
                })
            })
            .collect();
        v.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        v
    }
}

impl Node for Script {
    fn id(&self) -> NodeId {
        NodeId::Tester
    }
    fn networks(&self) -> &'static [Network] {
        &[Network::Vehicle]
    }
    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        for (_, t) in &mut self.testers {
            t.handle_frame(now, network, frame);
        }
    }
    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        for (_, t) in &mut self.testers {
            if t.poll_at() <= now {
                t.poll(now, out);
            }
        }
    }
    fn poll_at(&self) -> Instant {
        self.testers
            .iter()
            .map(|(_, t)| t.poll_at())
            .min()
            .unwrap_or(Instant::MAX)
    }
    fn receives(&self, message: &MessageInfo) -> bool {
        self.testers.iter().any(|(_, t)| t.receives(message))
    }
}
