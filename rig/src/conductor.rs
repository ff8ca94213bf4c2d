//! The plant as the conductor of a distributed run: it starts the
//! scenario's clock only once it has heard every node it expects (or after
//! a timeout), so that start order never changes a result, and it says when
//! the run is over.
//!
//! Before the start it sends nothing and only listens; afterwards it is the
//! [`World`] on a clock whose zero is the start. It samples the HCU's ABS
//! flags from each `HCU_Status` (the only way a process learns them: CAN) for
//! the summary. The in-process run and the lockstep run use it too (with
//! nothing to wait for and no linger), so that all three summarise the same way.

use dbc::vehicle::{HcuStatus, VcuBrakeCmd};
use dbc::{CanMessage, Frame, MessageInfo, Network, NodeId};
use runtime::{Duration, Instant, Node, Outbox};

use plant::world::World;

/// How long the car stands before a real-time run is over, so that the last frames are logged.
pub const LINGER: Duration = Duration::from_millis(200);

/// The run's end is checked at whole multiples of this (the in-process run's step).
const CHECK_EVERY: Duration = Duration::from_millis(10);

/// When a scenario's run is over (`[run] until`); in every case at `max_time_s` at the latest.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum RunEnd {
    /// Once the car stands (the default: a stop).
    #[default]
    Stopped,
    /// Once the car stands and the driver's demand is zero (a held pedal at standstill
    /// keeps the run going).
    Released,
    /// At `max_time_s` only.
    MaxTime,
}

impl RunEnd {
    /// The names a scenario file uses.
    pub const NAMES: [(&'static str, RunEnd); 3] = [
        ("stopped", RunEnd::Stopped),
        ("released", RunEnd::Released),
        ("max_time", RunEnd::MaxTime),
    ];

    /// From its name in a scenario file.
    pub fn from_name(name: &str) -> Option<RunEnd> {
        RunEnd::NAMES
            .iter()
            .find(|(n, _)| *n == name)
            .map(|(_, e)| *e)
    }
}

/// What the ECUs were doing, sampled every 10 ms of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EcuSample {
    /// Time, s.
    pub t_s: f64,
    /// The HCU's wheel-pressure targets from the driver (FL, FR, RL, RR), MPa (not on
    /// the bus: filled in by the in-process run; NaN when the HCU runs in another process
    /// or under scripted faults).
    pub target_mpa: [f64; 4],
    /// The pressures the HCU drove the wheels towards, ABS included
    /// ([`hcu::HcuApp::setpoints_mpa`]), MPa (as the targets).
    pub setpoint_mpa: [f64; 4],
    /// The wheels ABS acts on.
    pub abs: runtime::WheelSet,
    /// The HCU's mode (`HCU_Status.HcuMode`): who brakes.
    pub hcu_mode: dbc::vehicle::hcu_status::HcuMode,
    /// The VCU's braking mode, from its last `VCU_BrakeCmd` (`BrakeModeReason`: Regenerative
    /// or why conventional); none before the first.
    pub vcu_mode: Option<dbc::vehicle::vcu_brake_cmd::BrakeModeReason>,
}

/// The conductor.
#[derive(Debug)]
pub struct Conductor {
    world: World,
    expect: Vec<NodeId>,
    heard: Vec<NodeId>,
    start_timeout: Duration,
    started: Option<Instant>,
    last_now: Instant,
    stopped_at: Option<Instant>,
    max_time: Duration,
    linger: Duration,
    check_at: Instant,
    end: RunEnd,
    ecu: Vec<EcuSample>,
    /// The VCU's braking mode from its last command.
    vcu_mode: Option<dbc::vehicle::vcu_brake_cmd::BrakeModeReason>,
    hold: bool,
    /// Holding: the world and the number of ECU samples as they were when the run ended.
    frozen: Option<Box<(World, usize)>>,
}

impl Conductor {
    /// Wait for `expect` (the ECUs that will run) up to `start_timeout`, then run `world`
    /// for at most `max_time`. With nothing to expect, the clock starts at once (at zero).
    pub fn new(
        world: World,
        expect: &[NodeId],
        start_timeout: Duration,
        max_time: Duration,
    ) -> Conductor {
        let cap = (max_time.as_micros() / 10_000 + 2) as usize;
        Conductor {
            world,
            expect: expect.to_vec(),
            heard: Vec::new(),
            start_timeout,
            started: expect.is_empty().then_some(Instant::ZERO),
            last_now: Instant::ZERO,
            stopped_at: None,
            max_time,
            linger: LINGER,
            check_at: Instant::ZERO,
            end: RunEnd::Stopped,
            ecu: Vec::with_capacity(cap),
            vcu_mode: None,
            hold: false,
            frozen: None,
        }
    }

    /// Keep the car on the bus once the run is over (it stands, its frames go on) until
    /// the driver stops the node, so that the ECUs are stopped while every input they
    /// have is alive. What is summarised is the world as it was when the run ended
    /// ([`Conductor::result`]); the lines logged after it are marked as the shutdown's.
    pub fn holding(mut self) -> Conductor {
        self.hold = true;
        self
    }

    /// True once the run is over and, holding, the world's state at its end is kept.
    pub fn held(&self) -> bool {
        self.frozen.is_some()
    }

    /// The world and the ECU samples to summarise: as they were when the run ended
    /// (holding), or as they are.
    pub fn result(&mut self) -> (&mut World, Vec<EcuSample>) {
        let mut ecu = std::mem::take(&mut self.ecu);
        match self.frozen.as_mut() {
            Some(f) => {
                ecu.truncate(f.1);
                (&mut f.0, ecu)
            }
            None => (&mut self.world, ecu),
        }
    }

    /// End the run as `end` says (at the car's stop unless told).
    pub fn with_end(mut self, end: RunEnd) -> Conductor {
        self.end = end;
        self
    }

    /// How long the car stands before the run is over ([`LINGER`] unless told).
    pub fn with_linger(mut self, linger: Duration) -> Conductor {
        self.linger = linger;
        self
    }

    /// The world.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// The world, to summarise it.
    pub fn world_mut(&mut self) -> &mut World {
        &mut self.world
    }

    /// Fill in the HCU's targets and set-points (read beside the bus) of the ECU samples
    /// taken at `t_us` since the scenario clock started (the last ones: samples are in
    /// time order).
    pub fn fill_targets(&mut self, t_us: u64, target_mpa: [f64; 4], setpoint_mpa: [f64; 4]) {
        for e in self.ecu.iter_mut().rev() {
            let us = (e.t_s * 1e6).round() as u64;
            if us > t_us {
                continue;
            }
            if us < t_us {
                break;
            }
            e.target_mpa = target_mpa;
            e.setpoint_mpa = setpoint_mpa;
        }
    }

    /// The ECU samples taken from the bus since the last drain, handed over in order
    /// (the held ones keep their room for the next).
    pub fn drain_ecu(&mut self) -> std::vec::Drain<'_, EcuSample> {
        self.ecu.drain(..)
    }

    /// The ECU samples taken from the bus.
    pub fn take_ecu(&mut self) -> Vec<EcuSample> {
        std::mem::take(&mut self.ecu)
    }

    /// When the scenario clock started (driver time).
    pub fn started(&self) -> Option<Instant> {
        self.started
    }

    /// True once the car has stood still (checked every 10 ms of scenario time) for the
    /// linger time, or the scenario's time is up.
    pub fn finished(&self) -> bool {
        self.stopped_at
            .is_some_and(|s| self.last_now.saturating_since(s) >= self.linger)
    }

    /// The scenario clock's zero on the node's clock.
    fn offset(&self) -> Duration {
        self.started
            .unwrap_or(Instant::ZERO)
            .saturating_since(Instant::ZERO)
    }

    fn local(&self, now: Instant) -> Instant {
        Instant::from_micros(
            now.saturating_since(self.started.unwrap_or(now))
                .as_micros(),
        )
    }
}

/// True when `frame` is a valid frame of `m` seen alone: the DBC's length, a right CRC
/// (E2E messages), every signal within its range and table. A frame that fails it (noise,
/// a sender with the wrong data ID or CRC) does not count as hearing its node.
fn valid_alone(m: &MessageInfo, frame: &Frame) -> bool {
    let data = frame.data();
    data.len() == usize::from(m.dlc)
        && m.e2e.is_none_or(|cfg| {
            dbc::e2e::Checker::default().check(&cfg, data) == dbc::e2e::E2eStatus::Initial
        })
        && m.signals
            .iter()
            .all(|s| s.raw_is_valid(s.extract_raw(data)))
}

impl Node for Conductor {
    fn id(&self) -> NodeId {
        self.world.id()
    }

    fn networks(&self) -> &'static [Network] {
        self.world.networks()
    }

    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        self.last_now = now;
        if let Some(m) = dbc::lookup(network, frame.id()) {
            if !self.heard.contains(&m.transmitter) && valid_alone(m, frame) {
                self.heard.push(m.transmitter);
                if self.expect.contains(&m.transmitter) {
                    tracing::info!(node = "PLANT", heard = m.transmitter.name(), "node heard");
                }
            }
            if m.name == VcuBrakeCmd::INFO.name {
                if let Ok(c) = VcuBrakeCmd::decode(frame.data()) {
                    self.vcu_mode = Some(c.brake_mode_reason);
                }
            }
            if m.name == HcuStatus::INFO.name && self.started.is_some() {
                if let Ok(s) = HcuStatus::decode(frame.data()) {
                    self.ecu.push(EcuSample {
                        t_s: self.local(now).as_secs_f64(),
                        target_mpa: [f64::NAN; 4],
                        setpoint_mpa: [f64::NAN; 4],
                        abs: runtime::WheelSet::from_fn(|k| s.abs_active_per_wheel()[k].is_set()),
                        hcu_mode: s.hcu_mode,
                        vcu_mode: self.vcu_mode,
                    });
                }
            }
        }
        if self.started.is_some() {
            let t = self.local(now);
            self.world.handle_frame(t, network, frame);
        }
    }

    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        self.last_now = now;
        if self.started.is_none() {
            let all = self.expect.iter().all(|n| self.heard.contains(n));
            if all || now >= Instant::ZERO + self.start_timeout {
                if all {
                    tracing::info!(
                        node = "PLANT",
                        "every expected node heard: the scenario clock starts"
                    );
                } else {
                    let missing: Vec<&str> = self
                        .expect
                        .iter()
                        .filter(|n| !self.heard.contains(n))
                        .map(|n| n.name())
                        .collect();
                    tracing::warn!(node = "PLANT", missing = ?missing, "start timeout: the scenario clock starts without them");
                }
                self.started = Some(now);
            } else {
                return;
            }
        }
        let t = self.local(now);
        self.world.poll(t, out);
        if self.stopped_at.is_none() && t >= self.check_at {
            while self.check_at <= t {
                self.check_at += CHECK_EVERY;
            }
            let stands = self.world.car().stopped();
            let over = match self.end {
                RunEnd::Stopped => stands,
                RunEnd::Released => stands && self.world.demand(t) <= 0.0,
                RunEnd::MaxTime => false,
            };
            if over {
                self.stopped_at = Some(now);
                tracing::debug!(node = "PLANT", t = %t, distance_m = self.world.car().distance_m, "the car stands");
            } else if t.saturating_since(Instant::ZERO) >= self.max_time {
                self.stopped_at = Some(now);
                tracing::debug!(node = "PLANT", t = %t, distance_m = self.world.car().distance_m, "the scenario's time is up");
            }
        }
        if self.hold && self.frozen.is_none() && self.finished() {
            self.frozen = Some(Box::new((self.world.clone(), self.ecu.len())));
            tracing::info!(
                node = "PLANT",
                "the run is over: the car stands on the bus until the plant is stopped"
            );
            runtime::logtime::set_shutdown();
        }
    }

    fn poll_at(&self) -> Instant {
        match self.started {
            None => self.last_now + Duration::from_millis(1),
            Some(t0) => t0 + Duration::from_micros(self.world.poll_at().as_micros()),
        }
    }

    fn transmits(&self, message: &MessageInfo) -> bool {
        self.world.transmits(message)
    }

    /// Everything the other nodes send: the world's inputs, every ECU's first frame (to
    /// start the clock) and `HCU_Status` (the ABS flags for the summary).
    fn receives(&self, message: &MessageInfo) -> bool {
        !message.lockstep_only && !self.transmits(message)
    }

    /// The world's inputs, their times on the node's clock.
    fn input_counters(&mut self) -> Vec<(&'static str, runtime::RxCounters)> {
        let by = self.offset();
        self.world
            .input_counters()
            .into_iter()
            .map(|(n, c)| (n, c.shifted(by)))
            .collect()
    }

    /// The world's fail-safes on the node's clock, the scenario's run (from the clock's
    /// start to the car's stop, or to now when stopped before), and whom it never heard.
    fn account(&self, now: Instant, report: &mut runtime::report::StopReport) {
        report.node = runtime::verdict::PLANT.to_string();
        let by = self.offset().as_micros();
        let local = self.local(now);
        let mut world = runtime::report::StopReport::default();
        self.world.account(local, &mut world);
        for mut f in world.fallbacks {
            f.first_us = f.first_us.map(|t| t + by);
            f.last_us = f.last_us.map(|t| t + by);
            report.fallbacks.push(f);
        }
        report.run = self.started.map(|s| runtime::report::Window {
            start_us: s.as_micros(),
            end_us: self.stopped_at.unwrap_or(now).as_micros(),
        });
        report.not_heard = self
            .expect
            .iter()
            .filter(|n| !self.heard.contains(n))
            .map(|n| n.name().to_string())
            .collect();
    }
}
