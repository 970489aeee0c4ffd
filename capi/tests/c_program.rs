//! The C library through C: compiles `tests/c/check.c` with the system `cc` against the built
//! `libuplift`, runs it on models written here, and compares every value it prints with the Rust
//! API's. Also checks that the committed header is the one cbindgen generates.

use std::path::{Path, PathBuf};
use std::process::Command;
use uplift_model::constraints::Constraint;
use uplift_model::model::{to_srgb8, FitConfig, Lookup, OutsidePolicy, RgbInput, Scene, Source};
use uplift_model::Model;
use uplift_spectral::spectrum::{wavelength, N_SAMPLES};

const HEADER: &str = include_str!("../include/uplift.h");
const GENERATED: &str = include_str!(concat!(env!("OUT_DIR"), "/uplift.h"));

#[test]
fn committed_header_is_the_generated_one() {
    assert!(
        HEADER == GENERATED,
        "capi/include/uplift.h is stale: copy {}/uplift.h over it",
        env!("OUT_DIR")
    );
}

fn chip(name: &str, f: impl Fn(f64) -> f64) -> Constraint {
    Constraint {
        name: name.into(),
        source: "test".into(),
        reflectance: std::array::from_fn(|i| f(wavelength(i))),
    }
}

fn bumpy(l: f64) -> f64 {
    0.35 + 0.25 * ((l - 380.0) / 37.0).sin() * ((l - 380.0) / 210.0).cos()
}

/// The directory of the built `libuplift.so` (cargo builds the cdylib into the test's `deps/`).
fn library_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("test executable path");
    exe.parent().expect("deps directory").to_path_buf()
}

/// Compiles the C program `source` (relative to this crate) against the library into `exe`.
fn cc(source: &str, exe: &Path) {
    let lib = library_dir();
    let manifest = Path::new(env!("CARGO_MANIFEST_DIR"));
    let status = Command::new("cc")
        .args(["-std=c99", "-Wall", "-Werror", "-I"])
        .arg(manifest.join("include"))
        .arg(manifest.join(source))
        .arg("-o")
        .arg(exe)
        .arg(format!("-L{}", lib.display()))
        .arg("-luplift")
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .arg("-lm")
        .status()
        .expect("the system cc runs");
    assert!(status.success(), "cc failed on {source}");
}

fn compile(dir: &Path) -> PathBuf {
    let out = dir.join("check");
    cc("tests/c/check.c", &out);
    out
}

#[test]
fn readme_example_compiles_links_and_reports_a_bad_path() {
    let dir = std::env::temp_dir().join(format!("uplift-capi-example-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let exe = dir.join("example");
    cc("examples/example.c", &exe);
    let run = Command::new(&exe)
        .arg(dir.join("no-such.uplift"))
        .output()
        .expect("runs");
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("no-such.uplift"));
    let _ = std::fs::remove_dir_all(&dir);
}

fn rust_values(l: &Lookup<'_>, lambdas: &[f32]) -> ([f32; N_SAMPLES], Vec<f32>) {
    let mut grid = [0f32; N_SAMPLES];
    l.eval_grid(&mut grid);
    let mut many = vec![0f32; lambdas.len()];
    l.eval_many(lambdas, &mut many);
    (grid, many)
}

#[test]
fn c_program_agrees_with_the_rust_api_and_gets_every_error_code() {
    let dir = std::env::temp_dir().join(format!("uplift-capi-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let config = FitConfig {
        base_depth: 3,
        ..Default::default()
    };
    let given = [chip("bumpy", bumpy)];
    let model = Model::fit(&config, &given, &|_, _, _| {}).expect("fit");
    model.save(&dir.join("model.uplift")).expect("save");
    let mut bytes = model.to_bytes().expect("bytes");
    let last = bytes.len() - 7;
    bytes[last] ^= 0x40;
    std::fs::write(dir.join("corrupt.uplift"), bytes).expect("write");
    let p = model.constraint_rgb(0).expect("constraint");
    let colours: Vec<[f64; 3]> = (0..50)
        .map(|i| (p + 0.0004 * i as f64).clamp(glam::DVec3::ZERO, glam::DVec3::ONE))
        .map(|v| v.to_array())
        .collect();
    let scene = Scene {
        colours: &colours,
        texels8: &[],
        keep_all_constraints: false,
        outside: OutsidePolicy::Error,
    };
    Model::fit_scene(&config, &given, &scene, &|_, _, _| {})
        .expect("scene fit")
        .save(&dir.join("scene.uplift"))
        .expect("save");

    let q = to_srgb8(p);
    let exe = compile(&dir);
    let run = Command::new(&exe)
        .arg(&dir)
        .args(q.map(|v| v.to_string()))
        .output()
        .expect("the C program runs");
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(
        run.status.success(),
        "C checks failed:\n{}",
        String::from_utf8_lossy(&run.stderr)
    );

    let inputs = [
        RgbInput::Linear([0.2, 0.4, 0.6]),
        RgbInput::Srgb([0.9, 0.1, 0.05].map(|v: f32| v as f64)),
        RgbInput::Linear([0.0; 3]),
        RgbInput::Srgb([1.0; 3]),
        RgbInput::Srgb([0.5; 3]),
        RgbInput::Srgb8([64, 128, 255]),
        RgbInput::Srgb8(q),
    ];
    let inputs = inputs.map(|i| match i {
        // The C side passes floats: the same f32 values, widened.
        RgbInput::Linear(v) => RgbInput::Linear(v.map(|c| c as f32 as f64)),
        RgbInput::Srgb(v) => RgbInput::Srgb(v.map(|c| c as f32 as f64)),
        other => other,
    });
    let lambdas = [380.0f32, 412.5, 550.0, 633.3, 780.0, 300.0, 900.0];
    let expected: Vec<_> = inputs
        .iter()
        .map(|&i| {
            let l = model.query(i).expect("valid input");
            (
                rust_values(&l, &lambdas),
                l.hit,
                matches!(l.source, Source::Spectrum(_)),
            )
        })
        .collect();
    let (mut seen_grid, mut seen_many, mut seen_hit) = (0, 0, 0);
    for line in stdout.lines() {
        let f: Vec<&str> = line.split_whitespace().collect();
        let num = |i: usize| f[i].parse::<usize>().expect("index");
        match f[0] {
            "grid" | "many" => {
                let (c, i) = (num(1), num(2));
                let v: f32 = f[3].parse().expect("value");
                let ((grid, many), _, _) = &expected[c];
                let want = if f[0] == "grid" { grid[i] } else { many[i] };
                assert_eq!(v.to_bits(), want.to_bits(), "{line}: Rust says {want}");
                if f[0] == "grid" {
                    seen_grid += 1
                } else {
                    seen_many += 1
                }
            }
            "hit" => {
                let c = num(1);
                let (_, hit, owned) = &expected[c];
                let k: i32 = f[2].parse().expect("constraint");
                assert_eq!(k, hit.constraint.map_or(-1, |k| k as i32), "{line}");
                assert_eq!(f[3] == "1", hit.modelled, "{line}");
                assert_eq!(f[4] == "1", *owned, "{line}");
                seen_hit += 1;
            }
            "constraints" => assert_eq!(num(1), model.constraints().len()),
            _ => {}
        }
    }
    assert_eq!(
        (seen_grid, seen_many, seen_hit),
        (7 * N_SAMPLES, 7 * lambdas.len(), 7)
    );
    // The snapped texel is the constraint's, as an owned spectrum.
    assert_eq!(expected[6].1.constraint, Some(0));
    assert!(expected[6].2);
    assert!(stdout.ends_with("ok\n"), "{stdout}");
    let _ = std::fs::remove_dir_all(&dir);
}
