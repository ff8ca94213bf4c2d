//! Behaviour of the generated codec at its edges.

use dbc::vehicle::{self, vcu_brake_cmd::BrakeMode, VcuBrakeCmd};
use dbc::{e2e, CanMessage, DecodeError, EncodeError, Network, NodeId, ALL_MESSAGES};

#[test]
fn constants_come_from_the_dbc() {
    assert_eq!(VcuBrakeCmd::INFO.id, 0x080);
    assert_eq!(VcuBrakeCmd::INFO.dlc, 8);
    assert_eq!(VcuBrakeCmd::INFO.cycle_time_ms, 10);
    assert_eq!(VcuBrakeCmd::INFO.transmitter, NodeId::Vcu);
    assert_eq!(VcuBrakeCmd::INFO.network, Network::Vehicle);
    assert!(VcuBrakeCmd::INFO.e2e.is_some());
    assert_eq!(vehicle::NETWORK.bitrate, 500_000);
    assert_eq!(vehicle::NETWORK.default_interface, "vcan0");
}

#[test]
fn out_of_range_and_nan_are_rejected() {
    let mut m = VcuBrakeCmd {
        front_hyd_force_tgt_n: 30_000.5,
        ..VcuBrakeCmd::default()
    };
    assert!(matches!(
        m.encode(),
        Err(EncodeError::OutOfRange {
            signal: "FrontHydForceTgt",
            ..
        })
    ));
    m.front_hyd_force_tgt_n = f64::NAN;
    assert!(matches!(m.encode(), Err(EncodeError::NotFinite { .. })));
    m.front_hyd_force_tgt_n = -0.1;
    assert!(m.encode().is_err());
    // Within cantools' tolerance of |factor| * 1e-6 beyond the maximum: accepted.
    m.front_hyd_force_tgt_n = 30_000.0 + 0.4e-6;
    assert!(m.encode().is_ok());
}

#[test]
fn wrong_length_is_an_error_not_a_panic() {
    for len in 0..=8usize {
        let data = [0u8; 8];
        let r = VcuBrakeCmd::decode(&data[..len]);
        if len == 8 {
            assert!(r.is_ok());
        } else {
            assert_eq!(
                r.unwrap_err(),
                DecodeError::WrongLength {
                    message: "VCU_BrakeCmd",
                    expected: 8,
                    got: len
                }
            );
        }
    }
    assert!(VcuBrakeCmd::decode(&[0u8; 12]).is_err());
}

#[test]
fn undefined_enum_value_and_raw_out_of_range_are_errors() {
    // BrakeMode is 2 bits at 12; raw 2 has no VAL_ entry.
    let mut d = [0u8; 8];
    d[1] = 0x20;
    assert!(matches!(
        VcuBrakeCmd::decode(&d),
        Err(DecodeError::UnknownValue {
            signal: "BrakeMode",
            raw: 2,
            ..
        })
    ));
    // BrakeStrengthReq is 10 bits at 48, factor 0.001, max 1: raw 1023 is 1.023 > 1.
    let mut d = [0u8; 8];
    d[6] = 0xFF;
    d[7] = 0x03;
    assert!(matches!(
        VcuBrakeCmd::decode(&d),
        Err(DecodeError::OutOfRange {
            signal: "BrakeStrengthReq",
            ..
        })
    ));
}

#[test]
fn roundtrip_through_frame_with_e2e() {
    let m = VcuBrakeCmd {
        brake_mode: BrakeMode::Regenerative,
        front_hyd_force_tgt_n: 1234.5,
        rear_hyd_force_tgt_n: 99.0,
        brake_strength_req: 0.31,
        ..VcuBrakeCmd::default()
    };
    let f = m.to_frame(9).expect("in range");
    let cfg = VcuBrakeCmd::INFO.e2e.expect("protected");
    assert_eq!(e2e::counter_of(f.data()), Some(9));
    assert_eq!(f.data()[0], e2e::crc_p11(cfg.data_id, f.data()));
    let back = VcuBrakeCmd::decode(f.data()).expect("decodes");
    assert_eq!(back, m);
}

#[test]
fn default_uses_gen_sig_start_value() {
    let t = vehicle::TcuStatus::default();
    assert_eq!(t.cvt_ratio_act, 1.0);
    let v = dbc::io::HcuValveDriveFront::default();
    assert_eq!(v.pwm_freq_hz, 90.0);
    // Every message's default encodes (start values lie inside [min|max]).
    for m in ALL_MESSAGES {
        let mut get = |sig: &'static str| {
            let s = m.signal(sig).expect("signal");
            s.to_physical(s.initial_raw)
        };
        dbc::encode_values(m.name, &mut get)
            .expect("known")
            .expect("start values encode");
    }
}

#[test]
fn ids_are_ordered_by_priority_brake_commands_first() {
    // On each network, commands that brake the car have the lowest IDs, after the SecOC
    // sync they are authenticated against (first, so that a receiver has the epoch before
    // the commands of the same instant).
    let veh = vehicle::NETWORK.messages;
    let mut by_id: Vec<_> = veh.iter().map(|m| (m.id, m.name)).collect();
    by_id.sort();
    assert_eq!((by_id[0].1, by_id[1].1), ("SEC_Sync", "VCU_BrakeCmd"));
    let io = dbc::io::NETWORK.messages;
    let mut ids: Vec<_> = io.iter().map(|m| (m.id, m.name)).collect();
    ids.sort();
    assert_eq!(ids[0].1, "HCU_ValveDriveFront");
    assert_eq!(ids[1].1, "HCU_ValveDriveRear");
    // Safety-relevant messages (E2E-protected, or SecOC's authenticators and sync, which
    // carry a MAC instead) all have higher priority than unprotected ones.
    let protected = |m: &dbc::MessageInfo| m.e2e.is_some() || m.secoc.is_some();
    for net in [veh, io] {
        let max_prot = net
            .iter()
            .filter(|m| protected(m))
            .map(|m| m.id)
            .max()
            .unwrap_or(0);
        let min_unprot = net
            .iter()
            .filter(|m| !protected(m))
            .map(|m| m.id)
            .min()
            .unwrap_or(u32::MAX);
        assert!(max_prot < min_unprot);
    }
}

#[test]
fn every_command_and_status_it_depends_on_is_protected() {
    for m in ALL_MESSAGES {
        // The lockstep clock's messages exist only in virtual time, never on a car. A
        // diagnostic message carries ISO-TP frames (UDS guards its services with sessions
        // and SecurityAccess, not with an alive counter).
        let informational = m.name.ends_with("_MotorSpeed") && m.network == Network::Vehicle
            || m.name == "VCU_Status"
            || m.lockstep_only
            || m.diag.is_some();
        // SecOC's authenticators and its sync carry a MAC over their freshness instead.
        let secoc = m.secoc.is_some();
        assert_eq!(m.e2e.is_none(), informational || secoc, "{}", m.name);
        assert!(!(informational && secoc), "{}", m.name);
    }
}

/// The generated range constants are the DBC's `[min|max]`, as the metadata has them.
#[test]
fn range_constants_are_the_dbcs() {
    use dbc::vehicle::*;
    let check = |info: &dbc::MessageInfo, signal: &str, min: f64, max: f64| {
        let s = info.signal(signal).expect("signal");
        assert_eq!((min, max), (s.min, s.max), "{}.{signal}", info.name);
    };
    check(
        VcuMotorCmd::INFO,
        "FrontMotorTrqTgt",
        vcu_motor_cmd::FRONT_MOTOR_TRQ_TGT_NM_MIN,
        vcu_motor_cmd::FRONT_MOTOR_TRQ_TGT_NM_MAX,
    );
    check(
        VcuCvtCmd::INFO,
        "CvtRatioTgt",
        vcu_cvt_cmd::CVT_RATIO_TGT_MIN,
        vcu_cvt_cmd::CVT_RATIO_TGT_MAX,
    );
    check(
        HcuStatus::INFO,
        "RearHydForceAct",
        hcu_status::REAR_HYD_FORCE_ACT_N_MIN,
        hcu_status::REAR_HYD_FORCE_ACT_N_MAX,
    );
    check(
        SnsInertial::INFO,
        "YawRate",
        sns_inertial::YAW_RATE_RADPS_MIN,
        sns_inertial::YAW_RATE_RADPS_MAX,
    );
    check(
        dbc::io::HuWheelPressure::INFO,
        "PressureFL",
        dbc::io::hu_wheel_pressure::PRESSURE_FL_MPA_MIN,
        dbc::io::hu_wheel_pressure::PRESSURE_FL_MPA_MAX,
    );
}

#[test]
fn shared_value_tables_wheels_and_saturation() {
    use dbc::vehicle::{hcu_status, HcuStatus, HcuWheelPressure, VcuMotorCmd};
    // The four ABS flags are one type: the DBC's `Activation` table.
    let flags: dbc::Wheels<dbc::values::Activation> = [
        hcu_status::AbsActiveFl::Active,
        hcu_status::AbsActiveFr::Inactive,
        hcu_status::AbsActiveRl::from_bool(true),
        hcu_status::AbsActiveRr::from_bool(false),
    ];
    let mut s = HcuStatus::default();
    s.set_abs_active_per_wheel(flags);
    assert_eq!(
        (s.abs_active_fl, s.abs_active_rl),
        (
            hcu_status::AbsActiveFl::Active,
            hcu_status::AbsActiveRl::Active
        )
    );
    assert_eq!(
        s.abs_active_per_wheel().map(|f| f.is_set()),
        [true, false, true, false]
    );
    let mut p = HcuWheelPressure::default();
    p.set_pressure_per_wheel_mpa([1.0, 2.0, 3.0, 4.0]);
    assert_eq!((p.pressure_fl_mpa, p.pressure_rr_mpa), (1.0, 4.0));
    assert_eq!(p.pressure_per_wheel_mpa(), [1.0, 2.0, 3.0, 4.0]);
    // Saturation: each physical field to its DBC range; NaN stays NaN and is refused.
    let m = VcuMotorCmd {
        front_motor_trq_tgt_nm: 1e6,
        rear_motor_trq_tgt_nm: -1e6,
        ..VcuMotorCmd::default()
    }
    .saturating();
    assert_eq!(
        m.front_motor_trq_tgt_nm,
        dbc::vehicle::vcu_motor_cmd::FRONT_MOTOR_TRQ_TGT_NM_MAX
    );
    assert_eq!(
        m.rear_motor_trq_tgt_nm,
        dbc::vehicle::vcu_motor_cmd::REAR_MOTOR_TRQ_TGT_NM_MIN
    );
    assert!(m.encode().is_ok());
    let nan = VcuMotorCmd {
        front_motor_trq_tgt_nm: f64::NAN,
        ..m
    }
    .saturating();
    assert!(nan.encode().is_err());
}

/// `lookup` finds every message of every network by its identifier, on its own network
/// only, and nothing at an identifier no message has or of the other kind.
#[test]
fn lookup_finds_each_message_by_its_identifier_and_nothing_else() {
    use dbc::{lookup, ExtendedId, Id, Network, StandardId};
    for &net in Network::ALL {
        for &m in net.info().messages {
            let found = lookup(net, m.can_id()).expect(m.name);
            assert!(core::ptr::eq(found, m), "{}", m.name);
            for &other in Network::ALL.iter().filter(|&&n| n != net) {
                assert!(
                    lookup(other, m.can_id()).is_none_or(|o| o.network == other),
                    "{} found on {other:?}",
                    m.name
                );
            }
            // The same number as the other kind of identifier is another frame.
            let twin = if m.extended {
                StandardId::new((m.id & 0x7FF) as u16).map(Id::Standard)
            } else {
                ExtendedId::new(m.id).map(Id::Extended)
            };
            if let Some(t) = twin {
                assert!(
                    lookup(net, t).is_none_or(|o| !core::ptr::eq(o, m)),
                    "{} by its number as the other kind",
                    m.name
                );
            }
        }
        for raw in 0..0x800u16 {
            let id = Id::Standard(StandardId::new(raw).expect("11 bits"));
            let by_scan = net.info().messages.iter().find(|m| m.can_id() == id);
            assert_eq!(
                lookup(net, id).map(|m| m.name),
                by_scan.map(|m| m.name),
                "{raw:#x}"
            );
        }
    }
}
