//! What the nodes report is what is: `HCU_Status.PumpState` is "as commanded by the HCU"
//! (DBC), so it follows `HCU_ValveDriveRear.PumpCmd`, ABS included, in either mode; the
//! pedal sensor reads the pedal the driver holds, ABS or not.

use dbc::io::{hcu_valve_drive_rear, HcuValveDriveRear};
use dbc::vehicle::{hcu_status, HcuStatus};
use rig::scenario::{Car, Scenario};
use runtime::Instant;
use system_tests::Probe;

fn probe_run(name: &str, soc: Option<f64>) -> Probe {
    let path = format!("{}/../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(&path).expect("scenario file");
    probe_text(&text, &path, soc)
}

fn probe_text(text: &str, path: &str, soc: Option<f64>) -> Probe {
    let s = Scenario::parse(text, path).expect("parses");
    let mut probe = Probe::default();
    let mut b = Car::builder(&s).tap(&mut probe);
    if let Some(soc) = soc {
        b = b.soc(soc);
    }
    b.build().expect("a car").run().expect("runs");
    probe
}

#[test]
fn pump_state_is_the_pump_as_commanded_abs_and_conventional_mode_included() {
    // The ABS scenario (μ 0.15) as the paper runs it, and with the SOC above the VCU's
    // regeneration limit (conventional mode: the master cylinder brakes, ABS pumps).
    for soc in [None, Some(0.95)] {
        let p = probe_run("abs", soc);
        let drives = p.decoded::<HcuValveDriveRear>();
        let status = p.decoded::<HcuStatus>();
        let (mut on, mut checked) = (0, 0);
        for (t, s) in &status {
            let Some((_, d)) = drives.iter().rev().find(|(td, _)| td <= t) else {
                continue;
            };
            let commanded = d.pump_cmd == hcu_valve_drive_rear::PumpCmd::On;
            let reported = s.pump_state == hcu_status::PumpState::On;
            assert_eq!(
                reported, commanded,
                "soc {soc:?}, t {t}: status vs the last drive"
            );
            on += usize::from(commanded);
            checked += 1;
        }
        assert!(
            checked > 500 && on > 50,
            "soc {soc:?}: {on} of {checked} with the pump on"
        );
    }
}

#[test]
fn the_pedal_reads_held_while_abs_acts_on_the_master_cylinder() {
    // Conventional mode (SOC 0.95), μ 0.3, the demand rising to 0.5 over 1 s and held: ABS
    // acts on the master cylinder's pressure. The pump returned reservoir fluid into the
    // master cylinder, so the pedal read 0.0 mm, switch released, from 1.25 s on.
    let text = "name = \"held\"\ndescription = \"conventional ABS\"\n[initial]\nspeed_kmh = 70.0\nsoc = 0.95\n\
                cvt_ratio = 1.55\n[road]\nmu = 0.3\n[driver]\nstrength = [[0.0, 0.0], [0.5, 0.0], [1.5, 0.5]]\n\
                [run]\nmax_time_s = 20.0\n";
    let p = probe_text(text, "held.toml", None);
    let status = p.decoded::<HcuStatus>();
    assert!(
        status
            .iter()
            .any(|(_, s)| s.abs_active == hcu_status::AbsActive::Active),
        "ABS acted"
    );
    let pedal = p.decoded::<dbc::vehicle::SnsPedal>();
    let held: Vec<_> = pedal
        .iter()
        .filter(|(t, _)| (1.2..6.0).contains(&t.as_secs_f64()))
        .collect();
    assert!(held.len() > 400);
    for (t, m) in held {
        // The static travel at z 0.5 is about 25 mm; with ABS taking fluid it stays well off 0.
        assert!(m.pedal_travel_mm > 10.0, "t {t}: {} mm", m.pedal_travel_mm);
        assert_eq!(
            m.brake_switch,
            dbc::vehicle::sns_pedal::BrakeSwitch::Pressed,
            "t {t}"
        );
    }
}

/// The VCU reads the driver's strength from the pedal for the car it brakes: a heavier
/// car needs more pedal for the same z, and the VCU, whose mass follows the car's, reads
/// the same z (the pedal map is a force map taken on the 1800 kg car).
#[test]
fn the_vcu_reads_the_drivers_strength_for_the_cars_mass() {
    let path = format!(
        "{}/../scenarios/constant-strength.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let base = std::fs::read_to_string(&path).expect("scenario file");
    // Conventional mode (SOC above the VCU's limit): the pedal is on the master cylinder,
    // z is read from the pedal the whole stop.
    let mut worst = Vec::new();
    for mass in [1800.0, 2400.0, 1400.0] {
        let text = format!(
            "{}\n[params.body]\nmass_kg = {mass}\n",
            base.replace(
                "[[0.0, 0.0], [0.5, 0.0], [1.5, 0.4]]",
                "[[0.0, 0.0], [0.5, 0.0], [1.0, 0.35]]"
            )
            .replace("soc = 0.7", "soc = 0.95")
        );
        let p = probe_text(&text, &path, None);
        let cmds = p.decoded::<dbc::vehicle::VcuBrakeCmd>();
        // After the pedal has settled (0.5 s past the end of the ramp), above 15 km/h.
        let held: Vec<f64> = cmds
            .iter()
            .filter(|(t, _)| *t > Instant::from_millis(1500) && *t < Instant::from_millis(3000))
            .map(|(_, c)| c.brake_strength_req)
            .collect();
        assert!(held.len() > 100, "{mass} kg: {} frames", held.len());
        let err = held.iter().map(|z| (z - 0.35).abs()).fold(0.0, f64::max);
        worst.push((mass, err));
    }
    // 0.02: four times the 1800 kg car's own error (0.005: the pedal map is the static
    // characteristic, piecewise linear between points 0.05-0.1 apart, read on a pedal the
    // master cylinder's flow still moves); a VCU that assumed 1800 kg is off by 0.12 at
    // 2400 kg and 0.08 at 1400 kg.
    for (mass, err) in &worst {
        assert!(
            *err < 0.02,
            "{mass} kg: the VCU's z is off the driver's 0.35 by up to {err:.3} ({worst:?})"
        );
    }
}
