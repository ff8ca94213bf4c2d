//! Pre-fill: the calipers' clearance taken up while the driver's foot is still on its way.
//!
//! In a panic stop the pedal moves fast long before it has moved far: for its first
//! millimetres the VCU's pedal map asks for next to nothing (z 0.02 at 8 mm), which the
//! motors brake, and brake assist acts only past `brake_assist_min_travel_mm`. The calipers
//! meanwhile stand empty, and when the full demand comes their clearance (0.3 cm³ a front
//! caliper by 0.2 MPa, `plant::hydraulics::caliper`) takes the first 30-40 ms of the build.
//! So a pedal pressed faster than `prefill_rate_mm_per_s` (on the sensor's clock, as the
//! VCU's brake assist takes it) raises every wheel's target to at least `prefill_mpa` (off
//! by default: [`PrefillParams::prefill_mpa`] says what it costs), in the coordinated mode, for `prefill_s` at most or until the pedal is back at rest; a
//! target above it (the VCU's) is the target. Once over, a pre-fill comes again only after
//! the pedal has been at rest. What it brakes is small: 0.3 MPa on the four wheels is
//! about 500 N, 3 % of the car's weight, for a fraction of a second, well within the VCU's
//! plausibility bound on the hydraulic force (1,500 N).

/// The pre-fill's calibration (`[params.hcu]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PrefillParams {
    /// Each wheel's pressure while pre-filling, MPa; 0: no pre-fill. Proposed: 0 (off),
    /// for what it costs on split μ. 0.3 (past the calipers' clearance, the bench's fill
    /// threshold 0.25 MPa with a margin) takes the emergency grid's worst stop from the
    /// step from 1.438 to 1.390 × the adhesion limit and the worst after the fill from
    /// 1.201 to 1.145 × (0.1: 1.415, 1.151 ×), but with the calipers full the first build
    /// reaches the high-μ wheels sooner, and on split μ (0.8/0.2, full braking in 0.3 s,
    /// no steering) the heading at rest grows from 5.4 to 9.0° at 80 km/h and from 13 to
    /// 21° at 90 km/h; without the over-ground sensor and the accelerometer, on μ 0.1 the
    /// stop is 1.13 × the one with them (1.05 × without pre-fill). A car on which that is
    /// not the trade sets it in `[params.hcu]`.
    pub prefill_mpa: f64,
    /// The pedal's speed that starts a pre-fill, mm/s. Proposed (100: two thirds of brake
    /// assist's 150; a step to full braking within 50 ms moves the pedal at 100 mm/s or
    /// more from its first millimetre, the paper's ramps at 5-25 mm/s).
    pub prefill_rate_mm_per_s: f64,
    /// The longest a pre-fill lasts, s. Proposed (0.3: brake assist's window; a driver who
    /// presses fast but stays light has not asked for a stop, and the calipers empty again).
    pub prefill_s: f64,
}

impl Default for PrefillParams {
    fn default() -> Self {
        PrefillParams {
            prefill_mpa: 0.0,
            prefill_rate_mm_per_s: 100.0,
            prefill_s: 0.3,
        }
    }
}

/// One pedal reading, as the pre-fill takes it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PedalReading {
    /// Travel at the pad, mm.
    pub travel_mm: f64,
    /// The brake-light switch is closed.
    pub pressed: bool,
    /// The sensor's clock: its cycles so far (`runtime::Rx::sender_cycles`).
    pub cycles: u64,
    /// The sensor's cycle, s.
    pub cycle_s: f64,
}

/// The pedal at rest: the brake-light switch open and the travel below this, mm (the
/// switch closes at 0.2 mm, plant; the VCU's brake assist takes the same margin).
const REST_MM: f64 = 0.5;

/// The pre-fill over time.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Prefill {
    /// The pedal's travel rate, mm/s, on the sensor's clock.
    rate: runtime::rate::SenderRate,
    /// How long the pre-fill has lasted, s; `None` while not pre-filling.
    active_s: Option<f64>,
    /// A pre-fill has ended in this application (none again until the pedal rests).
    spent: bool,
}

impl Prefill {
    /// True while pre-filling.
    pub fn active(&self) -> bool {
        self.active_s.is_some()
    }

    /// One control step of `dt` s with the pedal's reading (none when the sensor is not
    /// valid: no pre-fill): the pressure every wheel's target is at least, MPa (0: none).
    pub fn step(&mut self, p: &PrefillParams, pedal: Option<PedalReading>, dt: f64) -> f64 {
        let Some(s) = pedal.filter(|s| s.travel_mm.is_finite()) else {
            *self = Prefill::default();
            return 0.0;
        };
        let rate = self.rate.update(s.travel_mm, s.cycles, s.cycle_s);
        if !s.pressed && s.travel_mm < REST_MM {
            self.active_s = None;
            self.spent = false;
            return 0.0;
        }
        self.active_s = match self.active_s {
            Some(t) if t + dt > p.prefill_s => {
                self.spent = true;
                None
            }
            Some(t) => Some(t + dt),
            None if !self.spent && p.prefill_mpa > 0.0 && rate > p.prefill_rate_mm_per_s => {
                Some(0.0)
            }
            None => None,
        };
        if self.active() {
            p.prefill_mpa
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT: f64 = 0.005;
    const CYCLE_S: f64 = 0.01;

    /// The pre-fill on, at 0.3 MPa (the default is off).
    fn on() -> PrefillParams {
        PrefillParams {
            prefill_mpa: 0.3,
            ..PrefillParams::default()
        }
    }

    /// The pedal at `travel_mm` in the sensor's cycle `cycles`.
    fn at(travel_mm: f64, cycles: u64) -> Option<PedalReading> {
        Some(PedalReading {
            travel_mm,
            pressed: travel_mm > 0.2,
            cycles,
            cycle_s: CYCLE_S,
        })
    }

    #[test]
    fn a_fast_pedal_prefills_until_its_time_is_up_and_not_again_until_it_rests() {
        let p = on();
        let mut f = Prefill::default();
        assert_eq!(f.step(&p, at(0.0, 0), DT), 0.0);
        // 1.2 mm in one 10 ms cycle: 120 mm/s.
        assert_eq!(f.step(&p, at(1.2, 1), DT), 0.3);
        // Between readings it goes on; the pedal held still does not end it.
        assert_eq!(f.step(&p, at(1.2, 1), DT), 0.3);
        // Held there, a reading every other step: it lasts prefill_s (0.3 s, 60 steps of
        // 5 ms; the first two above).
        let (mut steps, mut c) = (2, 1);
        loop {
            if steps % 2 == 0 {
                c += 1;
            }
            if f.step(&p, at(1.2, c), DT) == 0.0 {
                break;
            }
            steps += 1;
            assert!(steps < 100, "never ends");
        }
        assert_eq!(steps, 60);
        // Fast again, the pedal not rested: no second pre-fill.
        assert_eq!(f.step(&p, at(5.0, c + 1), DT), 0.0);
        // At rest, then fast: again.
        assert_eq!(f.step(&p, at(0.0, c + 2), DT), 0.0);
        assert_eq!(f.step(&p, at(1.5, c + 3), DT), 0.3);
    }

    #[test]
    fn a_slow_pedal_a_lost_sensor_or_no_calibration_prefill_nothing() {
        let p = on();
        let mut f = Prefill::default();
        // The paper's ramps: 25 mm/s, and 90 mm/s just below the threshold.
        for k in 0..20 {
            assert_eq!(f.step(&p, at(0.25 * k as f64, k), DT), 0.0);
        }
        assert_eq!(f.step(&p, at(0.25 * 19.0 + 0.9, 20), DT), 0.0);
        // The rate is on the sensor's clock: the same travel two cycles on is half as fast.
        let mut g = Prefill::default();
        g.step(&p, at(1.0, 10), DT);
        assert_eq!(g.step(&p, at(2.8, 12), DT), 0.0, "90 mm/s over two cycles");
        assert_eq!(g.step(&p, at(4.0, 13), DT), 0.3, "120 mm/s");
        // The sensor lost: none, and the state is gone.
        assert_eq!(g.step(&p, None, DT), 0.0);
        assert!(!g.active());
        let off = PrefillParams {
            prefill_mpa: 0.0,
            ..p
        };
        let mut h = Prefill::default();
        h.step(&off, at(0.0, 0), DT);
        assert_eq!(h.step(&off, at(3.0, 1), DT), 0.0);
        assert!(!h.active());
    }

    #[test]
    fn a_rate_needs_a_new_reading_on_a_known_cycle() {
        let p = on();
        let reading = |travel_mm: f64, cycles: u64, cycle_s: f64| {
            Some(PedalReading {
                travel_mm,
                pressed: true,
                cycles,
                cycle_s,
            })
        };
        let mut f = Prefill::default();
        f.step(&p, reading(1.0, 5, CYCLE_S), DT);
        // The same cycle again with another travel (no reading can say that): no rate.
        assert_eq!(f.step(&p, reading(4.0, 5, CYCLE_S), DT), 0.0);
        // A cycle of no known length: no rate.
        assert_eq!(f.step(&p, reading(8.0, 6, 0.0), DT), 0.0);
        // A sensor that restarted, its cycles from 0 again: no rate from the old reading.
        assert_eq!(f.step(&p, reading(12.0, 1, CYCLE_S), DT), 0.0);
        assert!(!f.active());
    }

    #[test]
    fn a_failed_brake_light_switch_does_not_hide_a_fast_pedal() {
        // The switch reads released (open circuit) while the pedal travels: past the rest
        // band, the travel alone says the pedal is pressed.
        let p = on();
        let released = |travel_mm: f64, cycles: u64| {
            Some(PedalReading {
                travel_mm,
                pressed: false,
                cycles,
                cycle_s: CYCLE_S,
            })
        };
        let mut f = Prefill::default();
        f.step(&p, released(0.0, 0), DT);
        assert_eq!(f.step(&p, released(2.0, 1), DT), 0.3);
    }

    #[test]
    fn the_pedal_back_at_rest_ends_a_prefill() {
        let p = on();
        let mut f = Prefill::default();
        f.step(&p, at(0.0, 0), DT);
        assert_eq!(f.step(&p, at(2.0, 1), DT), 0.3);
        assert_eq!(f.step(&p, at(0.1, 2), DT), 0.0);
        assert!(!f.active());
    }
}
