//! The ABS's reference speed survives losing the over-ground speed sensor: the HCU
//! goes on from its own wheel-speed sensors (`hcu/src/reference.rs`), so ABS still
//! keeps the wheels turning when `SNS_Speed` no longer reaches it.

use dbc::vehicle::SnsSpeed;
use dbc::{CanMessage, Frame, MessageInfo, Network, NodeId};
use plant::scenario::Scenario;
use runtime::membus::MemoryBus;
use runtime::{Instant, Node, Outbox};
use system_tests::car;

/// An HCU that hears no `SNS_Speed` from `deaf_from` on (a cut wire, a sensor gone).
struct Deaf {
    hcu: hcu::Hcu,
    deaf_from: Instant,
}

impl Node for Deaf {
    fn id(&self) -> NodeId {
        self.hcu.id()
    }
    fn networks(&self) -> &'static [Network] {
        self.hcu.networks()
    }
    fn handle_frame(&mut self, now: Instant, network: Network, frame: &Frame) {
        if now >= self.deaf_from && frame.id() == SnsSpeed::INFO.can_id() {
            return;
        }
        self.hcu.handle_frame(now, network, frame);
    }
    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        self.hcu.poll(now, out);
    }
    fn poll_at(&self) -> Instant {
        self.hcu.poll_at()
    }
    fn receives(&self, message: &MessageInfo) -> bool {
        self.hcu.receives(message)
    }
}

struct Run {
    distance_m: f64,
    /// Longest time a wheel spent at slip ≥ 0.95 above 10 km/h, s.
    locked_s: f64,
    abs_seen: bool,
}

/// A stop from 60 km/h on μ `mu` with the demand stepped to `z` at 0.5 s; the HCU hears no
/// SNS_Speed from `deaf_from_s`.
fn stop(mu: f64, z: f64, deaf_from_s: f64) -> Run {
    let text = format!(
        "name = \"deaf\"\ndescription = \"step\"\n[initial]\nspeed_kmh = 60.0\nsoc = 0.7\ncvt_ratio = 1.55\n\
         [road]\nmu = {mu}\n[driver]\nstrength = [[0.0, 0.0], [0.5, 0.0], [0.55, {z}]]\n[run]\nmax_time_s = 40.0\n"
    );
    let s = Scenario::parse(&text, "deaf.toml").expect("parses");
    let (mut world, end_ms) = car(&s, None);
    let ecus = s.ecu_params().expect("a car");
    let mut vcu = vcu::Vcu::with_params(Instant::ZERO, ecus.vcu);
    let mut hcu = Deaf {
        hcu: hcu::Hcu::new(Instant::ZERO, ecus.hcu),
        deaf_from: Instant::from_millis((deaf_from_s * 1000.0) as u64),
    };
    let mut mcu = mcu::Mcu::with_params(Instant::ZERO, ecus.mcu);
    let mut bus = MemoryBus::new();
    let (mut t_ms, mut run_s, mut locked_s, mut abs_seen) = (0, [0.0f64; 4], 0.0f64, false);
    while !world.car().stopped() && t_ms < end_ms {
        t_ms += 10;
        let mut nodes: [&mut dyn Node; 4] = [&mut vcu, &mut hcu, &mut mcu, &mut world];
        bus.run_until(&mut nodes, Instant::from_millis(t_ms))
            .expect("runs");
        abs_seen |= hcu.hcu.abs_active();
        let c = world.car();
        for k in 0..4 {
            run_s[k] = if c.slip[k] >= 0.95 && c.speed_mps > 10.0 / 3.6 {
                run_s[k] + 0.01
            } else {
                0.0
            };
            locked_s = locked_s.max(run_s[k]);
        }
    }
    assert!(world.car().stopped(), "μ {mu}: stopped");
    Run {
        distance_m: world.car().distance_m,
        locked_s,
        abs_seen,
    }
}

#[test]
fn abs_goes_on_without_the_over_ground_speed_sensor() {
    for mu in [0.15, 0.5, 0.9] {
        let z = (mu + 0.3f64).min(1.0);
        let intact = stop(mu, z, 1e6);
        let deaf = stop(mu, z, 0.3);
        assert!(intact.abs_seen && deaf.abs_seen, "μ {mu}: ABS acted");
        // 0.1 s: the bound for a locked wheel (slip ≥ 0.95 above 10 km/h).
        assert!(
            deaf.locked_s <= 0.1,
            "μ {mu}: a wheel locked {:.2} s without SNS_Speed",
            deaf.locked_s
        );
        // 10 % longer at most: the reference from the wheels trails or leads the car by its
        // margin (2 m/s²) between re-anchorings, so ABS releases a little early or late.
        // Measured: 0.953 (μ 0.15: the reference trails, ABS releases less), 0.985, 1.029.
        let r = deaf.distance_m / intact.distance_m;
        eprintln!(
            "μ {mu}: {:.2} m vs {:.2} m ({r:.3}), locked {:.2} s",
            deaf.distance_m, intact.distance_m, deaf.locked_s
        );
        assert!(
            r < 1.10,
            "μ {mu}: {:.1} m without the sensor vs {:.1} m with it",
            deaf.distance_m,
            intact.distance_m
        );
    }
}
