//! AUTOSAR E2E Profile 11 (data ID mode BOTH, offset 0).
//!
//! Layout, as the DBCs declare it with signals `CRC` (0|8) and `Counter` (8|4):
//! byte 0 is the CRC, the low nibble of byte 1 the alive counter 0..=14.
//! The CRC is CRC-8 SAE J1850 (polynomial 0x1D) with start value 0x00 and no
//! final XOR, over the data ID (low byte, then high byte) followed by bytes
//! 1..len of the payload. This is the Profile 11 CRC; it matches the PyPI
//! `autosar-e2e` package byte for byte (see `tests/e2e_crosscheck.py`).
//!
//! [`crc8_sae_j1850`] is the plain CRC-8 SAE J1850 (start 0xFF, final XOR 0xFF),
//! whose check value for `"123456789"` is 0x4B; Profile 11 runs the same table
//! with a different start and final XOR.

/// Largest counter value of Profile 11; the counter wraps from 14 to 0.
pub const COUNTER_MAX: u8 = 14;

/// Per-message E2E parameters from the DBC (`E2E_DataID`, `E2E_MaxDeltaCounter`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct E2eConfig {
    /// Data ID, unique across all networks.
    pub data_id: u16,
    /// Largest counter jump still accepted as "some frames lost".
    pub max_delta_counter: u8,
}

const fn make_table() -> [u8; 256] {
    let mut t = [0u8; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = i as u8;
        let mut k = 0;
        while k < 8 {
            c = if c & 0x80 != 0 {
                (c << 1) ^ 0x1D
            } else {
                c << 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

static TABLE: [u8; 256] = make_table();

#[inline]
fn crc8_update(mut crc: u8, data: &[u8]) -> u8 {
    for &b in data {
        crc = TABLE[usize::from(crc ^ b)];
    }
    crc
}

/// CRC-8 SAE J1850: poly 0x1D, init 0xFF, final XOR 0xFF. Check value 0x4B.
pub fn crc8_sae_j1850(data: &[u8]) -> u8 {
    crc8_update(0xFF, data) ^ 0xFF
}

/// The Profile 11 CRC of a payload (byte 0, the CRC itself, is skipped).
#[inline]
pub fn crc_p11(data_id: u16, payload: &[u8]) -> u8 {
    let [lo, hi] = data_id.to_le_bytes();
    let crc = crc8_update(0x00, &[lo, hi]);
    crc8_update(crc, payload.get(1..).unwrap_or(&[]))
}

/// Write `counter` (taken modulo 15) and the CRC into a payload of at least 2 bytes.
#[inline]
pub fn protect(cfg: &E2eConfig, payload: &mut [u8], counter: u8) {
    if payload.len() < 2 {
        return;
    }
    payload[1] = (payload[1] & 0xF0) | (counter % (COUNTER_MAX + 1));
    payload[0] = crc_p11(cfg.data_id, payload);
}

/// The next counter value after `c`.
#[inline]
pub fn next_counter(c: u8) -> u8 {
    if c >= COUNTER_MAX {
        0
    } else {
        c + 1
    }
}

/// The alive counter of a payload.
#[inline]
pub fn counter_of(payload: &[u8]) -> Option<u8> {
    payload.get(1).map(|b| b & 0x0F)
}

/// Sender side: holds the counter, which starts at 0 and advances once per frame.
#[derive(Clone, Copy, Debug, Default)]
pub struct Protector {
    counter: u8,
}

impl Protector {
    /// Protect the next frame and advance the counter.
    pub fn protect(&mut self, cfg: &E2eConfig, payload: &mut [u8]) {
        protect(cfg, payload, self.counter);
        self.counter = next_counter(self.counter);
    }

    /// The counter the next frame will carry.
    pub fn counter(&self) -> u8 {
        self.counter
    }

    /// Take the next counter value and advance.
    pub fn take(&mut self) -> u8 {
        let c = self.counter;
        self.counter = next_counter(c);
        c
    }
}

/// The receiver's classification of one frame, as Profile 11's check status.
///
/// `Initial` is this project's addition (Profile 1 has it, Profile 11 leaves
/// start-up to the E2E state machine): the first frame with a good CRC after
/// start or after [`Checker::reset`], whose counter cannot be judged yet.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum E2eStatus {
    /// CRC good, counter advanced by exactly one.
    Ok,
    /// First good frame; counter accepted as the reference.
    Initial,
    /// CRC good, counter advanced by 2..=max_delta_counter: frames were lost.
    OkSomeLost,
    /// CRC good, counter unchanged: the same frame again (replay or frozen sender).
    Repeated,
    /// CRC good, counter jumped by more than max_delta_counter (or holds the invalid value 15).
    WrongSequence,
    /// CRC wrong (or payload too short to carry one).
    WrongCrc,
}

impl E2eStatus {
    /// Statuses whose data may be used.
    pub fn is_usable(self) -> bool {
        matches!(
            self,
            E2eStatus::Ok | E2eStatus::Initial | E2eStatus::OkSomeLost
        )
    }
}

/// Receiver side: the Profile 11 check with its state (the last counter).
#[derive(Clone, Copy, Debug, Default)]
pub struct Checker {
    last: Option<u8>,
}

impl Checker {
    /// Classify one received payload and update the state.
    ///
    /// As in Profile 11, the reference counter follows every frame whose CRC
    /// is good, whatever its sequence; a frame with a bad CRC changes nothing.
    #[inline]
    pub fn check(&mut self, cfg: &E2eConfig, payload: &[u8]) -> E2eStatus {
        if payload.len() < 2 || crc_p11(cfg.data_id, payload) != payload[0] {
            return E2eStatus::WrongCrc;
        }
        let c = payload[1] & 0x0F;
        if c > COUNTER_MAX {
            return E2eStatus::WrongSequence;
        }
        let status = match self.last {
            None => E2eStatus::Initial,
            Some(last) => {
                let delta = (c + COUNTER_MAX + 1 - last) % (COUNTER_MAX + 1);
                if delta == 0 {
                    E2eStatus::Repeated
                } else if delta == 1 {
                    E2eStatus::Ok
                } else if delta <= cfg.max_delta_counter {
                    E2eStatus::OkSomeLost
                } else {
                    E2eStatus::WrongSequence
                }
            }
        };
        self.last = Some(c);
        status
    }

    /// The reference counter: the last good frame's, `None` before the first.
    pub fn last_counter(&self) -> Option<u8> {
        self.last
    }

    /// Forget the reference counter (after a timeout): the next good frame is `Initial`.
    pub fn reset(&mut self) {
        self.last = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_checker_keeps_the_last_good_frames_counter() {
        let cfg = E2eConfig {
            data_id: 0x123,
            max_delta_counter: 2,
        };
        let frame = |c: u8| {
            let mut p = [0u8; 4];
            protect(&cfg, &mut p, c);
            p
        };
        let mut ch = Checker::default();
        assert_eq!(ch.last_counter(), None);
        ch.check(&cfg, &frame(7));
        assert_eq!(ch.last_counter(), Some(7));
        ch.check(&cfg, &frame(9));
        assert_eq!(ch.last_counter(), Some(9));
        let mut bad = frame(10);
        bad[0] ^= 1;
        ch.check(&cfg, &bad);
        assert_eq!(ch.last_counter(), Some(9), "a bad CRC changes nothing");
        ch.reset();
        assert_eq!(ch.last_counter(), None);
    }

    #[test]
    fn crc8_check_value() {
        assert_eq!(crc8_sae_j1850(b"123456789"), 0x4B);
    }

    /// Vector from the PyPI autosar-e2e package: e2e_p11_protect(data_id=0x123, length=8)
    /// on `00 00 11 22 33 44 55 66` without counter increment gives CRC 0xDD.
    #[test]
    fn p11_crc_matches_autosar_e2e_vector() {
        let mut p = [0x00, 0x00, 0x11, 0x22, 0x33, 0x44, 0x55, 0x66];
        protect(
            &E2eConfig {
                data_id: 0x123,
                max_delta_counter: 1,
            },
            &mut p,
            0,
        );
        assert_eq!(p[0], 0xDD);
    }

    #[test]
    fn counter_wraps_after_14() {
        let mut c = 13;
        c = next_counter(c);
        assert_eq!(c, 14);
        assert_eq!(next_counter(c), 0);
    }

    #[test]
    fn classification() {
        let cfg = E2eConfig {
            data_id: 7,
            max_delta_counter: 2,
        };
        let mut chk = Checker::default();
        let frame = |c: u8| {
            let mut p = [0u8, 0, 1, 2];
            protect(&cfg, &mut p, c);
            p
        };
        assert_eq!(chk.check(&cfg, &frame(5)), E2eStatus::Initial);
        assert_eq!(chk.check(&cfg, &frame(6)), E2eStatus::Ok);
        assert_eq!(chk.check(&cfg, &frame(6)), E2eStatus::Repeated);
        assert_eq!(chk.check(&cfg, &frame(8)), E2eStatus::OkSomeLost);
        assert_eq!(chk.check(&cfg, &frame(12)), E2eStatus::WrongSequence);
        assert_eq!(chk.check(&cfg, &frame(13)), E2eStatus::Ok);
        assert_eq!(chk.check(&cfg, &frame(14)), E2eStatus::Ok);
        assert_eq!(
            chk.check(&cfg, &frame(0)),
            E2eStatus::Ok,
            "14 -> 0 is a step of one"
        );
        let mut bad = frame(1);
        bad[3] ^= 0x10;
        assert_eq!(chk.check(&cfg, &bad), E2eStatus::WrongCrc);
        assert_eq!(
            chk.check(&cfg, &frame(1)),
            E2eStatus::Ok,
            "a bad CRC leaves the state alone"
        );
        assert_eq!(chk.check(&cfg, &[0u8]), E2eStatus::WrongCrc);
    }

    const CFG: E2eConfig = E2eConfig {
        data_id: 0x2A,
        max_delta_counter: 2,
    };

    #[test]
    fn the_shortest_protected_payload_is_two_bytes_and_shorter_ones_are_never_good() {
        let mut p = [0u8, 0xA0];
        protect(&CFG, &mut p, 3);
        assert_eq!(
            p[1], 0xA3,
            "the counter in the low nibble, the high nibble kept"
        );
        assert_eq!(p[0], crc_p11(CFG.data_id, &p));
        assert_ne!(p[0], 0, "this payload's CRC is not the zero it started as");
        assert_eq!(Checker::default().check(&CFG, &p), E2eStatus::Initial);
        // Shorter payloads carry no CRC: protect leaves them alone, check calls them bad,
        // even a byte that equals the CRC of the data ID alone.
        let mut one = [0x55u8];
        protect(&CFG, &mut one, 3);
        assert_eq!(one, [0x55]);
        let mut none: [u8; 0] = [];
        protect(&CFG, &mut none, 3);
        let id_only = [crc_p11(CFG.data_id, &[0])];
        let mut chk = Checker::default();
        assert_eq!(chk.check(&CFG, &id_only), E2eStatus::WrongCrc);
        assert_eq!(chk.check(&CFG, &[]), E2eStatus::WrongCrc);
    }

    #[test]
    fn a_protector_counts_0_to_14_wraps_and_protects_every_frame() {
        let mut tx = Protector::default();
        let mut rx = Checker::default();
        for k in 0..32u8 {
            assert_eq!(tx.counter(), k % 15, "frame {k}");
            let mut p = [0u8, 0, k, 0x5A];
            tx.protect(&CFG, &mut p);
            assert_eq!(counter_of(&p), Some(k % 15));
            assert_eq!(p[0], crc_p11(CFG.data_id, &p));
            let want = if k == 0 {
                E2eStatus::Initial
            } else {
                E2eStatus::Ok
            };
            assert_eq!(rx.check(&CFG, &p), want, "frame {k}");
        }
        let mut t = Protector::default();
        let taken: Vec<u8> = (0..16).map(|_| t.take()).collect();
        assert_eq!(taken, [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 0]);
        assert_eq!(t.counter(), 1);
    }

    #[test]
    fn only_ok_initial_and_some_lost_are_usable() {
        use E2eStatus::*;
        for (s, usable) in [
            (Ok, true),
            (Initial, true),
            (OkSomeLost, true),
            (Repeated, false),
            (WrongSequence, false),
            (WrongCrc, false),
        ] {
            assert_eq!(s.is_usable(), usable, "{s:?}");
        }
    }

    #[test]
    fn reset_forgets_the_reference_counter() {
        let frame = |c: u8| {
            let mut p = [0u8, 0, 1, 2];
            protect(&CFG, &mut p, c);
            p
        };
        let mut chk = Checker::default();
        assert_eq!(chk.check(&CFG, &frame(5)), E2eStatus::Initial);
        assert_eq!(
            chk.check(&CFG, &frame(9)),
            E2eStatus::WrongSequence,
            "a jump of 4 > 2"
        );
        chk.reset();
        assert_eq!(
            chk.check(&CFG, &frame(2)),
            E2eStatus::Initial,
            "any counter after a reset"
        );
        assert_eq!(chk.check(&CFG, &frame(3)), E2eStatus::Ok);
    }

    #[test]
    fn the_counter_nibble_15_is_a_wrong_sequence_even_with_a_good_crc() {
        let mut p = [0u8, 0x0F, 1, 2];
        p[0] = crc_p11(CFG.data_id, &p);
        assert_eq!(Checker::default().check(&CFG, &p), E2eStatus::WrongSequence);
    }
}
