//! The pressure-tracking bench of paper §3.6 (Figure 11).
//!
//! Only the hydraulic unit and the HCU, on the memory bus, talking the
//! DBC's messages: the car's sensors read a car at rest, and a bench node standing in for the VCU sends
//! `VCU_BrakeCmd` in the decoupled mode with axle force targets made from a
//! target-pressure signal; the HCU's pressure controller drives the valves
//! over `HCU_ValveDriveFront/Rear`; the hydraulic unit answers with
//! `HU_WheelPressure`. The bench reads the true wheel pressures from the
//! plant and reports, per wheel:
//!
//! - fill delay: from the start of the demand until the pressure first
//!   exceeds 0.25 MPa;
//! - mean absolute tracking error from the fill until the end of the signal;
//! - ripple: peak-to-peak pressure over the last half of a hold at a constant
//!   target that follows the signal.

use dbc::vehicle::{vcu_brake_cmd, VcuBrakeCmd};
use dbc::{Frame, MessageInfo, Network, NodeId};
use hcu::{Hcu, HcuParams};
use runtime::membus::MemoryBus;
use runtime::{Instant, Node, Outbox, Tx};

use plant::hydraulic_node::HydraulicNode;
use plant::hydraulics::HydraulicParams;

/// Pressure above which a wheel counts as filled, MPa (the bench's definition).
pub const FILL_THRESHOLD_MPA: f64 = 0.25;

/// A target-pressure signal, the same for every wheel, from the demand's start.
#[derive(Clone, Debug, PartialEq)]
pub enum Signal {
    /// `peak/2 · (1 − cos 2π f t)`: from 0 to `peak_mpa` and back, `freq_hz`.
    Sine {
        /// Peak, MPa.
        peak_mpa: f64,
        /// Frequency, Hz.
        freq_hz: f64,
    },
    /// A ramp from 0 to `peak_mpa` over `period_s`, then back to 0 at once, repeated.
    Sawtooth {
        /// Peak, MPa.
        peak_mpa: f64,
        /// Period, s.
        period_s: f64,
    },
    /// Levels held for `dwell_s` each.
    Steps {
        /// Levels, MPa.
        levels_mpa: Vec<f64>,
        /// Time at each level, s.
        dwell_s: f64,
    },
    /// A constant target.
    Constant {
        /// Level, MPa.
        level_mpa: f64,
    },
}

impl Signal {
    /// Target at `t` seconds after the demand's start, MPa.
    pub fn at(&self, t: f64) -> f64 {
        if t < 0.0 {
            return 0.0;
        }
        match self {
            Signal::Sine { peak_mpa, freq_hz } => {
                peak_mpa / 2.0 * (1.0 - (2.0 * core::f64::consts::PI * freq_hz * t).cos())
            }
            Signal::Sawtooth { peak_mpa, period_s } => peak_mpa * (t / period_s).fract(),
            Signal::Steps {
                levels_mpa,
                dwell_s,
            } => {
                let k = (t / dwell_s) as usize;
                levels_mpa
                    .get(k)
                    .or(levels_mpa.last())
                    .copied()
                    .unwrap_or(0.0)
            }
            Signal::Constant { level_mpa } => *level_mpa,
        }
    }
}

/// What to run.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchConfig {
    /// The target signal.
    pub signal: Signal,
    /// Time before the demand starts (pump off, nothing commanded), s.
    pub lead_s: f64,
    /// How long the signal runs, s.
    pub signal_s: f64,
    /// Constant target held after the signal, for the ripple, MPa.
    pub hold_mpa: f64,
    /// How long the hold lasts, s; the ripple is taken over its second half.
    pub hold_s: f64,
    /// Hydraulic unit.
    pub hydraulics: HydraulicParams,
    /// HCU (PWM frequency in `hcu.pressure.pwm_hz`).
    pub hcu: HcuParams,
}

impl BenchConfig {
    /// The bench with `signal` and the paper's parameters.
    pub fn new(signal: Signal, signal_s: f64) -> BenchConfig {
        BenchConfig {
            signal,
            lead_s: 0.1,
            signal_s,
            hold_mpa: 3.0,
            hold_s: 1.0,
            hydraulics: HydraulicParams::paper(),
            hcu: HcuParams::default(),
        }
    }

    /// Target at absolute bench time `t`, MPa.
    pub fn target_at(&self, t: f64) -> f64 {
        let s = t - self.lead_s;
        if s < 0.0 {
            0.0
        } else if s < self.signal_s {
            self.signal.at(s)
        } else {
            self.hold_mpa
        }
    }

    /// Bench duration, s.
    pub fn duration_s(&self) -> f64 {
        self.lead_s + self.signal_s + self.hold_s
    }
}

/// The §3.6 sine at 0–4, 0–5 and 0–6 MPa, 1 Hz, each started at five phases of the
/// 11.1 ms PWM period against the 5 ms control step: one bench run is deterministic, and a
/// loop whose smallest pulses dither can meet a bound at one phase by luck. Fifteen
/// configurations with the paper's parameters.
pub fn sine_variants() -> impl Iterator<Item = BenchConfig> {
    [0.1, 0.1033, 0.1071, 0.1102, 0.0957]
        .into_iter()
        .flat_map(|lead_s| {
            [4.0, 5.0, 6.0].into_iter().map(move |peak_mpa| {
                let mut cfg = BenchConfig::new(
                    Signal::Sine {
                        peak_mpa,
                        freq_hz: 1.0,
                    },
                    2.0,
                );
                cfg.lead_s = lead_s;
                cfg
            })
        })
}

/// Results for one wheel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WheelReport {
    /// From the demand's start until the pressure first exceeds 0.25 MPa, s.
    pub fill_delay_s: Option<f64>,
    /// Mean |p − target| from the fill to the end of the signal, MPa.
    pub tracking_error_mean_mpa: f64,
    /// Peak-to-peak pressure over the last half of the hold, MPa.
    pub ripple_pp_mpa: f64,
    /// Mean pressure over the last half of the hold, MPa.
    pub hold_mean_mpa: f64,
}

/// Results of a bench run.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchReport {
    /// FL, FR, RL, RR.
    pub wheels: [WheelReport; 4],
    /// Frames exchanged.
    pub frames: u64,
    /// Newton steps that did not converge.
    pub unconverged_steps: u64,
}

/// Why a bench run failed.
#[derive(Debug)]
pub enum BenchError {
    /// The memory bus stopped.
    Bus(runtime::membus::BusError),
    /// The model produced a non-finite state.
    Model(plant::hydraulics::NonFinite),
}

impl core::fmt::Display for BenchError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            BenchError::Bus(e) => write!(f, "{e}"),
            BenchError::Model(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for BenchError {}

/// Stands in for the VCU: sends the decoupled-mode braking command.
#[derive(Debug)]
struct BenchVcu {
    cfg: BenchConfig,
    tx: Tx<VcuBrakeCmd>,
    front_gain_n_per_mpa: f64,
    rear_gain_n_per_mpa: f64,
}

impl Node for BenchVcu {
    fn id(&self) -> NodeId {
        NodeId::Vcu
    }
    fn networks(&self) -> &'static [Network] {
        &[Network::Vehicle]
    }
    fn handle_frame(&mut self, _now: Instant, _network: Network, _frame: &Frame) {}
    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        if self.tx.due(now) {
            let t = now.as_secs_f64();
            let p = self.cfg.target_at(t);
            let active = t >= self.cfg.lead_s;
            let cmd = VcuBrakeCmd {
                brake_mode: vcu_brake_cmd::BrakeMode::Regenerative,
                mode_valve_cmd: if active {
                    vcu_brake_cmd::ModeValveCmd::Decoupled
                } else {
                    vcu_brake_cmd::ModeValveCmd::MasterCylinder
                },
                pump_cmd: if active {
                    vcu_brake_cmd::PumpCmd::On
                } else {
                    vcu_brake_cmd::PumpCmd::Off
                },
                front_hyd_force_tgt_n: p * self.front_gain_n_per_mpa,
                rear_hyd_force_tgt_n: p * self.rear_gain_n_per_mpa,
                brake_strength_req: 0.0,
                clutch_cmd: vcu_brake_cmd::ClutchCmd::Disengaged,
                brake_mode_reason: vcu_brake_cmd::BrakeModeReason::Regenerative,
            }
            .saturating();
            let _ = self.tx.send(&cmd, out);
        }
    }
    fn poll_at(&self) -> Instant {
        self.tx.poll_at()
    }
    fn transmits(&self, m: &MessageInfo) -> bool {
        m.transmitter == NodeId::Vcu
    }
}

/// Stands in for the sensors of a car at rest on the bench: wheel speeds and the
/// over-ground speed read zero, so that the HCU's inputs are alive (its ABS has nothing
/// to do at standstill). No pedal: the bench commands pressures without a driver, and a
/// pedal at rest under a braking command is what the HCU refuses as implausible
/// (`hcu::command`).
#[derive(Debug)]
struct BenchSensors {
    wss: Tx<dbc::io::WssWheelSpeed>,
    speed: Tx<dbc::vehicle::SnsSpeed>,
    inertial: Tx<dbc::vehicle::SnsInertial>,
}

impl Node for BenchSensors {
    fn id(&self) -> NodeId {
        NodeId::Sim
    }
    fn networks(&self) -> &'static [Network] {
        &[Network::Vehicle, Network::Io]
    }
    fn handle_frame(&mut self, _now: Instant, _network: Network, _frame: &Frame) {}
    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        if self.wss.due(now) {
            let _ = self.wss.send(&dbc::io::WssWheelSpeed::default(), out);
        }
        if self.speed.due(now) {
            let _ = self.speed.send(
                &dbc::vehicle::SnsSpeed {
                    vehicle_speed_kmh: 0.0,
                    long_accel_mps2: 0.0,
                },
                out,
            );
        }
        if self.inertial.due(now) {
            let _ = self.inertial.send(
                &dbc::vehicle::SnsInertial {
                    long_accel_mps2: 0.0,
                    yaw_rate_radps: 0.0,
                    lat_accel_mps2: 0.0,
                    steer_angle_rad: 0.0,
                },
                out,
            );
        }
    }
    fn poll_at(&self) -> Instant {
        self.wss
            .poll_at()
            .min(self.speed.poll_at())
            .min(self.inertial.poll_at())
    }
    fn transmits(&self, m: &MessageInfo) -> bool {
        matches!(m.transmitter, NodeId::Sns | NodeId::Wss)
    }
}

/// Run the bench.
pub fn run(cfg: &BenchConfig) -> Result<BenchReport, BenchError> {
    run_traced(cfg).map(|(r, _)| r)
}

/// Run the bench and return the recorded samples (every 0.5 ms) too.
pub fn run_traced(
    cfg: &BenchConfig,
) -> Result<(BenchReport, Vec<plant::hydraulic_node::Sample>), BenchError> {
    let g = cfg.hcu.geometry;
    let mut vcu = BenchVcu {
        front_gain_n_per_mpa: 2.0 * g.wheel_gain_n_per_pa(true) * 1e6,
        rear_gain_n_per_mpa: 2.0 * g.wheel_gain_n_per_pa(false) * 1e6,
        cfg: cfg.clone(),
        tx: Tx::new(Instant::ZERO),
    };
    let mut sensors = BenchSensors {
        wss: Tx::new(Instant::ZERO),
        speed: Tx::new(Instant::ZERO),
        inertial: Tx::new(Instant::ZERO),
    };
    let mut hcu = Hcu::with_params(Instant::ZERO, cfg.hcu);
    let every_us = 500;
    let n = (cfg.duration_s() * 1e6 / every_us as f64) as usize + 2;
    let mut hu = HydraulicNode::new(Instant::ZERO, cfg.hydraulics, every_us, n);
    let mut bus = MemoryBus::new();
    let end = Instant::from_micros((cfg.duration_s() * 1e6) as u64);
    bus.run_until(&mut [&mut vcu, &mut sensors, &mut hcu, &mut hu], end)
        .map_err(BenchError::Bus)?;
    if let Some(e) = hu.error() {
        return Err(BenchError::Model(e));
    }
    let trace = hu.trace();
    let mut wheels = [WheelReport {
        fill_delay_s: None,
        tracking_error_mean_mpa: 0.0,
        ripple_pp_mpa: 0.0,
        hold_mean_mpa: 0.0,
    }; 4];
    let signal_end = cfg.lead_s + cfg.signal_s;
    let hold_from = signal_end + cfg.hold_s / 2.0;
    for (k, w) in wheels.iter_mut().enumerate() {
        let mut fill_t = None;
        let (mut err_sum, mut err_n) = (0.0, 0usize);
        let (mut lo, mut hi, mut sum, mut cnt) = (f64::MAX, f64::MIN, 0.0, 0usize);
        for s in trace {
            let t = s.t_us as f64 * 1e-6;
            let p = s.wheel_pa[k] * 1e-6;
            if fill_t.is_none() && t >= cfg.lead_s && p > FILL_THRESHOLD_MPA {
                fill_t = Some(t);
            }
            if let Some(tf) = fill_t {
                if t >= tf && t < signal_end {
                    err_sum += (p - cfg.target_at(t)).abs();
                    err_n += 1;
                }
            }
            if t >= hold_from {
                lo = lo.min(p);
                hi = hi.max(p);
                sum += p;
                cnt += 1;
            }
        }
        w.fill_delay_s = fill_t.map(|t| t - cfg.lead_s);
        w.tracking_error_mean_mpa = if err_n > 0 {
            err_sum / err_n as f64
        } else {
            f64::NAN
        };
        w.ripple_pp_mpa = if cnt > 0 { hi - lo } else { f64::NAN };
        w.hold_mean_mpa = if cnt > 0 { sum / cnt as f64 } else { f64::NAN };
    }
    let report = BenchReport {
        wheels,
        frames: bus.stats().frames,
        unconverged_steps: hu.unit().unconverged_steps(),
    };
    Ok((report, trace.to_vec()))
}
