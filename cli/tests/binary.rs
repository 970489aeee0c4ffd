//! The `uplift` binary starts and describes itself. (Having an integration test here also makes
//! `cargo test --workspace` build the binary that the workspace tests in `tests/` drive.)

use std::process::Command;

#[test]
fn uplift_lists_its_subcommands() {
    let out = Command::new(env!("CARGO_BIN_EXE_uplift"))
        .arg("--help")
        .output()
        .expect("run uplift");
    assert!(out.status.success());
    let help = String::from_utf8_lossy(&out.stdout);
    for sub in ["fit", "query", "eval", "inspect", "texture"] {
        assert!(help.contains(sub), "`uplift --help` lacks {sub}: {help}");
    }
    let out = Command::new(env!("CARGO_BIN_EXE_uplift"))
        .arg("no-such-command")
        .output()
        .expect("run uplift");
    assert_eq!(out.status.code(), Some(2));
}
