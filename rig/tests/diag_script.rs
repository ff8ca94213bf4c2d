//! `[[diag]]` in a scenario: scripted tester requests on the memory bus, their answers in
//! the summary; bad entries refused with the file, the line and the field.

use rig::scenario::{run_full, Scenario};

fn integrated_with(diag: &str) -> String {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let text = std::fs::read_to_string(root.join("scenarios/integrated.toml")).expect("read");
    format!("{text}\n{diag}")
}

#[test]
fn scripted_requests_are_answered_into_the_summary() {
    let text = integrated_with(
        r#"
[[diag]]
at_s = 1.0
ecu = "hcu"
request = "22 0201 0204"

[[diag]]
at_s = 0.5
ecu = "mcu"
request = "3E00"
functional = true

[[diag]]
at_s = 2.0
ecu = "vcu"
request = "22 F186"
"#,
    );
    let s = Scenario::parse(&text, "integrated+diag.toml").expect("parses");
    assert_eq!(s.diag.len(), 3);
    let out = run_full(&s).expect("runs");
    let d = &out.summary.diag;
    assert_eq!(d.len(), 3, "{d:#?}");
    // In time order, each answered within P2 (50 ms) of its request.
    assert_eq!(
        (d[0].ecu.as_str(), d[0].response.as_deref()),
        ("MCU", Some("7E 00"))
    );
    assert_eq!(
        (d[2].ecu.as_str(), d[2].response.as_deref()),
        ("VCU", Some("62 F1 86 01"))
    );
    let hcu = d[1].response.as_deref().expect("answered");
    // 0x62, the two DIDs: four wheel pressures (braking at 1 s: above 0) and the mode.
    assert!(hcu.starts_with("62 02 01"), "{hcu}");
    for x in d {
        let (at, ans) = (x.at_s, x.answered_s.expect("answered"));
        assert!(ans >= at && ans - at < 0.05, "{x:?}");
    }
    assert!((d[1].at_s - 1.0).abs() < 0.011, "{:?}", d[1]);
    // The JSON has them; a run without [[diag]] has no such key (golden summaries).
    let json = serde_json::to_string(&out.summary).expect("json");
    assert!(json.contains("\"diag\":["), "{json}");
}

#[test]
fn bad_entries_name_the_line_and_the_field() {
    for (entry, want) in [
        ("[[diag]]\nat_s = 1.0\necu = \"abs\"\nrequest = \"22F190\"\n", "diag[0].ecu"),
        ("[[diag]]\nat_s = 1.0\necu = \"vcu\"\nrequest = \"22F19\"\n", "diag[0].request"),
        ("[[diag]]\nat_s = -1.0\necu = \"vcu\"\nrequest = \"22F190\"\n", "diag[0].at_s"),
        (
            "[[diag]]\nat_s = 1.0\necu = \"vcu\"\nrequest = \"22F190F18CF195F1\"\nfunctional = true\n",
            "at most 7 bytes",
        ),
        ("[[diag]]\nat_s = 1.0\necu = \"vcu\"\nrequest = \"22F190\"\nwhen = 3\n", "when"),
    ] {
        let text = integrated_with(entry);
        let e = Scenario::parse(&text, "x.toml").expect_err(entry).to_string();
        assert!(e.contains("x.toml") && e.contains(want), "{entry}: {e}");
    }
}
