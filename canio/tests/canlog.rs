//! canlog's command line: bad usage exits 2, an interface it cannot open exits 1 with one
//! line naming it (the recording itself is tested against candump over vcan:
//! tests/py/test_vcan.py, tests/vcan/canlog.sh).

use std::process::Command;

fn canlog(args: &[&str]) -> (Option<i32>, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_canlog"))
        .args(args)
        .output()
        .expect("runs");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn bad_usage_exits_2() {
    let (code, err) = canlog(&["--linger", "5000"]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--linger"), "{err}");
    let many: Vec<String> = (0..17).map(|i| format!("vcan{i}")).collect();
    let many: Vec<&str> = many.iter().map(String::as_str).collect();
    let (code, err) = canlog(&many);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("at most 16 interfaces"), "{err}");
}

#[test]
fn an_interface_that_cannot_be_opened_is_one_line_and_exit_1() {
    let (code, err) = canlog(&["ehbnosuch0"]);
    assert_eq!(code, Some(1), "{err}");
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.starts_with("canlog: ") && err.contains("ehbnosuch0"),
        "{err}"
    );
}
