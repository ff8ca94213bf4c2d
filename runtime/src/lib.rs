//! Sans-IO node runtime.
//!
//! Every ECU and the plant is a [`Node`]: frames and `now` go in, frames come
//! out. Nothing in this crate opens a socket, spawns a thread or reads a clock;
//! time is the value [`Instant`] that the caller passes. The same node code
//! runs on the deterministic [`MemoryBus`] (tests, sweeps, the in-process run)
//! and, through the `canio` crate, on SocketCAN.
//!
//! - [`time`]: microsecond [`Instant`] and [`Duration`].
//! - [`node`]: the [`Node`] trait and the [`Outbox`] a node writes frames to.
//! - [`cyclic`]: [`Ticker`] (deadline scheduling without drift) and [`Tx`], a
//!   message sent at its DBC cycle time with its E2E counter.
//! - [`health`]: [`Rx`], a received message with E2E check, timeout and
//!   validity.
//! - [`membus`]: many nodes on virtual time in one process.
//! - [`fault`]: scripted faults on an ECU's output ([`fault::Faulty`]).
//! - [`lockstep`]: the same virtual time across processes on a real bus.
//! - [`toml_read`]: TOML files with file/line/field errors.
//! - [`params`](mod@params): parameter tables with units, sources and ranges, from TOML.
//! - [`candump`]: the `candump -L` log format, written and read.
//! - [`ecu`]: the one ECU shape ([`ecu::Ecu`] around an [`ecu::Application`]), and
//!   [`uds`]: its diagnostics (UDS over [`isotp`], the fault memory).

pub mod candump;
pub mod compare;
pub mod cyclic;
pub mod ecu;
pub mod fault;
pub mod health;
pub mod isotp;
pub mod lockstep;
pub mod logtime;
pub mod membus;
pub mod node;
pub mod params;
pub mod rate;
pub mod receivers;
pub mod report;
pub mod restbus;
pub mod secoc;
pub mod stall;
pub mod time;
pub mod toml_read;
pub mod uds;
pub mod verdict;
pub mod wheels;

pub use cyclic::{Ticker, Tx};
pub use ecu::{Application, Ecu};
pub use health::{Rx, RxCounters, RxEvent, Validity};
pub use membus::MemoryBus;
pub use node::{Node, Outbox};
pub use restbus::Restbus;
pub use time::{Duration, Instant};
pub use wheels::WheelSet;
