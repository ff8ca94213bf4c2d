//! `plant run`'s spill files: the plant's and the ECUs' samples written as the run goes
//! and read back for the summary, `timeseries.csv` and the figures, so that a long run's
//! memory does not grow with its length.

use std::io::Write as _;
use std::os::unix::fs::FileExt as _;
use std::sync::Mutex;

use plant::world::WorldSample;
use rig::scenario::samples::{self, ECU_RECORD_BYTES, RECORD_BYTES};
use rig::scenario::EcuSample;

/// Records read from a file at a time.
const PER_READ: usize = 512;

/// Fixed-size records in a file with no name: written in order, then read back from
/// any thread, as often as wanted.
#[derive(Debug)]
struct Records<const N: usize> {
    file: std::fs::File,
    writer: Option<std::io::BufWriter<std::fs::File>>,
    len: u64,
}

impl<const N: usize> Records<N> {
    /// An empty file in `dir`: made, opened and removed at once, so nothing is left
    /// behind however the process ends.
    fn create(dir: &std::path::Path, name: &str) -> std::io::Result<Self> {
        let path = dir.join(format!(".ehb-{name}-{}", std::process::id()));
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&path)?;
        std::fs::remove_file(&path)?;
        let writer = std::io::BufWriter::with_capacity(1 << 16, file.try_clone()?);
        Ok(Records {
            file,
            writer: Some(writer),
            len: 0,
        })
    }

    fn push(&mut self, r: &[u8; N]) -> std::io::Result<()> {
        let Some(w) = &mut self.writer else {
            return Ok(());
        };
        match w.write_all(r) {
            Ok(()) => {
                self.len += 1;
                Ok(())
            }
            Err(e) => {
                self.writer = None;
                Err(e)
            }
        }
    }

    fn seal(&mut self) -> std::io::Result<()> {
        self.writer.take().map_or(Ok(()), |mut w| w.flush())
    }

    /// Records `from..` into `buf` (as many as fit), their count.
    fn read(&self, from: u64, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = (self.len - from).min((buf.len() / N) as u64) as usize;
        self.file
            .read_exact_at(&mut buf[..n * N], from * N as u64)
            .map(|()| n)
    }
}

/// The plant's and the ECUs' samples of a run, spilled (see the module).
#[derive(Debug)]
pub struct TraceFile {
    plant: Records<RECORD_BYTES>,
    ecu: Records<ECU_RECORD_BYTES>,
    /// The first error reading or writing (a pass that meets one stops there).
    error: Mutex<Option<String>>,
}

impl TraceFile {
    /// Empty spill files in `dir`.
    pub fn create(dir: &std::path::Path) -> std::io::Result<TraceFile> {
        Ok(TraceFile {
            plant: Records::create(dir, "trace")?,
            ecu: Records::create(dir, "ecu")?,
            error: Mutex::new(None),
        })
    }

    fn fail(&self, what: &str, e: impl core::fmt::Display) {
        if let Ok(mut slot) = self.error.lock() {
            slot.get_or_insert(format!("cannot {what}: {e}"));
        }
    }
}

impl rig::scenario::Spill for TraceFile {
    fn push(&mut self, x: &WorldSample) {
        let mut r = [0u8; RECORD_BYTES];
        samples::encode(x, &mut r);
        if let Err(e) = self.plant.push(&r) {
            self.fail("write the trace", e);
        }
    }

    fn push_ecu(&mut self, e: &EcuSample) {
        let mut r = [0u8; ECU_RECORD_BYTES];
        samples::encode_ecu(e, &mut r);
        if let Err(e) = self.ecu.push(&r) {
            self.fail("write the ECUs' samples", e);
        }
    }

    fn seal(&mut self) {
        if let Err(e) = self.plant.seal().and_then(|()| self.ecu.seal()) {
            self.fail("write the trace", e);
        }
    }

    fn error(&self) -> Option<String> {
        self.error.lock().ok().and_then(|e| e.clone())
    }
}

impl rig::scenario::Samples for TraceFile {
    fn each(&self, f: &mut dyn FnMut(&WorldSample)) {
        let mut buf = vec![0u8; RECORD_BYTES * PER_READ];
        let mut done = 0u64;
        while done < self.plant.len {
            let n = match self.plant.read(done, &mut buf) {
                Ok(n) => n,
                Err(e) => return self.fail("read the trace back", e),
            };
            for r in buf[..n * RECORD_BYTES].chunks_exact(RECORD_BYTES) {
                if let Ok(rec) = <&[u8; RECORD_BYTES]>::try_from(r) {
                    f(&samples::decode(rec));
                }
            }
            done += n as u64;
        }
    }
}

impl rig::scenario::EcuSamples for TraceFile {
    fn iter(&self) -> Box<dyn Iterator<Item = EcuSample> + '_> {
        Box::new(EcuReader {
            spill: self,
            buf: vec![0u8; ECU_RECORD_BYTES * PER_READ],
            next: 0,
            held: 0..0,
        })
    }
}

/// The ECUs' samples read back in order, a buffer at a time.
struct EcuReader<'a> {
    spill: &'a TraceFile,
    buf: Vec<u8>,
    /// The first record not yet read into `buf`.
    next: u64,
    /// The records in `buf` not yet handed out.
    held: core::ops::Range<usize>,
}

impl Iterator for EcuReader<'_> {
    type Item = EcuSample;

    fn next(&mut self) -> Option<EcuSample> {
        if self.held.is_empty() {
            if self.next >= self.spill.ecu.len {
                return None;
            }
            match self.spill.ecu.read(self.next, &mut self.buf) {
                Ok(n) => {
                    self.next += n as u64;
                    self.held = 0..n;
                }
                Err(e) => {
                    self.spill.fail("read the ECUs' samples back", e);
                    self.next = self.spill.ecu.len;
                    return None;
                }
            }
        }
        let k = self.held.next()?;
        let r = &self.buf[k * ECU_RECORD_BYTES..(k + 1) * ECU_RECORD_BYTES];
        let decoded = <&[u8; ECU_RECORD_BYTES]>::try_from(r)
            .ok()
            .and_then(samples::decode_ecu);
        if decoded.is_none() {
            self.spill
                .fail("read the ECUs' samples back", "a record of no known mode");
            (self.next, self.held) = (self.spill.ecu.len, 0..0);
        }
        decoded
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rig::scenario::{EcuSamples as _, Samples as _, Spill as _};

    /// Bytes from a simple generator (any f64 bit patterns, NaNs too).
    fn bytes<const N: usize>(k: u64) -> [u8; N] {
        let mut r = [0u8; N];
        let mut v = k.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        for b in r.iter_mut() {
            v ^= v << 13;
            v ^= v >> 7;
            v ^= v << 17;
            *b = v as u8;
        }
        r
    }

    /// Plant record `k`: the mode valves 0/1.
    fn record(k: u64) -> [u8; RECORD_BYTES] {
        let mut r = bytes::<RECORD_BYTES>(k);
        for b in &mut r[RECORD_BYTES - 3..] {
            *b &= 1;
        }
        r
    }

    /// ECU record `k`: modes the DBC has.
    fn ecu_record(k: u64) -> [u8; ECU_RECORD_BYTES] {
        let mut r = bytes::<ECU_RECORD_BYTES>(k);
        r[72] &= 0x0f;
        r[73] %= 3;
        r[74] &= 1;
        r[75] = if r[74] == 1 { r[75] % 2 } else { 0 };
        r
    }

    #[test]
    fn a_spilled_run_reads_back_to_the_bit_on_every_pass_and_leaves_no_file() {
        let dir = std::env::temp_dir().join(format!("ehb-spill-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let mut t = TraceFile::create(&dir).expect("spill files");
        // More than one read's worth (512 records), not a multiple of it.
        let recs: Vec<[u8; RECORD_BYTES]> = (0..1300).map(record).collect();
        let ecu_recs: Vec<[u8; ECU_RECORD_BYTES]> = (0..700).map(ecu_record).collect();
        for r in &recs {
            t.push(&samples::decode(r));
        }
        for r in &ecu_recs {
            t.push_ecu(&samples::decode_ecu(r).expect("a known mode"));
        }
        t.seal();
        assert_eq!(std::fs::read_dir(&dir).expect("dir").count(), 0, "unnamed");
        for _ in 0..2 {
            let mut back = Vec::new();
            t.each(&mut |x: &WorldSample| {
                let mut r = [0u8; RECORD_BYTES];
                samples::encode(x, &mut r);
                back.push(r);
            });
            assert!(back == recs, "the plant's, as written");
            let ecu_back: Vec<[u8; ECU_RECORD_BYTES]> = t
                .iter()
                .map(|e| {
                    let mut r = [0u8; ECU_RECORD_BYTES];
                    samples::encode_ecu(&e, &mut r);
                    r
                })
                .collect();
            assert!(ecu_back == ecu_recs, "the ECUs', as written");
        }
        assert_eq!(t.error(), None);
        let _ = std::fs::remove_dir(&dir);
    }

    #[test]
    fn a_folder_that_cannot_take_the_file_is_an_error_at_the_start() {
        let missing = std::env::temp_dir().join("ehb-spill-no-such-folder/inner");
        assert!(TraceFile::create(&missing).is_err());
    }
}
