//! SecOC on the memory bus: the cars brake as without it, and a node without the keys
//! moves nothing — not by forging (counter and CRC followed), not by replaying a recording;
//! a restarted sender is back within a sync cycle.
//!
//! The attacks are checked twice: against the nodes with authentication (nothing
//! accepted, the stop as undisturbed) and without it (the same attack passes E2E), so that
//! the first result says something. Without authentication the forgeries stand for one
//! that slips through (a leaked key): the second line, the HCU's check of the command
//! against the pedal and the VCU's of the HCU against the command, must still notice it.

use dbc::vehicle::VcuBrakeCmd;
use dbc::{e2e, CanMessage, Frame, Network};
use plant::vehicle::{Initial, Road};
use plant::world::{Driver, PlantParams, World};
use runtime::membus::MemoryBus;
use runtime::secoc::{authenticator_of, Failure, Secured};
use runtime::uds::Keys;
use runtime::{Instant, Node, Outbox};

const END_MS: u64 = 6_000;
/// `VCU_BrakeCmd` frames the VCU sends in a run: every 10 ms from 0 to `END_MS`.
const REAL_COMMANDS: u64 = END_MS / 10 + 1;

/// A car at 60 km/h braked to z = 0.3 from 0.2 s (both motors and the HCU at work).
fn world() -> World {
    world_driven(vec![(0.0, 0.0), (0.2, 0.0), (0.7, 0.3)])
}

/// A car at 60 km/h whose driver's braking strength follows `points` (time s, z).
fn world_driven(points: Vec<(f64, f64)>) -> World {
    World::new(
        Instant::ZERO,
        PlantParams::paper(),
        Initial {
            speed_mps: 60.0 / 3.6,
            soc: 0.70,
            cvt_ratio: 1.55,
        },
        Road::uniform(0.8),
        Driver {
            points,
            ..Driver::default()
        },
        0,
        END_MS as f64 * 1e-3,
    )
}

struct Car {
    vcu: Secured<vcu::Vcu>,
    hcu: Secured<hcu::Hcu>,
    mcu: Secured<mcu::Mcu>,
    world: Secured<World>,
}

fn car(secoc: bool) -> Car {
    car_in(secoc, world())
}

fn car_in(secoc: bool, world: World) -> Car {
    let k = Keys::dev();
    Car {
        vcu: Secured::new_if(secoc, vcu::Vcu::new(Instant::ZERO), &k, 0).expect("keys"),
        hcu: Secured::new_if(
            secoc,
            hcu::Hcu::with_params(Instant::ZERO, hcu::HcuParams::default()),
            &k,
            0,
        )
        .expect("keys"),
        mcu: Secured::new_if(secoc, mcu::Mcu::new(Instant::ZERO), &k, 0).expect("keys"),
        world: Secured::new_if(secoc, world, &k, 0).expect("keys"),
    }
}

fn distance(c: &Car) -> f64 {
    c.world.inner().car().distance_m
}

/// The HCU's own counters of its `VCU_BrakeCmd` input.
fn hcu_brake_cmd_rx(c: &Car) -> runtime::RxCounters {
    let (_, _, rx) = c
        .hcu
        .inner()
        .input_health()
        .into_iter()
        .find(|(n, _, _)| *n == "VCU_BrakeCmd")
        .expect("an input");
    rx
}

/// What the HCU took of `VCU_BrakeCmd`: accepted, rejected by E2E (or length, or range),
/// failed authentication (the wrapper's count).
fn hcu_brake_cmd(c: &Car) -> (u64, u64, u64) {
    let rx = hcu_brake_cmd_rx(c);
    (
        rx.accepted,
        rx.rejected() - rx.unauthentic,
        c.hcu.failures("VCU_BrakeCmd").0,
    )
}

/// An attacker on the vehicle network without the keys. `Forge`: after every real
/// `VCU_BrakeCmd`, 1 ms later, the same with no braking force, the next counter and a right
/// CRC, and an authenticator with the next freshness value and a made-up MAC. `Replay`:
/// records the real command and its authenticator from `from` to `until` and sends them
/// again, in their timing, `after` later.
enum Attack {
    Forge,
    /// From `from` to `until`, after every real `VCU_BrakeCmd`, 1 ms later, one that asks for
    /// full braking on the decoupled hydraulics (next counter, right CRC).
    Brake {
        from: Instant,
        until: Instant,
    },
    Replay {
        from: Instant,
        until: Instant,
        after: u64,
    },
}

struct Attacker {
    attack: Attack,
    queue: Vec<(Instant, Frame)>,
    recorded: Vec<(Instant, Frame)>,
    sent: u64,
    mac_guess: u32,
}

impl Attacker {
    fn new(attack: Attack) -> Attacker {
        Attacker {
            attack,
            queue: Vec::new(),
            recorded: Vec::new(),
            sent: 0,
            mac_guess: 0x1234_5678,
        }
    }
}

fn auth() -> &'static dbc::MessageInfo {
    authenticator_of(VcuBrakeCmd::INFO).expect("VCU_BrakeCmd is authenticated")
}

impl Node for Attacker {
    fn id(&self) -> dbc::NodeId {
        dbc::NodeId::Sns
    }
    fn networks(&self) -> &'static [Network] {
        &[Network::Vehicle]
    }
    fn transmits(&self, _: &dbc::MessageInfo) -> bool {
        false
    }
    fn receives(&self, _: &dbc::MessageInfo) -> bool {
        true
    }
    fn handle_frame(&mut self, now: Instant, _: Network, f: &Frame) {
        let cmd = VcuBrakeCmd::INFO;
        match self.attack {
            Attack::Forge if f.id() == cmd.can_id() => {
                let mut m = VcuBrakeCmd::decode(f.data()).expect("a real command");
                m.front_hyd_force_tgt_n = 0.0;
                m.rear_hyd_force_tgt_n = 0.0;
                m.brake_strength_req = 0.0;
                let mut p = m.encode().expect("encodes");
                let counter = e2e::next_counter(e2e::counter_of(f.data()).expect("counter"));
                e2e::protect(&cmd.e2e.expect("E2E"), p.as_mut_bytes(), counter);
                let forged = Frame::new(cmd.can_id(), p.as_bytes()).expect("frame");
                self.queue
                    .push((now + runtime::Duration::from_millis(1), forged));
            }
            Attack::Brake { from, until }
                if f.id() == cmd.can_id() && now >= from && now < until =>
            {
                use dbc::vehicle::vcu_brake_cmd::{ModeValveCmd, PumpCmd};
                let mut m = VcuBrakeCmd::decode(f.data()).expect("a real command");
                m.mode_valve_cmd = ModeValveCmd::Decoupled;
                m.pump_cmd = PumpCmd::On;
                m.front_hyd_force_tgt_n = 12_000.0;
                m.rear_hyd_force_tgt_n = 4_000.0;
                m.brake_strength_req = 1.0;
                let mut p = m.encode().expect("encodes");
                let counter = e2e::next_counter(e2e::counter_of(f.data()).expect("counter"));
                e2e::protect(&cmd.e2e.expect("E2E"), p.as_mut_bytes(), counter);
                let forged = Frame::new(cmd.can_id(), p.as_bytes()).expect("frame");
                self.queue
                    .push((now + runtime::Duration::from_millis(1), forged));
            }
            Attack::Forge if f.id() == auth().can_id() => {
                let mut d = [0u8; 8];
                d[..f.len()].copy_from_slice(f.data());
                let counter = auth().signal("FvCounter").expect("signal");
                let next = counter.extract_raw(&d) + 1;
                counter.insert_raw(&mut d, next);
                self.mac_guess = self.mac_guess.wrapping_mul(2_654_435_761).wrapping_add(1);
                auth()
                    .signal("Mac")
                    .expect("signal")
                    .insert_raw(&mut d, i64::from(self.mac_guess));
                let forged = Frame::new(auth().can_id(), &d[..f.len()]).expect("frame");
                self.queue
                    .push((now + runtime::Duration::from_millis(1), forged));
            }
            Attack::Replay { from, until, after }
                if (f.id() == cmd.can_id() || f.id() == auth().can_id())
                    && now >= from
                    && now < until =>
            {
                self.recorded.push((now, *f));
                self.queue
                    .push((now + runtime::Duration::from_millis(after), *f));
            }
            _ => {}
        }
    }
    fn poll(&mut self, now: Instant, out: &mut Outbox) {
        let mut k = 0;
        while k < self.queue.len() {
            if self.queue[k].0 <= now {
                out.push(Network::Vehicle, self.queue.remove(k).1);
                self.sent += 1;
            } else {
                k += 1;
            }
        }
    }
    fn poll_at(&self) -> Instant {
        self.queue
            .iter()
            .map(|(t, _)| *t)
            .min()
            .unwrap_or(Instant::from_micros(u64::MAX))
    }
}

fn run(c: &mut Car, attacker: Option<&mut Attacker>, until_ms: u64) {
    let mut bus = MemoryBus::new();
    let until = Instant::from_millis(until_ms);
    match attacker {
        Some(a) => bus.run_until(
            &mut [&mut c.vcu, &mut c.hcu, &mut c.mcu, &mut c.world, a],
            until,
        ),
        None => bus.run_until(
            &mut [&mut c.vcu, &mut c.hcu, &mut c.mcu, &mut c.world],
            until,
        ),
    }
    .expect("runs");
    assert!(c.world.inner().error().is_none());
}

#[test]
fn every_scenario_brakes_as_without_authentication() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    for name in rig::scenario::PAPER_SCENARIOS {
        let path = root.join("scenarios").join(format!("{name}.toml"));
        let text = std::fs::read_to_string(&path).expect("scenario");
        let s = rig::scenario::Scenario::parse(&text, name).expect("parses");
        let with = rig::scenario::run_full(&s).expect("runs");
        let without = rig::scenario::run_unauthenticated(&s).expect("runs");
        assert_eq!(
            rig::scenario::summary_json(&with.summary).expect("json"),
            rig::scenario::summary_json(&without.summary).expect("json"),
            "{name}"
        );
        assert!(with.dtcs.is_empty(), "{name}: {:?}", with.dtcs);
    }
}

#[test]
fn the_car_brakes_alike_and_every_command_is_authenticated() {
    let mut plain = car(false);
    run(&mut plain, None, END_MS);
    let mut c = car(true);
    run(&mut c, None, END_MS);
    assert_eq!(distance(&c).to_bits(), distance(&plain).to_bits());
    let (accepted, rejected, failed) = hcu_brake_cmd(&c);
    // Every 10 ms from 0 to 6 s: the VCU, the sync's master, has its epoch from the start.
    assert_eq!(accepted, REAL_COMMANDS);
    assert_eq!((rejected, failed), (0, 0));
    assert!(c.hcu.epoch().is_some() && c.world.epoch() == c.hcu.epoch());
}

#[test]
fn a_forger_that_follows_counter_and_crc_gets_nothing_accepted() {
    let mut undisturbed = car(true);
    run(&mut undisturbed, None, END_MS);

    // Without authentication the forgery passes E2E (this is what the test is about): the
    // HCU takes the forged frames and rejects the real VCU's as repeated; only the second
    // line stops it, the HCU refusing a command that ignores the pressed pedal.
    let mut plain = car(false);
    let mut a = Attacker::new(Attack::Forge);
    run(&mut plain, Some(&mut a), END_MS);
    assert!(a.sent >= REAL_COMMANDS - 1, "{}", a.sent);
    let rx = hcu_brake_cmd_rx(&plain);
    assert!(rx.repeated > REAL_COMMANDS / 2, "{rx:?}");
    assert_eq!(
        plain.hcu.inner().app().command_refused(),
        Some(hcu::command::Disagreement::IgnoresDriver)
    );

    let mut c = car(true);
    let mut a = Attacker::new(Attack::Forge);
    run(&mut c, Some(&mut a), END_MS);
    let (accepted, rejected, failed) = hcu_brake_cmd(&c);
    // Every forged pair fails (its MAC); every real one is still taken.
    assert!(a.sent >= 2 * (REAL_COMMANDS - 1), "{}", a.sent);
    assert_eq!(rejected, 0);
    assert_eq!(accepted, REAL_COMMANDS);
    assert!(
        failed >= a.sent / 2 - 1,
        "{failed} of {} forged frames",
        a.sent
    );
    assert_eq!(c.hcu.failures("VCU_BrakeCmd").1, Some(Failure::Mac));
    // Each failure is the HCU's input's rejection: in its counters (as "failed
    // authentication" in its stop report) and its fault memory, as the VCU's signal
    // protection failing (U0293-83).
    assert_eq!(hcu_brake_cmd_rx(&c).unauthentic, failed);
    let mut report = runtime::report::StopReport::default();
    c.hcu.account(Instant::from_millis(END_MS), &mut report);
    assert!(
        report.dtcs.iter().any(|d| d.dtc == "U0293-83"),
        "{:?}",
        report.dtcs
    );
    println!(
        "forged {} frames: without SecOC {:.1} m, with {:.1} m ({failed} failed authentication), undisturbed {:.1} m",
        a.sent,
        distance(&plain),
        distance(&c),
        distance(&undisturbed)
    );
    assert_eq!(distance(&c).to_bits(), distance(&undisturbed).to_bits());
}

#[test]
fn a_recording_replayed_later_is_refused() {
    let mut undisturbed = car(true);
    run(&mut undisturbed, None, END_MS);
    let attack = || Attack::Replay {
        from: Instant::from_millis(200),
        until: Instant::from_millis(1_200),
        after: 1_500,
    };

    let mut plain = car(false);
    let mut a = Attacker::new(attack());
    run(&mut plain, Some(&mut a), END_MS);
    // Without authentication the replayed commands collide with the real ones' counters:
    // E2E rejects some of each, and the car brakes otherwise.
    assert!(hcu_brake_cmd(&plain).1 > 0);

    let mut c = car(true);
    let mut a = Attacker::new(attack());
    run(&mut c, Some(&mut a), END_MS);
    assert_eq!(
        a.recorded.len(),
        200,
        "1 s of a command and its authenticator"
    );
    let (accepted, rejected, failed) = hcu_brake_cmd(&c);
    assert_eq!(rejected, 0);
    assert_eq!(accepted, REAL_COMMANDS);
    // Each replayed authenticator is stale; each replayed data frame is left without one.
    assert!(failed >= 100, "{failed}");
    println!(
        "replayed {} frames: {failed} failed authentication, none accepted",
        a.sent
    );
    assert_eq!(distance(&c).to_bits(), distance(&undisturbed).to_bits());
}

#[test]
fn a_restarted_sender_is_back_within_a_sync_cycle() {
    let k = Keys::dev();
    let mut c = car(true);
    run(&mut c, None, 1_000);
    let accepted = |c: &mut Car| {
        c.world
            .input_counters()
            .into_iter()
            .find(|(n, _)| *n == "HCU_ValveDriveFront")
            .map_or(0, |(_, rx)| rx.accepted)
    };
    // The HCU is gone from 1.0 s to 1.55 s, then a new one starts (counters from 0).
    let mut bus = MemoryBus::new();
    bus.run_until(
        &mut [&mut c.vcu, &mut c.mcu, &mut c.world],
        Instant::from_millis(1_550),
    )
    .expect("runs");
    let at = Instant::from_millis(1_550);
    c.hcu =
        Secured::new(hcu::Hcu::with_params(at, hcu::HcuParams::default()), &k, 0).expect("keys");
    let before = accepted(&mut c);
    let mut back = None;
    for ms in (1_555..=2_000).step_by(5) {
        bus.run_until(
            &mut [&mut c.vcu, &mut c.hcu, &mut c.mcu, &mut c.world],
            Instant::from_millis(ms),
        )
        .expect("runs");
        if back.is_none() && accepted(&mut c) > before {
            back = Some(ms);
        }
    }
    let back = back.expect("the restarted HCU's valve drive is accepted again") - 1_550;
    // Its first SEC_Sync comes within a sync cycle (100 ms); the epoch is newer than any
    // frame of the old HCU, so its next valve drive (5 ms) is taken.
    println!("the restarted HCU's valve drive accepted again {back} ms after its start");
    assert!(back <= 105, "back after {back} ms");
    assert_eq!(c.world.failures("HCU_ValveDriveFront").0, 0);
    // Until its first SEC_Sync the new HCU could judge none of the VCU's commands: dropped
    // unjudged, none counted as failed (a start-up is no attack).
    assert!(c.hcu.unjudged("VCU_BrakeCmd") > 0);
    assert_eq!(c.hcu.failures("VCU_BrakeCmd").0, 0);
}

/// The second line against a forged release that passed E2E (and, standing for a leaked
/// key, any authentication): the HCU refuses a command that asks for nothing while the
/// driver brakes, within 0.2 s of the pedal passing 14 mm, and brakes on the master
/// cylinder; the VCU, seeing the HCU leave its command, brakes there too. Without the line
/// the same forgery left this car at 22 km/h after 272 m (issue 29).
#[test]
fn a_forged_release_that_passes_the_mac_is_refused_within_its_bound() {
    let mut undisturbed = car(true);
    run(&mut undisturbed, None, END_MS);
    let mut c = car(false);
    let mut a = Attacker::new(Attack::Forge);
    run(&mut c, Some(&mut a), END_MS);
    let hcu = c.hcu.inner().app();
    assert_eq!(
        hcu.command_refused(),
        Some(hcu::command::Disagreement::IgnoresDriver)
    );
    assert_eq!(hcu.mode(), hcu::Mode::Conventional);
    let vcu = c.vcu.inner().app();
    assert_eq!(
        vcu.decision().expect("decided").mode,
        vcu::strategy::Mode::Conventional(vcu::strategy::ConventionalReason::HcuImplausible)
    );
    let mut report = runtime::report::StopReport::default();
    c.hcu.account(Instant::from_millis(END_MS), &mut report);
    assert!(
        report.dtcs.iter().any(|d| d.dtc == "U0293-64"),
        "{:?}",
        report.dtcs
    );
    let mut report = runtime::report::StopReport::default();
    c.vcu.account(Instant::from_millis(END_MS), &mut report);
    assert!(
        report.dtcs.iter().any(|d| d.dtc == "U0129-64"),
        "{:?}",
        report.dtcs
    );
    // The car rolls unbraked at most for the check's 0.2 s plus the master cylinder's
    // pressure build (0.1 s, proposed), at 60 km/h at most: 5 m.
    let bound = 60.0 / 3.6 * (hcu::command::COMMAND_FOR_S + 0.1);
    let (d, d0) = (distance(&c), distance(&undisturbed));
    println!("forged release past the MAC: {d:.1} m, undisturbed {d0:.1} m (bound +{bound:.1} m)");
    assert!(d - d0 < bound, "{d:.1} m against {d0:.1} m");
    // And the speed at the end is as much above as 0.3 s of the driver's z 0.3 gives.
    let (v, v0) = (
        c.world.inner().car().speed_mps,
        undisturbed.world.inner().car().speed_mps,
    );
    assert!(v - v0 < 0.3 * 9.81 * 0.3, "{v:.2} against {v0:.2} m/s");
}

/// The second line against forged full braking with the driver's foot off the pedal (the
/// issue's 0.5 s forgery braked this car to rest in 71 m): the HCU refuses it after 0.2 s and
/// releases; the car loses at most what 0.2 s of braking at the road's grip and the
/// release take.
#[test]
fn forged_braking_without_the_driver_is_refused_within_its_bound() {
    let coast = || world_driven(vec![(0.0, 0.0)]);
    let mut undisturbed = car_in(false, coast());
    run(&mut undisturbed, None, END_MS);
    let mut c = car_in(false, coast());
    let mut a = Attacker::new(Attack::Brake {
        from: Instant::from_millis(1_000),
        until: Instant::from_millis(1_500),
    });
    run(&mut c, Some(&mut a), END_MS);
    assert!(a.sent >= 49, "{}", a.sent);
    assert_eq!(
        c.hcu.inner().app().command_refused(),
        Some(hcu::command::Disagreement::BrakesWithoutDriver)
    );
    let v0 = undisturbed.world.inner().car().speed_mps;
    let v = c.world.inner().car().speed_mps;
    // At most 0.2 s of the check and 0.1 s of release (proposed) at μ 0.8 g.
    let bound = 0.8 * 9.81 * (hcu::command::COMMAND_FOR_S + 0.1);
    println!(
        "forged braking, foot off: {:.1} km/h at the end, undisturbed {:.1} km/h (bound -{:.1} km/h)",
        v * 3.6,
        v0 * 3.6,
        bound * 3.6
    );
    assert!(v0 - v < bound, "{v} against {v0} m/s");
    assert!(
        v0 - v > 0.1,
        "the forgery did brake before it was refused: {v} against {v0}"
    );
}
