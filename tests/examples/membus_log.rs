//! Record every node on the memory bus to a `candump -L` log.
//!
//!     cargo run -p system-tests --example membus_log -- OUT.log [SECONDS]
//!
//! Used by the vcan replay test: `canplayer` must read what the recorder writes.

use std::io::BufWriter;

use runtime::membus::MemoryBus;
use runtime::Instant;

fn main() -> std::process::ExitCode {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next() else {
        eprintln!("usage: membus_log OUT.log [SECONDS]");
        return std::process::ExitCode::from(2);
    };
    let secs: f64 = match args.next().map(|s| s.parse()) {
        None => 1.0,
        Some(Ok(s)) if s > 0.0 && s < 3600.0 => s,
        Some(_) => {
            eprintln!("error: SECONDS must be a number between 0 and 3600");
            return std::process::ExitCode::from(2);
        }
    };
    let file = match std::fs::File::create(&path) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: cannot create {path}: {e}");
            return std::process::ExitCode::from(1);
        }
    };
    let mut vcu = vcu::Vcu::new(Instant::ZERO);
    let mut hcu = hcu::Hcu::with_params(Instant::ZERO, hcu::HcuParams::default());
    let mut mcu = mcu::Mcu::new(Instant::ZERO);
    let mut plant = plant::stand_in(Instant::ZERO);
    let mut bus = MemoryBus::new();
    bus.record_to(Box::new(BufWriter::new(file)));
    let end = Instant::from_micros((secs * 1e6) as u64);
    if let Err(e) = bus
        .run_until(&mut [&mut vcu, &mut hcu, &mut mcu, &mut plant], end)
        .and_then(|()| bus.finish())
    {
        eprintln!("error: {e}");
        return std::process::ExitCode::from(1);
    }
    eprintln!("{} frames to {path}", bus.stats().frames);
    std::process::ExitCode::SUCCESS
}
