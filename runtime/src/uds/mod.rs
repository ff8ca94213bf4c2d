//! Diagnostics: a UDS (ISO 14229-1) server over ISO-TP ([`crate::isotp`]), sans-IO, and
//! the ECU's fault memory, as [`crate::ecu::Ecu`] runs them for every ECU.
//!
//! Addressing comes from the DBC: the physical request whose only receiver is this ECU,
//! the functional request it receives with the others (single frames only, as ISO 15765-2
//! has it), and the response it transmits (`DiagRequest` / `DiagResponse` messages).
//!
//! Services (docs/diagnostics.md has the tables and the rules):
//! - 0x10 DiagnosticSessionControl: default (0x01) and extended (0x03); programming
//!   (0x02) is refused with 0x12 (the ECUs have no boot loader). The response carries
//!   P2 = 50 ms and P2* = 5 s. Outside the default session, S3 = 5 s without a request
//!   ends the session: back to default, communication and DTC setting on again.
//! - 0x3E TesterPresent (0x00; suppressPosRsp 0x80).
//! - 0x11 ECUReset: hard (0x01) and soft (0x03) restart the application as a restarted
//!   ECU starts (inputs waiting, first transmissions from then), after the response; the
//!   fault memory stays (it is non-volatile) and a new operation cycle begins.
//! - 0x22 ReadDataByIdentifier: up to [`MAX_DIDS`] identifiers per request; those this
//!   ECU has are answered, in the order asked; none: 0x31.
//! - 0x19 ReadDTCInformation: 0x01 (count by status mask), 0x02 (DTCs by status mask),
//!   0x04 (snapshot records by DTC: 0x01 first failure, 0x02 latest), 0x06 (extended data by DTC), 0x0A (supported DTCs).
//! - 0x14 ClearDiagnosticInformation: all (0xFFFFFF), the network group (0xC00000: every
//!   U code), the chassis group (0x400000) or one DTC.
//! - 0x28 CommunicationControl (extended session): the application's frames (0x01 normal
//!   messages, 0x03 all) are sent or dropped, received or dropped, for real: the other
//!   ECUs' message health sees it, and this ECU's inputs time out if its reception is off.
//! - 0x85 ControlDTCSetting (extended session): on (0x01) / off (0x02).
//! - 0x27 SecurityAccess (extended session, [`security`]): seed and AES-128-CMAC key.
//! - 0x2F InputOutputControlByIdentifier (extended session, unlocked): 0x03
//!   short-term adjustment of one of the application's outputs, 0x00 return control to
//!   the ECU; every adjustment ends with the session (S3, 0x10 0x01, a reset).
//! - 0x31 RoutineControl: 0x01 start (extended session; answered 0x78 responsePending
//!   at once and every [`PENDING_EVERY`] while it runs, then with its result record or
//!   the NRC of its refusal or abort), 0x03 the latest result; the routines are the
//!   application's (the HCU's valve and pump test).
//! - 0x2E WriteDataByIdentifier (extended session, unlocked): one calibration field per
//!   request ([`CALIBRATION_DIDS`]), checked as a parameter file is (its range, finite,
//!   the calibration's own rules): 0x31 and nothing written when it does not hold. It
//!   takes effect at the next step and lasts through a reset (as in non-volatile memory),
//!   not past the process.
//!
//! Every other service is 0x11 serviceNotSupported. A request to a functional address is
//! answered like a physical one, except that the negative responses 0x11, 0x12, 0x31,
//! 0x7E and 0x7F are not sent (ISO 14229-1 §7.5). A malformed request gets 0x13; a
//! service that exists but not in the session, 0x7F; a sub-function that exists but not
//! in the session, 0x7E.
//!
//! The fault memory ([`FaultMemory`]) holds, for every input, the DTCs of its sender
//! (lost communication, alive counter, CRC, invalid data) and the application's own
//! monitors ([`crate::ecu::Application::monitors`]), with ISO 14229-1 Annex D's status
//! bits.

use dbc::{DiagRole, Frame, MessageInfo, Network, NodeId, ALL_MESSAGES};

mod data;
mod memory;
pub mod security;
mod services;
pub mod tester;

pub use data::{Did, VIN};
pub use security::Keys;
pub use tester::Tester;

use security::{Outcome, Security};
use services::Answer;

pub use memory::{
    ftb, input_dtcs, peer_code, status, Dtc, DtcInfo, FaultMemory, Snapshot, AGEING_CYCLES,
    CONFIRM_AFTER, SNAPSHOT_DIDS,
};

use crate::isotp::{self, Channel, Event};
use crate::node::Outbox;
use crate::receivers::ReceiverSet;
use crate::time::{Duration, Instant};

/// P2server: the time an ECU takes at most to begin its response (reported in 0x10's
/// response; this server answers at its next poll).
pub const P2: Duration = Duration::from_millis(50);
/// P2*server: the time after a 0x78 responsePending.
pub const P2_STAR: Duration = Duration::from_millis(5_000);
/// S3server: a non-default session ends after this long without a request.
pub const S3: Duration = Duration::from_millis(5_000);
/// The most data identifiers one 0x22 request may name.
pub const MAX_DIDS: usize = 16;
/// The status bits this fault memory supports (ISO 14229-1 D.2: bits 0-6;
/// warningIndicatorRequested is not).
pub const STATUS_AVAILABILITY: u8 = 0x7F;

/// Negative response codes (ISO 14229-1 Annex A).
#[allow(missing_docs)]
pub mod nrc {
    pub const GENERAL_REJECT: u8 = 0x10;
    pub const SERVICE_NOT_SUPPORTED: u8 = 0x11;
    pub const SUB_FUNCTION_NOT_SUPPORTED: u8 = 0x12;
    pub const INCORRECT_LENGTH: u8 = 0x13;
    pub const RESPONSE_TOO_LONG: u8 = 0x14;
    pub const CONDITIONS_NOT_CORRECT: u8 = 0x22;
    pub const REQUEST_SEQUENCE_ERROR: u8 = 0x24;
    pub const REQUEST_OUT_OF_RANGE: u8 = 0x31;
    pub const SECURITY_ACCESS_DENIED: u8 = 0x33;
    pub const INVALID_KEY: u8 = 0x35;
    pub const EXCEEDED_NUMBER_OF_ATTEMPTS: u8 = 0x36;
    pub const REQUIRED_TIME_DELAY_NOT_EXPIRED: u8 = 0x37;
    pub const RESPONSE_PENDING: u8 = 0x78;
    pub const SUB_FUNCTION_NOT_SUPPORTED_IN_SESSION: u8 = 0x7E;
    pub const SERVICE_NOT_SUPPORTED_IN_SESSION: u8 = 0x7F;
}

/// The name ISO 14229-1 gives a negative response code.
pub fn nrc_name(code: u8) -> &'static str {
    match code {
        0x10 => "generalReject",
        0x11 => "serviceNotSupported",
        0x12 => "subFunctionNotSupported",
        0x13 => "incorrectMessageLengthOrInvalidFormat",
        0x14 => "responseTooLong",
        0x21 => "busyRepeatRequest",
        0x22 => "conditionsNotCorrect",
        0x24 => "requestSequenceError",
        0x31 => "requestOutOfRange",
        0x33 => "securityAccessDenied",
        0x35 => "invalidKey",
        0x36 => "exceedNumberOfAttempts",
        0x37 => "requiredTimeDelayNotExpired",
        0x78 => "requestCorrectlyReceived-ResponsePending",
        0x7E => "subFunctionNotSupportedInActiveSession",
        0x7F => "serviceNotSupportedInActiveSession",
        _ => "(not one of this server's)",
    }
}

/// The name ISO 14229-1 gives a service.
pub fn service_name(sid: u8) -> &'static str {
    match sid {
        0x10 => "DiagnosticSessionControl",
        0x11 => "ECUReset",
        0x14 => "ClearDiagnosticInformation",
        0x19 => "ReadDTCInformation",
        0x22 => "ReadDataByIdentifier",
        0x27 => "SecurityAccess",
        0x28 => "CommunicationControl",
        0x2E => "WriteDataByIdentifier",
        0x2F => "InputOutputControlByIdentifier",
        0x31 => "RoutineControl",
        0x3E => "TesterPresent",
        0x85 => "ControlDTCSetting",
        _ => "(not one of this server's)",
    }
}

/// A diagnostic session.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Session {
    /// 0x01, after start-up and after S3.
    Default,
    /// 0x03.
    Extended,
}

impl Session {
    /// Its number (DID 0xF186, 0x10's sub-function).
    pub fn number(self) -> u8 {
        match self {
            Session::Default => 0x01,
            Session::Extended => 0x03,
        }
    }
}

/// What the server needs of the ECU it serves.
pub trait Diagnosed {
    /// The ECU's inputs.
    fn inputs(&self) -> &dyn ReceiverSet;
    /// The DTCs of its own monitors.
    fn own_dtcs(&self) -> Vec<DtcInfo>;
    /// Its own monitors' results of the last step.
    fn monitors(&self, report: &mut dyn FnMut(Dtc, bool));
    /// What a snapshot records now (the time is the server's).
    fn snapshot(&self) -> Snapshot;
    /// Append live data identifier `id`'s record to `out`; false when it has none.
    fn read(&self, id: u16, out: &mut Vec<u8>) -> bool;
    /// The calibration's fields (0x22 / 0x2E at [`CALIBRATION_DIDS`] + their index).
    fn calibration_fields(&self) -> &'static [crate::params::FieldInfo];
    /// A calibration field's value now.
    fn calibration(&self, name: &str) -> Option<f64>;
    /// Whether the calibration with `name` set to `value` (in its range) holds together.
    fn check_calibration(&self, name: &str, value: f64) -> Result<(), String>;
    /// The routines it offers (0x31).
    fn routines(&self) -> &'static [Routine];
    /// The inputs and outputs a tester may adjust (0x2F).
    fn io_controls(&self) -> &'static [IoControl];
    /// Routine `id`'s latest result: None while it runs or before it ever ran; an error
    /// is the NRC of a run that was aborted.
    fn routine_result(&self, id: u16) -> Option<Result<Vec<u8>, u8>>;
}

/// A routine an ECU offers (0x31), for the tester's documentation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Routine {
    /// The routine identifier.
    pub id: u16,
    /// What it does, when it may run and what its result record holds.
    pub what: &'static str,
}

/// An output a tester may adjust for a while (0x2F), for the tester's documentation.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct IoControl {
    /// The identifier.
    pub id: u16,
    /// The control state's length, bytes (short-term adjustment).
    pub state_len: u8,
    /// What it adjusts, when, and its state's layout.
    pub what: &'static str,
}

/// While a routine runs, a responsePending is repeated this often (within P2*).
pub const PENDING_EVERY: Duration = Duration::from_millis(2_000);

/// The first calibration identifier: field `k` of the ECU's calibration is
/// `CALIBRATION_DIDS + k`, its value an IEEE 754 single, big-endian, in the field's unit.
pub const CALIBRATION_DIDS: u16 = 0x0400;

/// What a request asks of the ECU beyond an answer.
#[derive(Clone, Debug, PartialEq)]
pub enum Action {
    /// Input/output control of identifier `id` (0x2F): `option` 0x00 return control to
    /// the ECU, 0x03 short-term adjustment to `state`; the ECU hands the outcome back with
    /// [`Server::io_done`].
    IoControl {
        /// The identifier.
        id: u16,
        /// The control option parameter.
        option: u8,
        /// The control state (short-term adjustment).
        state: Vec<u8>,
    },
    /// The session ended: release every short-term adjustment.
    ReleaseIo,
    /// Start routine `id` with `args` (0x31 0x01); the ECU hands the outcome back with
    /// [`Server::routine_started`].
    StartRoutine {
        /// The routine.
        id: u16,
        /// Its option record.
        args: Vec<u8>,
    },
    /// Start the application again (0x11), now that the response is out.
    Reset,
    /// Set calibration field `name` to `value` (0x2E; checked, answered).
    Calibrate {
        /// The field.
        name: &'static str,
        /// Its new value, in its unit.
        value: f64,
    },
}

/// Counts of the server's life, for logs and tests.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ServerCounts {
    /// Requests answered positively.
    pub positive: u64,
    /// Requests answered negatively.
    pub negative: u64,
    /// Requests given no answer (suppressPosRsp, or a functional request's suppressed
    /// negative response).
    pub silent: u64,
    /// Functional frames that were no single frame (ignored, as ISO 15765-2 says).
    pub functional_ignored: u64,
}

/// The communication control state (0x28).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Comm {
    rx: bool,
    tx: bool,
}

/// One ECU's UDS server with its fault memory.
#[derive(Debug)]
pub struct Server {
    node: NodeId,
    physical: Option<&'static MessageInfo>,
    functional: Option<&'static MessageInfo>,
    response: Option<&'static MessageInfo>,
    channel: Channel,
    /// A request taken, not yet answered, and whether it came functionally.
    pending: Option<(Vec<u8>, bool)>,
    session: Session,
    last_request: Instant,
    comm: Comm,
    dtc_setting: bool,
    reset_after_send: bool,
    calibrate: Option<(&'static str, f64)>,
    /// A routine to start (asked, answered with 0x78).
    start_routine: Option<(u16, Vec<u8>)>,
    /// The routine running: its identifier and when the last 0x78 went out.
    running: Option<(u16, Instant)>,
    /// An input/output control to apply (0x2F), answered once the ECU has.
    io_control: Option<(u16, u8, Vec<u8>)>,
    /// The session ended: every short-term adjustment is released.
    release_io: bool,
    security: Security,
    /// Frames the channel owes the tester since a frame came in.
    flush_at: Option<Instant>,
    memory: Option<FaultMemory>,
    start: Instant,
    counts: ServerCounts,
}

fn find(node: NodeId, role: DiagRole, functional: bool) -> Option<&'static MessageInfo> {
    ALL_MESSAGES.iter().copied().find(|m| {
        m.diag == Some(role)
            && match role {
                DiagRole::Response => m.transmitter == node,
                DiagRole::Request => {
                    m.receivers.contains(&node) && (m.receivers.len() > 1) == functional
                }
            }
    })
}

impl Server {
    /// The server of `node`, at its DBC addresses.
    pub fn new(node: NodeId, start: Instant) -> Server {
        Server {
            node,
            physical: find(node, DiagRole::Request, false),
            functional: find(node, DiagRole::Request, true),
            response: find(node, DiagRole::Response, false),
            channel: Channel::new(isotp::Config::default()),
            pending: None,
            session: Session::Default,
            last_request: start,
            comm: Comm { rx: true, tx: true },
            dtc_setting: true,
            reset_after_send: false,
            calibrate: None,
            start_routine: None,
            running: None,
            io_control: None,
            release_io: false,
            security: Security::new(
                Keys::dev().security_access(node),
                0x9E37_79B9_7F4A_7C15 ^ u64::from(node.name().as_bytes()[0]),
            ),
            flush_at: None,
            memory: None,
            start,
            counts: ServerCounts::default(),
        }
    }

    /// Take the SecurityAccess key from `keys` (keys/dev.toml's shape) when it has one
    /// for this ECU.
    pub fn set_keys(&mut self, keys: &Keys) {
        if let Some(k) = keys.security_access(self.node) {
            self.security.set_key(k);
        }
    }

    /// Seed the seeds' generator (the binaries give it the system's randomness; in
    /// process it is fixed, so that a run is deterministic).
    pub fn set_entropy(&mut self, entropy: u64) {
        self.security.set_entropy(entropy);
    }

    /// The outcome of an input/output control ([`Action::IoControl`]): the state now
    /// (answered positively), or the NRC of the refusal.
    pub fn io_done(
        &mut self,
        now: Instant,
        id: u16,
        option: u8,
        outcome: Result<Vec<u8>, u8>,
        out: &mut Outbox,
    ) {
        let answer = match outcome {
            Ok(state) => {
                let [hi, lo] = id.to_be_bytes();
                let mut b = vec![0x6F, hi, lo, option];
                b.extend_from_slice(&state);
                Answer::Positive(b)
            }
            Err(code) => Answer::Negative(code),
        };
        self.respond(now, &[0x2F], false, answer);
        self.flush(out);
    }

    /// The outcome of starting a routine ([`Action::StartRoutine`]): running (the final
    /// answer follows when its result is there), or refused with an NRC.
    pub fn routine_started(
        &mut self,
        now: Instant,
        id: u16,
        outcome: Result<(), u8>,
        out: &mut Outbox,
    ) {
        match outcome {
            Ok(()) => {
                tracing::info!(node = self.node.name(), routine = id, "routine started");
                self.running = Some((id, now));
            }
            Err(code) => {
                self.respond(now, &[0x31], false, Answer::Negative(code));
                self.flush(out);
            }
        }
    }

    /// The session.
    pub fn session(&self) -> Session {
        self.session
    }

    /// The fault memory, once the ECU has run a step.
    pub fn memory(&self) -> Option<&FaultMemory> {
        self.memory.as_ref()
    }

    /// Counts.
    pub fn counts(&self) -> ServerCounts {
        self.counts
    }

    /// The ISO-TP channel's counts.
    pub fn transport_counts(&self) -> isotp::Counts {
        self.channel.counts()
    }

    /// True for a frame of this ECU's diagnostic requests.
    pub fn takes(&self, network: Network, frame: &Frame) -> bool {
        [self.physical, self.functional]
            .into_iter()
            .flatten()
            .any(|m| m.network == network && !frame.is_extended() && m.has_id(frame.id()))
    }

    /// True for this ECU's diagnostic request messages (for a driver's kernel filter).
    pub fn takes_message(&self, message: &MessageInfo) -> bool {
        [self.physical, self.functional]
            .into_iter()
            .flatten()
            .any(|m| core::ptr::eq(m, message))
    }

    /// Whether the application's frames go out (0x28).
    pub fn sends_application(&self) -> bool {
        self.comm.tx
    }

    /// Whether the application's frames come in (0x28).
    pub fn receives_application(&self) -> bool {
        self.comm.rx
    }

    /// A frame of a diagnostic request (see [`takes`](Server::takes)).
    pub fn on_frame(&mut self, now: Instant, frame: &Frame) {
        let functional = self.functional.is_some_and(|m| m.has_id(frame.id()));
        if functional {
            // Functional addressing carries single frames only.
            let d = frame.data();
            match d.first() {
                Some(&pci) if pci >> 4 == 0 && (1..=7).contains(&(pci & 0x0F)) => {
                    let n = usize::from(pci & 0x0F);
                    if d.len() > n
                        && self.pending.is_none()
                        && self.running.is_none()
                        && !self.channel.sending()
                    {
                        self.pending = Some((d[1..=n].to_vec(), true));
                    } else {
                        self.counts.functional_ignored += 1;
                    }
                }
                _ => self.counts.functional_ignored += 1,
            }
            return;
        }
        self.channel.on_frame(now, frame.data());
        if self.channel.has_frames() {
            // A flow control owed to the tester goes out at once.
            self.flush_at = Some(now);
        }
        while let Some(e) = self.channel.take_event() {
            match e {
                Event::Received(req) => {
                    // A request while the last is still being answered is dropped (the
                    // tester breaks the protocol; ISO 14229-1 has the server busy).
                    if self.pending.is_none() && self.running.is_none() && !self.channel.sending() {
                        self.pending = Some((req, false));
                    }
                }
                Event::Error(err) => {
                    tracing::debug!(node = self.node.name(), error = ?err, "ISO-TP transfer aborted")
                }
                Event::Sent => {}
            }
        }
    }

    /// When the server has work next: a request to answer, a frame to pace, a timeout,
    /// the end of the session. None while idle in the default session.
    pub fn poll_at(&self) -> Option<Instant> {
        let mut at = self.channel.poll_at();
        let mut add = |t: Instant| at = Some(at.map_or(t, |a: Instant| a.min(t)));
        if let Some(t) = self.flush_at {
            add(t);
        }
        if let Some((_, last)) = self.running {
            add(last + PENDING_EVERY);
        }
        if self.pending.is_some()
            || self.reset_after_send
            || self.release_io
            || self.io_control.is_some()
        {
            add(self.last_request);
        }
        if self.session != Session::Default {
            add(self.last_request + S3);
        }
        at
    }

    /// Test the inputs and the application's monitors after a step at `now`.
    pub fn observe(&mut self, now: Instant, app: &dyn Diagnosed) {
        if self.memory.is_none() {
            let mut inputs = Vec::new();
            app.inputs().each_ref(&mut |h| inputs.push(h.info()));
            self.memory = Some(FaultMemory::new(&inputs, &app.own_dtcs()));
        }
        if !self.dtc_setting {
            return;
        }
        let snapshot = Snapshot {
            time_s: now.saturating_since(self.start).as_secs_f64(),
            ..app.snapshot()
        };
        let Some(mem) = self.memory.as_mut() else {
            return;
        };
        // Inputs are not judged while the tester has their reception off.
        if self.comm.rx {
            mem.test_inputs(now, app.inputs(), snapshot);
        }
        app.monitors(&mut |dtc, failed| {
            if let Some(e) = mem.entry(dtc) {
                e.result(now, failed, snapshot);
            }
        });
    }

    /// Answer a pending request, pace the transfer, end a session past S3.
    pub fn poll(&mut self, now: Instant, app: &dyn Diagnosed, out: &mut Outbox) -> Option<Action> {
        self.flush_at = None;
        self.channel.poll(now);
        while let Some(e) = self.channel.take_event() {
            if let Event::Error(err) = e {
                tracing::debug!(node = self.node.name(), error = ?err, "ISO-TP transfer aborted");
            }
        }
        if let Some((id, last)) = self.running {
            self.last_request = now;
            match app.routine_result(id) {
                Some(Ok(record)) => {
                    self.running = None;
                    let [hi, lo] = id.to_be_bytes();
                    let mut b = vec![0x71, 0x01, hi, lo];
                    b.extend_from_slice(&record);
                    self.respond(now, &[0x31], false, Answer::Positive(b));
                }
                Some(Err(code)) => {
                    self.running = None;
                    self.respond(now, &[0x31], false, Answer::Negative(code));
                }
                None if now >= last + PENDING_EVERY => {
                    self.running = Some((id, now));
                    self.respond(now, &[0x31], false, Answer::Pending);
                }
                None => {}
            }
        } else if let Some((req, functional)) = self.pending.take() {
            self.last_request = now;
            let answer = self.answer(now, app, &req);
            self.respond(now, &req, functional, answer);
        } else if self.session != Session::Default && now >= self.last_request + S3 {
            tracing::info!(
                node = self.node.name(),
                "diagnostic session ended (S3): default session"
            );
            self.end_session();
        }
        self.flush(out);
        if let Some((name, value)) = self.calibrate.take() {
            return Some(Action::Calibrate { name, value });
        }
        if let Some((id, args)) = self.start_routine.take() {
            return Some(Action::StartRoutine { id, args });
        }
        if let Some((id, option, state)) = self.io_control.take() {
            return Some(Action::IoControl { id, option, state });
        }
        if self.release_io {
            self.release_io = false;
            return Some(Action::ReleaseIo);
        }
        if self.reset_after_send && !self.channel.sending() {
            self.reset_after_send = false;
            self.end_session();
            if let Some(m) = self.memory.as_mut() {
                m.new_cycle();
            }
            return Some(Action::Reset);
        }
        None
    }

    fn flush(&mut self, out: &mut Outbox) {
        let Some(resp) = self.response else {
            while self.channel.take_frame().is_some() {}
            return;
        };
        while let Some(pdu) = self.channel.take_frame() {
            if let Some(f) = Frame::new(resp.can_id(), pdu.bytes()) {
                out.push(resp.network, f);
            }
        }
    }

    fn end_session(&mut self) {
        if self.session != Session::Default {
            // Every short-term adjustment (0x2F) ends with the session.
            self.release_io = true;
        }
        self.session = Session::Default;
        self.security.lock();
        self.comm = Comm { rx: true, tx: true };
        self.dtc_setting = true;
    }

    fn respond(&mut self, now: Instant, req: &[u8], functional: bool, answer: Answer) {
        let sid = req.first().copied().unwrap_or(0);
        let bytes = match answer {
            Answer::Positive(b) => {
                self.counts.positive += 1;
                b
            }
            Answer::Suppressed => {
                self.counts.positive += 1;
                self.counts.silent += 1;
                return;
            }
            Answer::Pending => vec![0x7F, sid, nrc::RESPONSE_PENDING],
            Answer::Deferred => return,
            Answer::Negative(code) => {
                let quiet = functional
                    && matches!(
                        code,
                        nrc::SERVICE_NOT_SUPPORTED
                            | nrc::SUB_FUNCTION_NOT_SUPPORTED
                            | nrc::REQUEST_OUT_OF_RANGE
                            | nrc::SUB_FUNCTION_NOT_SUPPORTED_IN_SESSION
                            | nrc::SERVICE_NOT_SUPPORTED_IN_SESSION
                    );
                self.counts.negative += 1;
                tracing::info!(
                    node = self.node.name(),
                    service = sid,
                    nrc = code,
                    functional,
                    "diagnostic request refused"
                );
                if quiet {
                    self.counts.silent += 1;
                    return;
                }
                vec![0x7F, sid, code]
            }
        };
        if bytes.len() > isotp::MAX_LEN {
            self.counts.negative += 1;
            let _ = self.channel.send(now, &[0x7F, sid, nrc::RESPONSE_TOO_LONG]);
            return;
        }
        if let Err(e) = self.channel.send(now, &bytes) {
            tracing::debug!(node = self.node.name(), error = ?e, "response not sent");
        }
    }
}
