//! Prints E2E Profile 11 vectors made by this crate, as JSON, for the
//! cross-check against the PyPI `autosar-e2e` package (`tests/py/test_e2e.py`).
//!
//! For every protected message: 40 frames from a [`Protector`] over
//! pseudo-random payloads (the counter wraps twice), then a received stream
//! with repeats, losses, jumps and corrupted bytes, and this crate's
//! classification of each frame by a [`Checker`].

use dbc::e2e::{Checker, Protector};
use dbc::ALL_MESSAGES;

struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> u64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        self.0 >> 33
    }
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02X}")).collect()
}

fn main() {
    let mut rng = Lcg(0x00E2_E011);
    let mut out = Vec::new();
    for m in ALL_MESSAGES {
        let Some(cfg) = m.e2e else { continue };
        let n = usize::from(m.dlc);
        let mut tx = Protector::default();
        let mut frames = Vec::new();
        for _ in 0..40 {
            let mut p = [0u8; 8];
            for b in p.iter_mut().take(n) {
                *b = rng.next() as u8;
            }
            tx.protect(&cfg, &mut p[..n]);
            frames.push(p[..n].to_vec());
        }
        // A received stream: pick frames by index with repeats, gaps and corruption.
        let mut rx = Checker::default();
        let mut stream = Vec::new();
        let mut i = 0usize;
        while i < frames.len() && stream.len() < 60 {
            let mut f = frames[i].clone();
            let r = rng.next() % 10;
            if r == 0 {
                let byte = (rng.next() as usize) % n;
                f[byte] ^= 1 << (rng.next() % 8);
            }
            let status = rx.check(&cfg, &f);
            stream.push(format!(
                "{{\"data\":\"{}\",\"status\":\"{status:?}\"}}",
                hex(&f)
            ));
            i += match rng.next() % 8 {
                0 => 0,                             // repeat
                1 => 2,                             // one lost
                2 => 2 + (rng.next() as usize % 5), // several lost
                _ => 1,
            };
        }
        out.push(format!(
            "{{\"message\":\"{}\",\"data_id\":{},\"max_delta_counter\":{},\"frames\":[{}],\"stream\":[{}]}}",
            m.name,
            cfg.data_id,
            cfg.max_delta_counter,
            frames.iter().map(|f| format!("\"{}\"", hex(f))).collect::<Vec<_>>().join(","),
            stream.join(",")
        ));
    }
    println!("[{}]", out.join(",\n"));
}
