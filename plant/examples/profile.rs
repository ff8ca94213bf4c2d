//! Runs the full plant for a few simulated seconds (for profilers).
use plant::hydraulics::Commands;
use plant::vehicle::{Initial, MotorCommand, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::Instant;

fn main() {
    let pwm = std::env::args().any(|a| a == "--pwm");
    let init = Initial {
        speed_mps: 100.0 / 3.6,
        soc: 0.7,
        cvt_ratio: 1.55,
    };
    let mut w = World::new(
        Instant::ZERO,
        PlantParams::paper(),
        init,
        Road::uniform(0.8),
        Driver {
            points: vec![(0.0, 0.3)],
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
    let t0 = std::time::Instant::now();
    w.advance(Instant::from_millis(2000));
    let wall = t0.elapsed().as_secs_f64();
    println!("2 s simulated in {wall:.4} s: {:.0}x real time", 2.0 / wall);
    let h = w.hydraulics();
    let steps = h.now_us() / h.step_us();
    println!(
        "Newton iterations per step: front {:.2}, rear {:.2}",
        h.front.newton_iterations as f64 / steps as f64,
        h.rear.newton_iterations as f64 / steps as f64
    );
}
