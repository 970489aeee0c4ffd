//! The harness of the whole-flow tests:
//!
//! - this module: where the built binaries are ([`binary`]), scratch directories ([`Scratch`]),
//!   running `uplift` ([`uplift`], [`uplift_with_input`]), the test models ([`tcs_model`], fitted
//!   by the CLI; [`tiny_model`], fitted by the library), colours for batches ([`spread_colours`]);
//! - [`server`]: `uplift-server` as a child process ([`server::Server`]);
//! - [`http`]: a minimal HTTP/1.1 client ([`http::request`], [`http::Resp`]);
//! - [`pg`]: a fresh PostgreSQL database per test ([`pg::TestDb`], from `DATABASE_URL`);
//! - [`images`]: tiny textures in every input format and byte mutations of them (fuzzing);
//! - [`fuzz`]: the one proptest runner of the fuzz targets.

pub mod fuzz;
pub mod http;
pub mod images;
pub mod pg;
pub mod server;

use std::path::PathBuf;
use std::sync::OnceLock;
use uplift_model::{FitConfig, Model};
use uplift_spectral::colour::Encoding;
use uplift_spectral::spectrum::N_SAMPLES;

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
    static MODEL: OnceLock<(Scratch, PathBuf)> = OnceLock::new();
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

/// The small model the server tests serve (id `tiny`): base depth 3 with TCS01–TCS04 as
/// constraints, fitted once per test binary through the library.
pub struct TinyModel {
    _dir: Scratch,
    /// Its file, `…/tiny.uplift`.
    pub path: PathBuf,
    /// The model as loaded back from the file (what the server serves).
    pub model: Model,
}

/// The [`TinyModel`], fitted on first use.
pub fn tiny_model() -> &'static TinyModel {
    static F: OnceLock<TinyModel> = OnceLock::new();
    F.get_or_init(|| {
        let dir = Scratch::new("tiny-model");
        let (all, _) = uplift_formats::builtin("tcs").expect("built-in tcs");
        let constraints: Vec<_> = all.into_iter().take(4).collect();
        let config = FitConfig {
            base_depth: 3,
            ..Default::default()
        };
        let model = Model::fit(&config, &constraints, &|_, _, _| {}).expect("fit");
        let path = dir.0.join("tiny.uplift");
        model.save(&path).expect("save");
        let model = Model::load(&path).expect("reload");
        TinyModel {
            _dir: dir,
            path,
            model,
        }
    })
}

impl TinyModel {
    /// The library's answer for `rgb` (sRGB- or linear-encoded; `None`: linear), and the name
    /// of the constraint it fell in, for comparison with the service's.
    pub fn expected(
        &self,
        rgb: [f64; 3],
        encoding: Option<Encoding>,
    ) -> ([f32; N_SAMPLES], Option<String>) {
        let lin = match encoding {
            Some(e) => rgb.map(|v| e.to_linear(v)),
            None => rgb,
        };
        let mut out = [0f32; N_SAMPLES];
        let hit = self.model.uplift(lin, &mut out);
        (out, self.name(hit.constraint))
    }

    /// As [`TinyModel::expected`] for an 8-bit sRGB texel.
    pub fn expected_srgb8(&self, q: [u8; 3]) -> ([f32; N_SAMPLES], Option<String>) {
        let mut out = [0f32; N_SAMPLES];
        let hit = self.model.uplift_srgb8(q, &mut out);
        (out, self.name(hit.constraint))
    }

    fn name(&self, k: Option<u32>) -> Option<String> {
        k.and_then(|k| self.model.constraint_name(k))
            .map(String::from)
    }
}

/// `n` colours spread over the cube: channel `k` of colour `i` is `(i % periods[k]) /
/// (periods[k] - 1)`, so co-prime periods give many distinct colours.
pub fn spread_colours(n: usize, periods: [usize; 3]) -> Vec<[f64; 3]> {
    (0..n)
        .map(|i| periods.map(|p| (i % p) as f64 / (p - 1) as f64))
        .collect()
}

/// A `w`×`h` 8-bit RGB PNG: a gradient (`seed` 0) or pseudo-random noise.
pub fn test_png(w: u32, h: u32, seed: u64) -> Vec<u8> {
    let mut state = 0x2545_f491_4f6c_dd1du64 ^ seed;
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        if seed == 0 {
            image::Rgb([(x * 255 / w.max(1)) as u8, (y * 255 / h.max(1)) as u8, 128])
        } else {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let v = state.to_le_bytes();
            image::Rgb([v[0], v[1], v[2]])
        }
    });
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .expect("encode png");
    out.into_inner()
}
