//! Scenarios as data (`scenarios/*.toml`), and the in-process run.
//!
//! A scenario file names the initial state, the road, the driver's braking
//! strength profile, the paper's values for the results table, and any
//! parameter overrides (`[params.SECTION]`, the same sections as a
//! parameter file). A bench scenario (`[bench]`) drives only the HCU and the
//! hydraulic unit (paper §3.6).
//!
//! [`run`] puts the VCU, HCU, MCU and the plant on the memory bus — the same
//! node code that runs as processes on vcan — until the car stops, and
//! returns a [`Summary`]; it reads no clock and touches no file.
//!
//! Its parts: `file` reads the format, [`car`] runs a car on the memory bus (the one
//! harness of every in-process car run), [`summary`] makes the results and their
//! tables, [`timeseries`] writes `timeseries.csv` from a table of columns.

use std::collections::BTreeMap;

use crate::bench::BenchConfig;
use plant::params::ParamError;
use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams};
use runtime::fault::Fault;
use runtime::toml_read::Doc;

pub mod car;
mod file;
pub use file::plant_params_of;
pub mod keys;
pub mod samples;
pub use samples::{EcuSamples, Samples, Spill, Spilled};
pub mod summary;
pub mod timeseries;

pub use car::{
    ecus_with_faults, in_process_conductor, run, run_full, run_logged, run_recorded, run_streamed,
    run_tapped, run_unauthenticated, run_with, Car, CarBuilder, Output, RunError,
};
pub use summary::{
    summarize, summary_json, summary_markdown, summary_of, table, AbsSlip, BenchSummary, Events,
    Summary, HYDRAULIC_ON_MPA, REGEN_ON_NM,
};
pub use timeseries::{
    bench_csv, timeseries_columns, timeseries_csv, write_timeseries, TIMESERIES_PERIOD_S,
};

pub use crate::conductor::EcuSample;

/// What the scenario runs.
#[derive(Clone, Debug, PartialEq)]
pub enum Kind {
    /// The whole car.
    Vehicle {
        /// Initial state.
        initial: Initial,
        /// Road.
        road: Road,
        /// Driver.
        driver: Driver,
        /// Longest run, s.
        max_time_s: f64,
        /// Plant parameters (paper values with the file's overrides).
        params: Box<PlantParams>,
        /// The ECUs' calibrations (`[params.vcu]`, `[params.hcu]`, `[params.mcu]`).
        ecus: Box<EcuParams>,
    },
    /// The pressure-tracking bench.
    Bench(Box<BenchConfig>),
}

/// The ECUs' calibrations of a car scenario: the defaults with the file's
/// `[params.vcu]`, `[params.hcu]` and `[params.mcu]`. Where the file does not set
/// them, the VCU's and the HCU's vehicle mass and the HCU's wheel radius are the car's
/// (`[params.body] mass_kg`, `[params.wheel] radius_m`, else the paper car's, which
/// the defaults are): each ECU's own reading of the file resolves this, once. The ECU
/// binaries read the same tables with `--params FILE`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EcuParams {
    /// The VCU's.
    pub vcu: vcu::strategy::VcuParams,
    /// The HCU's.
    pub hcu: hcu::HcuParams,
    /// The MCU's.
    pub mcu: mcu::limits::McuParams,
}

impl EcuParams {
    /// The tables of a scenario file (the plant's sections are the plant's to check).
    pub fn from_scenario(doc: &Doc<'_>) -> Result<EcuParams, ParamError> {
        Ok(EcuParams {
            vcu: vcu::strategy::VcuParams::from_scenario(doc)?,
            hcu: hcu::HcuParams::from_scenario(doc)?,
            mcu: mcu::limits::McuParams::from_scenario(doc)?,
        })
    }
}

/// The sections of `[params]` that are the ECUs' (the rest are the plant's).
pub const ECU_SECTIONS: [&str; 3] = ["vcu", "hcu", "mcu"];

/// The five scenarios of paper §5, by file stem in `scenarios/`.
pub const PAPER_SCENARIOS: [&str; 5] = [
    "variable-strength",
    "constant-strength",
    "conventional",
    "abs",
    "integrated",
];

/// A scenario.
#[derive(Clone, Debug, PartialEq)]
pub struct Scenario {
    /// Name (the file's `name`).
    pub name: String,
    /// What it reproduces.
    pub description: String,
    /// What runs.
    pub kind: Kind,
    /// The paper's values, by summary key, for the results table.
    pub paper: BTreeMap<String, f64>,
    /// Scripted faults (`[[fault]]`), applied to the ECUs' output.
    pub faults: Vec<Fault>,
    /// Seed of the faults' random choices (`run.seed`).
    pub seed: u64,
    /// When the run is over (`run.until`: stopped, released or max_time).
    pub end: crate::conductor::RunEnd,
    /// Scripted tester requests (`[[diag]]`), their answers into the summary.
    pub diag: Vec<crate::diag_script::DiagRequest>,
}
