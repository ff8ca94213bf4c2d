//! A car on the memory bus: the VCU, HCU and MCU (each inside its scripted faults,
//! with SecOC), the plant and any taps, stepped 10 ms at a time: the one harness of
//! every in-process car run.

use super::{summarize, BenchSummary, EcuParams, Kind, Scenario, Summary};
use crate::conductor::EcuSample;
use dbc::NodeId;
use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::fault::Fault;
use runtime::membus::MemoryBus;
use runtime::secoc::Secured;
use runtime::Instant;

/// Why a run failed.
#[derive(Debug)]
pub enum RunError {
    /// The memory bus stopped.
    Bus(runtime::membus::BusError),
    /// The model went non-finite.
    Model(plant::hydraulics::NonFinite),
    /// The bench failed.
    Bench(crate::bench::BenchError),
    /// A node has no SecOC key for a message it sends or receives.
    Keys(String),
    /// A bench scenario where a car was asked for.
    NotACar(String),
}

impl core::fmt::Display for RunError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            RunError::Bus(e) => write!(f, "{e}"),
            RunError::Model(e) => write!(f, "{e}"),
            RunError::Bench(e) => write!(f, "{e}"),
            RunError::Keys(e) => write!(f, "{e}"),
            RunError::NotACar(name) => write!(f, "{name}: a bench scenario, not a car"),
        }
    }
}

impl std::error::Error for RunError {}

fn end_ms_of(max_time_s: f64) -> u64 {
    (max_time_s * 1000.0) as u64
}

/// Everything a run produced.
#[derive(Clone, Debug, PartialEq)]
pub struct Output {
    /// The summary.
    pub summary: Summary,
    /// The plant's samples (10 ms, and once at the end); empty when they went to a
    /// spill file ([`Output::spill`]).
    pub trace: Vec<plant::world::WorldSample>,
    /// The plant's and the ECUs' samples spilled to files as the run went
    /// ([`CarBuilder::spill`]).
    pub spill: Option<super::Spilled>,
    /// The ECUs' samples (10 ms); empty when they went to a spill file.
    pub ecu: Vec<EcuSample>,
    /// A bench run's hydraulic samples (0.5 ms); empty for a car.
    pub bench: Vec<plant::hydraulic_node::Sample>,
    /// The DTCs each ECU stored in the run (`VCU U0129-87`), in ECU order: what a tester
    /// would read at its end.
    pub dtcs: Vec<String>,
}

/// Run a scenario in one process.
pub fn run(s: &Scenario) -> Result<(Summary, Vec<plant::world::WorldSample>), RunError> {
    run_with(s, |_| {})
}

/// Run a scenario with the HCU's calibration changed by `tune` (for studies).
pub fn run_with(
    s: &Scenario,
    tune: impl FnOnce(&mut hcu::HcuParams),
) -> Result<(Summary, Vec<plant::world::WorldSample>), RunError> {
    run_full_with(s, tune, None, None, true).map(|o| (o.summary, o.trace))
}

/// Run a scenario and keep the ECUs' samples too.
pub fn run_full(s: &Scenario) -> Result<Output, RunError> {
    run_full_with(s, |_| {}, None, None, true)
}

/// As [`run_full`], without SecOC authentication (every node sends and takes frames
/// as they are): what authentication must not change.
pub fn run_unauthenticated(s: &Scenario) -> Result<Output, RunError> {
    run_full_with(s, |_| {}, None, None, false)
}

/// As [`run_full`], and write every frame to `log` in `candump -L` format.
pub fn run_logged(s: &Scenario, log: Box<dyn std::io::Write>) -> Result<Output, RunError> {
    run_full_with(
        s,
        |_| {},
        Some(Box::new(runtime::candump::Recorder::new(
            log,
            runtime::candump::VIRTUAL_EPOCH_US,
        ))),
        None,
        true,
    )
}

/// As [`run_full`], and hand every frame to `sink`.
pub fn run_recorded(
    s: &Scenario,
    sink: Box<dyn runtime::candump::FrameSink>,
) -> Result<Output, RunError> {
    run_full_with(s, |_| {}, Some(sink), None, true)
}

/// As [`run_recorded`], the plant's samples spilled to `spill` as the run goes (not
/// held: `plant run`'s way, so that its memory does not grow with the run's length).
pub fn run_streamed(
    s: &Scenario,
    sink: Box<dyn runtime::candump::FrameSink>,
    spill: Box<dyn super::Spill + Sync>,
) -> Result<Output, RunError> {
    let mut car = Car::builder(s).log(sink).spill(spill).build()?;
    car.run()?;
    car.finish()
}

/// As [`run_full`], with `tap` on both networks too (a node that listens: tests, the fault table).
pub fn run_tapped(s: &Scenario, tap: &mut dyn runtime::Node) -> Result<Output, RunError> {
    run_full_with(s, |_| {}, None, Some(tap), true)
}

impl Output {
    /// The plant's samples, wherever they are held.
    pub fn samples(&self) -> &dyn super::Samples {
        match &self.spill {
            Some(f) => &*f.0,
            None => &self.trace,
        }
    }

    /// The ECUs' samples, wherever they are held.
    pub fn ecu_samples(&self) -> &dyn super::EcuSamples {
        match &self.spill {
            Some(f) => &*f.0,
            None => &self.ecu,
        }
    }
}

impl Scenario {
    /// The plant of this car scenario at time zero, sampling every 10 ms (`None` for a bench).
    pub fn world(&self) -> Option<World> {
        match &self.kind {
            Kind::Bench(_) => None,
            Kind::Vehicle {
                initial,
                road,
                driver,
                max_time_s,
                params,
                ..
            } => Some(car_world(params, initial, road, driver, *max_time_s)),
        }
    }

    /// The ECUs' calibrations for this car scenario (`None` for a bench): see [`EcuParams`].
    pub fn ecu_params(&self) -> Option<EcuParams> {
        match &self.kind {
            Kind::Bench(_) => None,
            Kind::Vehicle { ecus, .. } => Some((**ecus).clone()),
        }
    }

    /// The plant of this car scenario on virtual time (in process, or the lockstep
    /// master): see [`in_process_conductor`].
    pub fn conductor(&self) -> Option<crate::conductor::Conductor> {
        let Kind::Vehicle { max_time_s, .. } = &self.kind else {
            return None;
        };
        Some(in_process_conductor(self.world()?, *max_time_s).with_end(self.end))
    }
}

fn car_world(
    params: &PlantParams,
    initial: &Initial,
    road: &Road,
    driver: &Driver,
    max_time_s: f64,
) -> World {
    World::new(
        Instant::ZERO,
        *params,
        *initial,
        *road,
        driver.clone(),
        10_000,
        max_time_s,
    )
}

/// The plant of a run on virtual time (in process, or the lockstep master over a bus):
/// nothing to wait for, the end checked every 10 ms, no linger.
pub fn in_process_conductor(world: World, max_time_s: f64) -> crate::conductor::Conductor {
    crate::conductor::Conductor::new(
        world,
        &[],
        runtime::Duration::ZERO,
        runtime::Duration::from_millis(end_ms_of(max_time_s)),
    )
    .with_linger(runtime::Duration::ZERO)
}

fn run_full_with(
    s: &Scenario,
    tune: impl FnOnce(&mut hcu::HcuParams),
    log: Option<Box<dyn runtime::candump::FrameSink>>,
    tap: Option<&mut dyn runtime::Node>,
    secoc: bool,
) -> Result<Output, RunError> {
    if let Kind::Bench(cfg) = &s.kind {
        let (r, bench) = crate::bench::run_traced(cfg).map_err(RunError::Bench)?;
        let b = BenchSummary {
            fill_delay_s: r.wheels.map(|w| w.fill_delay_s),
            tracking_error_mean_mpa: r.wheels.map(|w| w.tracking_error_mean_mpa),
            ripple_pp_mpa: r.wheels.map(|w| w.ripple_pp_mpa),
        };
        return Ok(Output {
            summary: Summary {
                scenario: s.name.clone(),
                bench: Some(b),
                ..Summary::default()
            },
            trace: Vec::new(),
            spill: None,
            ecu: Vec::new(),
            bench,
            dtcs: Vec::new(),
        });
    }
    let mut b = Car::builder(s).secoc(secoc).hcu(tune);
    if let Some(log) = log {
        b = b.log(log);
    }
    if let Some(tap) = tap {
        b = b.tap(tap);
    }
    let mut car = b.build()?;
    car.run()?;
    car.finish()
}

/// How a [`Car`] is built: the scenario's car and calibrations, SecOC on, no log, no taps,
/// unless changed here.
pub struct CarBuilder<'t> {
    s: &'t Scenario,
    secoc: bool,
    tune: Box<dyn FnOnce(&mut hcu::HcuParams) + 't>,
    log: Option<Box<dyn runtime::candump::FrameSink>>,
    taps: Vec<&'t mut dyn runtime::Node>,
    soc: Option<f64>,
    faults: Vec<Fault>,
    spill: Option<Box<dyn super::Spill + Sync>>,
}

impl<'t> CarBuilder<'t> {
    /// The plant's and the ECUs' samples written to `file` as the run goes, not held (a
    /// long run's memory then does not grow with its length); the output reads them from
    /// there.
    pub fn spill(mut self, file: Box<dyn super::Spill + Sync>) -> Self {
        self.spill = Some(file);
        self
    }

    /// With SecOC (the development keys) or without (every node sends and takes frames
    /// as they are).
    pub fn secoc(mut self, on: bool) -> Self {
        self.secoc = on;
        self
    }

    /// The HCU's calibration changed by `tune` after the scenario's (for studies).
    pub fn hcu(mut self, tune: impl FnOnce(&mut hcu::HcuParams) + 't) -> Self {
        self.tune = Box::new(tune);
        self
    }

    /// Every frame handed to `sink` too.
    pub fn log(mut self, sink: Box<dyn runtime::candump::FrameSink>) -> Self {
        self.log = Some(sink);
        self
    }

    /// `tap` on both networks (a node that listens or injects: tests, the fault table),
    /// polled after the plant, in the order given.
    pub fn tap(mut self, tap: &'t mut dyn runtime::Node) -> Self {
        self.taps.push(tap);
        self
    }

    /// The battery's initial state of charge in place of the scenario's.
    pub fn soc(mut self, soc: f64) -> Self {
        self.soc = Some(soc);
        self
    }

    /// A fault beside the scenario's `[[fault]]`s.
    pub fn fault(mut self, f: Fault) -> Self {
        self.faults.push(f);
        self
    }

    /// `node` stops at `at` (sends nothing, hears nothing: over vcan, SIGKILL), and a
    /// fresh one starts `restart_after` later if given.
    pub fn crash(
        self,
        node: NodeId,
        at: Instant,
        restart_after: Option<runtime::Duration>,
    ) -> Self {
        self.fault(Fault {
            node,
            message: None,
            action: runtime::fault::Action::Crash { restart_after },
            from: at,
            until: None,
            probability: 1.0,
        })
    }

    /// The car at time zero; [`RunError::Keys`] when a node lacks a SecOC key,
    /// [`RunError::NotACar`] for a bench scenario.
    pub fn build(self) -> Result<Car<'t>, RunError> {
        let s = self.s;
        let Kind::Vehicle {
            initial,
            road,
            driver,
            max_time_s,
            params,
            ecus,
        } = &s.kind
        else {
            return Err(RunError::NotACar(s.name.clone()));
        };
        let mut ecus = (**ecus).clone();
        (self.tune)(&mut ecus.hcu);
        let mut initial = *initial;
        if let Some(soc) = self.soc {
            initial.soc = soc;
        }
        let mut world = car_world(params, &initial, road, driver, *max_time_s);
        if self.spill.is_some() {
            world.stream_trace();
        }
        // The development keys: a scenario run is the bench's own, on virtual time (epoch base 0).
        let keys = runtime::uds::Keys::dev();
        let plant = Secured::new_if(
            self.secoc,
            in_process_conductor(world, *max_time_s).with_end(s.end),
            &keys,
            0,
        )
        .map_err(RunError::Keys)?;
        let mut bus = MemoryBus::new();
        if let Some(w) = self.log {
            bus.record_with(w);
        }
        let mut faults = s.faults.clone();
        faults.extend(self.faults);
        Ok(Car {
            s,
            plant,
            // The ECUs always inside their scripted faults (none: they pass every frame).
            ecus: ecus_with_faults(&faults, s.seed, &ecus, self.secoc),
            bus,
            script: crate::diag_script::Script::new(&s.diag),
            taps: self.taps,
            now_ms: 0,
            spill: self.spill,
        })
    }
}

impl core::fmt::Debug for CarBuilder<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("CarBuilder")
            .field("scenario", &self.s.name)
            .field("secoc", &self.secoc)
            .field("taps", &self.taps.len())
            .field("soc", &self.soc)
            .field("faults", &self.faults)
            .finish()
    }
}

impl core::fmt::Debug for Car<'_> {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("Car")
            .field("scenario", &self.s.name)
            .field("now_ms", &self.now_ms)
            .field("ecus", &self.ecus)
            .field("taps", &self.taps.len())
            .finish()
    }
}

/// The step of [`Car::step`], ms: the plant's sample period.
const STEP_MS: u64 = 10;

/// A car scenario on the memory bus: the VCU, HCU and MCU, each inside its scripted
/// faults ([`runtime::fault::Faulty`]) with SecOC, the plant (on virtual time, ending as
/// the scenario says), the scenario's tester script and any taps, in that order on the
/// bus. Stepped 10 ms at a time; [`Car::finish`] gives the run's [`Output`].
pub struct Car<'t> {
    s: &'t Scenario,
    plant: Secured<crate::conductor::Conductor>,
    ecus: [runtime::fault::Faulty; 3],
    bus: MemoryBus,
    script: crate::diag_script::Script,
    taps: Vec<&'t mut dyn runtime::Node>,
    now_ms: u64,
    spill: Option<Box<dyn super::Spill + Sync>>,
}

impl<'t> Car<'t> {
    /// The car of scenario `s`, built as [`CarBuilder`] says.
    pub fn builder(s: &'t Scenario) -> CarBuilder<'t> {
        CarBuilder {
            s,
            secoc: true,
            tune: Box::new(|_| {}),
            log: None,
            taps: Vec::new(),
            soc: None,
            faults: Vec::new(),
            spill: None,
        }
    }

    /// Run 10 ms: every node on the bus up to the next step. An error when the bus
    /// stopped or the model went non-finite.
    pub fn step(&mut self) -> Result<(), RunError> {
        self.step_ms(STEP_MS)
    }

    /// Run `ms` milliseconds (a finer step than [`Car::step`] for a test that watches
    /// the bus closely; the figures' HCU targets are kept at each step).
    pub fn step_ms(&mut self, ms: u64) -> Result<(), RunError> {
        self.now_ms += ms;
        let now = Instant::from_millis(self.now_ms);
        {
            let [a, b, c] = &mut self.ecus;
            let mut nodes: Vec<&mut dyn runtime::Node> = vec![a, b, c, &mut self.plant];
            for t in &mut self.taps {
                nodes.push(&mut **t);
            }
            nodes.push(&mut self.script);
            self.bus.run_until(&mut nodes, now).map_err(RunError::Bus)?;
        }
        if let Some(e) = self.plant.inner().world().error() {
            return Err(RunError::Model(e));
        }
        // The HCU's targets are not on the bus: read beside it (none while crashed), into
        // the ECU samples of this instant.
        if let Some((target, setpoint)) = self.hcu().map(|h| (h.targets_mpa(), h.setpoints_mpa())) {
            self.plant
                .inner_mut()
                .fill_targets(self.now_ms * 1000, target, setpoint);
        }
        // A spilled run's samples to the spill (the ECUs' with their targets filled in).
        if let Some(f) = &mut self.spill {
            let c = self.plant.inner_mut();
            c.world_mut().drain_trace().for_each(|x| f.push(&x));
            c.drain_ecu().for_each(|e| f.push_ecu(&e));
        }
        Ok(())
    }

    /// Step until the run is over (the scenario's end, or its longest time).
    pub fn run(&mut self) -> Result<(), RunError> {
        while !self.finished() {
            self.step()?;
        }
        Ok(())
    }

    /// Step until `t` or the run's end, whichever is first.
    pub fn run_until(&mut self, t: Instant) -> Result<(), RunError> {
        while !self.finished() && self.now() < t {
            self.step()?;
        }
        Ok(())
    }

    /// True when the run is over.
    pub fn finished(&self) -> bool {
        self.plant.inner().finished()
    }

    /// The time reached.
    pub fn now(&self) -> Instant {
        Instant::from_millis(self.now_ms)
    }

    /// The plant.
    pub fn world(&self) -> &World {
        self.plant.inner().world()
    }

    /// The VCU, HCU or MCU inside its faults.
    pub fn ecu(&self, node: NodeId) -> Option<&runtime::fault::Faulty> {
        self.ecus.iter().find(|e| runtime::Node::id(*e) == node)
    }

    /// The VCU, unless crashed.
    pub fn vcu(&self) -> Option<&vcu::Vcu> {
        self.ecu_as(0)
    }

    /// The HCU, unless crashed.
    pub fn hcu(&self) -> Option<&hcu::Hcu> {
        self.ecu_as(1)
    }

    /// The MCU, unless crashed.
    pub fn mcu(&self) -> Option<&mcu::Mcu> {
        self.ecu_as(2)
    }

    fn ecu_as<T: 'static>(&self, k: usize) -> Option<&T> {
        runtime::Node::as_any(&self.ecus[k]).and_then(|n| n.downcast_ref::<T>())
    }

    /// The `k`th tap, as given to [`CarBuilder::tap`].
    pub fn tap(&self, k: usize) -> Option<&dyn runtime::Node> {
        self.taps.get(k).map(|t| &**t)
    }

    /// The memory bus's counts so far.
    pub fn bus_stats(&self) -> runtime::membus::BusStats {
        self.bus.stats()
    }

    /// The run's output: the summary (with the tester's exchanges), the plant's and the
    /// ECUs' samples (the HCU's targets beside its reported ABS flags), the stored DTCs.
    pub fn finish(mut self) -> Result<Output, RunError> {
        let [a, b, c] = &self.ecus;
        let dtcs = stored_dtcs(&[a, b, c], self.now());
        self.bus.finish().map_err(RunError::Bus)?;
        let plant = self.plant.inner_mut();
        let ecu = plant.take_ecu();
        let origin_s = plant.started().map_or(0.0, |t| t.as_micros() as f64 * 1e-6);
        let mut out = match self.spill.take() {
            Some(mut f) => {
                let world = plant.world_mut();
                world.record_final();
                world.drain_trace().for_each(|x| f.push(&x));
                ecu.iter().for_each(|e| f.push_ecu(e));
                f.seal();
                let summary = super::summary_of(self.s, world, &*f, &*f);
                Output {
                    summary,
                    trace: Vec::new(),
                    spill: Some(super::Spilled(std::sync::Arc::from(f))),
                    ecu: Vec::new(),
                    bench: Vec::new(),
                    dtcs: Vec::new(),
                }
            }
            None => summarize(self.s, plant.world_mut(), ecu),
        };
        out.summary.diag = self.script.exchanges(origin_s);
        out.dtcs = dtcs;
        Ok(out)
    }
}

/// The DTCs each ECU stored (its stop report's), `VCU U0129-87`.
fn stored_dtcs(ecus: &[&dyn runtime::Node], now: Instant) -> Vec<String> {
    let mut v = Vec::new();
    for n in ecus {
        let mut r = runtime::report::StopReport::default();
        n.account(now, &mut r);
        v.extend(
            r.dtcs
                .iter()
                .map(|d| format!("{} {}", n.id().name(), d.dtc)),
        );
    }
    v
}

/// VCU, HCU and MCU, each with SecOC (when `secoc`, the development keys, epoch base 0)
/// inside its scripted faults ([`runtime::fault::Faulty`]: a fault acts on the frames the
/// unit puts on the wire, its authenticators and the sync included); a restart makes a
/// fresh node, its SecOC state too, whose clock starts then. The ECU binaries do the same
/// with `--faults FILE`.
pub fn ecus_with_faults(
    faults: &[Fault],
    seed: u64,
    ecus: &EcuParams,
    secoc: bool,
) -> [runtime::fault::Faulty; 3] {
    use runtime::fault::Faulty;
    fn boxed<N: runtime::Node + 'static>(secoc: bool, n: N) -> Box<dyn runtime::Node> {
        // The development keys have every key (runtime::secoc's tests).
        let keys = runtime::uds::Keys::dev();
        match Secured::new_if(secoc, n, &keys, 0) {
            Ok(n) => Box::new(n),
            Err(e) => panic!("the development keys: {e}"),
        }
    }
    let (vp, hp, mp) = (ecus.vcu.clone(), ecus.hcu, ecus.mcu);
    let vp2 = vp.clone();
    [
        Faulty::new(
            boxed(secoc, vcu::Vcu::with_params(Instant::ZERO, vp)),
            Some(Box::new(move |at| {
                boxed(secoc, vcu::Vcu::with_params(at, vp2.clone()))
            })),
            faults,
            seed,
        ),
        Faulty::new(
            boxed(secoc, hcu::Hcu::with_params(Instant::ZERO, hp)),
            Some(Box::new(move |at| {
                boxed(secoc, hcu::Hcu::with_params(at, hp))
            })),
            faults,
            seed,
        ),
        Faulty::new(
            boxed(secoc, mcu::Mcu::with_params(Instant::ZERO, mp)),
            Some(Box::new(move |at| {
                boxed(secoc, mcu::Mcu::with_params(at, mp))
            })),
            faults,
            seed,
        ),
    ]
}
