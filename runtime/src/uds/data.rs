//! Data identifiers: the live values an ECU gives a tester (0x22), declared as data.

/// A live value for a tester: a data identifier, its scale and how the application reads it.
pub struct Did<A> {
    /// The identifier.
    pub id: u16,
    /// What it is.
    pub name: &'static str,
    /// Unit of the physical value.
    pub unit: &'static str,
    /// Physical value of one raw step.
    pub scale: f64,
    /// Bytes per value: 1, 2 or 4, big-endian.
    pub bytes: u8,
    /// Two's complement.
    pub signed: bool,
    /// Values in the record: 1..=4 (a value per wheel, per axle, per motor).
    pub count: u8,
    /// The values, physical; NaN where the ECU has none (sent as the largest raw value).
    pub read: fn(&A) -> [f64; 4],
}

impl<A> Did<A> {
    /// The record's length, bytes.
    pub fn len(&self) -> usize {
        usize::from(self.bytes) * usize::from(self.count)
    }

    /// True for a record of no bytes (none is).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The raw range: (smallest, largest, not available).
    pub fn raw_range(&self) -> (i64, i64, i64) {
        let bits = 8 * u32::from(self.bytes);
        if self.signed {
            let max = (1i64 << (bits - 1)) - 1;
            (-max - 1, max - 1, max)
        } else {
            let max = (1i64 << bits) - 1;
            (0, max - 1, max)
        }
    }

    /// Append the record of `app`'s values to `out`.
    pub fn encode(&self, app: &A, out: &mut Vec<u8>) {
        let values = (self.read)(app);
        let (lo, hi, na) = self.raw_range();
        for v in values.iter().take(usize::from(self.count)) {
            let raw = if v.is_nan() {
                na
            } else {
                ((v / self.scale).round() as i64).clamp(lo, hi)
            };
            let b = (raw as u64).to_be_bytes();
            out.extend_from_slice(&b[8 - usize::from(self.bytes)..]);
        }
    }
}

impl<A> core::fmt::Debug for Did<A> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "Did(0x{:04X} {})", self.id, self.name)
    }
}

/// The vehicle identification number every ECU reports (DID 0xF190; proposed: 17
/// characters of ISO 3779's alphabet).
pub const VIN: &str = "LEHB2018PHEV00001";
