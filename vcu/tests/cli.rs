//! The ECU binaries' bad command lines and fault files: one clear error, exit 2,
//! before any CAN interface is opened (so this runs without vcan).

use std::process::Command;

fn vcu() -> Command {
    Command::new(env!("CARGO_BIN_EXE_vcu"))
}

#[test]
fn a_bad_fault_file_is_one_error_naming_file_and_line() {
    let dir = std::env::temp_dir().join(format!("ehb-vcu-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let f = dir.join("bad.toml");
    std::fs::write(
        &f,
        "name = \"x\"\n\n[[fault]]\nnode = \"VCU\"\naction = \"drop\"\nat_s = -1\n",
    )
    .expect("write");
    let out = vcu().arg("--faults").arg(&f).output().expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    let line = err
        .lines()
        .find(|l| l.starts_with("error:"))
        .expect("an error line");
    assert!(
        line.contains(&format!("{}:6: fault[0].at_s", f.display())),
        "{line}"
    );
    let out = vcu()
        .arg("--faults")
        .arg(dir.join("missing.toml"))
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read the fault file"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_bad_clock_is_a_usage_error() {
    let out = vcu().args(["--clock", "sundial"]).output().expect("runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr)
        .contains("\"sundial\" is not a clock: realtime or lockstep"));
}

#[test]
fn a_bad_parameter_table_is_one_error_naming_file_line_and_field() {
    let dir = std::env::temp_dir().join(format!("ehb-vcu-params-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let f = dir.join("car.toml");
    // The plant's sections are the plant's: the VCU reads [params.vcu] (and the car's mass).
    std::fs::write(
        &f,
        "name = \"x\"\n\n[params.body]\nmass_kg = 2400\n\n[params.vcu]\nz_e = 3\n",
    )
    .expect("write");
    let out = vcu().arg("--params").arg(&f).output().expect("runs");
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains(&format!(
            "error: {}:7: params.vcu.z_e: 3 1 is outside (0, 2] 1",
            f.display()
        )),
        "{err}"
    );
    let out = vcu()
        .arg("--params")
        .arg(dir.join("missing.toml"))
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("cannot read the parameter file"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_fault_file_that_would_apply_nothing_is_refused() {
    let dir = std::env::temp_dir().join(format!("ehb-vcu-nofaults-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("tmp");
    let cases = [
        (
            "name = \"x\"\n",
            "has no [[fault]] entries: nothing to apply",
        ),
        (
            "name = \"x\"\n\n[[faults]]\nnode = \"VCU\"\naction = \"drop\"\nat_s = 1\n",
            ":3: faults: unknown table: the faults are [[fault]] entries",
        ),
        (
            "[run]\nmax_time_s = 5\n\n[[fault]]\nnode = \"VCU\"\naction = \"drop\"\nat_s = 6\n",
            ":7: fault[0].at_s: 6 s is not before the run's end (run.max_time_s 5 s)",
        ),
    ];
    for (k, (text, want)) in cases.iter().enumerate() {
        let f = dir.join(format!("f{k}.toml"));
        std::fs::write(&f, text).expect("write");
        let out = vcu().arg("--faults").arg(&f).output().expect("runs");
        assert_eq!(out.status.code(), Some(2), "{text}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains(want), "{text:?}\n{err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
