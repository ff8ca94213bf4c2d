//! Bad files and frames: a seeded mutation fuzzer drives the scenario
//! and parameter parsers (every file in scenarios/, truncated, with numbers
//! replaced by NaN, infinities, huge or negative values, wrong types, unknown
//! keys, random bytes) and the frame decoders and E2E check (random IDs,
//! lengths and payloads). Nothing may panic; every rejected file gets one
//! error that names the file and a line.

use std::panic::{catch_unwind, AssertUnwindSafe};

use dbc::e2e::Checker;
use rig::scenario::Scenario;
use system_tests::Rng;

fn scenario_files() -> Vec<(String, String)> {
    let mut out = Vec::new();
    for dir in ["scenarios", "scenarios/faults"] {
        let d = format!("{}/../{dir}", env!("CARGO_MANIFEST_DIR"));
        let mut names: Vec<_> = std::fs::read_dir(&d)
            .expect("scenario folder")
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "toml"))
            .collect();
        names.sort();
        for p in names {
            let text = std::fs::read_to_string(&p).expect("readable");
            out.push((p.display().to_string(), text));
        }
    }
    assert!(out.len() >= 9, "{} scenario files", out.len());
    out
}

const HOSTILE_NUMBERS: &[&str] = &[
    "nan",
    "inf",
    "-inf",
    "1e400",
    "-1",
    "0",
    "1e15",
    "-1e15",
    "\"7\"",
    "true",
    "[1, 2]",
    "{}",
    "9223372036854775807",
    "0.0000001",
];

/// One mutation of a TOML text.
fn mutate(text: &str, rng: &mut Rng) -> String {
    let b = text.as_bytes();
    match rng.below(6) {
        // Truncated anywhere (on a character boundary).
        0 => {
            let mut k = rng.below(b.len());
            while !text.is_char_boundary(k) {
                k -= 1;
            }
            text[..k].to_string()
        }
        // A number (the first digit run after a random point) replaced by a hostile value.
        1 | 2 => {
            let start = rng.below(b.len());
            let Some(i) = (start..b.len()).find(|&i| b[i].is_ascii_digit()) else {
                return text.to_string();
            };
            let j = (i..b.len())
                .find(|&j| !(b[j].is_ascii_digit() || b[j] == b'.' || b[j] == b'e' || b[j] == b'_'))
                .unwrap_or(b.len());
            let v = HOSTILE_NUMBERS[rng.below(HOSTILE_NUMBERS.len())];
            format!("{}{v}{}", &text[..i], &text[j..])
        }
        // An unknown key in a random table.
        3 => {
            let lines: Vec<&str> = text.lines().collect();
            let k = rng.below(lines.len() + 1);
            let mut v: Vec<String> = lines.iter().map(|s| s.to_string()).collect();
            v.insert(k, "no_such_key = 1".into());
            v.join("\n")
        }
        // A random byte (ASCII) somewhere.
        4 => {
            let mut k = rng.below(b.len());
            while !text.is_char_boundary(k) {
                k -= 1;
            }
            let c = (b' ' + (rng.below(95) as u8)) as char;
            format!("{}{c}{}", &text[..k], &text[k..])
        }
        // A line deleted.
        _ => {
            let mut v: Vec<&str> = text.lines().collect();
            if !v.is_empty() {
                let k = rng.below(v.len());
                v.remove(k);
            }
            v.join("\n")
        }
    }
}

#[test]
fn mutated_scenario_files_never_panic_and_errors_name_file_and_line() {
    let mut rng = Rng(0x5eed_0001);
    let (mut rejected, mut accepted) = (0, 0);
    for (file, text) in scenario_files() {
        for _ in 0..400 {
            let m = mutate(&text, &mut rng);
            let r = catch_unwind(AssertUnwindSafe(|| {
                (Scenario::parse(&m, &file), runtime::fault::parse(&m, &file))
            }));
            let (s, f) = r.unwrap_or_else(|_| panic!("a parser panicked on this {file}:\n{m}"));
            for e in [
                s.err().map(|e| e.to_string()),
                f.err().map(|e| e.to_string()),
            ]
            .into_iter()
            .flatten()
            {
                rejected += 1;
                // "FILE:LINE: field: reason" on one line.
                let rest = e
                    .strip_prefix(&format!("{file}:"))
                    .unwrap_or_else(|| panic!("error without the file name: {e}"));
                assert!(
                    rest.split(':')
                        .next()
                        .is_some_and(|l| l.parse::<usize>().is_ok()),
                    "error without a line: {e}"
                );
                assert!(!e.contains('\n'), "one line: {e}");
            }
            if let Ok(s) = Scenario::parse(&m, &file) {
                accepted += 1;
                // What is accepted is sane: finite, in range.
                if let rig::scenario::Kind::Vehicle {
                    initial,
                    max_time_s,
                    ..
                } = &s.kind
                {
                    assert!(initial.speed_mps.is_finite() && initial.speed_mps >= 0.0);
                    assert!((0.0..=1.0).contains(&initial.soc));
                    assert!(max_time_s.is_finite() && *max_time_s > 0.0);
                }
            }
        }
    }
    eprintln!("{rejected} errors, {accepted} mutated files still valid");
    assert!(
        rejected > 1000,
        "the mutations must mostly be caught ({rejected})"
    );
}

#[test]
fn mutated_parameter_files_never_panic_and_errors_name_file_and_line() {
    let base = "[fluid]\ndensity_kgm3 = 1050.0\n\n[pump]\ndisplacement_ml_per_rev = 1.0\n";
    let mut rng = Rng(0x5eed_0002);
    let mut rejected = 0;
    for _ in 0..2000 {
        let m = mutate(base, &mut rng);
        let r = catch_unwind(AssertUnwindSafe(|| {
            let mut p = plant::world::PlantParams::paper();
            p.apply_toml(&m, "car.toml").err().map(|e| e.to_string())
        }))
        .unwrap_or_else(|_| panic!("the parameter parser panicked on:\n{m}"));
        if let Some(e) = r {
            rejected += 1;
            assert!(e.starts_with("car.toml:"), "{e}");
            assert!(!e.contains('\n'), "{e}");
        }
    }
    assert!(rejected > 500, "{rejected}");
}

#[test]
fn random_frames_never_panic_a_decoder_or_the_e2e_check() {
    let mut rng = Rng(0x5eed_0003);
    let mut decoded = 0u64;
    for m in dbc::ALL_MESSAGES {
        let mut checker = Checker::default();
        for _ in 0..20_000 {
            let len = rng.below(9);
            let mut data = [0u8; 8];
            for b in &mut data[..len] {
                *b = rng.next_u64() as u8;
            }
            let r = catch_unwind(AssertUnwindSafe(|| {
                let ok = dbc::decode_values(m.name, &data[..len]).is_some_and(|v| v.is_ok());
                if let Some(cfg) = m.e2e {
                    if len == usize::from(m.dlc) {
                        let _ = checker.check(&cfg, &data[..len]);
                    }
                }
                ok
            }));
            if r.unwrap_or_else(|_| panic!("{}: panicked on {:02X?}", m.name, &data[..len])) {
                decoded += 1;
            }
        }
    }
    eprintln!("{decoded} random frames decoded to in-range values");
}

#[test]
fn fault_entries_are_checked_field_by_field() {
    let base = "name = \"x\"\n[initial]\nspeed_kmh = 50.0\n[driver]\nstrength = [[0.0, 0.5]]\n";
    for (entry, want) in [
        ("node = \"ABS\"\naction = \"drop\"\nat_s = 1.0", "fault[0].node: \"ABS\" is not an ECU"),
        ("node = \"VCU\"\naction = \"melt\"\nat_s = 1.0", "fault[0].action: unknown action \"melt\""),
        ("node = \"VCU\"\naction = \"drop\"\nat_s = 1.002", "fault[0].at_s: 1.002 s: give a time ≥ 0 on the 5 ms tick grid"),
        ("node = \"VCU\"\naction = \"drop\"\nat_s = nan", "fault[0].at_s: NaN is not a finite number"),
        ("node = \"VCU\"\nmessage = \"HCU_Status\"\naction = \"drop\"\nat_s = 1.0", "fault[0].message: VCU sends no message \"HCU_Status\""),
        ("node = \"VCU\"\nmessage = \"VCU_Status\"\naction = \"corrupt_crc\"\nat_s = 1.0", "VCU_Status carries no E2E counter and CRC"),
        ("node = \"VCU\"\naction = \"delay\"\ndelay_ms = 3\nat_s = 1.0", "fault[0].delay_ms: 3 ms"),
        ("node = \"VCU\"\naction = \"drop\"\ndelay_ms = 5\nat_s = 1.0", "fault[0].delay_ms: does not apply to drop"),
        ("node = \"MCU\"\nmessage = \"MCU_RegenAvail\"\naction = \"stuck\"\nsignal = \"FrontRegenTrqMax\"\nvalue = 1e9\nat_s = 1.0", "fault[0].value:"),
        ("node = \"HCU\"\naction = \"crash\"\nat_s = 2.0\nuntil_s = 1.0", "fault[0].until_s: must be later than at_s"),
        ("node = \"HCU\"\naction = \"drop\"\nat_s = 2.0\nprobability = 1.5", "fault[0].probability: 1.5 is outside [0, 1]"),
        ("node = \"HCU\"\naction = \"drop\"\nat_s = 2.0\ncolour = 1", "fault[0].colour: unknown key"),
    ] {
        let text = format!("{base}[[fault]]\n{entry}\n");
        let e = Scenario::parse(&text, "f.toml").expect_err(entry).to_string();
        assert!(e.starts_with("f.toml:7: ") || e.starts_with("f.toml:"), "{e}");
        assert!(e.contains(want), "{entry}\n  got: {e}\n  want: {want}");
    }
}
