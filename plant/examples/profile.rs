//! Runs the full plant for a few simulated seconds (for profilers).
use plant::hydraulics::Commands;
use plant::vehicle::{Initial, MotorCommand, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::Instant;

fn main() {
    // The best of REPEAT runs (default 1): a short run on a busy machine is noisy.
    let repeat: usize = std::env::var("REPEAT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1);
    if std::env::args().any(|a| a == "--reference") {
        let best = (0..repeat.max(1))
            .map(|_| reference())
            .fold(f64::INFINITY, f64::min);
        println!("reference loop, best of {repeat}: {:.1} ms", best * 1e3);
        return;
    }
    let mut best = f64::INFINITY;
    for _ in 0..repeat.max(1) {
        best = best.min(once());
    }
    println!("best of {repeat}: {:.0}x real time", 1.0 / best);
}

/// A fixed workload of the plant's kind of arithmetic (`exp`, `sqrt`, divisions and a
/// data-dependent branch on f64, 20 million rounds, no memory traffic), wall seconds: a
/// rate times this is the same on two machines to the extent they differ in speed alone
/// (`scripts/perf.py`'s machine-independent figures).
fn reference() -> f64 {
    let t = std::time::Instant::now();
    let (mut x, mut acc) = (0.5f64, 0.0f64);
    for _ in 0..20_000_000u32 {
        x = (x * 1.000_001 + 1e-7).fract();
        acc += (x * 3.0).exp().sqrt() / (1.0 + x);
        if acc > 1e12 {
            acc = 0.0;
        }
    }
    std::hint::black_box(acc);
    t.elapsed().as_secs_f64()
}

/// One run; returns wall seconds per simulated second.
fn once() -> f64 {
    let pwm = std::env::args().any(|a| a == "--pwm");
    let init = Initial {
        speed_mps: 100.0 / 3.6,
        soc: 0.7,
        cvt_ratio: 1.55,
    };
    let mut w = World::new(
        Instant::ZERO,
        {
            // STEP_S / SUBSTEP_S override the hydraulic step and the valve sub-step (studies).
            let mut p = PlantParams::paper();
            let env = |k: &str| std::env::var(k).ok().and_then(|s| s.parse::<f64>().ok());
            if let Some(h) = env("STEP_S") {
                p.hydraulics.numerics.hydraulic_step_s = h;
            }
            if let Some(h) = env("SUBSTEP_S") {
                p.hydraulics.numerics.valve_substep_s = h;
            }
            p
        },
        init,
        Road::uniform(0.8),
        Driver {
            points: vec![(0.0, 0.3)],
            ..Driver::default()
        },
        0,
        0.0,
    );
    if pwm {
        w.hydraulics_mut().apply(&Commands {
            front_enabled: true,
            rear_enabled: true,
            inlet_duty: [0.3; 4],
            outlet_duty: [0.2; 4],
            valve1: true,
            valve2: true,
            valve3: true,
            pump: true,
            pwm_hz: 90.0,
        });
    }
    w.car_mut().set_motor_command(MotorCommand {
        enabled: true,
        front_nm: -40.0,
        rear_nm: -60.0,
    });
    let ms: u64 = std::env::var("PROFILE_MS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(2000);
    let t0 = std::time::Instant::now();
    w.advance(Instant::from_millis(ms));
    let wall = t0.elapsed().as_secs_f64();
    let sim = ms as f64 / 1000.0;
    println!(
        "{sim} s simulated in {wall:.4} s: {:.0}x real time",
        sim / wall
    );
    let h = w.hydraulics();
    let steps = h.now_us() / h.step_us();
    println!(
        "Newton iterations per step: front {:.2}, rear {:.2}",
        h.front.newton_iterations as f64 / steps as f64,
        h.rear.newton_iterations as f64 / steps as f64
    );
    wall / sim
}
