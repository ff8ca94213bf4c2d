//! The fault model's required outcomes (docs/faults.md), in process: any one of VCU, HCU and MCU stops
//! ("crashes") during a §5 scenario's braking.
//!
//! - The car still stops, within 10 % of the distance of the same scenario run
//!   in conventional mode (the same file with the SOC above the VCU's 0.9 limit,
//!   which is the VCU's conventional-mode rule; nothing else changes).
//! - The others reach their safe state, seen on the bus, within 50 ms of the
//!   dead node's last frame (the timeout is 3 periods of 10 ms).
//!
//! One exception, stated where it is tested: with the HCU dead on μ 0.15 there
//! is no ABS, and the distance is compared with the car whose HCU is dead from
//! the start.

use dbc::vehicle::{hcu_status, mcu_status, vcu_brake_cmd, vcu_motor_cmd};
use dbc::vehicle::{HcuStatus, McuStatus, VcuBrakeCmd, VcuMotorCmd};
use dbc::{CanMessage, NodeId};
use rig::scenario::{Car, Scenario};
use runtime::Instant;
use system_tests::{probe_of, Probe};

const SCENARIOS: [&str; 5] = rig::scenario::PAPER_SCENARIOS;

fn scenario(name: &str) -> Scenario {
    let path = format!("{}/../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("scenario file");
    Scenario::parse(&text, &path).expect("parses")
}

struct Outcome {
    end: Instant,
    distance_m: f64,
    stopped: bool,
    probe: Probe,
}

/// Run `s` (its car, its ECUs' calibrations, SecOC); at `kill` the node `victim` stops
/// (a scripted crash: it sends nothing and hears nothing).
fn run(s: &Scenario, soc: Option<f64>, kill: Option<(NodeId, Instant)>) -> Outcome {
    let mut probe = Probe::default();
    let mut b = Car::builder(s).tap(&mut probe);
    if let Some(soc) = soc {
        b = b.soc(soc);
    }
    if let Some((victim, at)) = kill {
        b = b.crash(victim, at, None);
    }
    let mut car = b.build().expect("a car");
    car.run().expect("runs");
    let (end, distance_m, stopped) = (
        car.now(),
        car.world().car().distance_m,
        car.world().car().stopped(),
    );
    drop(car);
    Outcome {
        end,
        distance_m,
        stopped,
        probe,
    }
}

/// Time of the first frame of `M` after `after` that satisfies `safe`.
fn first_safe<M: CanMessage>(p: &Probe, after: Instant, safe: impl Fn(&M) -> bool) -> Instant {
    p.decoded::<M>()
        .into_iter()
        .find(|(t, m)| *t > after && safe(m))
        .map(|(t, _)| t)
        .unwrap_or_else(|| panic!("{}: never in its safe state", M::INFO.name))
}

/// The dead node's last frame.
fn last_frame_of(p: &Probe, node: NodeId) -> Instant {
    p.frames
        .iter()
        .filter(|(_, net, f)| dbc::lookup(*net, f.id()).is_some_and(|m| m.transmitter == node))
        .map(|(t, _, _)| *t)
        .max()
        .expect("the node sent frames")
}

#[test]
fn any_one_ecu_stopped_during_braking_the_car_still_stops() {
    // Every §5 scenario brakes from 1 s on, with regeneration where it has any;
    // at 4.5 s the integrated scenario is in ABS.
    let mut cases = 0;
    for name in SCENARIOS {
        let s = scenario(name);
        let conventional = run(&s, Some(0.95), None);
        assert!(
            conventional.stopped,
            "{name}: conventional run did not stop"
        );
        for (kill_ms, victim) in [1000, 2000, 4500]
            .into_iter()
            .flat_map(|t| [NodeId::Vcu, NodeId::Hcu, NodeId::Mcu].map(|n| (t, n)))
        {
            let kill_at = Instant::from_millis(kill_ms);
            let o = run(&s, None, Some((victim, kill_at)));
            if o.end <= kill_at {
                continue; // stopped before
            }
            cases += 1;
            let d = o.distance_m;
            let dc = conventional.distance_m;
            eprintln!(
                "{name}: {} stopped at {kill_ms} ms: {d:.1} m, conventional {dc:.1} m ({:+.1} %)",
                victim.name(),
                (d / dc - 1.0) * 100.0
            );
            assert!(o.stopped, "{name}, {victim:?} dead: the car did not stop");
            if name == "abs" && victim == NodeId::Hcu {
                // The ABS lives in the HCU: without it the master cylinder brakes
                // (the fault chart: controller lost → master-cylinder braking) and
                // locks the wheels on μ 0.15, 12–20 % farther than conventional mode
                // with ABS. The reference is then the car whose HCU is dead from
                // the start, within the same 10 %.
                let dead0 = run(&s, None, Some((victim, Instant::ZERO))).distance_m;
                eprintln!("  HCU dead from the start (no ABS): {dead0:.1} m");
                assert!(
                    (d - dead0).abs() <= 0.10 * dead0,
                    "{d:.1} m vs {dead0:.1} m"
                );
            } else {
                assert!(
                    (d - dc).abs() <= 0.10 * dc,
                    "{name}, {victim:?} dead: {d:.1} m vs {dc:.1} m conventional"
                );
            }
            let last = last_frame_of(&o.probe, victim);
            assert!(last <= kill_at, "{victim:?} sent after its death");
            let budget = runtime::Duration::from_millis(50);
            let reached: Vec<(&str, Instant)> = match victim {
                NodeId::Vcu => vec![
                    (
                        "HCU conventional, VCU command invalid",
                        first_safe::<HcuStatus>(&o.probe, last, |m| {
                            m.hcu_mode == hcu_status::HcuMode::Conventional
                                && m.vcu_cmd_valid == hcu_status::VcuCmdValid::Invalid
                        }),
                    ),
                    (
                        "MCU: VCU command invalid (torque ramps to zero)",
                        first_safe::<McuStatus>(&o.probe, last, |m| {
                            m.vcu_cmd_valid == mcu_status::VcuCmdValid::Invalid
                        }),
                    ),
                ],
                NodeId::Hcu => vec![
                    (
                        "VCU conventional, mode valves de-energised",
                        first_safe::<VcuBrakeCmd>(&o.probe, last, |m| {
                            m.brake_mode == vcu_brake_cmd::BrakeMode::Conventional
                                && m.mode_valve_cmd == vcu_brake_cmd::ModeValveCmd::MasterCylinder
                        }),
                    ),
                    (
                        "VCU: regeneration disabled",
                        first_safe::<VcuMotorCmd>(&o.probe, last, |m| {
                            m.regen_enable == vcu_motor_cmd::RegenEnable::Disabled
                        }),
                    ),
                ],
                // The VCU stays in the pressure-coordinated mode (README, safe states):
                // no regenerative request, the hydraulics take the whole demand.
                _ => vec![(
                    "VCU: zero motor torque requested",
                    first_safe::<VcuMotorCmd>(&o.probe, last, |m| {
                        m.front_motor_trq_tgt_nm == 0.0 && m.rear_motor_trq_tgt_nm == 0.0
                    }),
                )],
            };
            for (what, t) in reached {
                eprintln!(
                    "  {what}: {} ms after the last frame",
                    (t - last).as_micros() as f64 / 1000.0
                );
                assert!(
                    t - last <= budget,
                    "{name}, {victim:?} dead: {what} after {:?}",
                    t - last
                );
            }
        }
    }
    assert!(cases >= 40, "{cases} cases");
}

/// A node stopped at 2.0 s and started again (a fresh instance, as a restarted
/// process) at 2.5 s: the others accept it again within 5 of its frames, and the
/// run finishes like one without the fault (within 10 %).
#[test]
fn a_restarted_ecu_rejoins_within_five_frames() {
    let kill_at = Instant::from_millis(2000);
    let back_at = Instant::from_millis(2500);
    for name in ["variable-strength", "integrated"] {
        let s = scenario(name);
        let clean = run(&s, None, None);
        for victim in [NodeId::Vcu, NodeId::Hcu, NodeId::Mcu] {
            let mut probe = Probe::default();
            let mut car = Car::builder(&s)
                .tap(&mut probe)
                .crash(victim, kill_at, Some(back_at - kill_at))
                .build()
                .expect("a car");
            // When the VCU accepts the restarted node's messages again (VCU restarts:
            // when the HCU and MCU say its command is valid again).
            let mut rejoined: Option<Instant> = None;
            // For HCU and MCU: when the VCU holds each of their messages valid again.
            let mut valid_again: std::collections::BTreeMap<&'static str, Instant> =
                Default::default();
            // 1 ms steps: the moment of acceptance to the millisecond.
            while !car.finished() {
                car.step_ms(1).expect("runs");
                let now = car.now();
                if rejoined.is_none() && now > back_at {
                    let probe = probe_of(&car, 0);
                    let ok = match victim {
                        NodeId::Vcu => {
                            let h = probe.decoded::<HcuStatus>();
                            let m = probe.decoded::<McuStatus>();
                            h.last().is_some_and(|(t, s)| {
                                *t > back_at && s.vcu_cmd_valid == hcu_status::VcuCmdValid::Valid
                            }) && m.last().is_some_and(|(t, s)| {
                                *t > back_at && s.vcu_cmd_valid == mcu_status::VcuCmdValid::Valid
                            })
                        }
                        other => {
                            let mut all = true;
                            let vcu = car.vcu().expect("the VCU runs");
                            for (n, v, _) in vcu.input_health() {
                                if !dbc::ALL_MESSAGES
                                    .iter()
                                    .any(|m| m.name == n && m.transmitter == other)
                                {
                                    continue;
                                }
                                if v == runtime::Validity::Valid {
                                    valid_again.entry(n).or_insert(now);
                                } else {
                                    all = false;
                                }
                            }
                            all
                        }
                    };
                    if ok {
                        rejoined = Some(now);
                    }
                }
            }
            let (d, stopped) = (car.world().car().distance_m, car.world().car().stopped());
            drop(car);
            let at = rejoined.unwrap_or_else(|| panic!("{name}: {victim:?} never rejoined"));
            // Frames of each of its messages it sent from the restart until the others
            // accepted that message again (VCU: until HCU and MCU say its command is valid).
            let sent = |m: &&dbc::MessageInfo| {
                let until = valid_again.get(m.name).copied().unwrap_or(at);
                probe
                    .frames
                    .iter()
                    .filter(|(t, n, f)| {
                        *t > back_at && *t <= until && *n == m.network && f.id() == m.can_id()
                    })
                    .count()
            };
            let most = dbc::ALL_MESSAGES
                .iter()
                .filter(|m| m.transmitter == victim && m.is_cyclic() && m.cycle_time_ms <= 10)
                .filter(|m| victim == NodeId::Vcu || m.receivers.contains(&NodeId::Vcu))
                .map(sent)
                .max()
                .unwrap_or(0);
            eprintln!(
                "{name}: {} back at 2.5 s, all accepted {:.0} ms later, each message after at most \
                 {most} of its frames; {d:.1} m (no fault {:.1} m)",
                victim.name(),
                (at - back_at).as_micros() as f64 / 1000.0,
                clean.distance_m
            );
            assert!(most <= 5, "{name}: {victim:?} needed {most} frames");
            assert!(stopped);
            assert!((d - clean.distance_m).abs() <= 0.10 * clean.distance_m);
        }
    }
}
