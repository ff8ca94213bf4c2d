//! The fault memory: DTCs, their status bits (ISO 14229-1 Annex D), occurrence and
//! ageing counters and snapshots (first and latest failure), filled from an ECU's inputs' health and
//! its own monitors.

use dbc::{MessageInfo, NodeId};

use crate::health::{Health, RxCounters, Validity};
use crate::receivers::ReceiverSet;
use crate::time::{Duration, Instant};

/// A DTC: the two bytes of its code (SAE J2012: P, C, B, U and four digits) and its
/// failure type byte.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Dtc(pub u32);

impl Dtc {
    /// `letter` (P, C, B, U), `code` (its four digits as written, hex: 0x0129 for U0129)
    /// and failure type byte `ftb`.
    pub const fn new(letter: char, code: u16, ftb: u8) -> Dtc {
        let l: u32 = match letter {
            'P' => 0,
            'C' => 1,
            'B' => 2,
            _ => 3,
        };
        Dtc((l << 22) | (((code & 0x3FFF) as u32) << 8) | ftb as u32)
    }

    /// The three bytes on the wire.
    pub fn bytes(self) -> [u8; 3] {
        [(self.0 >> 16) as u8, (self.0 >> 8) as u8, self.0 as u8]
    }

    /// From the three bytes on the wire.
    pub fn from_bytes(b: [u8; 3]) -> Dtc {
        Dtc(u32::from(b[0]) << 16 | u32::from(b[1]) << 8 | u32::from(b[2]))
    }

    /// As a workshop writes it: `U0129-87`.
    pub fn text(self) -> String {
        let letter = ['P', 'C', 'B', 'U'][(self.0 >> 22) as usize & 3];
        format!(
            "{letter}{:04X}-{:02X}",
            (self.0 >> 8) & 0x3FFF,
            self.0 & 0xFF
        )
    }
}

/// Failure type bytes (SAE J2012 / ISO 15031-6) of the input DTCs.
pub mod ftb {
    /// Invalid serial data received (a wrong length or a value outside the DBC's range).
    pub const INVALID_DATA: u8 = 0x81;
    /// Alive / sequence counter incorrect or not updated.
    pub const COUNTER: u8 = 0x82;
    /// Value of signal protection calculation incorrect (the E2E CRC, or SecOC's MAC).
    pub const CRC: u8 = 0x83;
    /// Missing message (timed out, or never received within its timeout from start-up).
    pub const MISSING: u8 = 0x87;
    /// Signal plausibility failure.
    pub const IMPLAUSIBLE: u8 = 0x64;
    /// Component internal failure (a safe state entered).
    pub const INTERNAL: u8 = 0x96;
}

/// The "lost communication with" code of each sender an ECU reads: SAE J2012's U0xxx
/// where one names the module, manufacturer-specific U1xxx (proposed) for the hardware
/// I/O network's units, which SAE J2012 does not name.
pub fn peer_code(node: NodeId) -> u16 {
    match node {
        NodeId::Vcu => 0x0293, // U0293 hybrid powertrain control module (SAE J2012)
        NodeId::Hcu => 0x0129, // U0129 brake system control module (SAE J2012)
        NodeId::Mcu => 0x0110, // U0110 drive motor control module A (SAE J2012)
        NodeId::Bcu => 0x0111, // U0111 battery energy control module A (SAE J2012)
        NodeId::Tcu => 0x0101, // U0101 transmission control module (SAE J2012)
        NodeId::Sns => 0x0125, // U0125 multi-axis acceleration sensor module (SAE J2012)
        NodeId::Hu => 0x1100,  // proposed: hydraulic unit (valve block, pressure sensors)
        NodeId::Wss => 0x1101, // proposed: wheel-speed sensors
        NodeId::Inv => 0x1102, // proposed: the two inverters
        _ => 0x11FF,           // proposed: any other node
    }
}

/// One DTC this ECU can store: its number and what it means.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct DtcInfo {
    /// The DTC.
    pub dtc: Dtc,
    /// What failing it means.
    pub what: String,
}

/// The input DTCs of an ECU that reads `inputs`: four per sender, in the order of first
/// appearance.
pub fn input_dtcs(inputs: &[&'static MessageInfo]) -> Vec<DtcInfo> {
    let mut peers: Vec<NodeId> = Vec::new();
    for m in inputs {
        if !peers.contains(&m.transmitter) {
            peers.push(m.transmitter);
        }
    }
    let mut v = Vec::new();
    for p in peers {
        let code = peer_code(p);
        let name = p.name();
        for (f, what) in [
            (
                ftb::MISSING,
                "lost communication: a message timed out or never came",
            ),
            (ftb::COUNTER, "alive counter wrong (repeated or jumped)"),
            (
                ftb::CRC,
                "signal protection wrong: E2E CRC, or SecOC authentication failed",
            ),
            (
                ftb::INVALID_DATA,
                "invalid data: wrong length or a value out of range",
            ),
        ] {
            v.push(DtcInfo {
                dtc: Dtc::new('U', code, f),
                what: format!("{name}: {what}"),
            });
        }
    }
    v
}

/// What the fault memory keeps of the moment a DTC failed (snapshot records 0x01, the
/// first failure since the last clear, and 0x02, the latest).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Snapshot {
    /// Time since the ECU started, s.
    pub time_s: f64,
    /// Vehicle speed, km/h, when the ECU reads it.
    pub speed_kmh: Option<f64>,
    /// Pedal travel, mm, when the ECU reads it.
    pub pedal_mm: Option<f64>,
}

/// The snapshot records' identifiers: time, speed, pedal.
pub const SNAPSHOT_DIDS: [(u16, &str, &str, f64); 3] = [
    (0xDD00, "time since the ECU started", "s", 0.01),
    (0xDD01, "vehicle speed", "km/h", 0.01),
    (0xDD02, "pedal travel", "mm", 0.01),
];

impl Snapshot {
    pub(crate) fn encode(&self, out: &mut Vec<u8>) {
        let raw = |v: Option<f64>, scale: f64| -> [u8; 2] {
            let r = v.map_or(0xFFFF, |v| {
                ((v / scale).round() as i64).clamp(0, 0xFFFE) as u16
            });
            r.to_be_bytes()
        };
        out.push(SNAPSHOT_DIDS.len() as u8);
        for (k, v) in [Some(self.time_s), self.speed_kmh, self.pedal_mm]
            .into_iter()
            .enumerate()
        {
            let (id, _, _, scale) = SNAPSHOT_DIDS[k];
            out.extend_from_slice(&id.to_be_bytes());
            out.extend_from_slice(&raw(v, scale));
        }
    }
}

/// DTC status bits (ISO 14229-1 D.2).
pub mod status {
    /// testFailed.
    pub const TF: u8 = 0x01;
    /// testFailedThisOperationCycle.
    pub const TFTOC: u8 = 0x02;
    /// pendingDTC.
    pub const PDTC: u8 = 0x04;
    /// confirmedDTC.
    pub const CDTC: u8 = 0x08;
    /// testNotCompletedSinceLastClear.
    pub const TNCSLC: u8 = 0x10;
    /// testFailedSinceLastClear.
    pub const TFSLC: u8 = 0x20;
    /// testNotCompletedThisOperationCycle.
    pub const TNCTOC: u8 = 0x40;
}

/// A failure lasting this long within one operation cycle confirms a DTC (proposed).
pub const CONFIRM_AFTER: Duration = Duration::from_millis(1_000);
/// A confirmed DTC is forgotten after this many operation cycles without failing
/// (proposed; ISO 14229-1 leaves ageing to the manufacturer).
pub const AGEING_CYCLES: u8 = 40;

#[derive(Clone, Debug)]
pub(crate) struct Entry {
    pub(crate) info: DtcInfo,
    pub(crate) status: u8,
    /// Since when the test has failed without a pass, this cycle.
    failing_since: Option<Instant>,
    pub(crate) occurrences: u8,
    /// Operation cycles since it last failed.
    pub(crate) ageing: u8,
    /// Cycles in which it failed in a row (pending -> confirmed at 2).
    failed_cycles: u8,
    /// Snapshot records: 0x01 at the first failure since the last clear, 0x02 at the latest.
    pub(crate) snapshots: [Option<Snapshot>; 2],
}

impl Entry {
    fn new(info: DtcInfo) -> Entry {
        Entry {
            info,
            status: status::TNCSLC | status::TNCTOC,
            failing_since: None,
            occurrences: 0,
            ageing: 0,
            failed_cycles: 0,
            snapshots: [None; 2],
        }
    }

    pub(crate) fn result(&mut self, now: Instant, failed: bool, snapshot: Snapshot) {
        use status::*;
        if failed {
            if self.status & TF == 0 {
                self.occurrences = self.occurrences.saturating_add(1);
                self.failing_since = Some(now);
                if self.snapshots[0].is_none() {
                    self.snapshots[0] = Some(snapshot);
                }
                self.snapshots[1] = Some(snapshot);
            }
            if self.status & TFTOC == 0 {
                self.failed_cycles = self.failed_cycles.saturating_add(1);
            }
            self.status |= TF | TFTOC | PDTC | TFSLC;
            self.status &= !(TNCSLC | TNCTOC);
            self.ageing = 0;
            let long = self
                .failing_since
                .is_some_and(|t| now.saturating_since(t) >= CONFIRM_AFTER);
            if long || self.failed_cycles >= 2 {
                self.status |= CDTC;
            }
        } else {
            self.status &= !(TF | TNCSLC | TNCTOC);
            self.failing_since = None;
        }
    }

    /// A new operation cycle begins.
    fn new_cycle(&mut self) {
        use status::*;
        let failed = self.status & TFTOC != 0;
        let completed = self.status & TNCTOC == 0;
        if completed && !failed {
            self.status &= !PDTC;
            self.failed_cycles = 0;
            if self.status & CDTC != 0 {
                self.ageing = self.ageing.saturating_add(1);
                if self.ageing >= AGEING_CYCLES {
                    self.status &= !CDTC;
                }
            }
        }
        self.status &= !TFTOC;
        self.status |= TNCTOC;
        self.failing_since = None;
    }

    fn clear(&mut self) {
        *self = Entry::new(self.info.clone());
    }
}

/// An ECU's fault memory: its DTCs with their status, occurrence and ageing counters and
/// snapshots.
#[derive(Clone, Debug)]
pub struct FaultMemory {
    pub(crate) entries: Vec<Entry>,
    /// Each input's counts at the last test: (counter errors, CRC errors, invalid data).
    last: Vec<[u64; 3]>,
    /// Where each input's four DTCs are in `entries`.
    input_at: Vec<usize>,
    /// Each entry's merged input test of the current step.
    verdicts: Vec<Verdict>,
}

/// The merged result of the tests of one input DTC at one step (several messages of a
/// sender share it).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Verdict {
    Untested,
    NotCompleted,
    Passed,
    Failed,
}

impl Verdict {
    /// This verdict with one more message's test (`None`: not completed) merged in.
    fn and(self, r: Option<bool>) -> Verdict {
        let r = match r {
            Some(true) => Verdict::Failed,
            Some(false) => Verdict::Passed,
            None => Verdict::NotCompleted,
        };
        match (self, r) {
            (Verdict::Untested, r) => r,
            (Verdict::Failed, _) | (_, Verdict::Failed) => Verdict::Failed,
            (Verdict::Passed, Verdict::Passed) => Verdict::Passed,
            _ => Verdict::NotCompleted,
        }
    }
}

fn reject_counts(c: &RxCounters) -> [u64; 3] {
    [
        c.repeated + c.wrong_sequence,
        // SAE J2012's "value of signal protection calculation incorrect": a CRC or a MAC.
        c.wrong_crc + c.unauthentic,
        c.wrong_dlc + c.bad_value,
    ]
}

impl FaultMemory {
    /// The fault memory of an ECU reading `inputs` with its own monitors `own`.
    pub fn new(inputs: &[&'static MessageInfo], own: &[DtcInfo]) -> FaultMemory {
        let mut dtcs = input_dtcs(inputs);
        let input_at = inputs
            .iter()
            .map(|m| {
                let d = Dtc::new('U', peer_code(m.transmitter), ftb::MISSING);
                dtcs.iter().position(|i| i.dtc == d).unwrap_or(0)
            })
            .collect();
        dtcs.extend(own.iter().cloned());
        FaultMemory {
            verdicts: vec![Verdict::Untested; dtcs.len()],
            entries: dtcs.into_iter().map(Entry::new).collect(),
            last: vec![[0; 3]; inputs.len()],
            input_at,
        }
    }

    /// The DTCs this memory supports, with their status.
    pub fn dtcs(&self) -> impl Iterator<Item = (&DtcInfo, u8)> + '_ {
        self.entries.iter().map(|e| (&e.info, e.status))
    }

    /// The status of `dtc`, if supported.
    pub fn status_of(&self, dtc: Dtc) -> Option<u8> {
        self.entries
            .iter()
            .find(|e| e.info.dtc == dtc)
            .map(|e| e.status)
    }

    pub(crate) fn entry(&mut self, dtc: Dtc) -> Option<&mut Entry> {
        self.entries.iter_mut().find(|e| e.info.dtc == dtc)
    }

    /// Test the inputs at `now`: each input's missing-message test fails on a timeout
    /// and passes while it is valid (not completed while it waits to become valid); its
    /// counter, CRC and invalid-data tests fail when such frames came since the last test
    /// and pass when the message is valid without them. Several messages of one sender
    /// share its DTCs: one failing fails them.
    pub(crate) fn test_inputs(&mut self, now: Instant, rx: &dyn ReceiverSet, snapshot: Snapshot) {
        // A sender's DTC fails if any of its messages fails, passes if all pass; merged in
        // `verdicts` (one per entry, kept between steps: no allocation in the ECU's cycle).
        self.verdicts
            .iter_mut()
            .for_each(|v| *v = Verdict::Untested);
        let mut k = 0;
        let (last, input_at, verdicts) = (&mut self.last, &self.input_at, &mut self.verdicts);
        rx.each_ref(&mut |h: &dyn Health| {
            let counts = reject_counts(h.counters());
            let before = last.get(k).copied().unwrap_or([0; 3]);
            if let Some(l) = last.get_mut(k) {
                *l = counts;
            }
            let missing = match h.validity() {
                Validity::Timeout => Some(true),
                Validity::Valid => Some(false),
                Validity::Pending => None,
            };
            let at = input_at.get(k).copied().unwrap_or(0);
            let mut merge = |i: usize, r: Option<bool>| {
                if let Some(v) = verdicts.get_mut(i) {
                    *v = v.and(r);
                }
            };
            merge(at, missing);
            for j in 0..3 {
                let r = if counts[j] > before[j] {
                    Some(true)
                } else if missing == Some(false) {
                    Some(false)
                } else {
                    None
                };
                merge(at + 1 + j, r);
            }
            k += 1;
        });
        for (e, v) in self.entries.iter_mut().zip(&self.verdicts) {
            match v {
                Verdict::Failed => e.result(now, true, snapshot),
                Verdict::Passed => e.result(now, false, snapshot),
                Verdict::Untested | Verdict::NotCompleted => {}
            }
        }
    }

    /// A new operation cycle (the ECU restarted).
    pub fn new_cycle(&mut self) {
        for e in &mut self.entries {
            e.new_cycle();
        }
    }

    /// Clear the DTCs in `group` (0xFFFFFF all, 0xC00000 network, 0x400000 chassis,
    /// 0x000000 powertrain, 0x800000 body, or one DTC); false when the group is none of
    /// these and no DTC of this memory.
    pub fn clear(&mut self, group: u32) -> bool {
        let letter = |d: Dtc| d.0 >> 22;
        let selected = |d: Dtc| match group {
            0xFF_FFFF => true,
            0x00_0000 | 0x40_0000 | 0x80_0000 | 0xC0_0000 => letter(d) == group >> 22,
            g => d.0 == g,
        };
        let known = matches!(
            group,
            0xFF_FFFF | 0x00_0000 | 0x40_0000 | 0x80_0000 | 0xC0_0000
        ) || self.entries.iter().any(|e| e.info.dtc.0 == group);
        if known {
            for e in self.entries.iter_mut().filter(|e| selected(e.info.dtc)) {
                e.clear();
            }
        }
        known
    }
}
