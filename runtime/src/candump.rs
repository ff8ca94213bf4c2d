//! The `candump -L` log format: `(SECONDS.MICROS) IFACE ID#DATA`.
//!
//! One frame per line, as written by `candump -L` and read by `canplayer`,
//! python-can (`CanutilsLogReader`) and `cantools decode`. Standard IDs are 3
//! hex digits, extended IDs 8; data is upper-case hex, two digits per byte.

use std::fmt::Write as _;
use std::io::{self, Write};

use dbc::{ExtendedId, Frame, Id, StandardId};

use crate::time::Instant;

/// One line of a log.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LogLine {
    /// Seconds and microseconds as written.
    pub time_us: u64,
    /// Interface name.
    pub iface: String,
    /// The frame.
    pub frame: Frame,
}

/// Why a line did not parse.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ParseError {
    /// 1-based line number (0 when parsing a single line).
    pub line: usize,
    /// What is wrong.
    pub reason: &'static str,
}

impl core::fmt::Display for ParseError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(f, "line {}: {}", self.line, self.reason)
    }
}

impl std::error::Error for ParseError {}

/// Where virtual time 0 sits on the calendar in a recorded log: 2018-01-01T00:00:00Z
/// (the paper's year), µs since the Unix epoch. A log of virtual time then reads as
/// one day's recording to the tools that convert it (`log2asc` starts a new header at
/// every jump back to 1970), and a real-time log (candump's wall clock) is never
/// mistaken for it.
pub const VIRTUAL_EPOCH_US: u64 = 1_514_764_800_000_000;

/// Format one frame as a `candump -L` line (without newline).
pub fn format_line(time_us: u64, iface: &str, frame: &Frame) -> String {
    let mut s = String::with_capacity(48);
    let _ = write!(
        s,
        "({}.{:06}) {iface} {frame:?}",
        time_us / 1_000_000,
        time_us % 1_000_000
    );
    s
}

/// Parse one `candump -L` line.
pub fn parse_line(line: &str) -> Result<LogLine, ParseError> {
    let err = |reason| ParseError { line: 0, reason };
    let line = line.trim();
    let rest = line
        .strip_prefix('(')
        .ok_or(err("no '(' before the timestamp"))?;
    let (ts, rest) = rest
        .split_once(')')
        .ok_or(err("no ')' after the timestamp"))?;
    let (secs, micros) = ts
        .split_once('.')
        .ok_or(err("timestamp is not SECONDS.MICROS"))?;
    let secs: u64 = secs.parse().map_err(|_| err("bad seconds"))?;
    if micros.len() != 6 {
        return Err(err("timestamp needs 6 digits of microseconds"));
    }
    let micros: u64 = micros.parse().map_err(|_| err("bad microseconds"))?;
    let mut parts = rest.split_whitespace();
    let iface = parts.next().ok_or(err("no interface"))?.to_string();
    let body = parts.next().ok_or(err("no frame"))?;
    let (id, data) = body.split_once('#').ok_or(err("no '#' in the frame"))?;
    let raw = u32::from_str_radix(id, 16).map_err(|_| err("bad ID"))?;
    let id: Id = match id.len() {
        3 => Id::Standard(StandardId::new(raw as u16).ok_or(err("standard ID above 0x7FF"))?),
        8 => Id::Extended(ExtendedId::new(raw).ok_or(err("extended ID above 0x1FFFFFFF"))?),
        _ => return Err(err("ID must have 3 or 8 hex digits")),
    };
    if data.starts_with('R') {
        return Err(err("remote frames are not supported"));
    }
    if data.len() % 2 != 0 || data.len() > 16 {
        return Err(err("data must be 0..8 bytes of two hex digits"));
    }
    let mut bytes = [0u8; 8];
    for (i, b) in bytes.iter_mut().enumerate().take(data.len() / 2) {
        *b = u8::from_str_radix(&data[2 * i..2 * i + 2], 16).map_err(|_| err("bad data byte"))?;
    }
    let frame = Frame::new(id, &bytes[..data.len() / 2]).ok_or(err("more than 8 bytes"))?;
    Ok(LogLine {
        time_us: secs * 1_000_000 + micros,
        iface,
        frame,
    })
}

/// Parse a whole log; blank lines are skipped.
pub fn parse(text: &str) -> Result<Vec<LogLine>, ParseError> {
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| parse_line(l).map_err(|e| ParseError { line: i + 1, ..e }))
        .collect()
}

/// Writes frames to a `candump -L` log.
#[derive(Debug)]
pub struct Recorder<W: Write> {
    out: W,
    /// Added to every timestamp (e.g. the wall-clock time of the run's start).
    epoch_us: u64,
    frames: u64,
}

impl<W: Write> Recorder<W> {
    /// Timestamps are `epoch_us + now`.
    pub fn new(out: W, epoch_us: u64) -> Recorder<W> {
        Recorder {
            out,
            epoch_us,
            frames: 0,
        }
    }

    /// Write one frame.
    pub fn record(&mut self, now: Instant, iface: &str, frame: &Frame) -> io::Result<()> {
        self.frames += 1;
        writeln!(
            self.out,
            "{}",
            format_line(self.epoch_us + now.as_micros(), iface, frame)
        )
    }

    /// Frames written.
    pub fn frames(&self) -> u64 {
        self.frames
    }

    /// Flush and return the writer.
    pub fn into_inner(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roundtrip() {
        let f = Frame::new(StandardId::new(0x80).expect("id"), &[1, 2, 0xAB]).expect("frame");
        let line = format_line(1_436_509_052_249_713, "vcan0", &f);
        assert_eq!(line, "(1436509052.249713) vcan0 080#0102AB");
        let back = parse_line(&line).expect("parses");
        assert_eq!(back.frame, f);
        assert_eq!(back.iface, "vcan0");
        assert_eq!(back.time_us, 1_436_509_052_249_713);
        let e = Frame::new(ExtendedId::new(0x1234_5678).expect("id"), &[]).expect("frame");
        let line = format_line(5, "vcan1", &e);
        assert_eq!(line, "(0.000005) vcan1 12345678#");
        assert_eq!(parse_line(&line).expect("parses").frame, e);
    }

    #[test]
    fn bad_lines_are_errors() {
        for l in [
            "",
            "(1.5) vcan0 080#00",
            "(1.000000) vcan0 80#00",
            "(1.000000) vcan0 080#0",
            "(1.000000) vcan0 800#00",
            "(1.000000) vcan0 080#001122334455667788",
            "(1.000000) vcan0 080#R",
            "(x.000000) vcan0 080#00",
        ] {
            assert!(parse_line(l).is_err(), "{l:?}");
        }
        let e = parse("(1.000000) vcan0 080#00\n\nbad\n").unwrap_err();
        assert_eq!(e.line, 3);
    }
}

/// A log kept in memory and shared: hand a clone to [`MemoryBus::record_to`](crate::MemoryBus::record_to)
/// and read it afterwards.
#[derive(Clone, Debug, Default)]
pub struct MemoryLog(std::sync::Arc<std::sync::Mutex<Vec<u8>>>);

impl MemoryLog {
    /// An empty log.
    pub fn new() -> MemoryLog {
        MemoryLog::default()
    }

    /// Everything written so far, as text.
    pub fn text(&self) -> String {
        self.0
            .lock()
            .map(|b| String::from_utf8_lossy(&b).into_owned())
            .unwrap_or_default()
    }

    /// Take everything written so far.
    pub fn take(&self) -> Vec<u8> {
        self.0
            .lock()
            .map(|mut b| std::mem::take(&mut *b))
            .unwrap_or_default()
    }
}

impl Write for MemoryLog {
    fn write(&mut self, b: &[u8]) -> io::Result<usize> {
        self.0
            .lock()
            .map_err(|_| io::Error::other("the log's lock is poisoned"))?
            .extend_from_slice(b);
        Ok(b.len())
    }
    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}
