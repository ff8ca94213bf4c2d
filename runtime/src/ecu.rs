//! One ECU shape: what every ECU is besides its control.
//!
//! An ECU's application ([`Application`]) declares its inputs as a receiver set
//! ([`receivers!`](macro@crate::receivers)) and runs its due tasks in `step`; [`Ecu`] wraps it
//! into a [`Node`] and does, once for every ECU, what the three would otherwise each
//! write: offering each frame to the input that takes it, counting frames it does not
//! take (an ID no DBC defines, a message it does not read), re-evaluating every input's
//! health before each step (logged in the same words for every ECU), the time since the
//! last step, the inputs' counts for the stop report, and diagnostics ([`crate::uds`]):
//! the tester's requests are answered here, the fault memory is filled from the inputs'
//! health and the application's own monitors, and communication control and a reset act
//! on the application from outside it.
//!
//! Invariants:
//! - The application sees the bus only through its receivers and the [`Outbox`]; it
//!   never learns whether a tester is connected, except through what a tester may change
//!   (a reset starts it again; communication control drops its frames or the inputs'
//!   frames, as a real ECU's communication stack does).
//! - Without a tester, an [`Ecu`] polls when its application asks to and sends exactly
//!   what its application sends: diagnostics adds no frame, no poll and no allocation to
//!   a run nobody diagnoses.

use core::ops::Deref;

use dbc::{Frame, MessageInfo, Network, NodeId};

use crate::health::{RxCounters, Validity};
use crate::node::{Node, Outbox};
use crate::report::StopReport;
use crate::time::Instant;
use crate::uds;

pub use crate::receivers::ReceiverSet;

/// One ECU's application: its inputs, its tasks, its calibration.
pub trait Application: Sized + 'static {
    /// The DBC node it is.
    const NODE: NodeId;
    /// The networks it is attached to.
    const NETWORKS: &'static [Network];
    /// Its calibration, kept so that a reset starts it again as it was started; its fields
    /// are what a tester may read and write (0x22, 0x2E).
    type Params: Clone + crate::params::Section;
    /// Its inputs.
    type Receivers: ReceiverSet;

    /// The application started at `start` (first transmissions, input timeouts from then).
    fn start(start: Instant, params: Self::Params) -> Self;
    /// The calibration it runs with.
    fn params(&self) -> Self::Params;
    /// Run with calibration `params` from the next step on (a tester wrote it).
    fn set_params(&mut self, params: Self::Params);
    /// Whether `params` holds together beyond each field's range (by default it does).
    fn check_params(params: &Self::Params) -> Result<(), String> {
        let _ = params;
        Ok(())
    }
    /// Its inputs.
    fn receivers(&mut self) -> &mut Self::Receivers;
    /// Its inputs, read only.
    fn receivers_ref(&self) -> &Self::Receivers;
    /// Run the tasks due at `now` (every input's health is up to date; `dt` is the time
    /// since the last step, s, 0.01 at the first).
    fn step(&mut self, now: Instant, dt: f64, out: &mut Outbox);
    /// When `step` has work next.
    fn poll_at(&self) -> Instant;
    /// Its part of the stop report: each safe state or fall-back it has.
    fn account(&self, now: Instant, report: &mut StopReport) {
        let _ = (now, report);
    }
    /// Its live values for a tester ([`uds::Did`]), identification aside.
    fn data() -> &'static [uds::Did<Self>] {
        &[]
    }
    /// The DTCs of its own monitors, beyond its inputs' (those come from its receivers).
    fn own_dtcs() -> Vec<uds::DtcInfo> {
        Vec::new()
    }
    /// Its own monitors for the fault memory: each test it ran at this step, with its DTC
    /// (one of [`own_dtcs`](Application::own_dtcs)) and whether it failed.
    fn monitors(&self, report: &mut dyn FnMut(uds::Dtc, bool)) {
        let _ = report;
    }
    /// The routines it offers (0x31).
    fn routines() -> &'static [uds::Routine] {
        &[]
    }
    /// Start routine `id` (one of [`routines`](Application::routines)) at `now`; an
    /// error is the NRC of the refusal (0x22: not now).
    fn start_routine(&mut self, now: Instant, id: u16, args: &[u8]) -> Result<(), u8> {
        let _ = (now, id, args);
        Err(uds::nrc::REQUEST_OUT_OF_RANGE)
    }
    /// Routine `id`'s latest result: None while it runs or before it ran.
    fn routine_result(&self, id: u16) -> Option<Result<Vec<u8>, u8>> {
        let _ = id;
        None
    }
    /// The outputs a tester may adjust (0x2F).
    fn io_controls() -> &'static [uds::IoControl] {
        &[]
    }
    /// Adjust output `id` (one of [`io_controls`](Application::io_controls)): `option`
    /// 0x03 to `state` until released, 0x00 back to the application; Ok with the state
    /// now, or the NRC of the refusal (0x22: not now, 0x31: a state out of range).
    fn io_control(
        &mut self,
        now: Instant,
        id: u16,
        option: u8,
        state: &[u8],
    ) -> Result<Vec<u8>, u8> {
        let _ = (now, id, option, state);
        Err(uds::nrc::REQUEST_OUT_OF_RANGE)
    }
    /// Release every adjustment (the session ended).
    fn release_io(&mut self) {}
    /// What a DTC's snapshot records of this moment (the time is the fault memory's).
    fn snapshot(&self) -> uds::Snapshot {
        uds::Snapshot::default()
    }
}

/// Counts of the frames an ECU did not take.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameCounts {
    /// Frames with an ID no DBC of their network defines.
    pub unknown: u64,
    /// Frames of DBC messages the ECU does not read.
    pub not_mine: u64,
    /// Frames of its inputs that were rejected (DLC, E2E, range).
    pub rejected: u64,
}

/// An ECU: an [`Application`] with what every ECU has around it.
#[derive(Debug)]
pub struct Ecu<A> {
    app: A,
    unknown: u64,
    not_mine: u64,
    last_poll: Option<Instant>,
    diag: uds::Server,
    /// Scratch for the application's frames while communication control drops them.
    muted: Outbox,
}

impl<A: Application> Ecu<A> {
    /// The ECU with its default calibration, started at `start`.
    pub fn new(start: Instant) -> Ecu<A>
    where
        A::Params: Default,
    {
        Ecu::with_params(start, A::Params::default())
    }

    /// The ECU with calibration `params`, started at `start`.
    pub fn with_params(start: Instant, params: A::Params) -> Ecu<A> {
        Ecu {
            app: A::start(start, params),
            unknown: 0,
            not_mine: 0,
            last_poll: None,
            diag: uds::Server::new(A::NODE, start),
            muted: Outbox::new(),
        }
    }

    /// The application.
    pub fn app(&self) -> &A {
        &self.app
    }

    /// Frames not taken, and frames of its inputs rejected.
    pub fn counters(&self) -> FrameCounts {
        FrameCounts {
            unknown: self.unknown,
            not_mine: self.not_mine,
            rejected: self.app.receivers_ref().rejected(),
        }
    }

    /// Every input's name, validity and counts.
    pub fn input_health(&self) -> Vec<(&'static str, Validity, RxCounters)> {
        let mut v = Vec::new();
        self.app
            .receivers_ref()
            .each_ref(&mut |h| v.push((h.info().name, h.validity(), *h.counters())));
        v
    }

    /// Take the SecurityAccess key from `keys` when it has one for this ECU.
    pub fn with_keys(mut self, keys: &uds::Keys) -> Ecu<A> {
        self.diag.set_keys(keys);
        self
    }

    /// Seed the SecurityAccess seeds' generator (a binary gives it the system's randomness).
    pub fn with_entropy(mut self, entropy: u64) -> Ecu<A> {
        self.diag.set_entropy(entropy);
        self
    }

    /// The diagnostic server (session, fault memory), for reports and tests.
    pub fn diagnostics(&self) -> &uds::Server {
        &self.diag
    }
}

impl<A> Deref for Ecu<A> {
    type Target = A;
    fn deref(&self) -> &A {
        &self.app
    }
}

impl<A: Application> Node for Ecu<A> {
    fn id(&self) -> NodeId {
        A::NODE
    }

    fn networks(&self) -> &'static [Network] {
        A::NETWORKS
    }

    fn as_any(&self) -> Option<&dyn core::any::Any> {
        Some(self)
    }

    fn unauthentic(&mut self, now: Instant, message: &'static MessageInfo) -> bool {
        let mut found = false;
        self.app.receivers().each(&mut |h| {
            let m = h.info();
            if m.network == message.network && m.id == message.id {
                h.reject_unauthentic(now);
                found = true;
            }
        });
        found
    }

    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        if self.diag.takes(network, frame) {
            self.diag.on_frame(now, frame);
            return;
        }
        if !self.diag.receives_application() {
            return;
        }
        if self.app.receivers().offer(now, network, frame) {
            return;
        }
        if dbc::lookup(network, frame.id()).is_some() {
            self.not_mine += 1;
        } else {
            self.unknown += 1;
            if self.unknown.is_power_of_two() {
                tracing::debug!(node = A::NODE.name(), frame = ?frame, count = self.unknown, "frame with an ID the DBC does not define");
            }
        }
    }

    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        let node = A::NODE.name();
        // The application runs when it asked to, never because the tester made the ECU
        // poll earlier: its time steps and inputs are those of a run without a tester.
        if self.app.poll_at() <= now {
            self.app.receivers().update_all(node, now);
            let dt = self
                .last_poll
                .map_or(0.01, |t| now.saturating_since(t).as_secs_f64());
            self.last_poll = Some(now);
            if self.diag.sends_application() {
                self.app.step(now, dt, out);
            } else {
                self.app.step(now, dt, &mut self.muted);
                self.muted.clear();
            }
            self.diag.observe(now, &Served(&self.app));
        }
        match self.diag.poll(now, &Served(&self.app), out) {
            Some(uds::Action::Reset) => {
                tracing::warn!(
                    node,
                    "ECU reset by the tester (0x11): the application starts again"
                );
                self.app = A::start(now, self.app.params());
                self.last_poll = None;
            }
            Some(uds::Action::IoControl { id, option, state }) => {
                let outcome = self.app.io_control(now, id, option, &state);
                self.diag.io_done(now, id, option, outcome, out);
            }
            Some(uds::Action::ReleaseIo) => self.app.release_io(),
            Some(uds::Action::StartRoutine { id, args }) => {
                let outcome = self.app.start_routine(now, id, &args);
                self.diag.routine_started(now, id, outcome, out);
            }
            Some(uds::Action::Calibrate { name, value }) => {
                let mut p = self.app.params();
                crate::params::Section::set(&mut p, name, value);
                self.app.set_params(p);
            }
            None => {}
        }
    }

    fn poll_at(&self) -> Instant {
        let app = self.app.poll_at();
        self.diag.poll_at().map_or(app, |d| d.min(app))
    }

    fn receives(&self, message: &MessageInfo) -> bool {
        !message.lockstep_only
            && (message.receivers.contains(&A::NODE) || self.diag.takes_message(message))
    }

    fn input_counters(&mut self) -> Vec<(&'static str, RxCounters)> {
        self.input_health()
            .into_iter()
            .map(|(n, _, c)| (n, c))
            .collect()
    }

    fn account(&self, now: Instant, report: &mut StopReport) {
        self.app.account(now, report);
        if let Some(m) = self.diag.memory() {
            report
                .dtcs
                .extend(
                    m.dtcs()
                        .filter(|(_, s)| s & uds::status::TFSLC != 0)
                        .map(|(d, s)| crate::report::DtcReport {
                            dtc: d.dtc.text(),
                            status: s,
                            what: d.what.clone(),
                        }),
                );
        }
    }
}

/// An application as the diagnostic server sees it.
struct Served<'a, A>(&'a A);

impl<A: Application> uds::Diagnosed for Served<'_, A> {
    fn inputs(&self) -> &dyn ReceiverSet {
        self.0.receivers_ref()
    }
    fn own_dtcs(&self) -> Vec<uds::DtcInfo> {
        A::own_dtcs()
    }
    fn monitors(&self, report: &mut dyn FnMut(uds::Dtc, bool)) {
        self.0.monitors(report);
    }
    fn snapshot(&self) -> uds::Snapshot {
        self.0.snapshot()
    }
    fn calibration_fields(&self) -> &'static [crate::params::FieldInfo] {
        crate::params::Section::fields(&self.0.params())
    }
    fn calibration(&self, name: &str) -> Option<f64> {
        crate::params::Section::field(&self.0.params(), name)
    }
    fn check_calibration(&self, name: &str, value: f64) -> Result<(), String> {
        let mut p = self.0.params();
        crate::params::Section::set(&mut p, name, value);
        A::check_params(&p)
    }
    fn routines(&self) -> &'static [uds::Routine] {
        A::routines()
    }
    fn io_controls(&self) -> &'static [uds::IoControl] {
        A::io_controls()
    }
    fn routine_result(&self, id: u16) -> Option<Result<Vec<u8>, u8>> {
        self.0.routine_result(id)
    }
    fn read(&self, id: u16, out: &mut Vec<u8>) -> bool {
        match A::data().iter().find(|d| d.id == id) {
            Some(d) => {
                d.encode(self.0, out);
                true
            }
            None => false,
        }
    }
}

/// [`diagnostics_tables`]' data identifiers: live data, calibration (with `app`'s
/// defaults), I/O controls and routines.
fn data_tables<A: Application>(app: &A, o: &mut String) {
    use core::fmt::Write;
    let _ = writeln!(o, "Live data (0x22):\n");
    let _ = writeln!(o, "| DID | value | unit | LSB | bytes × values | signed |");
    let _ = writeln!(o, "|---|---|---|---|---|---|");
    for d in A::data() {
        let _ = writeln!(
            o,
            "| 0x{:04X} | {} | {} | {} | {} × {} | {} |",
            d.id,
            d.name,
            if d.unit.is_empty() { "-" } else { d.unit },
            d.scale,
            d.bytes,
            d.count,
            if d.signed { "yes" } else { "no" }
        );
    }
    let params = app.params();
    let fields = crate::params::Section::fields(&params);
    let _ = writeln!(
        o,
        "\nCalibration (0x22; 0x2E in the extended session after 0x27), an IEEE 754 single each:\n"
    );
    let _ = writeln!(o, "| DID | field | unit | range | default | source |");
    let _ = writeln!(o, "|---|---|---|---|---|---|");
    for (k, f) in fields.iter().enumerate() {
        let _ = writeln!(
            o,
            "| 0x{:04X} | `{}` | {} | {} | {} | {} |",
            uds::CALIBRATION_DIDS + k as u16,
            f.name,
            if f.unit.is_empty() { "-" } else { f.unit },
            f.range,
            crate::params::Section::field(&params, f.name).unwrap_or(f64::NAN),
            f.source
        );
    }
    if !A::io_controls().is_empty() {
        let _ = writeln!(o, "\nInput/output control (0x2F):\n");
        let _ = writeln!(o, "| DID | state bytes | what |");
        let _ = writeln!(o, "|---|---|---|");
        for c in A::io_controls() {
            let _ = writeln!(o, "| 0x{:04X} | {} | {} |", c.id, c.state_len, c.what);
        }
    }
    if !A::routines().is_empty() {
        let _ = writeln!(o, "\nRoutines (0x31):\n");
        let _ = writeln!(o, "| RID | what |");
        let _ = writeln!(o, "|---|---|");
        for r in A::routines() {
            let _ = writeln!(o, "| 0x{:04X} | {} |", r.id, r.what);
        }
    }
}

/// docs/diagnostics.md's tables for ECU `A` (as it starts with its default calibration):
/// its addresses, live data identifiers, calibration identifiers and DTCs, rendered from
/// the same data the server answers from.
pub fn diagnostics_tables<A: Application>() -> String
where
    A::Params: Default,
{
    use core::fmt::Write;
    let app = A::start(Instant::ZERO, A::Params::default());
    let node = A::NODE.name();
    let mut o = String::new();
    let addr = |role: dbc::DiagRole, functional: bool| {
        dbc::ALL_MESSAGES
            .iter()
            .find(|m| {
                m.diag == Some(role)
                    && match role {
                        dbc::DiagRole::Response => m.transmitter == A::NODE,
                        dbc::DiagRole::Request => {
                            m.receivers.contains(&A::NODE) && (m.receivers.len() > 1) == functional
                        }
                    }
            })
            .map_or("none".to_string(), |m| {
                format!("0x{:03X} `{}`", m.id, m.name)
            })
    };
    let _ = writeln!(o, "### {node}\n");
    let _ = writeln!(
        o,
        "Physical request {}, response {}, functional request {}.\n",
        addr(dbc::DiagRole::Request, false),
        addr(dbc::DiagRole::Response, false),
        addr(dbc::DiagRole::Request, true)
    );
    data_tables::<A>(&app, &mut o);
    let mut inputs = Vec::new();
    app.receivers_ref().each_ref(&mut |h| inputs.push(h.info()));
    let _ = writeln!(o, "\nDTCs (0x19, 0x14):\n");
    let _ = writeln!(o, "| DTC | 3 bytes | fails when |");
    let _ = writeln!(o, "|---|---|---|");
    for d in uds::input_dtcs(&inputs).into_iter().chain(A::own_dtcs()) {
        let b = d.dtc.bytes();
        let _ = writeln!(
            o,
            "| {} | {:02X} {:02X} {:02X} | {} |",
            d.dtc.text(),
            b[0],
            b[1],
            b[2],
            d.what
        );
    }
    o.push('\n');
    o
}
