//! The two-track car: split μ with and without the HCU's select-low and yaw-moment
//! build-up delay, the steady-state circle against the linear single-track model,
//! braking in a turn within the friction circle, and straight runs that stay straight.

use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams, Steering, World};
use rig::scenario::{run_full, Kind, Scenario};
use runtime::Instant;

fn scenario(text: &str) -> Scenario {
    Scenario::parse(text, "test.toml").expect("parses")
}

/// μ 0.8 left, 0.2 right, 80 km/h, z to 1 in 0.3 s, no steering; `hcu` is extra
/// `[params.hcu]` lines.
fn split_mu(hcu: &str, driver: &str) -> String {
    format!(
        "name = \"split\"\ndescription = \"split mu\"\n[initial]\nspeed_kmh = 80.0\nsoc = 0.7\n\
         cvt_ratio = 1.55\n[road]\nmu = [0.8, 0.2]\n[driver]\n\
         strength = [[0.0, 0.0], [0.5, 0.0], [0.8, 1.0]]\n{driver}\n[run]\nmax_time_s = 30.0\n\
         [params.hcu]\n{hcu}\n"
    )
}

struct Stop {
    distance_m: f64,
    heading_deg: f64,
    offset_m: f64,
    max_steer_deg: f64,
    max_offset_m: f64,
}

fn stop(text: &str) -> Stop {
    let out = run_full(&scenario(text)).expect("runs");
    assert!(out.summary.stopped);
    // Every run's energy ledger closes (issue: < 0.5 % of the kinetic energy).
    assert!(
        out.summary.energy_balance_error.abs() < 0.005,
        "{}",
        out.summary.energy_balance_error
    );
    let last = out.trace.last().expect("samples");
    Stop {
        distance_m: out.summary.braking_distance_m,
        heading_deg: last.heading_rad.to_degrees(),
        offset_m: last.y_m,
        max_steer_deg: out
            .trace
            .iter()
            .map(|x| x.steer_rad.abs().to_degrees())
            .fold(0.0, f64::max),
        max_offset_m: out.trace.iter().map(|x| x.y_m.abs()).fold(0.0, f64::max),
    }
}

#[test]
fn select_low_and_the_yaw_build_up_delay_keep_the_car_straight_on_split_mu() {
    let per_wheel = stop(&split_mu(
        "rear_split_max_mpa = 100.0\nfront_split_rate_mpa_per_s = 1000000.0",
        "",
    ));
    let coordinated = stop(&split_mu("", ""));
    eprintln!(
        "per wheel: {:.1} m, heading {:.1}°, offset {:.2} m; select-low + delay: {:.1} m, {:.1}°, {:.2} m",
        per_wheel.distance_m,
        per_wheel.heading_deg,
        per_wheel.offset_m,
        coordinated.distance_m,
        coordinated.heading_deg,
        coordinated.offset_m
    );
    // The target: heading change and lateral offset at standstill at least halved.
    assert!(coordinated.heading_deg.abs() <= 0.5 * per_wheel.heading_deg.abs());
    assert!(coordinated.offset_m.abs() <= 0.5 * per_wheel.offset_m.abs());
    // Within the physics: no shorter than every wheel at its own μ from the first
    // braking (0.5 s), no longer than every wheel at the low μ after the ramp (0.8 s).
    let (v, g) = (80.0 / 3.6, 9.81);
    let lower = v * 0.5 + v * v / (2.0 * g * 0.5);
    let upper = v * 0.8 + v * v / (2.0 * g * 0.2);
    assert!(
        (lower..=upper).contains(&coordinated.distance_m),
        "{} m outside [{lower:.1}, {upper:.1}]",
        coordinated.distance_m
    );
}

#[test]
fn a_lane_holding_driver_keeps_the_coordinated_car_in_its_lane() {
    let held = stop(&split_mu("", "hold_lane = true"));
    eprintln!(
        "held: {:.1} m, heading {:.1}°, largest offset {:.2} m, largest steer {:.1}°",
        held.distance_m, held.heading_deg, held.max_offset_m, held.max_steer_deg
    );
    // Half a lane's margin (a 3.5 m lane, a 1.8 m car) and a few degrees of steer.
    assert!(held.max_offset_m < 0.85, "{} m", held.max_offset_m);
    assert!(held.max_steer_deg < 15.0, "{}°", held.max_steer_deg);
}

/// A car coasting on a circle at constant road-wheel angle, no ECU on the bus: the
/// plant alone. Returns (speed, yaw rate, lateral acceleration) after `t_s`.
fn circle(steer_deg: f64, speed_kmh: f64, mu: f64, t_s: f64) -> (f64, f64, f64) {
    let mut w = World::new(
        Instant::ZERO,
        PlantParams::paper(),
        Initial {
            speed_mps: speed_kmh / 3.6,
            soc: 0.7,
            cvt_ratio: 1.55,
        },
        Road::uniform(mu),
        Driver {
            points: vec![(0.0, 0.0)],
            steer: Steering::Points(vec![(0.0, steer_deg.to_radians())]),
        },
        0,
        0.0,
    );
    w.advance(Instant::from_micros((t_s * 1e6) as u64));
    assert!(w.error().is_none());
    let c = w.car();
    (
        c.speed_mps,
        c.yaw_rate_radps,
        c.speed_mps * c.yaw_rate_radps,
    )
}

#[test]
fn the_steady_circle_matches_the_linear_single_track_understeer_gradient() {
    let p = PlantParams::paper();
    let b = &p.car.body;
    let w = &p.car.wheel;
    let (m, l, rear) = (b.mass_kg, b.wheelbase_m, b.cog_to_rear_axle_m);
    let front = l - rear;
    // μ at the Burckhardt curve's peak: the tyres' cornering stiffness is the parameter's.
    let mu = w.burckhardt_peak;
    let (fzf, fzr) = (
        m * b.gravity_mps2 * rear / l,
        m * b.gravity_mps2 * front / l,
    );
    let (cf, cr) = (
        w.front_cornering_stiffness_per_load * fzf,
        w.rear_cornering_stiffness_per_load * fzr,
    );
    // Linear single-track model: δ = L/R + K a_y, K = m/L (b/C_f − a/C_r).
    let k_linear = m / l * (rear / cf - front / cr);
    assert!(k_linear > 0.0, "the car understeers");
    for (steer_deg, kmh) in [(1.0, 60.0), (0.6, 80.0)] {
        let (u, r, ay) = circle(steer_deg, kmh, mu, 6.0);
        let delta = steer_deg.to_radians();
        let k = (delta - l * r / u) / ay;
        eprintln!(
            "δ {steer_deg}° at {u:.1} m/s: a_y {ay:.2} m/s², K {k:.5} vs {k_linear:.5} rad/(m/s²)"
        );
        // Low lateral acceleration (the linear range).
        assert!(ay < 0.3 * b.gravity_mps2);
        // The tolerance: within 10 %.
        assert!((k / k_linear - 1.0).abs() < 0.10, "K {k} vs {k_linear}");
    }
}

#[test]
fn braking_in_a_turn_stays_within_the_friction_circle() {
    let text =
        "name = \"turn\"\ndescription = \"braking in a turn\"\n[initial]\nspeed_kmh = 60.0\n\
                soc = 0.7\ncvt_ratio = 1.55\n[road]\nmu = 0.8\n[driver]\n\
                strength = [[0.0, 0.0], [2.0, 0.0], [2.3, 0.5]]\n\
                steer_deg = [[0.0, 0.0], [0.5, 3.0]]\n[run]\nmax_time_s = 30.0\n";
    let out = run_full(&scenario(text)).expect("runs");
    let Kind::Vehicle { road, .. } = &scenario(text).kind else {
        panic!("a car")
    };
    // Lateral acceleration about 0.4 g before the braking.
    let at = |t: f64| {
        out.trace
            .iter()
            .find(|x| x.t_s >= t)
            .expect("sample")
            .lateral_accel_mps2
    };
    let ay = at(1.9);
    assert!((0.3..0.5).contains(&(ay / 9.81)), "{ay} m/s²");
    let mut worst: f64 = 0.0;
    for x in &out.trace {
        for k in 0..4 {
            let f = x.tyre_force_n[k].hypot(x.tyre_lateral_force_n[k]);
            let limit = road.mu_at(k, 0.0) * x.wheel_load_n[k];
            if limit > 0.0 {
                worst = worst.max(f / limit);
            }
        }
    }
    eprintln!("largest tyre force / μ F_z: {worst:.4}");
    // Burckhardt's curve peaks at the road's μ: no tyre force above μ F_z (1e-9: rounding).
    assert!(worst <= 1.0 + 1e-9, "{worst}");
    assert!(out.summary.stopped);
    assert!(
        out.summary.energy_balance_error.abs() < 0.005,
        "{}",
        out.summary.energy_balance_error
    );
}

#[test]
fn a_straight_run_on_uniform_mu_stays_exactly_straight() {
    let path = format!(
        "{}/../scenarios/integrated.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let text = std::fs::read_to_string(&path).expect("scenario");
    let out = run_full(&Scenario::parse(&text, &path).expect("parses")).expect("runs");
    assert!(out.trace.iter().all(|x| x.yaw_rate_radps == 0.0
        && x.lateral_mps == 0.0
        && x.y_m == 0.0
        && x.heading_rad == 0.0
        && x.tyre_lateral_force_n == [0.0; 4]));
}
