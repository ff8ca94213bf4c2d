//! Fixed-point decimals written as `format!("{v:.N}")` writes them, without the formatting
//! machinery: the CSV's and the SVGs' numbers are most of their writing time otherwise.

/// `v` with `digits` (≤ 9) decimals into `buf`, as `format!("{v:.digits$}")` writes it
/// (the exact binary value rounded half to even, a sign for a negative value that rounds
/// to zero): the mantissa times 10^digits in 128-bit integers, shifted by the exponent with
/// the bits it drops rounded. Returns where the text starts in `buf`; none for values past
/// 2^64 / 10^digits and non-finite ones (the caller writes those with `format!`).
fn digits_into(buf: &mut [u8; 32], v: f64, digits: u32) -> Option<usize> {
    debug_assert!(digits <= 9);
    let bits = v.to_bits();
    let negative = bits >> 63 == 1;
    let exp_bits = ((bits >> 52) & 0x7ff) as i32;
    let frac = bits & ((1u64 << 52) - 1);
    let scale = 10u64.pow(digits);
    if exp_bits == 0x7ff || v.abs() >= (u64::MAX / scale) as f64 / 2.0 {
        return None;
    }
    // v = m 2^e exactly.
    let (m, e) = if exp_bits == 0 {
        (frac, -1074)
    } else {
        (frac | 1 << 52, exp_bits - 1075)
    };
    let n = u128::from(m) * u128::from(scale);
    let q: u128 = if e >= 0 {
        n << e
    } else {
        let shift = (-e) as u32;
        if shift >= 128 {
            0
        } else {
            let q = n >> shift;
            let rest = n - (q << shift);
            let half = 1u128 << (shift - 1);
            if rest > half || rest == half && q & 1 == 1 {
                q + 1
            } else {
                q
            }
        }
    };
    // The digits from the last, the point `digits` from the end, at least one before it.
    let mut q = q as u64;
    let mut at = buf.len();
    let mut written = 0;
    while q > 0 || written <= digits {
        if written == digits && digits > 0 {
            at -= 1;
            buf[at] = b'.';
        }
        at -= 1;
        buf[at] = b'0' + (q % 10) as u8;
        q /= 10;
        written += 1;
    }
    if negative {
        at -= 1;
        buf[at] = b'-';
    }
    Some(at)
}

/// `v` with `digits` decimals appended to `out`, as `format!` writes it.
pub(crate) fn push(out: &mut Vec<u8>, v: f64, digits: u32) {
    use std::io::Write as _;
    let mut buf = [0u8; 32];
    match digits_into(&mut buf, v, digits) {
        Some(at) => out.extend_from_slice(&buf[at..]),
        None => {
            let _ = write!(out, "{v:.prec$}", prec = digits as usize);
        }
    }
}

/// [`push`] onto a `String`.
pub(crate) fn push_str(out: &mut String, v: f64, digits: u32) {
    use std::fmt::Write as _;
    let mut buf = [0u8; 32];
    match digits_into(&mut buf, v, digits).and_then(|at| core::str::from_utf8(&buf[at..]).ok()) {
        Some(text) => out.push_str(text),
        None => {
            let _ = write!(out, "{v:.prec$}", prec = digits as usize);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{push, push_str};

    fn check(v: f64, digits: u32) {
        let want = format!("{v:.prec$}", prec = digits as usize);
        let mut s = Vec::new();
        push(&mut s, v, digits);
        assert_eq!(String::from_utf8(s).unwrap(), want, "{v:e} to {digits}");
        let mut s = String::from("x");
        push_str(&mut s, v, digits);
        assert_eq!(s[1..], want, "{v:e} to {digits}");
    }

    #[test]
    fn fixed_decimals_are_what_format_writes() {
        // Ties (exact binary halves round to even), signs of zero, subnormals, the
        // fallback's edges, non-finite values.
        for v in [
            0.0,
            -0.0,
            0.5,
            1.5,
            2.5,
            0.25,
            0.125,
            0.35,
            -1e-9,
            1e-9,
            5e-7,
            1.5e-6,
            2.5e-6,
            0.000_000_5,
            123_456.789_012_345,
            -98_765.432_1,
            5e-324,
            -5e-324,
            1e12,
            1.8e13,
            1.9e13,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN_POSITIVE,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            9.999_999_5,
            0.999_999_5,
            1.0 / 3.0,
        ] {
            for digits in [0, 1, 2, 6, 9] {
                check(v, digits);
            }
        }
        // Every power of two a value of a run can have, and random values of every scale
        // (a fixed xorshift: the same values every run).
        for e in -1074..1024 {
            check(2f64.powi(e), 6);
            check(-(2f64.powi(e)) * 1.5, 1);
        }
        let mut x: u64 = 0x2545_f491_4f6c_dd1d;
        for _ in 0..50_000 {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            let v = f64::from_bits(x);
            let scaled = (x >> 11) as f64 / (1u64 << 53) as f64 * 10f64.powi((x % 24) as i32 - 12);
            for v in [v, scaled, -scaled] {
                check(v, 6);
                check(v, 1);
            }
        }
        // Decimal ties of the CSV's precision that are exact in binary: k + 0.5 at 1 decimal
        // is 10k+5 halves, exact up to 2^52.
        for k in 0..10_000u32 {
            check(f64::from(k) / 20.0, 1);
            check(f64::from(k) / 2_000_000.0 * 1.0, 6);
        }
    }
}
