//! What the generator knows of a network: its messages and their signals, as
//! read from a DBC file and checked.

/// Tolerance cantools applies to range checks: `|factor| * 1e-6`.
pub(crate) const RANGE_TOLERANCE: f64 = 1e-6;

/// A value table's (raw, text) entries, in DBC order.
pub(crate) type ValueTable = Vec<(i64, String)>;

pub(crate) struct Network {
    pub(crate) file: String,
    /// Module name, from the `DBName` attribute.
    pub(crate) name: String,
    pub(crate) comment: String,
    pub(crate) bitrate: u64,
    pub(crate) default_interface: String,
    pub(crate) nodes: Vec<(String, String)>,
    /// The named value tables (`VAL_TABLE_`): (name, (raw, text) in DBC order).
    pub(crate) tables: Vec<(String, ValueTable)>,
    pub(crate) messages: Vec<Message>,
}

pub(crate) struct Message {
    pub(crate) name: String,
    pub(crate) id: u32,
    pub(crate) extended: bool,
    pub(crate) dlc: u8,
    pub(crate) cycle_ms: u64,
    pub(crate) jitter_us: u64,
    pub(crate) lockstep_only: bool,
    /// `DiagRequest` / `DiagResponse`: `"Request"` or `"Response"` (ISO-TP frames, not cyclic).
    pub(crate) diag: Option<&'static str>,
    pub(crate) transmitter: String,
    pub(crate) comment: String,
    pub(crate) e2e: Option<(u16, u8)>,
    /// `SecOcRole` with `SecOcAuthFor` and `SecOcDataId`.
    pub(crate) secoc: Option<SecOc>,
    pub(crate) signals: Vec<Signal>,
}

/// A message's part in SecOC authentication.
#[derive(Clone, PartialEq, Eq)]
pub(crate) enum SecOc {
    /// The authenticator of the messages with IDs `of` (one, or two sent together) on the
    /// same network.
    Auth { of: Vec<u32>, data_id: u16 },
    /// The freshness synchronisation.
    Sync { data_id: u16 },
}

pub(crate) struct Signal {
    pub(crate) name: String,
    pub(crate) start: u64,
    pub(crate) len: u64,
    pub(crate) big_endian: bool,
    pub(crate) signed: bool,
    pub(crate) factor: f64,
    pub(crate) offset: f64,
    pub(crate) min: f64,
    pub(crate) max: f64,
    pub(crate) unit: String,
    pub(crate) comment: String,
    pub(crate) receivers: Vec<String>,
    pub(crate) values: Vec<(i64, String)>,
    /// The `VAL_TABLE_` whose entries are exactly `values`: the signal takes its shared enum.
    pub(crate) table: Option<String>,
    pub(crate) initial_raw: i64,
    /// CRC or counter of E2E protection: not a field of the typed struct.
    pub(crate) e2e_role: Option<&'static str>,
}

impl Signal {
    pub(crate) fn raw_bounds(&self) -> (i64, i64) {
        if self.signed {
            (-(1i64 << (self.len - 1)), (1i64 << (self.len - 1)) - 1)
        } else if self.len == 64 {
            (0, i64::MAX)
        } else {
            (0, (1i64 << self.len) - 1)
        }
    }
    /// Raw values whose physical value lies in [min, max] with cantools' tolerance.
    pub(crate) fn raw_range(&self) -> (i64, i64) {
        let tol = self.factor.abs() * RANGE_TOLERANCE;
        let a = (self.min - tol - self.offset) / self.factor;
        let b = (self.max + tol - self.offset) / self.factor;
        let (lo, hi) = if a <= b { (a, b) } else { (b, a) };
        (lo.ceil() as i64, hi.floor() as i64)
    }
}
