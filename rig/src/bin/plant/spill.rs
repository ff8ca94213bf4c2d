//! `plant run`'s spill file: the plant's samples written as the run goes and read back
//! for the summary, `timeseries.csv` and the figures, so that a long run's memory does
//! not grow with its length.

use std::io::Write as _;
use std::sync::Mutex;

use plant::world::WorldSample;
use rig::scenario::samples::RECORD_BYTES;

/// Samples spilled to a file as the run goes: written in order, then read back from
/// the file in as many passes as wanted, from any thread. The file has no name once
/// opened (made in the folder given and removed at once), so nothing is left behind
/// however the process ends.
#[derive(Debug)]
pub struct TraceFile {
    file: std::fs::File,
    writer: Option<std::io::BufWriter<std::fs::File>>,
    len: u64,
    /// The first error reading or writing the file (a pass that meets one stops there).
    error: Mutex<Option<String>>,
}

impl TraceFile {
    /// An empty spill file in `dir`.
    pub fn create(dir: &std::path::Path) -> std::io::Result<TraceFile> {
        let path = dir.join(format!(".ehb-trace-{}", std::process::id()));
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create_new(true)
            .open(&path)?;
        std::fs::remove_file(&path)?;
        let writer = std::io::BufWriter::with_capacity(1 << 16, file.try_clone()?);
        Ok(TraceFile {
            file,
            writer: Some(writer),
            len: 0,
            error: Mutex::new(None),
        })
    }

    fn fail(&self, e: String) {
        if let Ok(mut slot) = self.error.lock() {
            slot.get_or_insert(e);
        }
    }
}

impl rig::scenario::Spill for TraceFile {
    /// Append a sample.
    fn push(&mut self, x: &WorldSample) {
        let mut r = [0u8; RECORD_BYTES];
        rig::scenario::samples::encode(x, &mut r);
        if let Some(w) = &mut self.writer {
            match w.write_all(&r) {
                Ok(()) => self.len += 1,
                Err(e) => {
                    self.fail(format!("cannot write the trace: {e}"));
                    self.writer = None;
                }
            }
        }
    }

    /// Done writing: what was pushed is in the file.
    fn seal(&mut self) {
        if let Some(mut w) = self.writer.take() {
            if let Err(e) = w.flush() {
                self.fail(format!("cannot write the trace: {e}"));
            }
        }
    }

    fn error(&self) -> Option<String> {
        self.error.lock().ok().and_then(|e| e.clone())
    }
}

impl rig::scenario::Samples for TraceFile {
    fn each(&self, f: &mut dyn FnMut(&WorldSample)) {
        use std::os::unix::fs::FileExt as _;
        const PER_READ: usize = 512;
        let mut buf = vec![0u8; RECORD_BYTES * PER_READ];
        let mut done = 0u64;
        while done < self.len {
            let n = (self.len - done).min(PER_READ as u64) as usize;
            let bytes = &mut buf[..n * RECORD_BYTES];
            if let Err(e) = self.file.read_exact_at(bytes, done * RECORD_BYTES as u64) {
                self.fail(format!("cannot read the trace back: {e}"));
                return;
            }
            for r in bytes.chunks_exact(RECORD_BYTES) {
                if let Ok(rec) = <&[u8; RECORD_BYTES]>::try_from(r) {
                    f(&rig::scenario::samples::decode(rec));
                }
            }
            done += n as u64;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rig::scenario::{Samples as _, Spill as _};

    /// Record `k`: bytes from a simple generator (any f64 bit patterns, NaNs too), the
    /// mode valves 0/1.
    fn record(k: u64) -> [u8; RECORD_BYTES] {
        let mut r = [0u8; RECORD_BYTES];
        let mut v = k.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        for b in r.iter_mut() {
            v ^= v << 13;
            v ^= v >> 7;
            v ^= v << 17;
            *b = v as u8;
        }
        for b in &mut r[RECORD_BYTES - 3..] {
            *b &= 1;
        }
        r
    }

    #[test]
    fn a_spilled_trace_reads_back_to_the_bit_on_every_pass_and_leaves_no_file() {
        let dir = std::env::temp_dir().join(format!("ehb-spill-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let mut t = TraceFile::create(&dir).expect("spill file");
        // More than one read's worth (512 records), not a multiple of it.
        let recs: Vec<[u8; RECORD_BYTES]> = (0..1300).map(record).collect();
        for r in &recs {
            t.push(&rig::scenario::samples::decode(r));
        }
        t.seal();
        assert_eq!(std::fs::read_dir(&dir).expect("dir").count(), 0, "unnamed");
        for _ in 0..2 {
            let mut back = Vec::new();
            t.each(&mut |x: &WorldSample| {
                let mut r = [0u8; RECORD_BYTES];
                rig::scenario::samples::encode(x, &mut r);
                back.push(r);
            });
            assert!(back == recs, "read back as written");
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
