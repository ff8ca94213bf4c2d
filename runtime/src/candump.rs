//! The `candump -L` log format: `(SECONDS.MICROS) IFACE ID#DATA`.
//!
//! One frame per line, as written by `candump -L` and read by `canplayer`,
//! python-can (`CanutilsLogReader`) and `cantools decode`. Standard IDs are 3
//! hex digits, extended IDs 8; data is upper-case hex, two digits per byte.

use std::io::{self, Write};

use dbc::{ExtendedId, Frame, Id, Network, StandardId};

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
    let mut b = Vec::with_capacity(48);
    format_into(&mut b, time_us, iface, frame);
    b.pop();
    // Only ASCII digits, hex and the interface name (a &str) were written.
    String::from_utf8(b).unwrap_or_default()
}

const HEX: &[u8; 16] = b"0123456789ABCDEF";

/// Append one `candump -L` line, with its newline, to `out`: the same text as
/// [`format_line`], written without the formatting machinery (this runs once per frame
/// of a recorded run).
pub fn format_into(out: &mut Vec<u8>, time_us: u64, iface: &str, frame: &Frame) {
    out.push(b'(');
    let secs = time_us / 1_000_000;
    let mut digits = [0u8; 20];
    let mut n = 0;
    let mut v = secs;
    loop {
        digits[n] = b'0' + (v % 10) as u8;
        n += 1;
        v /= 10;
        if v == 0 {
            break;
        }
    }
    out.extend(digits[..n].iter().rev());
    out.push(b'.');
    let mut micros = (time_us % 1_000_000) as u32;
    let mut m = [0u8; 6];
    for d in m.iter_mut().rev() {
        *d = b'0' + (micros % 10) as u8;
        micros /= 10;
    }
    out.extend_from_slice(&m);
    out.extend_from_slice(b") ");
    out.extend_from_slice(iface.as_bytes());
    out.push(b' ');
    let (raw, width) = if frame.is_extended() {
        (frame.raw_id(), 8)
    } else {
        (frame.raw_id(), 3)
    };
    for k in (0..width).rev() {
        out.push(HEX[((raw >> (4 * k)) & 0xF) as usize]);
    }
    out.push(b'#');
    for &byte in frame.data() {
        out.push(HEX[usize::from(byte >> 4)]);
        out.push(HEX[usize::from(byte & 0xF)]);
    }
    out.push(b'\n');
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

/// Where a bus puts the frames it carries (see [`MemoryBus::record_with`](crate::MemoryBus::record_with)).
pub trait FrameSink {
    /// One frame, sent at `now` on `network`.
    fn record(&mut self, now: Instant, network: Network, frame: &Frame) -> io::Result<()>;
    /// No more frames: write out what is held.
    fn finish(&mut self) -> io::Result<()>;
}

/// A frame as a bus carried it: when, where and what (a few dozen bytes; formatting
/// waits).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Record {
    /// Bus time.
    pub at: Instant,
    /// Network.
    pub network: Network,
    /// The frame.
    pub frame: Frame,
}

/// Frames kept as [`Record`]s and handed over in batches of `batch` to `deliver`
/// (e.g. a channel to a thread that writes them out), so that the bus's loop neither
/// formats text nor holds the whole log.
pub struct Batcher<F: FnMut(Vec<Record>) -> io::Result<()>> {
    batch: Vec<Record>,
    size: usize,
    deliver: F,
}

impl<F: FnMut(Vec<Record>) -> io::Result<()>> core::fmt::Debug for Batcher<F> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Batcher")
            .field("held", &self.batch.len())
            .field("size", &self.size)
            .finish()
    }
}

impl<F: FnMut(Vec<Record>) -> io::Result<()>> Batcher<F> {
    /// Hand over every `size` frames (at least 1).
    pub fn new(size: usize, deliver: F) -> Batcher<F> {
        let size = size.max(1);
        Batcher {
            batch: Vec::with_capacity(size),
            size,
            deliver,
        }
    }
}

/// A batcher dropped before [`FrameSink::finish`] (a run that failed) still hands over
/// what it holds: the log of a failed run is the one most worth reading.
impl<F: FnMut(Vec<Record>) -> io::Result<()>> Drop for Batcher<F> {
    fn drop(&mut self) {
        let _ = self.finish();
    }
}

impl<F: FnMut(Vec<Record>) -> io::Result<()>> FrameSink for Batcher<F> {
    fn record(&mut self, now: Instant, network: Network, frame: &Frame) -> io::Result<()> {
        self.batch.push(Record {
            at: now,
            network,
            frame: *frame,
        });
        if self.batch.len() >= self.size {
            let full = std::mem::replace(&mut self.batch, Vec::with_capacity(self.size));
            (self.deliver)(full)?;
        }
        Ok(())
    }
    fn finish(&mut self) -> io::Result<()> {
        if !self.batch.is_empty() {
            (self.deliver)(std::mem::take(&mut self.batch))?;
        }
        Ok(())
    }
}

/// Writes frames to a `candump -L` log, interfaces named as the DBCs' defaults.
#[derive(Debug)]
pub struct Recorder<W: Write> {
    out: W,
    /// Added to every timestamp (e.g. the wall-clock time of the run's start).
    epoch_us: u64,
    frames: u64,
    line: Vec<u8>,
}

impl<W: Write> Recorder<W> {
    /// Timestamps are `epoch_us + now`.
    pub fn new(out: W, epoch_us: u64) -> Recorder<W> {
        Recorder {
            out,
            epoch_us,
            frames: 0,
            line: Vec::with_capacity(48),
        }
    }

    /// Write one frame.
    pub fn record(&mut self, now: Instant, iface: &str, frame: &Frame) -> io::Result<()> {
        self.frames += 1;
        self.line.clear();
        format_into(
            &mut self.line,
            self.epoch_us + now.as_micros(),
            iface,
            frame,
        );
        self.out.write_all(&self.line)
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

impl<W: Write> FrameSink for Recorder<W> {
    fn record(&mut self, now: Instant, network: Network, frame: &Frame) -> io::Result<()> {
        Recorder::record(self, now, network.info().default_interface, frame)
    }
    fn finish(&mut self) -> io::Result<()> {
        self.out.flush()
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
    fn the_fast_formatter_writes_what_the_formatting_machinery_does() {
        let mut b = Vec::new();
        for (t, id, data) in [
            (0u64, Id::Standard(StandardId::new(0).expect("id")), &[][..]),
            (
                1_514_764_800_000_001,
                Id::Standard(StandardId::new(0x7FF).expect("id")),
                &[0, 0x0F, 0xF0, 0xFF, 0x5A, 0xA5, 1, 0x80][..],
            ),
            (
                999_999,
                Id::Extended(ExtendedId::new(0x1FFF_FFFF).expect("id")),
                &[0xAB][..],
            ),
            (
                u64::MAX,
                Id::Extended(ExtendedId::new(0x0000_0001).expect("id")),
                &[9, 8, 7][..],
            ),
        ] {
            let f = Frame::new(id, data).expect("frame");
            let slow = format!("({}.{:06}) vcan1 {f:?}\n", t / 1_000_000, t % 1_000_000);
            b.clear();
            format_into(&mut b, t, "vcan1", &f);
            assert_eq!(String::from_utf8_lossy(&b), slow);
        }
    }

    #[test]
    fn a_batcher_hands_over_full_batches_and_the_rest_at_the_end() {
        let f = Frame::new(StandardId::new(0x80).expect("id"), &[1]).expect("frame");
        let mut got: Vec<usize> = Vec::new();
        {
            let mut b = Batcher::new(3, |v: Vec<Record>| {
                got.push(v.len());
                Ok(())
            });
            for k in 0..7 {
                b.record(Instant::from_micros(k), Network::Vehicle, &f)
                    .expect("ok");
            }
            b.finish().expect("ok");
        }
        assert_eq!(got, [3, 3, 1]);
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
