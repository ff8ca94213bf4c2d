//! The bus log of an in-process run, written as the run goes by a thread of its own
//! (part of the `plant` binary, not the library: the library starts no thread).
//!
//! The bus hands its frames over in batches of binary [`Record`]s; the thread formats
//! them as `candump -L` lines into `bus.log`, or into one log per network
//! (`bus-vcan0.log`, `bus-vcan1.log`: what `cantools decode` wants, one DBC per log).
//! So the simulation loop formats no text and the log is never held whole in memory.

use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{sync_channel, SyncSender};
use std::thread::JoinHandle;

use dbc::Network;
use runtime::candump::{format_into, Batcher, FrameSink, Record, VIRTUAL_EPOCH_US};

/// Frames per batch handed to the writer.
const BATCH: usize = 4096;
/// Batches in flight before the run waits for the writer.
const IN_FLIGHT: usize = 8;

/// The writer thread and the files it writes.
pub struct BusLog {
    handle: JoinHandle<io::Result<()>>,
    /// The files, in network order.
    pub files: Vec<PathBuf>,
}

/// The log file of `network` in `dir`.
fn file_of(dir: &Path, network: Option<Network>) -> PathBuf {
    match network {
        None => dir.join("bus.log"),
        Some(n) => dir.join(format!("bus-{}.log", n.info().default_interface)),
    }
}

/// Start the writer: the sink to give the bus, and the handle to [`BusLog::finish`].
pub fn start(dir: &Path, per_network: bool) -> io::Result<(Box<dyn FrameSink>, BusLog)> {
    let networks = [Network::Vehicle, Network::Io];
    let paths: Vec<PathBuf> = if per_network {
        networks.iter().map(|&n| file_of(dir, Some(n))).collect()
    } else {
        vec![file_of(dir, None)]
    };
    let mut outs = paths
        .iter()
        .map(|p| std::fs::File::create(p).map(|f| BufWriter::with_capacity(1 << 16, f)))
        .collect::<io::Result<Vec<_>>>()?;
    let (tx, rx) = sync_channel::<Vec<Record>>(IN_FLIGHT);
    let handle =
        std::thread::Builder::new()
            .name("bus-log".into())
            .spawn(move || -> io::Result<()> {
                let mut lines: Vec<Vec<u8>> = vec![Vec::with_capacity(BATCH * 40); outs.len()];
                for batch in rx {
                    for r in &batch {
                        let k = if per_network {
                            networks.iter().position(|&n| n == r.network).unwrap_or(0)
                        } else {
                            0
                        };
                        format_into(
                            &mut lines[k],
                            VIRTUAL_EPOCH_US + r.at.as_micros(),
                            r.network.info().default_interface,
                            &r.frame,
                        );
                    }
                    for (o, l) in outs.iter_mut().zip(&mut lines) {
                        o.write_all(l)?;
                        l.clear();
                    }
                }
                for o in &mut outs {
                    o.flush()?;
                }
                Ok(())
            })?;
    let sink = Batcher::new(BATCH, move |v| send(&tx, v));
    Ok((
        Box::new(sink),
        BusLog {
            handle,
            files: paths,
        },
    ))
}

fn send(tx: &SyncSender<Vec<Record>>, v: Vec<Record>) -> io::Result<()> {
    tx.send(v)
        .map_err(|_| io::Error::other("the bus-log writer stopped"))
}

impl BusLog {
    /// Wait for the writer (the sink must be dropped first: that ends its input) and
    /// return its error, if any.
    pub fn finish(self) -> io::Result<()> {
        self.handle
            .join()
            .map_err(|_| io::Error::other("the bus-log writer panicked"))?
    }
}
