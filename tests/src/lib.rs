//! Helpers shared by the integration tests: where the built binaries are, scratch directories.

use std::path::PathBuf;

/// Path of a binary built by `cargo test --workspace` (next to the test executable's `deps/`).
pub fn binary(name: &str) -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    let dir = exe
        .parent()
        .and_then(|d| d.parent())
        .expect("target profile directory");
    let path = dir.join(name);
    assert!(
        path.exists(),
        "{} not built; run the tests with `cargo test --workspace`",
        path.display()
    );
    path
}

/// A fresh scratch directory under the target directory, removed when dropped.
pub struct Scratch(pub PathBuf);

impl Scratch {
    /// Creates `target/scratch/<name>-<pid>-<n>`.
    pub fn new(name: &str) -> Scratch {
        use std::sync::atomic::{AtomicUsize, Ordering};
        static N: AtomicUsize = AtomicUsize::new(0);
        let exe = std::env::current_exe().expect("test executable path");
        let base = exe
            .parent()
            .and_then(|d| d.parent())
            .expect("target dir")
            .join("scratch");
        let dir = base.join(format!(
            "{name}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).expect("create scratch dir");
        Scratch(dir)
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

/// Runs `uplift` with `args` (no standard input) and collects its output.
pub fn uplift(args: &[&str]) -> std::process::Output {
    std::process::Command::new(binary("uplift"))
        .args(args)
        .output()
        .expect("run uplift")
}

/// Runs `uplift` with `args`, feeding `input` on standard input from a second thread.
pub fn uplift_with_input(args: &[&str], input: &str) -> std::process::Output {
    use std::io::Write;
    use std::process::{Command, Stdio};
    let mut child = Command::new(binary("uplift"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn uplift");
    let mut stdin = child.stdin.take().expect("stdin");
    let text = input.to_string();
    let writer = std::thread::spawn(move || {
        let _ = stdin.write_all(text.as_bytes());
    });
    let out = child.wait_with_output().expect("wait");
    writer.join().expect("writer");
    out
}

/// Process output as text.
pub fn text(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// A small constrained model (depth 3, the 14 CIE test colours), fitted once per test binary.
pub fn tcs_model() -> &'static std::path::Path {
    static MODEL: std::sync::OnceLock<(Scratch, PathBuf)> = std::sync::OnceLock::new();
    let (_, path) = MODEL.get_or_init(|| {
        let dir = Scratch::new("tcs-model");
        let path = dir.0.join("tcs.uplift");
        let out = uplift(&[
            "fit",
            "--out",
            path.to_str().expect("utf-8 path"),
            "--depth",
            "3",
            "--atlas",
            "tcs",
            "--quiet",
        ]);
        assert!(out.status.success(), "fit failed: {}", text(&out.stderr));
        (dir, path)
    });
    path
}
