//! The generated codec against cantools, byte for byte.
//!
//! `dbc/tests/golden.json` is written by `scripts/golden.py` with cantools from
//! the same DBC files (CI re-runs it with `--check`, so the file cannot drift
//! from the DBCs or from cantools).

use std::collections::BTreeSet;

use dbc::{decode_values, encode_values, E2eRole, ALL_MESSAGES};
use serde_json::Value;

fn vectors() -> Vec<Value> {
    let text = include_str!("golden.json");
    let v: Value = serde_json::from_str(text).expect("golden.json is JSON");
    v["vectors"].as_array().expect("vectors array").clone()
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02X}")).collect()
}

fn unhex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).expect("hex"))
        .collect()
}

#[test]
fn every_message_has_vectors() {
    let have: BTreeSet<String> = vectors()
        .iter()
        .map(|v| v["message"].as_str().unwrap_or_default().to_string())
        .collect();
    for m in ALL_MESSAGES {
        assert!(
            have.contains(m.name),
            "no golden vectors for {}: run scripts/golden.py",
            m.name
        );
    }
    assert_eq!(
        have.len(),
        ALL_MESSAGES.len(),
        "golden.json names messages the DBCs do not have"
    );
}

#[test]
fn encode_matches_cantools_bytes() {
    let mut n = 0;
    for v in vectors() {
        let name = v["message"].as_str().expect("name");
        let info = ALL_MESSAGES
            .iter()
            .find(|m| m.name == name)
            .expect("known message");
        let values = v["values"].as_object().expect("values");
        let mut get = |sig: &'static str| values[sig].as_f64().expect("number");
        let payload = encode_values(name, &mut get)
            .expect("known message")
            .unwrap_or_else(|e| panic!("{name}: {e} for {values:?}"));
        // The E2E fields are raw numbers in the vector; write them where the DBC says.
        let mut bytes = [0u8; 8];
        bytes[..payload.as_bytes().len()].copy_from_slice(payload.as_bytes());
        for s in info.signals.iter().filter(|s| s.e2e_role.is_some()) {
            let raw = values[s.name].as_f64().expect("number").round_ties_even() as i64;
            s.insert_raw(&mut bytes, raw);
        }
        let got = hex(&bytes[..usize::from(info.dlc)]);
        assert_eq!(got, v["data"].as_str().expect("data"), "{name} {values:?}");
        n += 1;
    }
    assert!(n > 300, "only {n} vectors");
}

#[test]
fn decode_matches_cantools_values() {
    for v in vectors() {
        let name = v["message"].as_str().expect("name");
        let info = ALL_MESSAGES
            .iter()
            .find(|m| m.name == name)
            .expect("known message");
        let data = unhex(v["data"].as_str().expect("data"));
        let decoded = decode_values(name, &data).expect("known").expect("decodes");
        let want = v["decoded"].as_object().expect("decoded");
        let given = v["values"].as_object().expect("values");
        for (sig, phys) in decoded {
            let s = info.signal(sig).expect("signal");
            // cantools and we both compute raw * factor + offset in f64: equal to the bit.
            assert_eq!(
                phys,
                want[sig].as_f64().expect("number"),
                "{name}.{sig} {}",
                v["data"]
            );
            // And within half an LSB of the value that was encoded.
            let asked = given[sig].as_f64().expect("number");
            assert!(
                (phys - asked).abs() <= s.factor.abs() * 0.5 * (1.0 + 1e-9),
                "{name}.{sig}: {phys} vs {asked}"
            );
        }
        for s in info.signals.iter().filter(|s| s.e2e_role.is_some()) {
            let raw = s.extract_raw(&data) as f64;
            assert_eq!(
                raw,
                want[s.name].as_f64().expect("number"),
                "{name}.{}",
                s.name
            );
            let role = s.e2e_role.expect("role");
            assert!(matches!(role, E2eRole::Crc | E2eRole::Counter));
        }
    }
}

#[test]
fn generic_metadata_agrees_with_typed_codec() {
    for v in vectors() {
        let name = v["message"].as_str().expect("name");
        let info = ALL_MESSAGES
            .iter()
            .find(|m| m.name == name)
            .expect("known message");
        let data = unhex(v["data"].as_str().expect("data"));
        let want = v["decoded"].as_object().expect("decoded");
        for s in info.signals {
            let phys = s.to_physical(s.extract_raw(&data));
            assert_eq!(
                phys,
                want[s.name].as_f64().expect("number"),
                "{name}.{}",
                s.name
            );
        }
    }
}
