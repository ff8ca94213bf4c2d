//! The rig: the car's ECUs and the plant run together, and what a run leaves.
//!
//! - [`scenario`]: scenario files as data, the in-process run (VCU, HCU, MCU and the
//!   plant on the memory bus), its summary and time series;
//! - [`conductor`]: the plant as a scenario's node on a real bus (waits for the ECUs,
//!   runs the scenario's clock, samples their status);
//! - [`faults`]: the fault table, every scenario under scripted faults;
//! - [`sweep`]: grids of scenario variants;
//! - [`bench`](mod@bench): the §3.6 pressure bench (the HCU and the hydraulic unit alone);
//! - [`report`] and [`plot`]: the figures of a run, and the plotter that draws them.
//!
//! Library code does no IO and starts no thread: the `plant` binary
//! (`src/bin/plant.rs`) writes the files and spreads runs over the cores.

pub mod bench;
pub mod conductor;
pub mod diag_script;
pub mod faults;
mod fixed;
pub mod plot;
pub mod replay;
pub mod report;
pub mod scenario;
pub mod sweep;
