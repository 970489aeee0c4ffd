//! The `uplift-server` binary starts and describes itself. (Having an integration test here also
//! makes `cargo test --workspace` build the binary that the workspace tests in `tests/` drive.)

use std::process::Command;

#[test]
fn server_describes_its_flags() {
    let out = Command::new(env!("CARGO_BIN_EXE_uplift-server"))
        .arg("--help")
        .output()
        .expect("run server");
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for flag in ["--listen", "--model", "--models-dir", "--max-body-bytes"] {
        assert!(help.contains(flag), "`uplift-server --help` lacks {flag}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_uplift-server"))
        .arg("--no-such-flag")
        .output()
        .expect("run server");
    assert_eq!(out.status.code(), Some(2));
}
