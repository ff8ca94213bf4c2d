//! The whole plant as one node: hydraulic unit, car, driver, and the DBC
//! nodes that stand for hardware and the car's other units (BCU, TCU, SNS on
//! the vehicle network; HU, WSS, INV on the hardware I/O network).
//!
//! The physics advances in chassis steps (`chassis_step_s`, a whole number
//! of hydraulic steps); each chassis step runs the hydraulic unit's steps and
//! then the car with their mean wheel pressures. Inputs from the bus take
//! effect from the next step after they arrive; outputs are sampled at the
//! DBC cycle times. No allocation happens in the step loop (the optional
//! trace is reserved up front).
//!
//! Fail-safes of the hardware, applied by the plant itself when a command
//! message stops arriving (three cycle times):
//! - valve drive lost: every valve de-energised, pump off (the master cylinder brakes);
//! - inverter command lost: zero motor torque;
//! - CVT command lost: the ratio holds.

use dbc::io::{
    self, HuStatus, HuWheelPressure, InvSpeed, InvStatus, McuInverterCmd, WssWheelSpeed,
};
use dbc::vehicle::{self, BcuStatus, SnsPedal, SnsSpeed, TcuStatus, VcuCvtCmd};
use dbc::{Frame, MessageInfo, Network, NodeId};
use runtime::health::{Health, RxEvent};
use runtime::{Instant, Node, Outbox, Rx, Tx};

use crate::hydraulics::{HydraulicParams, HydraulicUnit, NonFinite};
use crate::params::{params, Range, Section};
use crate::vehicle::{Car, CarParams, Initial, MotorCommand, Road};

mod driver;
mod sample;
pub use driver::{check_profile, Driver, Steering, PREVIEW_MIN_M, STRENGTH_MAX};
pub use sample::WorldSample;

params! {
    /// Numerics of the whole plant.
    pub struct PlantNumerics {
        /// Step of the car, powertrain and battery; a whole number of hydraulic steps.
        chassis_step_s: "s", "proposed (1 ms: the body's and motors' time constants are ≥ 10 ms)", Range::between(1e-5, 0.01), 1e-3;
    }
}

/// Every parameter of the plant.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlantParams {
    /// Hydraulic unit.
    pub hydraulics: HydraulicParams,
    /// Car.
    pub car: CarParams,
    /// `[plant_numerics]`
    pub numerics: PlantNumerics,
}

impl PlantParams {
    /// The paper's values with the proposed ones where it has none.
    pub fn paper() -> PlantParams {
        PlantParams {
            hydraulics: HydraulicParams::paper(),
            car: CarParams::default(),
            numerics: PlantNumerics::default(),
        }
    }

    /// The names of the parameter sections (`[body]`, `[params.body]` in a scenario).
    pub fn section_names() -> Vec<&'static str> {
        let mut p = PlantParams::paper();
        let mut names: Vec<&'static str> = p.hydraulics.sections().map(|(n, _)| n).to_vec();
        names.extend(p.car.sections().map(|(n, _)| n));
        names.push("plant_numerics");
        names
    }

    /// Apply a TOML text (all or nothing) and check the result.
    pub fn apply_toml(&mut self, text: &str, file: &str) -> Result<(), crate::params::ParamError> {
        let doc = crate::params::parse(text, file)?;
        self.apply_table(doc.get_ref(), text, file, "")
    }

    /// Apply a parsed table of parameter sections (all or nothing) and check the result.
    pub fn apply_table(
        &mut self,
        doc: &toml::de::DeTable<'_>,
        text: &str,
        file: &str,
        prefix: &str,
    ) -> Result<(), crate::params::ParamError> {
        let mut next = *self;
        crate::params::apply_table(doc, text, file, prefix, &mut next.sections())?;
        let cross = next
            .hydraulics
            .check()
            .and_then(|()| next.car.check())
            .and_then(|()| next.check());
        cross.map_err(|reason| crate::params::ParamError {
            file: file.to_string(),
            line: 0,
            field: String::new(),
            reason,
        })?;
        *self = next;
        Ok(())
    }

    /// Every section, by its name in a parameter file (`[params.NAME]`): the hydraulic
    /// unit's, the car's and the plant's numerics.
    pub fn sections(&mut self) -> [(&'static str, &mut dyn Section); 17] {
        let [a, b, c, d, e, f, g, h, i, j] = self.hydraulics.sections();
        let [k, l, m, n, o, p] = self.car.sections();
        [
            a,
            b,
            c,
            d,
            e,
            f,
            g,
            h,
            i,
            j,
            k,
            l,
            m,
            n,
            o,
            p,
            ("plant_numerics", &mut self.numerics),
        ]
    }

    /// Checks across the plant.
    pub fn check(&self) -> Result<(), String> {
        let n = self.numerics.chassis_step_s / self.hydraulics.numerics.hydraulic_step_s;
        if (n - n.round()).abs() > 1e-9 || n.round() < 1.0 {
            return Err("plant_numerics.chassis_step_s must be a whole multiple of hydraulic_numerics.hydraulic_step_s".into());
        }
        Ok(())
    }
}

/// The plant node.
#[derive(Clone, Debug)]
pub struct World {
    params: PlantParams,
    initial: Initial,
    hu: HydraulicUnit,
    car: Car,
    driver: Driver,
    pedal_gain_pa_per_n: f64,
    brake_gain_n_per_pa: f64,
    hydraulic_per_chassis: u64,
    chassis_us: u64,
    t_us: u64,
    valve_drive: crate::valve_drive::ValveDrive,
    inverter: Rx<McuInverterCmd>,
    cvt: Rx<VcuCvtCmd>,
    /// With a real HCU and its own hydraulics: the wheel pressures it reports, and the
    /// last valid ones, Pa (`None`: the plant's own hydraulic model brakes the car).
    external: Option<(Rx<dbc::vehicle::HcuWheelPressure>, [f64; 4])>,
    bcu_tx: Tx<BcuStatus>,
    tcu_tx: Tx<TcuStatus>,
    pedal_tx: Tx<SnsPedal>,
    speed_tx: Tx<SnsSpeed>,
    inertial_tx: Tx<vehicle::SnsInertial>,
    pressure_tx: Tx<HuWheelPressure>,
    wss_tx: Tx<WssWheelSpeed>,
    hu_tx: Tx<HuStatus>,
    inv_status_tx: Tx<InvStatus>,
    inv_speed_tx: Tx<InvSpeed>,
    error: Option<NonFinite>,
    trace: Vec<WorldSample>,
    trace_every_us: u64,
    trace_next_us: u64,
    /// The trace is drained as the run goes ([`World::stream_trace`]).
    trace_streamed: bool,
    /// The hardware fail-safes after their command had been received: the valves
    /// de-energised (valve drive lost), the inverters off, the CVT holding its ratio.
    failsafe: [runtime::report::Episodes; 3],
}

/// What each of [`World`]'s fail-safes is, for the stop report.
const FAILSAFES: [&str; 3] = [
    "hardware fail-safe: valves de-energised (valve drive lost)",
    "hardware fail-safe: inverters off (MCU_InverterCmd lost)",
    "hardware fail-safe: CVT holds its ratio (VCU_CvtCmd lost)",
];

const NETWORKS: &[Network] = &[Network::Vehicle, Network::Io];

/// Samples a streamed trace holds between drains ([`World::stream_trace`]): 10 s at 10 ms.
pub const STREAM_CHUNK: usize = 1024;

impl World {
    /// A plant at `init` on `road` with `driver`, the first frames at `start`.
    /// `trace_every_us` > 0 records a sample that often, for `duration_s` (reserved now).
    pub fn new(
        start: Instant,
        p: PlantParams,
        init: Initial,
        road: Road,
        driver: Driver,
        trace_every_us: u64,
        duration_s: f64,
    ) -> World {
        let hu = HydraulicUnit::new(p.hydraulics);
        let car = Car::new(p.car, p.hydraulics.brakes, init, road);
        let m = &p.hydraulics.master;
        let area = core::f64::consts::PI * m.diameter_m * m.diameter_m / 4.0;
        let torques = car.brake_torques(&[1.0; 4]);
        let brake_gain = torques.iter().sum::<f64>() / p.car.wheel.radius_m;
        let ratio = (p.numerics.chassis_step_s / p.hydraulics.numerics.hydraulic_step_s)
            .round()
            .max(1.0) as u64;
        let cap = if trace_every_us > 0 {
            (duration_s * 1e6 / trace_every_us as f64) as usize + 2
        } else {
            0
        };
        World {
            params: p,
            initial: init,
            chassis_us: hu.step_us() * ratio,
            hydraulic_per_chassis: ratio,
            hu,
            car,
            driver,
            pedal_gain_pa_per_n: m.pedal_ratio * m.servo_ratio / area,
            brake_gain_n_per_pa: brake_gain,
            t_us: 0,
            valve_drive: crate::valve_drive::ValveDrive::new(start),
            inverter: Rx::new(start),
            cvt: Rx::new(start),
            external: None,
            failsafe: Default::default(),
            bcu_tx: Tx::new(start),
            tcu_tx: Tx::new(start),
            pedal_tx: Tx::new(start),
            speed_tx: Tx::new(start),
            inertial_tx: Tx::new(start),
            pressure_tx: Tx::new(start),
            wss_tx: Tx::new(start),
            hu_tx: Tx::new(start),
            inv_status_tx: Tx::new(start),
            inv_speed_tx: Tx::new(start),
            error: None,
            trace: Vec::with_capacity(cap),
            trace_every_us,
            trace_next_us: 0,
            trace_streamed: false,
        }
    }

    /// For a real HCU with its own hydraulic unit: brake the car with the wheel pressures
    /// the HCU reports in `HCU_WheelPressure` instead of the plant's hydraulic model (which
    /// then stands idle). When the report times out, the last valid pressures hold: the
    /// plant cannot know better. The I/O network is then not the HCU's (it has wires); the
    /// plant's I/O frames carry the idle model.
    pub fn with_external_hydraulics(mut self, start: Instant) -> World {
        self.external = Some((Rx::new(start), [0.0; 4]));
        self
    }

    /// True when the wheel pressures come from the HCU's reports.
    pub fn external_hydraulics(&self) -> bool {
        self.external.is_some()
    }

    /// The parameters.
    pub fn params(&self) -> &PlantParams {
        &self.params
    }

    /// The initial state.
    pub fn initial(&self) -> Initial {
        self.initial
    }

    /// The car.
    pub fn car(&self) -> &Car {
        &self.car
    }

    /// The hydraulic unit.
    pub fn hydraulics(&self) -> &HydraulicUnit {
        &self.hu
    }

    /// The hydraulic unit, to drive it directly (benchmarks, tests).
    pub fn hydraulics_mut(&mut self) -> &mut HydraulicUnit {
        &mut self.hu
    }

    /// The car, to drive it directly (benchmarks, tests).
    pub fn car_mut(&mut self) -> &mut Car {
        &mut self.car
    }

    /// The error that stopped the physics, if any.
    pub fn error(&self) -> Option<NonFinite> {
        self.error
    }

    /// Recorded samples.
    pub fn trace(&self) -> &[WorldSample] {
        &self.trace
    }

    /// The recorded samples, handed over (the world records no more: its trace is left
    /// empty, with no capacity).
    pub fn take_trace(&mut self) -> Vec<WorldSample> {
        std::mem::take(&mut self.trace)
    }

    /// Hold only a few samples from now on, for a caller that takes them as the run goes
    /// ([`World::drain_trace`], e.g. every 10 ms): the trace's memory no longer grows with
    /// the run's length (a caller that drains less often than every
    /// [`STREAM_CHUNK`] samples makes the trace grow, nothing is lost).
    pub fn stream_trace(&mut self) {
        self.trace_streamed = true;
        let mut held = Vec::with_capacity(STREAM_CHUNK.max(self.trace.len()));
        held.append(&mut self.trace);
        self.trace = held;
    }

    /// The samples recorded since the last drain, handed over in order.
    pub fn drain_trace(&mut self) -> std::vec::Drain<'_, WorldSample> {
        self.trace.drain(..)
    }

    /// Simulated time, s.
    pub fn time_s(&self) -> f64 {
        self.t_us as f64 * 1e-6
    }

    /// Pedal force that makes the master cylinder brake the car at strength z in a static, conventional stop, N.
    pub fn pedal_force_for(&self, z: f64) -> f64 {
        let g = self.car.params().body.mass_kg * self.car.params().body.gravity_mps2;
        (g * z / self.brake_gain_n_per_pa) / self.pedal_gain_pa_per_n
    }

    /// Pedal travel of a static, conventional application at braking strength z, m:
    /// the fluid the four calipers take at the master-cylinder pressure that
    /// brakes the car at z, over the bore, times the lever ratio. The stroke
    /// simulator is sized to give the same travel in the decoupled mode.
    pub fn static_pedal_travel_m(&self, z: f64) -> f64 {
        let g = self.car.params().body.mass_kg * self.car.params().body.gravity_mps2;
        let p = g * z.max(0.0) / self.brake_gain_n_per_pa;
        let v: f64 = self
            .hu
            .front
            .wheels
            .iter()
            .chain(self.hu.rear.wheels.iter())
            .map(|w| w.volume_at_m3(p))
            .sum();
        let m = &self.hu.params().master;
        let area = core::f64::consts::PI * m.diameter_m * m.diameter_m / 4.0;
        v / area * m.pedal_ratio
    }

    /// Pedal travel now, m.
    pub fn pedal_travel_m(&self) -> f64 {
        let m = &self.hu.params().master;
        let area = core::f64::consts::PI * m.diameter_m * m.diameter_m / 4.0;
        (self.hu.master_volume_m3() / area * m.pedal_ratio).max(0.0)
    }

    /// Advance the physics to `now` in whole chassis steps.
    pub fn advance(&mut self, now: Instant) {
        if self.error.is_some() {
            return;
        }
        while self.t_us + self.chassis_us <= now.as_micros() {
            if let Err(e) = self.chassis_step() {
                tracing::error!(node = "PLANT", "{e}");
                self.error = Some(e);
                return;
            }
        }
    }

    fn chassis_step(&mut self) -> Result<(), NonFinite> {
        let t = self.t_us as f64 * 1e-6;
        let z = self.driver.z_at(t).max(0.0);
        let c = &self.car;
        let steer = self.driver.steer.angle(
            t,
            (c.x_m, c.y_m, c.heading_rad),
            c.speed_mps,
            c.params().body.wheelbase_m,
            c.steer_rad,
            self.chassis_us as f64 * 1e-6,
        );
        self.car.set_steer(steer);
        // The state at the start of the step, on the sample grid (0, 10 ms, ...).
        if self.trace_every_us > 0 && self.t_us >= self.trace_next_us {
            self.trace_next_us = self.t_us + self.trace_every_us;
            self.record(z);
        }
        if let Some((rx, held)) = &mut self.external {
            if let Some(p) = rx.get() {
                *held = [
                    p.pressure_fl_mpa * 1e6,
                    p.pressure_fr_mpa * 1e6,
                    p.pressure_rl_mpa * 1e6,
                    p.pressure_rr_mpa * 1e6,
                ];
            }
            let mean = *held;
            self.car.step(self.chassis_us as f64 * 1e-6, &mean)?;
            self.t_us += self.chassis_us;
            return Ok(());
        }
        self.hu.set_pedal_force(self.pedal_force_for(z));
        let mut sum = [0.0; 4];
        for _ in 0..self.hydraulic_per_chassis {
            self.hu.step()?;
            let p = self.hu.wheel_pressures_pa();
            for k in 0..4 {
                sum[k] += p[k];
            }
        }
        let n = self.hydraulic_per_chassis as f64;
        let mean = [sum[0] / n, sum[1] / n, sum[2] / n, sum[3] / n];
        self.car.step(self.chassis_us as f64 * 1e-6, &mean)?;
        self.t_us += self.chassis_us;
        Ok(())
    }

    /// The driver's braking demand z at `now` (node time).
    pub fn demand(&self, now: Instant) -> f64 {
        self.driver.z_at(now.as_secs_f64()).max(0.0)
    }

    fn refresh(&mut self, now: Instant) {
        // The valve drive and its hardware fail-safe (`valve_drive`), then the other commands.
        self.valve_drive.update("PLANT", now);
        let inputs: [&mut dyn Health; 2] = [&mut self.inverter, &mut self.cvt];
        runtime::health::update_each(inputs, now, |h, e| match e {
            RxEvent::TimedOut { .. } => tracing::warn!(
                node = "PLANT",
                input = h.info().name,
                "command lost: hardware fail-safe applies"
            ),
            RxEvent::BecameValid => {
                tracing::info!(node = "PLANT", input = h.info().name, "command valid")
            }
        });
        if let Some((rx, _)) = &mut self.external {
            let report = [rx as &mut dyn Health];
            runtime::health::update_each(report, now, |_, e| match e {
                RxEvent::TimedOut { .. } => tracing::warn!(
                    node = "PLANT",
                    "HCU_WheelPressure lost: the wheel pressures hold at the last report"
                ),
                RxEvent::BecameValid => {
                    tracing::info!(node = "PLANT", "wheel pressures from HCU_WheelPressure")
                }
            });
        }
        let lost =
            |h: &dyn Health| h.validity() == runtime::Validity::Timeout && h.counters().stale > 0;
        let [front, rear] = self.valve_drive.health();
        let lost = [
            lost(front) || lost(rear),
            lost(&self.inverter),
            lost(&self.cvt),
        ];
        for (e, lost) in self.failsafe.iter_mut().zip(lost) {
            e.set(now, lost);
        }
        let cmd = self.valve_drive.commands();
        if cmd != *self.hu.commands() {
            self.hu.apply(&cmd);
        }
        let motor = match self.inverter.get() {
            Some(c) => MotorCommand {
                enabled: c.inverter_enable == io::mcu_inverter_cmd::InverterEnable::Enabled,
                front_nm: c.front_trq_cmd_nm,
                rear_nm: c.rear_trq_cmd_nm,
            },
            None => MotorCommand::default(),
        };
        self.car.set_motor_command(motor);
        if let Some(c) = self.cvt.get() {
            self.car.set_cvt_target(c.cvt_ratio_tgt);
        } else {
            let hold = self.car.cvt_ratio;
            self.car.set_cvt_target(hold);
        }
    }

    fn send(&mut self, now: Instant, out: &mut Outbox) {
        self.send_vehicle(now, out);
        self.send_io(now, out);
    }

    /// The vehicle network's messages that are due: battery, transmission, pedal, speed,
    /// inertial sensors.
    fn send_vehicle(&mut self, now: Instant, out: &mut Outbox) {
        let c = &self.car;
        let bp = c.params().battery;
        if self.bcu_tx.due(now) {
            let allowed = c.soc < bp.charge_soc_limit;
            let m = BcuStatus {
                soc_pct: c.soc * 100.0,
                pack_voltage_v: c.battery_voltage_v,
                pack_current_a: c.battery_current_a,
                charge_power_limit_kw: if allowed {
                    bp.max_charge_power_w / 1000.0
                } else {
                    0.0
                },
                charge_allowed: if allowed {
                    vehicle::bcu_status::ChargeAllowed::Allowed
                } else {
                    vehicle::bcu_status::ChargeAllowed::NotAllowed
                },
            }
            .saturating();
            let _ = self.bcu_tx.send(&m, out);
        }
        if self.tcu_tx.due(now) {
            let m = TcuStatus {
                clutch_state: vehicle::tcu_status::ClutchState::Disengaged,
                cvt_ratio_act: c.cvt_ratio,
            }
            .saturating();
            let _ = self.tcu_tx.send(&m, out);
        }
        if self.pedal_tx.due(now) {
            let travel_mm = self.pedal_travel_m() * 1e3;
            // The brake-light switch closes at the pedal's first movement (proposed: 0.2 mm at the pad).
            let m = SnsPedal {
                brake_switch: if travel_mm > 0.2 {
                    vehicle::sns_pedal::BrakeSwitch::Pressed
                } else {
                    vehicle::sns_pedal::BrakeSwitch::Released
                },
                pedal_travel_mm: travel_mm,
            }
            .saturating();
            let _ = self.pedal_tx.send(&m, out);
        }
        if self.speed_tx.due(now) {
            let m = SnsSpeed {
                vehicle_speed_kmh: c.speed_mps * 3.6,
                long_accel_mps2: c.accel_mps2,
            }
            .saturating();
            let _ = self.speed_tx.send(&m, out);
        }
        if self.inertial_tx.due(now) {
            let m = vehicle::SnsInertial {
                // The accelerometer reads the body's acceleration (a level road: no grade).
                long_accel_mps2: c.accel_mps2,
                yaw_rate_radps: c.yaw_rate_radps,
                lat_accel_mps2: c.lateral_accel_mps2,
                steer_angle_rad: c.steer_rad,
            }
            .saturating();
            let _ = self.inertial_tx.send(&m, out);
        }
    }

    /// The I/O network's messages that are due: the hydraulic unit's sensors, the wheel
    /// speeds, the inverter's state and speeds.
    fn send_io(&mut self, now: Instant, out: &mut Outbox) {
        let c = &self.car;
        if self.pressure_tx.due(now) {
            let s = self.hu.sensors_pa();
            let mut m = HuWheelPressure::default();
            m.set_pressure_per_wheel_mpa(core::array::from_fn(|k| s[k] * 1e-6));
            let m = m.saturating();
            let _ = self.pressure_tx.send(&m, out);
        }
        if self.wss_tx.due(now) {
            let mut m = WssWheelSpeed::default();
            m.set_wheel_speed_per_wheel_radps(c.omega_radps);
            let m = m.saturating();
            let _ = self.wss_tx.send(&m, out);
        }
        if self.hu_tx.due(now) {
            let m = HuStatus {
                master_cyl_pressure_mpa: self.hu.sensors_pa()[4] * 1e-6,
                pump_speed_rpm: self.hu.pump_rpm().round(),
                accumulator_volume_cm3: self.hu.accumulator_m3() * 1e6,
                simulator_travel_mm: self.hu.simulator_travel_m() * 1e3,
            }
            .saturating();
            let _ = self.hu_tx.send(&m, out);
        }
        if self.inv_status_tx.due(now) {
            let enabled = self.inverter.get().is_some_and(|c| {
                c.inverter_enable == io::mcu_inverter_cmd::InverterEnable::Enabled
            });
            let m = InvStatus {
                inverter_state: if enabled {
                    io::inv_status::InverterState::Running
                } else {
                    io::inv_status::InverterState::Off
                },
                front_trq_act_nm: c.motor_torque_nm[0],
                rear_trq_act_nm: c.motor_torque_nm[1],
                dc_current_a: c.battery_current_a,
            }
            .saturating();
            let _ = self.inv_status_tx.send(&m, out);
        }
        if self.inv_speed_tx.due(now) {
            let rpm = |w: f64| w * 30.0 / core::f64::consts::PI;
            let m = InvSpeed {
                front_motor_speed_rpm: rpm(c.motor_speed_radps[0]),
                rear_motor_speed_rpm: rpm(c.motor_speed_radps[1]),
                dc_link_voltage_v: c.battery_voltage_v,
            }
            .saturating();
            let _ = self.inv_speed_tx.send(&m, out);
        }
    }
}

impl Node for World {
    fn id(&self) -> NodeId {
        NodeId::Hu
    }

    fn networks(&self) -> &'static [Network] {
        NETWORKS
    }

    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        self.advance(now);
        let taken = match network {
            Network::Io => self.valve_drive.offer(now, frame) || self.inverter.offer(now, frame),
            Network::Vehicle => {
                self.cvt.offer(now, frame)
                    || self
                        .external
                        .as_mut()
                        .is_some_and(|(rx, _)| rx.offer(now, frame))
            }
        };
        if taken {
            self.refresh(now);
        }
    }

    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        self.advance(now);
        self.refresh(now);
        self.send(now, out);
    }

    fn poll_at(&self) -> Instant {
        [
            self.bcu_tx.poll_at(),
            self.tcu_tx.poll_at(),
            self.pedal_tx.poll_at(),
            self.speed_tx.poll_at(),
            self.inertial_tx.poll_at(),
            self.pressure_tx.poll_at(),
            self.wss_tx.poll_at(),
            self.hu_tx.poll_at(),
            self.inv_status_tx.poll_at(),
            self.inv_speed_tx.poll_at(),
        ]
        .into_iter()
        .min()
        .unwrap_or(Instant::ZERO)
    }

    fn transmits(&self, message: &MessageInfo) -> bool {
        crate::PLANT_NODES.contains(&message.transmitter)
    }

    fn receives(&self, message: &MessageInfo) -> bool {
        !message.lockstep_only
            && message
                .receivers
                .iter()
                .any(|r| crate::PLANT_NODES.contains(r))
    }

    fn account(&self, now: Instant, report: &mut runtime::report::StopReport) {
        for (what, e) in FAILSAFES.iter().zip(&self.failsafe) {
            report
                .fallbacks
                .push(runtime::report::FallbackReport::new(what, e, now));
        }
    }

    fn input_counters(&mut self) -> Vec<(&'static str, runtime::RxCounters)> {
        let [front, rear] = self.valve_drive.health();
        let mut inputs: Vec<&dyn runtime::health::Health> =
            vec![front, rear, &self.inverter, &self.cvt];
        if let Some((rx, _)) = &self.external {
            inputs.push(rx);
        }
        inputs
            .into_iter()
            .map(|h| (h.info().name, *h.counters()))
            .collect()
    }
}
