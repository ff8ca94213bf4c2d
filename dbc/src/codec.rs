//! What the generated code is built on: payloads, errors, the message trait.

use crate::e2e;
use crate::frame::Frame;
use crate::meta::MessageInfo;

/// An encoded payload of `len` bytes (bytes past `len` are zero).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Payload {
    bytes: [u8; 8],
    len: u8,
}

impl Payload {
    /// Wrap bytes; `len` is clamped to 8 and bytes past it are cleared.
    pub fn new(mut bytes: [u8; 8], len: u8) -> Payload {
        let len = len.min(8);
        for b in &mut bytes[usize::from(len)..] {
            *b = 0;
        }
        Payload { bytes, len }
    }

    /// The payload bytes.
    pub fn as_bytes(&self) -> &[u8] {
        &self.bytes[..usize::from(self.len)]
    }

    /// The payload bytes, mutable (for the E2E layer).
    pub fn as_mut_bytes(&mut self) -> &mut [u8] {
        &mut self.bytes[..usize::from(self.len)]
    }
}

/// Why a payload did not decode.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeError {
    /// The frame's length is not the DBC's DLC.
    WrongLength {
        /// Message name.
        message: &'static str,
        /// DLC from the DBC.
        expected: u8,
        /// Length received.
        got: usize,
    },
    /// A raw value whose physical value lies outside the DBC's `[min|max]`.
    OutOfRange {
        /// Message name.
        message: &'static str,
        /// Signal name.
        signal: &'static str,
        /// The raw value received.
        raw: i64,
    },
    /// A raw value the signal's `VAL_` table does not define.
    UnknownValue {
        /// Message name.
        message: &'static str,
        /// Signal name.
        signal: &'static str,
        /// The raw value received.
        raw: i64,
    },
}

impl core::fmt::Display for DecodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            DecodeError::WrongLength {
                message,
                expected,
                got,
            } => {
                write!(f, "{message}: length {got}, the DBC says {expected}")
            }
            DecodeError::OutOfRange {
                message,
                signal,
                raw,
            } => {
                write!(
                    f,
                    "{message}.{signal}: raw value {raw} is outside the DBC range"
                )
            }
            DecodeError::UnknownValue {
                message,
                signal,
                raw,
            } => {
                write!(f, "{message}.{signal}: raw value {raw} has no VAL_ entry")
            }
        }
    }
}

impl std::error::Error for DecodeError {}

/// Why a value did not encode.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EncodeError {
    /// The value is outside the DBC's `[min|max]`.
    OutOfRange {
        /// Message name.
        message: &'static str,
        /// Signal name.
        signal: &'static str,
        /// The value given.
        value: f64,
        /// DBC minimum.
        min: f64,
        /// DBC maximum.
        max: f64,
    },
    /// The value is NaN or infinite.
    NotFinite {
        /// Message name.
        message: &'static str,
        /// Signal name.
        signal: &'static str,
    },
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            EncodeError::OutOfRange {
                message,
                signal,
                value,
                min,
                max,
            } => {
                write!(f, "{message}.{signal}: {value} is outside [{min}, {max}]")
            }
            EncodeError::NotFinite { message, signal } => {
                write!(f, "{message}.{signal}: value is not finite")
            }
        }
    }
}

impl std::error::Error for EncodeError {}

/// Physical to raw, as cantools does it: range check with a tolerance of
/// `|factor| * 1e-6`, then `round((value - offset) / factor)` with ties to even.
#[inline]
pub fn phys_to_raw(
    value: f64,
    factor: f64,
    offset: f64,
    min: f64,
    max: f64,
    message: &'static str,
    signal: &'static str,
) -> Result<i64, EncodeError> {
    if !value.is_finite() {
        return Err(EncodeError::NotFinite { message, signal });
    }
    let tol = factor.abs() * 1e-6;
    if value < min - tol || value > max + tol {
        return Err(EncodeError::OutOfRange {
            message,
            signal,
            value,
            min,
            max,
        });
    }
    Ok(((value - offset) / factor).round_ties_even() as i64)
}

/// A message of one of the networks, generated from its DBC.
pub trait CanMessage: Sized + Copy + Default + core::fmt::Debug {
    /// What the DBC says about this message.
    const INFO: &'static MessageInfo;

    /// Decode a payload. The E2E counter and CRC are not checked here (see [`e2e`]).
    fn decode(data: &[u8]) -> Result<Self, DecodeError>;

    /// Encode to a payload with the E2E counter and CRC left zero.
    fn encode(&self) -> Result<Payload, EncodeError>;

    /// Encode, protect with E2E (when the DBC asks for it) using `counter`,
    /// and build the frame.
    fn to_frame(&self, counter: u8) -> Result<Frame, EncodeError> {
        let mut p = self.encode()?;
        if let Some(cfg) = Self::INFO.e2e {
            e2e::protect(&cfg, p.as_mut_bytes(), counter);
        }
        // The generator guarantees DLC <= 8, so Frame::new cannot fail.
        Ok(Frame::new(Self::INFO.can_id(), p.as_bytes())
            .unwrap_or_else(|| unreachable!("DLC <= 8")))
    }
}
