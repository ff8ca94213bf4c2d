//! The ABS's reference speed survives losing the over-ground speed sensor: the HCU
//! goes on from the inertial sensor's accelerometer and its own wheel-speed sensors, or
//! from the wheels and the brakes alone (`hcu/src/reference.rs`), so ABS still keeps the
//! wheels turning when `SNS_Speed` (and `SNS_Inertial`) no longer reach it.

use dbc::vehicle::{SnsInertial, SnsSpeed};
use dbc::{CanMessage, NodeId};
use rig::scenario::{Car, Scenario};
use runtime::fault::{Action, Fault};
use runtime::Instant;

/// The HCU hears no `message` from `from` on (a cut wire, a sensor gone): a scripted fault.
fn unheard(message: &'static dbc::MessageInfo, from: Instant) -> Fault {
    Fault {
        node: NodeId::Hcu,
        message: Some(message),
        action: Action::Unheard,
        from,
        until: None,
        probability: 1.0,
    }
}

struct Run {
    distance_m: f64,
    /// Longest time a wheel spent at slip ≥ 0.95 above 10 km/h, s.
    locked_s: f64,
    /// The highest speed at which a wheel had been at slip ≥ 0.95 for 0.1 s, km/h (0: none).
    locked_from_kmh: f64,
    abs_seen: bool,
    /// The reference's largest error while ABS acted on all four wheels, above the
    /// ABS's exit speed, relative to the car's speed.
    all_in_abs_error: f64,
    /// The car's speed when ABS's cycle ended on the last wheel, km/h (none: it never
    /// acted).
    abs_end_kmh: Option<f64>,
}

/// A stop from 60 km/h on μ `mu` with the demand stepped to `z` at 0.5 s; the HCU hears no
/// SNS_Speed from `deaf_from_s`, nor SNS_Inertial when `no_accel`.
fn stop(mu: f64, z: f64, deaf_from_s: f64, no_accel: bool) -> Run {
    let text = format!(
        "name = \"deaf\"\ndescription = \"step\"\n[initial]\nspeed_kmh = 60.0\nsoc = 0.7\ncvt_ratio = 1.55\n\
         [road]\nmu = {mu}\n[driver]\nstrength = [[0.0, 0.0], [0.5, 0.0], [0.55, {z}]]\n[run]\nmax_time_s = 40.0\n"
    );
    let s = Scenario::parse(&text, "deaf.toml").expect("parses");
    let deaf_from = Instant::from_millis((deaf_from_s * 1000.0) as u64);
    let mut b = Car::builder(&s);
    if deaf_from_s < 40.0 {
        b = b.fault(unheard(SnsSpeed::INFO, deaf_from));
        if no_accel {
            b = b.fault(unheard(SnsInertial::INFO, deaf_from));
        }
    }
    let mut car = b.build().expect("a car");
    let exit_mps = s.ecu_params().expect("a car").hcu.abs.exit_speed_kmh / 3.6;
    let (mut all_in_abs_error, mut abs_end_kmh, mut was_active) = (0.0f64, None, false);
    let (mut run_s, mut locked_s, mut abs_seen) = ([0.0f64; 4], 0.0f64, false);
    let mut locked_from_kmh = 0.0f64;
    while !car.finished() {
        car.step().expect("runs");
        let hcu = car.hcu().expect("the HCU runs");
        abs_seen |= hcu.abs_active();
        let c = car.world().car();
        // ABS's cycle (the hold below the exit speed apart).
        let active = hcu.abs_wheels().map(|w| w.cycling());
        if active.iter().all(|&a| a) && c.speed_mps > exit_mps {
            if let Some(r) = hcu.reference_mps() {
                all_in_abs_error = all_in_abs_error.max((r - c.speed_mps).abs() / c.speed_mps);
            }
        }
        let any = active.iter().any(|&a| a);
        if was_active && !any {
            abs_end_kmh = Some(c.speed_mps * 3.6);
        }
        was_active = any;
        for k in 0..4 {
            run_s[k] = if c.slip[k] >= 0.95 && c.speed_mps > 10.0 / 3.6 {
                run_s[k] + 0.01
            } else {
                0.0
            };
            locked_s = locked_s.max(run_s[k]);
            if run_s[k] > 0.1 {
                locked_from_kmh = locked_from_kmh.max(c.speed_mps * 3.6);
            }
        }
    }
    assert!(car.world().car().stopped(), "μ {mu}: stopped");
    Run {
        distance_m: car.world().car().distance_m,
        locked_s,
        locked_from_kmh,
        abs_seen,
        all_in_abs_error,
        abs_end_kmh,
    }
}

#[test]
fn abs_goes_on_without_the_over_ground_speed_sensor() {
    let mut bad = Vec::new();
    for mu in [0.1, 0.15, 0.3, 0.5, 0.7, 0.9, 1.1] {
        let z = (mu + 0.3f64).min(1.0);
        let intact = stop(mu, z, 1e6, false);
        let deaf = stop(mu, z, 0.3, true);
        let r = deaf.distance_m / intact.distance_m;
        eprintln!(
            "μ {mu}: {:.2} m without the sensors vs {:.2} m ({r:.3}), locked {:.2} s from {:.1} km/h (intact {:.2} s); ABS ended at {:?} km/h",
            deaf.distance_m, intact.distance_m, deaf.locked_s, deaf.locked_from_kmh, intact.locked_s, deaf.abs_end_kmh
        );
        if z > mu && !(intact.abs_seen && deaf.abs_seen) {
            bad.push(format!("μ {mu}: ABS did not act"));
        }
        if intact.locked_s > 0.1 {
            bad.push(format!(
                "μ {mu}: a wheel locked {:.2} s with the sensor",
                intact.locked_s
            ));
        }
        // No lock above 10 km/h for more than 0.1 s (the bound) on μ ≥ 0.3. On ice
        // the reference from the brakes trails the car (up to 45 % at μ 0.1: with all
        // four wheels in ABS none comes back to the car's speed to re-anchor it), so ABS
        // ends when its reference reaches its exit speed with the car faster: no lock
        // above 15 km/h.
        let from = if mu >= 0.3 { 10.0 } else { 15.0 };
        if deaf.locked_from_kmh > from {
            bad.push(format!(
                "μ {mu}: a wheel locked from {:.1} km/h without SNS_Speed",
                deaf.locked_from_kmh
            ));
        }
        // 10 % longer at most: the reference trails or leads the car by its margin between
        // re-anchorings, so ABS releases a little early or late. Measured 0.94-1.03.
        if r >= 1.10 {
            bad.push(format!(
                "μ {mu}: {:.1} m without the sensor vs {:.1} m with it",
                deaf.distance_m, intact.distance_m
            ));
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// With the accelerometer the reference holds without the ground sensor: on μ 0.1 and 0.15
/// with every wheel in ABS (none of them comes back to the car's speed to re-anchor the
/// reference) it stays within 10 % of the car's speed above the ABS's exit speed, and ABS
/// ends within 1 km/h of that speed (the wheels and the brakes alone: up to 45 %, ABS
/// ending at up to 5.8 km/h against 5). On every grip it stops as short as with the
/// sensor, within 5 %.
#[test]
fn with_the_accelerometer_the_reference_holds_on_ice_without_the_ground_sensor() {
    let mut bad = Vec::new();
    for mu in [0.1, 0.15, 0.3, 0.5, 0.9] {
        let z = (mu + 0.3f64).min(1.0);
        let intact = stop(mu, z, 1e6, false);
        let deaf = stop(mu, z, 0.3, false);
        let r = deaf.distance_m / intact.distance_m;
        eprintln!(
            "μ {mu}: {:.2} m without SNS_Speed vs {:.2} m ({r:.3}); reference off by {:.1} % with all four in ABS; ABS ended at {:?} km/h",
            deaf.distance_m, intact.distance_m, deaf.all_in_abs_error * 100.0, deaf.abs_end_kmh
        );
        let exit_kmh = hcu::abs::AbsParams::default().exit_speed_kmh;
        if mu <= 0.15 {
            if deaf.all_in_abs_error > 0.10 {
                bad.push(format!(
                    "μ {mu}: the reference {:.1} % off",
                    deaf.all_in_abs_error * 100.0
                ));
            }
            match deaf.abs_end_kmh {
                Some(v) if (v - exit_kmh).abs() <= 1.0 => {}
                other => bad.push(format!(
                    "μ {mu}: ABS ended at {other:?} km/h, not within 1 of {exit_kmh}"
                )),
            }
        }
        if deaf.locked_from_kmh > exit_kmh {
            bad.push(format!(
                "μ {mu}: a wheel locked from {:.1} km/h",
                deaf.locked_from_kmh
            ));
        }
        if r >= 1.05 {
            bad.push(format!(
                "μ {mu}: {:.1} m vs {:.1} m",
                deaf.distance_m, intact.distance_m
            ));
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}
