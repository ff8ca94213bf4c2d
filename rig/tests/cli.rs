//! The `plant` binary: `plant run` writes every file, bad input is refused clearly.

mod common;

use std::process::Command;

fn plant() -> Command {
    Command::new(env!("CARGO_BIN_EXE_plant"))
}

fn scenario(name: &str) -> String {
    format!("{}/../scenarios/{name}.toml", env!("CARGO_MANIFEST_DIR"))
}

fn tmp(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ehb-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// `/dev/zero` as a scenario, parameter or sweep file: one line and exit 2 once the size
/// cap is read, not a run out of memory.
#[test]
fn an_endless_file_is_refused_at_its_size_cap() {
    if !std::path::Path::new("/dev/zero").exists() {
        return;
    }
    for args in [
        &["run", "/dev/zero"][..],
        &["sweep", "/dev/zero"],
        &["--params", "/dev/zero"],
    ] {
        let r = plant().args(args).output().expect("runs");
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains("larger than 1048576 bytes"), "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
    }
}

#[test]
fn run_writes_every_file() {
    let out = tmp("run");
    let r = plant()
        .args(["-q", "run", &scenario("constant-strength"), "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(stdout.contains("braking_distance_m") && stdout.contains("paper"));
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("summary.json")).expect("summary.json"),
    )
    .expect("JSON");
    assert_eq!(summary["scenario"], "constant-strength");
    assert!(std::fs::read_to_string(out.join("summary.md"))
        .expect("summary.md")
        .contains("| braking_distance_m |"));
    let csv = std::fs::read_to_string(out.join("timeseries.csv")).expect("timeseries.csv");
    let last = csv.lines().last().expect("rows");
    let header: Vec<&str> = csv.lines().next().expect("header").split(',').collect();
    let k = header
        .iter()
        .position(|h| *h == "distance_m")
        .expect("distance column");
    let d: f64 = last
        .split(',')
        .nth(k)
        .expect("cell")
        .parse()
        .expect("number");
    assert!((d - summary["braking_distance_m"].as_f64().expect("number")).abs() < 1e-5);
    for stem in common::CAR_FIGURES {
        let png = std::fs::read(out.join(format!("{stem}.png"))).expect("png");
        assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n", "{stem}.png");
        let (w, h) = (
            u32::from_be_bytes([png[16], png[17], png[18], png[19]]),
            u32::from_be_bytes([png[20], png[21], png[22], png[23]]),
        );
        // Four-panel figures are taller.
        assert_eq!(w, rig::report::SIZE.0, "{stem}");
        assert!(
            [rig::report::SIZE.1, rig::report::TALL].contains(&h),
            "{stem}: {h}"
        );
        let svg = std::fs::read_to_string(out.join(format!("{stem}.svg"))).expect("svg");
        assert!(
            svg.contains(&format!(r#"width="{w}" height="{h}""#)),
            "{stem}.svg"
        );
        assert!(svg.trim_end().ends_with("</svg>"));
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn bad_input_is_one_clear_error_and_exit_2() {
    let dir = tmp("bad");
    std::fs::create_dir_all(&dir).expect("dir");
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "name = \"x\"\n[initial]\nspeed_kmh = 60\n[road]\nmu = 3\n",
    )
    .expect("write");
    for (args, want) in [
        (
            vec!["run".to_string(), bad.display().to_string()],
            "bad.toml:5: road.mu",
        ),
        (
            vec![
                "run".to_string(),
                dir.join("missing.toml").display().to_string(),
            ],
            "cannot read the scenario",
        ),
        (
            vec![
                "--mu".to_string(),
                "0.3".to_string(),
                "run".to_string(),
                scenario("abs"),
            ],
            "does not apply to `plant run`",
        ),
        (
            vec!["--mu".to_string(), "5".to_string()],
            "μ must lie in (0, 2]",
        ),
        (
            vec!["--brake".to_string(), "1:0,0.5:1".to_string()],
            "times must increase",
        ),
    ] {
        let r = plant().args(&args).output().expect("runs");
        let err = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn help_and_version() {
    let r = plant().arg("--help").output().expect("runs");
    assert!(r.status.success());
    let s = String::from_utf8_lossy(&r.stdout);
    assert!(s.contains("Examples:") && s.contains("Exit codes"));
    let r = plant().arg("--version").output().expect("runs");
    assert!(r.status.success() && String::from_utf8_lossy(&r.stdout).starts_with("plant "));
}

#[test]
fn sweep_writes_its_table_and_heatmaps() {
    let dir = tmp("sweep");
    std::fs::create_dir_all(&dir).expect("dir");
    let file = dir.join("s.toml");
    std::fs::write(&file, format!("name = \"s\"\nbase = \"{}\"\n[grid]\n\"road.mu\" = [0.4, 0.8]\n\"initial.soc\" = [0.6, 0.7]\n", scenario("constant-strength"))).expect("write");
    let out = dir.join("out");
    let r = plant()
        .args(["-q", "sweep"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .args(["--jobs", "2"])
        .output()
        .expect("runs");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(String::from_utf8_lossy(&r.stdout).contains("4 runs on 2 threads"));
    assert_eq!(
        std::fs::read_to_string(out.join("sweep.csv"))
            .expect("csv")
            .lines()
            .count(),
        5
    );
    for m in ["recovery_rate", "braking_distance_m", "peak_slip"] {
        assert_eq!(
            &std::fs::read(out.join(format!("{m}.png"))).expect("png")[..8],
            b"\x89PNG\r\n\x1a\n"
        );
        assert!(std::fs::read_to_string(out.join(format!("{m}.svg")))
            .expect("svg")
            .contains("<svg"));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_car_that_did_not_stop_has_no_braking_distance() {
    let dir = tmp("notstopped");
    std::fs::create_dir_all(&dir).expect("dir");
    let text = std::fs::read_to_string(scenario("integrated"))
        .expect("scenario")
        .replace("max_time_s = 30.0", "max_time_s = 1.0");
    assert!(
        text.contains("max_time_s = 1.0"),
        "the scenario's max_time_s line moved"
    );
    let file = dir.join("short.toml");
    std::fs::write(&file, text).expect("write");
    let out = dir.join("out");
    let r = plant()
        .args(["-q", "run"])
        .arg(&file)
        .arg("--out")
        .arg(&out)
        .output()
        .expect("runs");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let table = String::from_utf8_lossy(&r.stdout);
    assert!(
        table.contains("did not stop within 1.0 s: still"),
        "{table}"
    );
    assert!(!table.contains("braking_distance_m"), "{table}");
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).expect("json"))
            .expect("parses");
    assert_eq!(json["stopped"], false);
    assert!(
        json["braking_distance_m"].is_null() && json["stop_time_s"].is_null(),
        "{json}"
    );
    assert!(
        json["end_speed_kmh"].as_f64().is_some_and(|v| v > 50.0),
        "{json}"
    );
    let md = std::fs::read_to_string(out.join("summary.md")).expect("md");
    assert!(md.contains("\ndid not stop within 1.0 s"), "{md}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_output_folder_and_negative_numbers_are_refused_before_anything_runs() {
    let t0 = std::time::Instant::now();
    let r = plant()
        .args(["-q", "run"])
        .arg(scenario("variable-strength"))
        .args(["--out", "/proc/no-such-place"])
        .output()
        .expect("runs");
    assert_eq!(r.status.code(), Some(2));
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(
        err.contains("error: cannot write to the output folder /proc/no-such-place"),
        "{err}"
    );
    assert!(r.stdout.is_empty(), "no run, no results table");
    assert!(t0.elapsed().as_secs_f64() < 30.0);
    // A folder that does not exist yet is not left behind by the check.
    let dir = tmp("checked");
    let r = plant()
        .args(["-q", "run", "/no/such/scenario.toml", "--out"])
        .arg(&dir)
        .output()
        .expect("runs");
    assert_eq!(r.status.code(), Some(2));
    assert!(!dir.exists());
    for (flag, value, says) in [
        ("--speed-kmh", "-50", "the speed must lie in 0..250 km/h"),
        ("--mu", "-1", "μ must lie in (0, 2]"),
    ] {
        let r = plant().args([flag, value]).output().expect("runs");
        assert_eq!(r.status.code(), Some(2), "{flag} {value}");
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(err.contains(says), "{flag} {value}: {err}");
    }
}

#[test]
fn batch_runs_are_quiet_unless_asked() {
    let dir = tmp("quiet");
    let r = plant()
        .arg("run")
        .arg(scenario("constant-strength"))
        .arg("--out")
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(r.status.success());
    let err = String::from_utf8_lossy(&r.stderr);
    assert!(!err.contains(" INFO "), "no INFO lines by default:\n{err}");
    assert!(
        String::from_utf8_lossy(&r.stdout).contains("braking_distance_m"),
        "the results"
    );
    let r = plant()
        .args(["-v", "run"])
        .arg(scenario("constant-strength"))
        .arg("--out")
        .arg(&dir)
        .output()
        .expect("runs");
    assert!(
        String::from_utf8_lossy(&r.stderr).contains(" INFO "),
        "-v shows them"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

/// The streamed bus log is the frames the run carried, in the same bytes as the
/// library's in-memory recorder; split per network it is the same lines, each on its
/// interface's file.
#[test]
fn the_bus_log_streams_whole_and_splits_per_network() {
    let path = scenario("integrated");
    let text = std::fs::read_to_string(&path).expect("scenario");
    let s = rig::scenario::Scenario::parse(&text, &path).expect("parses");
    let mem = runtime::candump::MemoryLog::new();
    rig::scenario::run_logged(&s, Box::new(mem.clone())).expect("runs");
    let want = mem.text();
    assert!(want.lines().count() > 10_000);

    let one = tmp("log-one");
    let r = plant()
        .args(["run", &path, "--no-figures", "--out"])
        .arg(&one)
        .output()
        .expect("runs");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert_eq!(
        std::fs::read_to_string(one.join("bus.log")).expect("bus.log"),
        want
    );
    // --no-figures: the summaries, the log and the time series, no figure.
    let names: Vec<String> = std::fs::read_dir(&one)
        .expect("dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        !names
            .iter()
            .any(|n| n.ends_with(".png") || n.ends_with(".svg")),
        "{names:?}"
    );
    assert!(names.contains(&"timeseries.csv".to_string()));

    let split = tmp("log-split");
    let r = plant()
        .args(["run", &path, "--no-figures", "--log-per-network", "--out"])
        .arg(&split)
        .output()
        .expect("runs");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    assert!(!split.join("bus.log").exists());
    for iface in ["vcan0", "vcan1"] {
        let got = std::fs::read_to_string(split.join(format!("bus-{iface}.log"))).expect("log");
        let mine: String = want
            .lines()
            .filter(|l| l.split_whitespace().nth(1) == Some(iface))
            .map(|l| format!("{l}\n"))
            .collect();
        assert!(!mine.is_empty());
        assert_eq!(got, mine, "{iface}");
    }
    let _ = std::fs::remove_dir_all(&one);
    let _ = std::fs::remove_dir_all(&split);
}

/// `plant --params` reads the scenario files' format: a plant section at the top level is
/// refused with where it belongs, a bad field with its line, before any interface opens;
/// `plant params` lists every section's fields.
#[test]
fn the_parameter_file_is_the_scenario_format_and_plant_params_lists_it() {
    let dir = tmp("params");
    std::fs::create_dir_all(&dir).expect("dir");
    for (text, want) in [
        (
            "[body]\nmass_kg = 1500\n",
            "p.toml:1: body: write it as [params.body]",
        ),
        (
            "[params.body]\nmass_kgg = 1500\n",
            "p.toml:2: params.body.mass_kgg: unknown parameter",
        ),
        ("[params.brakes]\n", ""),
    ] {
        let file = dir.join("p.toml");
        std::fs::write(&file, text).expect("write");
        let r = plant()
            .arg("--params")
            .arg(&file)
            .args(["--iface", "ehb-no-such-if0"])
            .output()
            .expect("runs");
        let err = String::from_utf8_lossy(&r.stderr);
        if want.is_empty() {
            // A good file: the plant gets as far as the missing interface.
            assert!(err.contains("ehb-no-such-if0"), "{err}");
        } else {
            assert_eq!(r.status.code(), Some(2), "{text}: {err}");
            assert!(err.contains(want), "{text}\n  got: {err}\n  want: {want}");
        }
    }
    let r = plant().arg("params").output().expect("runs");
    assert!(r.status.success());
    let out = String::from_utf8_lossy(&r.stdout);
    for field in [
        "body.mass_kg",
        "pump.speed_rpm",
        "hcu.slip_dump",
        "vcu.mass_kg",
        "mcu.fade_start_kmh",
    ] {
        assert!(out.lines().any(|l| l.starts_with(field)), "{field}: {out}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `plant run` holds none of the plant's samples (they go to a spill file as the run goes,
/// and every output is read back from it; its figures draw their curves from it, none
/// held whole): its summary, time series and figures are the bytes of the library's run
/// with every sample in memory, and it leaves nothing else in its folder.
#[test]
fn the_spilled_run_writes_what_the_run_in_memory_does() {
    let path = scenario("split-mu");
    let text = std::fs::read_to_string(&path).expect("scenario");
    let s = rig::scenario::Scenario::parse(&text, &path).expect("parses");
    let mem = rig::scenario::run_full(&s).expect("runs");
    assert!(mem.spill.is_none() && mem.trace.len() > 500);
    let rig::scenario::Kind::Vehicle { params, road, .. } = &s.kind else {
        panic!("a car scenario")
    };
    let out = tmp("spilled");
    let r = plant()
        .args(["-q", "run", &path, "--out"])
        .arg(&out)
        .output()
        .expect("runs");
    assert!(r.status.success(), "{}", String::from_utf8_lossy(&r.stderr));
    let read = |name: &str| std::fs::read(out.join(name)).expect(name);
    assert_eq!(
        read("summary.json"),
        rig::scenario::summary_json(&mem.summary)
            .expect("json")
            .into_bytes()
    );
    assert_eq!(
        read("timeseries.csv"),
        rig::scenario::timeseries_csv(&mem.trace, &mem.ecu, params).into_bytes()
    );
    let figs = rig::report::figures(&mem, params, road);
    assert_eq!(figs.len(), common::CAR_FIGURES.len());
    for (stem, fig) in figs {
        let held = fig.into_owned();
        assert_eq!(
            read(&format!("{stem}.svg")),
            rig::plot::render_svg(&held).into_bytes(),
            "{stem}.svg"
        );
        assert_eq!(
            read(&format!("{stem}.png")),
            rig::plot::render_png(&held).expect("png"),
            "{stem}.png"
        );
    }
    let hidden: Vec<String> = std::fs::read_dir(&out)
        .expect("dir")
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    assert!(hidden.is_empty(), "{hidden:?}");
    let _ = std::fs::remove_dir_all(&out);
}
