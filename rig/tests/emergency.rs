//! Emergency stops against the road's grip:
//! the driver's demand stepped within 50 ms to z ≥ μ, over a grid of roads, speeds and
//! demands. Judged against first principles: after the step the car cannot stop in less
//! than the adhesion limit, every tyre at the peak of its μ–slip curve with the road load
//! (rolling resistance, drag) helping; a good ABS comes close to it, holds the car's
//! deceleration near μ g while it acts, and no wheel stays locked.

use rig::scenario::{run_full, Scenario};
use std::sync::Mutex;

/// What one stop measured.
#[derive(Clone, Copy, Debug)]
struct Stop {
    v0_kmh: f64,
    mu: f64,
    z: f64,
    /// Distance after the step over the adhesion limit with road load.
    ratio: f64,
    /// The same, with the hydraulics' fill delay (and the step's own ramp) taken off.
    ratio_after_fill: f64,
    /// Longest time a wheel spent at slip ≥ 0.95 above 5 km/h, s.
    locked_s: f64,
    /// Longest time a wheel spent at slip ≥ 0.95 between 5 and 1 km/h (the last metres,
    /// below the ABS's cycle), s.
    locked_low_s: f64,
    /// Mean deceleration while ABS acted above 10 km/h, over μ g (None: ABS never acted).
    abs_decel: Option<f64>,
    /// The largest wheel slip from 30 ms before ABS first acted to the plant's next 10 ms
    /// sample (None: it never did).
    slip_at_onset: Option<f64>,
}

/// The calipers' fill delay on the §3.6 bench (0.100 s to 0.25 MPa, README) plus half the
/// driver's 50 ms step: the time the hydraulics need before they brake at all, s.
const FILL_S: f64 = 0.100 + 0.025;

/// The stop of a car from `v0_kmh` on μ `mu` when the demand steps from 0 to `z` at 0.5 s
/// (over 50 ms).
fn stop(v0_kmh: f64, mu: f64, z: f64) -> Stop {
    let text = format!(
        "name = \"emergency\"\ndescription = \"step\"\n[initial]\nspeed_kmh = {v0_kmh}\nsoc = 0.7\ncvt_ratio = 1.55\n\
         [road]\nmu = {mu}\n[driver]\nstrength = [[0.0, 0.0], [0.5, 0.0], [0.55, {z}]]\n[run]\nmax_time_s = 90.0\n{}",
        // A study may try other calibrations (`[params.hcu]` ...) on the whole grid.
        std::env::var("EHB_STUDY_PARAMS").unwrap_or_default()
    );
    let s = Scenario::parse(&text, "emergency.toml").expect("parses");
    let o = run_full(&s).expect("runs");
    assert!(
        o.summary.stopped,
        "{v0_kmh} km/h, μ {mu}, z {z}: did not stop"
    );
    let trace = &o.trace;
    let at_step = trace.iter().find(|x| x.t_s >= 0.5).expect("sampled");
    let b = plant::world::PlantParams::paper().car.body;
    let g = b.gravity_mps2;
    // Every tyre at its peak μ, with rolling resistance and drag: dv/dt = −(A + B v²),
    // A = (μ + f) g, B = ½ ρ c_d A_f / m, so s = ln(1 + B v² / A) / (2 B).
    let (aa, bb) = (
        (mu + b.rolling_resistance) * g,
        0.5 * b.air_density_kgm3 * b.drag_coefficient * b.frontal_area_m2 / b.mass_kg,
    );
    let v = at_step.speed_mps;
    let limit = (1.0 + bb * v * v / aa).ln() / (2.0 * bb);
    let after = o.summary.braking_distance_m - at_step.distance_m;
    let mut locked_s: f64 = 0.0;
    let mut run_s = [0.0f64; 4];
    let (mut locked_low_s, mut low_s) = (0.0f64, [0.0f64; 4]);
    let dt = trace[1].t_s - trace[0].t_s;
    for x in trace {
        for k in 0..4 {
            if x.slip[k] >= 0.95 && x.speed_mps > 5.0 / 3.6 {
                run_s[k] += dt;
                locked_s = locked_s.max(run_s[k]);
            } else {
                run_s[k] = 0.0;
            }
            let low = x.speed_mps <= 5.0 / 3.6 && x.speed_mps > 1.0 / 3.6;
            if x.slip[k] >= 0.95 && low {
                low_s[k] += dt;
                locked_low_s = locked_low_s.max(low_s[k]);
            } else {
                low_s[k] = 0.0;
            }
        }
    }
    // Mean deceleration while any wheel's ABS acts (the HCU's flags, every 10 ms), above 10 km/h.
    let mut sum = 0.0;
    let mut n = 0usize;
    for e in o.ecu.iter().filter(|e| !e.abs.is_empty()) {
        if let Some(x) = trace.iter().find(|x| x.t_s >= e.t_s - 1e-9) {
            if x.speed_mps > 10.0 / 3.6 {
                sum += -x.accel_mps2;
                n += 1;
            }
        }
    }
    let onset = o.ecu.iter().find(|e| !e.abs.is_empty()).map(|e| e.t_s);
    let slip_at_onset = onset.map(|t| {
        trace
            .iter()
            .filter(|x| x.t_s > t - 0.03 && x.t_s <= t + 0.01 + 1e-9)
            .flat_map(|x| x.slip)
            .fold(0.0, f64::max)
    });
    Stop {
        v0_kmh,
        mu,
        z,
        slip_at_onset,
        ratio: after / limit,
        ratio_after_fill: (after - v * FILL_S) / limit,
        locked_s,
        locked_low_s,
        abs_decel: (n > 10).then(|| sum / n as f64 / (mu * g)),
    }
}

/// The grid: roads × speeds × demands (z = μ, halfway to 1, and 1).
fn grid() -> Vec<(f64, f64, f64)> {
    let mut points = Vec::new();
    for mu in [0.1, 0.2, 0.35, 0.5, 0.7, 0.85, 1.0] {
        for v0 in [30.0, 50.0, 80.0, 110.0, 150.0] {
            let mut zs = vec![mu];
            if mu < 0.95 {
                zs.push((mu + 1.0) / 2.0);
                zs.push(1.0);
            }
            for z in zs {
                points.push((v0, mu, z));
            }
        }
    }
    points
}

/// Run the grid on every core.
fn run_grid() -> Vec<Stop> {
    let points = grid();
    let next = Mutex::new(0usize);
    let out = Mutex::new(Vec::new());
    let threads = std::thread::available_parallelism()
        .map_or(2, |n| n.get())
        .min(8);
    std::thread::scope(|s| {
        for _ in 0..threads {
            s.spawn(|| loop {
                let k = {
                    let mut n = next.lock().expect("lock");
                    let k = *n;
                    *n += 1;
                    k
                };
                let Some(&(v0, mu, z)) = points.get(k) else {
                    break;
                };
                let r = stop(v0, mu, z);
                out.lock().expect("lock").push(r);
            });
        }
    });
    let mut v = out.into_inner().expect("lock");
    v.sort_by(|a, b| {
        (a.mu, a.v0_kmh, a.z)
            .partial_cmp(&(b.mu, b.v0_kmh, b.z))
            .expect("finite")
    });
    v
}

/// The goal for the stop after the step, × the adhesion limit with road load,
/// once the fill delay is taken off. Met from 80 km/h up (worst 1.104, μ 0.85).
const GOAL: f64 = 1.15;
/// Below 80 km/h the stop is short beside what a step costs before ABS holds the
/// wheels: the build from the fill to the lock-up pressure (~0.05 s) and the first ABS
/// cycle. Measured worst 1.201 (μ 0.2, 30 km/h), 1.154 at 50 km/h.
const GOAL_BELOW_80: f64 = 1.25;
/// No stop below this: nothing brakes harder than every tyre at its peak.
const BEST: f64 = 0.98;
/// Mean deceleration while ABS acts, over μ g: the goal, from 50 km/h up
/// (lowest 0.903). At 30 km/h ABS acts for 0.6 s and its first cycle is most of it:
/// lowest 0.885 (μ 0.5).
const ABS_DECEL_GOAL: f64 = 0.9;
const ABS_DECEL_AT_30: f64 = 0.85;

#[test]
fn emergency_stops_use_the_road() {
    let stops = run_grid();
    assert!(stops.len() >= 60, "{} points", stops.len());
    let mut bad = Vec::new();
    for s in &stops {
        let what = format!("μ {:.2}, {:.0} km/h, z {:.2}", s.mu, s.v0_kmh, s.z);
        if s.ratio < BEST {
            bad.push(format!(
                "{what}: {:.3} × the adhesion limit: faster than physics",
                s.ratio
            ));
        }
        let goal = if s.v0_kmh >= 80.0 {
            GOAL
        } else {
            GOAL_BELOW_80
        };
        if s.ratio_after_fill > goal {
            bad.push(format!(
                "{what}: {:.3} × the limit after the fill delay (goal {goal})",
                s.ratio_after_fill
            ));
        }
        // No ABS while every wheel's slip is below λ1/2 (a pressure step alone starts
        // nothing). 0.9: the HCU measures slip against its reference speed from sensors of
        // 0.02 rad/s and 0.01 km/h, the plant's is the true one, 10 ms apart.
        let lambda_half = hcu::abs::AbsParams::default().slip_predict;
        if let Some(slip) = s.slip_at_onset {
            if slip < 0.9 * lambda_half {
                bad.push(format!(
                    "{what}: ABS started with every wheel's slip at or below {slip:.3}"
                ));
            }
        }
        if s.locked_s > 0.1 {
            bad.push(format!("{what}: a wheel locked {:.2} s", s.locked_s));
        }
        // Nor in the last metres, below the ABS's cycle (5 km/h), where it holds the
        // re-apply pressure down to 1 km/h. Measured: 0.08 s at most;
        // with the driver's pressure at 5 km/h instead, 90 of the 95 stops locked a wheel
        // for up to 1.18 s.
        if s.locked_low_s > 0.1 {
            bad.push(format!(
                "{what}: a wheel locked {:.2} s below 5 km/h",
                s.locked_low_s
            ));
        }
        if let Some(d) = s.abs_decel {
            let goal = if s.v0_kmh >= 50.0 {
                ABS_DECEL_GOAL
            } else {
                ABS_DECEL_AT_30
            };
            if d < goal {
                bad.push(format!("{what}: {d:.3} μ g mean deceleration under ABS"));
            }
        }
    }
    let worst = stops.iter().map(|s| s.ratio_after_fill).fold(0.0, f64::max);
    let worst_abs = stops
        .iter()
        .filter_map(|s| s.abs_decel)
        .fold(f64::MAX, f64::min);
    eprintln!("{} stops: worst {worst:.3} × after the fill delay, lowest ABS deceleration {worst_abs:.3} μ g", stops.len());
    assert!(
        bad.is_empty(),
        "{} of {} stops miss:\n{}",
        bad.len(),
        stops.len(),
        bad.join("\n")
    );
}

/// On ice the motors must not lock the wheels: μ 0.1, the demand rising to 0.5 over 1 s
/// from 50 km/h (regeneration withdrawn from the force in use within one VCU period once
/// ABS acts), nor hold them deep in slip; and a step to 0.5 (brake assist: full braking
/// at once) locks none.
#[test]
fn the_motors_do_not_lock_the_wheels_on_ice() {
    for (v0, ramp_end) in [(50.0, 1.5), (60.0, 0.55)] {
        let text = format!(
            "name = \"ice\"\ndescription = \"ramp\"\n[initial]\nspeed_kmh = {v0}\nsoc = 0.7\ncvt_ratio = 1.55\n\
             [road]\nmu = 0.1\n[driver]\nstrength = [[0.0, 0.0], [0.5, 0.0], [{ramp_end}, 0.5]]\n[run]\nmax_time_s = 60.0\n"
        );
        let s = Scenario::parse(&text, "ice.toml").expect("parses");
        let o = run_full(&s).expect("runs");
        assert!(o.summary.stopped);
        let dt = o.trace[1].t_s - o.trace[0].t_s;
        let (mut locked, mut deep) = ([0.0f64; 4], [0.0f64; 4]);
        for x in &o.trace {
            for k in 0..4 {
                let moving = x.speed_mps > 10.0 / 3.6;
                locked[k] = if x.slip[k] >= 0.95 && moving {
                    locked[k] + dt
                } else {
                    0.0
                };
                deep[k] = if x.slip[k] >= 0.5 && moving {
                    deep[k] + dt
                } else {
                    0.0
                };
                assert!(
                    locked[k] <= 0.1,
                    "{v0} km/h: wheel {k} locked {:.2} s at {:.2} s",
                    locked[k],
                    x.t_s
                );
                if ramp_end > 1.0 {
                    // The motors' case. 0.5: past the μ–slip curve's peak (0.17) a tyre
                    // gives neither braking nor steering; withdrawn over 0.4 s the front
                    // motor held both front wheels at 0.6-0.7 for 0.4 s here. (The step's
                    // first cycle dips to 0.66 for 0.11 s: 6 MPa of brake assist on ice,
                    // released down to the low-pressure accumulator's 0.28 MPa.)
                    assert!(
                        deep[k] <= 0.1,
                        "wheel {k} at slip ≥ 0.5 for {:.2} s at {:.2} s",
                        deep[k],
                        x.t_s
                    );
                }
            }
        }
    }
}

#[test]
#[ignore = "a study: prints the grid (cargo test -p rig --test emergency -- --ignored --nocapture); EHB_STUDY_PARAMS appends TOML to every scenario"]
fn emergency_stops_over_roads_and_speeds() {
    let stops = run_grid();
    let worst = stops.iter().map(|s| s.ratio_after_fill).fold(0.0, f64::max);
    let mean = stops.iter().map(|s| s.ratio_after_fill).sum::<f64>() / stops.len() as f64;
    let worst_abs = stops
        .iter()
        .filter_map(|s| s.abs_decel)
        .fold(f64::MAX, f64::min);
    let over = stops.iter().filter(|s| s.ratio_after_fill > GOAL).count();
    let locked = stops.iter().map(|s| s.locked_s).fold(0.0, f64::max);
    let low = stops.iter().map(|s| s.locked_low_s).fold(0.0, f64::max);
    let low_n = stops.iter().filter(|s| s.locked_low_s > 0.05).count();
    let worst_all = stops.iter().map(|s| s.ratio).fold(0.0, f64::max);
    println!("summary: {} stops, worst {worst_all:.3} with the fill, after the fill worst {worst:.3} mean {mean:.3}, {over} over {GOAL}, lowest ABS decel {worst_abs:.3} μg, longest lock {locked:.2} s, below 5 km/h {low:.2} s ({low_n} stops over 0.05 s)", stops.len());
    for s in stops {
        println!(
            "mu {:.2} v0 {:>5.0} z {:.2}: {:.3} x the limit, {:.3} after the fill, locked {:.2} s, below 5 km/h {:.2} s, ABS decel {}",
            s.mu,
            s.v0_kmh,
            s.z,
            s.ratio,
            s.ratio_after_fill,
            s.locked_s,
            s.locked_low_s,
            s.abs_decel.map_or("-".into(), |d| format!("{d:.3} μg"))
        );
    }
}
