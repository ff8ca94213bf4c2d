//! Development aid: one scenario, everything on the memory bus.
use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::membus::MemoryBus;
use runtime::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let which = args.get(1).map(String::as_str).unwrap_or("variable");
    let (v0, mu, pts): (f64, f64, Vec<(f64, f64)>) = match which {
        "constant" => (60.0, 0.8, vec![(0.0, 0.0), (0.5, 0.0), (1.5, 0.4)]),
        "conventional" => (
            40.0,
            0.8,
            vec![(0.0, 0.0), (0.5, 0.0), (0.5 + 1.0 / 0.23, 1.0)],
        ),
        _ => (60.0, 0.8, vec![(0.0, 0.0), (0.5, 0.0), (10.5, 1.0)]),
    };
    let init = Initial {
        speed_mps: v0 / 3.6,
        soc: 0.7,
        cvt_ratio: 1.55,
    };
    let mut world = World::new(
        Instant::ZERO,
        PlantParams::paper(),
        init,
        Road::uniform(mu),
        Driver { points: pts },
        100_000,
        40.0,
    );
    let mut vcu = vcu::Vcu::new(Instant::ZERO);
    let mut hcu = hcu::Hcu::new(Instant::ZERO, hcu::HcuParams::default());
    let mut mcu = mcu::Mcu::new(Instant::ZERO);
    let mut bus = MemoryBus::new();
    let mut t = 0;
    let mut last_mode = None;
    while !world.car().stopped() && t < 40_000 {
        t += 10;
        bus.run_until(
            &mut [&mut vcu, &mut hcu, &mut mcu, &mut world],
            Instant::from_millis(t),
        )
        .expect("runs");
        let d = vcu.decision();
        let mode = d.map(|d| d.mode);
        if mode != last_mode || t % 500 == 0 {
            let c = world.car();
            let p = world.hydraulics().wheel_pressures_pa();
            if let Some(d) = d {
                println!("closure {:.2e} {:.2}s v {:.1} km/h z {:.3} a {:.2} {:?} Fm {:.0}/{:.0} Fh {:.0}/{:.0} T {:.1}/{:.1} p {:.2}/{:.2} cvt {:.2} soc {:.4}",
                    c.ledger.closure_error(), t as f64 / 1000.0, c.speed_mps * 3.6, d.z, c.accel_mps2, d.mode, d.forces.front_motor_n, d.forces.rear_motor_n, d.forces.front_hydraulic_n, d.forces.rear_hydraulic_n,
                    c.motor_torque_nm[0], c.motor_torque_nm[1], p[0] * 1e-6, p[2] * 1e-6, c.cvt_ratio, c.soc);
            }
            last_mode = mode;
        }
    }
    let c = world.car();
    let l = c.ledger;
    let ke = 0.5 * 1800.0 * (v0 / 3.6f64).powi(2);
    println!("{:?}", l);
    println!("stopped {} at {:.2} s, {:.1} m; recovered {:.1} kJ = {:.1} % of {:.0} kJ; SOC {:.4}; closure {:.2e}; regen wheel {:.1} kJ shaft {:.1} kJ",
        c.stopped(), world.time_s(), c.distance_m, l.battery_terminal_j / 1e3, l.battery_terminal_j / ke * 100.0, ke / 1e3, c.soc, l.closure_error(), l.regen_wheel_j / 1e3, l.regen_shaft_j / 1e3);
}
