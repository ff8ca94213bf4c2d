//! For a real HCU with its own hydraulic unit, the plant takes the wheel
//! pressures from the HCU's `HCU_WheelPressure` reports instead of its model.
//! A stand-in "real HCU" reports 2 MPa on every wheel until 2 s, then falls silent.

use dbc::vehicle::HcuWheelPressure;
use dbc::{Frame, Network, NodeId};
use rig::scenario::Scenario;
use runtime::membus::MemoryBus;
use runtime::{Instant, Node, Outbox, Tx};

/// Reports fixed wheel pressures every 10 ms (with E2E) until `until`.
struct RealHcu {
    tx: Tx<HcuWheelPressure>,
    until: Instant,
}

impl Node for RealHcu {
    fn id(&self) -> NodeId {
        NodeId::Hcu
    }
    fn networks(&self) -> &'static [Network] {
        &[Network::Vehicle]
    }
    fn handle_frame(&mut self, _: Instant, _: Network, _: &Frame) {}
    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        if self.tx.due(now) && now < self.until {
            let m = HcuWheelPressure {
                pressure_fl_mpa: 2.0,
                pressure_fr_mpa: 2.0,
                pressure_rl_mpa: 2.0,
                pressure_rr_mpa: 2.0,
            };
            self.tx.send(&m, out).expect("encodes");
        }
    }
    fn poll_at(&self) -> Instant {
        if self.tx.poll_at() < self.until {
            self.tx.poll_at()
        } else {
            Instant::from_micros(u64::MAX)
        }
    }
}

#[test]
fn the_plant_brakes_with_the_pressures_the_hcu_reports() {
    let path = format!(
        "{}/../scenarios/constant-strength.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let s = Scenario::parse(&std::fs::read_to_string(&path).expect("file"), &path).expect("parses");
    let mut world = s
        .world()
        .expect("a car")
        .with_external_hydraulics(Instant::ZERO);
    assert!(world.external_hydraulics());
    let mut hcu = RealHcu {
        tx: Tx::new(Instant::ZERO),
        until: Instant::from_millis(2000),
    };
    let mut bus = MemoryBus::new();
    bus.run_until(&mut [&mut hcu, &mut world], Instant::from_millis(3000))
        .expect("runs");
    assert!(world.error().is_none());
    world.record_final();
    let trace = world.trace();
    // From the second report on (valid after two frames), the wheels see 2 MPa, and they
    // hold 2 MPa after the reports stop (the plant cannot know better).
    for x in trace.iter().filter(|x| x.t_s >= 0.05) {
        assert_eq!(x.wheel_pa, [2e6; 4], "at {} s", x.t_s);
    }
    // The plant's own model stands idle although the driver brakes (z 0.5 in this scenario).
    let idle = world.hydraulics().wheel_pressures_pa();
    assert!(idle.iter().all(|p| p.abs() < 1e3), "{idle:?}");
    // The car decelerates by the brake torque those pressures make: the tyres' force
    // (brake torque / radius) against m·a, within 5 % (rolling and air resistance, and
    // the wheels' own inertia, make up the rest at 60 km/h; proposed tolerance).
    let car = world.car();
    let r = car.params().wheel.radius_m;
    let m = car.params().body.mass_kg;
    let force: f64 = car.brake_torque_nm.iter().sum::<f64>() / r;
    assert!(force > 1000.0, "{force} N");
    let a = trace.last().expect("samples").accel_mps2;
    assert!(
        ((-a * m) / force - 1.0).abs() < 0.05,
        "m·a {} N vs {force} N",
        -a * m
    );
}
