//! Property-based fuzzing of image decoding as a texture job does it: `uplift_texture::probe`,
//! `uplift_texture::decode_limited` and `uplift_texture::process_bytes` with the options a job's stored
//! parameters give ([`uplift_server::JobParams::options`]), on damaged PNG (8/16-bit,
//! alpha, grey; chunk checksums mostly recomputed so that the damage reaches the inflater and
//! the filters), JPEG, TIFF (8/16-bit) and OpenEXR (half, float) files, on random bytes behind
//! each format's signature, under small pixel limits.
//!
//! The property: no panic escapes, and either a clean [`uplift_texture::TextureError`] of the input
//! kind (decode, unsupported, too large) or a valid answer (an image of the header's size within
//! the limit; a report with the outputs written). A panic inside a third-party decoder is turned
//! into a decode error by the texture crate's guard; those are counted and printed.
//!
//! CI runs a short budget (a few seconds per target); `PROPTEST_CASES=N` runs N cases per target.

use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use uplift_server::JobParams;
use uplift_tests::images::{fix_png_crcs, mutate, mutations, samples};
use uplift_tests::{tiny_model, Scratch};
use uplift_texture::TextureError;

fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Outcome counts of one target.
#[derive(Default)]
struct Tally {
    ok: AtomicU64,
    input_errors: AtomicU64,
    guarded_panics: AtomicU64,
}

impl Tally {
    fn record<T>(&self, r: &Result<T, TextureError>) {
        match r {
            Ok(_) => self.ok.fetch_add(1, Ordering::Relaxed),
            Err(e) if e.to_string().contains("decoder failed on malformed data") => {
                self.guarded_panics.fetch_add(1, Ordering::Relaxed)
            }
            Err(_) => self.input_errors.fetch_add(1, Ordering::Relaxed),
        };
    }

    fn show(&self) -> String {
        format!(
            "ok {}, input errors {}, decoder panics caught by the guard {}",
            self.ok.load(Ordering::Relaxed),
            self.input_errors.load(Ordering::Relaxed),
            self.guarded_panics.load(Ordering::Relaxed)
        )
    }
}

/// [`uplift_tests::fuzz::run`] with this file's regressions and `tally`'s figures.
fn run<S: Strategy>(
    name: &str,
    cases: u32,
    strategy: S,
    tally: &Tally,
    test: impl Fn(S::Value) -> Result<(), TestCaseError>,
) {
    uplift_tests::fuzz::run(file!(), name, cases, strategy, || tally.show(), test)
}

/// An error must be a clean one about the input, with a message.
fn check_error(e: &TextureError, what: &str) -> Result<(), TestCaseError> {
    prop_assert!(!e.to_string().is_empty(), "{what}");
    prop_assert!(e.is_input_error(), "{what}: not an input error: {e:?}");
    Ok(())
}

/// A damaged file: a sample with mutations (PNG checksums recomputed or not), or random bytes
/// after one format's signature; and the file name given with it.
fn damaged() -> impl Strategy<Value = (Vec<u8>, String)> {
    let names = prop::sample::select(vec![
        "t.png", "t.jpg", "t.jpeg", "t.tif", "t.tiff", "t.exr", "t", "t.bin", "T.PNG",
    ]);
    let mutated = (
        0..samples().len(),
        mutations(5),
        any::<bool>(),
        any::<bool>(),
    )
        .prop_map(|(i, m, fix, own_name)| {
            let s = &samples()[i];
            let mut b = mutate(&s.bytes, &m);
            if fix {
                fix_png_crcs(&mut b);
            }
            (b, own_name.then(|| s.name.to_string()))
        });
    let random = (
        prop::sample::select(vec![
            &[0x89u8, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'][..],
            &[0xff, 0xd8, 0xff, 0xe0][..],
            &[0xff, 0xd8, 0xff, 0xdb][..],
            b"II*\0",
            b"MM\0*",
            &[0x76, 0x2f, 0x31, 0x01][..],
            b"",
        ]),
        prop::collection::vec(any::<u8>(), 0..400),
    )
        .prop_map(|(magic, rest)| {
            let mut b = magic.to_vec();
            b.extend(rest);
            (b, None)
        });
    (prop_oneof![6 => mutated, 1 => random], names)
        .prop_map(|((b, own), name)| (b, own.unwrap_or_else(|| name.to_string())))
}

fn max_pixels() -> impl Strategy<Value = u64> {
    prop::sample::select(vec![
        1u64,
        12,
        35,
        64,
        4096,
        uplift_texture::DEFAULT_MAX_PIXELS,
    ])
}

#[test]
fn probe_and_decode_refuse_damage_cleanly() {
    // The samples themselves decode.
    for s in samples() {
        let img =
            uplift_texture::decode(&s.bytes, s.name).unwrap_or_else(|e| panic!("{}: {e}", s.name));
        assert!(img.pixels() > 0, "{}", s.name);
    }
    let tally = Tally::default();
    run(
        "texture probe and decode",
        cases(8192),
        (damaged(), max_pixels()),
        &tally,
        |((bytes, name), max)| {
            let what = format!("{name} ({} bytes), max_pixels {max}", bytes.len());
            let probed = uplift_texture::probe(&bytes, &name);
            if let Err(e) = &probed {
                check_error(e, &what)?;
            }
            let decoded = uplift_texture::decode_limited(&bytes, &name, max);
            tally.record(&decoded);
            match decoded {
                Ok(img) => {
                    let (_, w, h) = probed.map_err(|e| {
                        TestCaseError::fail(format!("{what}: decoded, but probe: {e}"))
                    })?;
                    prop_assert_eq!((img.width, img.height), (w, h), "{}", what);
                    prop_assert!(img.pixels() > 0 && img.pixels() <= max, "{what}");
                    prop_assert_eq!(img.rgb.len() as u64, 3 * img.pixels(), "{}", what);
                    if let Some(a) = &img.alpha {
                        prop_assert_eq!(a.len() as u64, img.pixels(), "{}", what);
                    }
                }
                Err(e) => check_error(&e, &what)?,
            }
            Ok(())
        },
    );
}

/// The parameters a job is stored with, as `POST /v1/jobs` makes them from its query.
fn job_params() -> impl Strategy<Value = JobParams> {
    (
        prop::option::weighted(0.3, prop::sample::select(vec!["srgb", "linear"])),
        prop::sample::select(vec![
            [380.0, 780.0, 5.0],
            [400.0, 700.0, 10.0],
            [380.0, 780.0, 1.0],
        ]),
        any::<bool>(),
        any::<bool>(),
        prop::sample::select(vec![vec![], vec!["D65"], vec!["D65", "FL11", "A"]]),
        prop::option::weighted(0.1, Just("FL11")),
        prop::option::weighted(
            0.3,
            prop::sample::select(vec!["piz", "zip", "zips", "rle", "none"]),
        ),
        prop::bool::weighted(0.2),
    )
        .prop_map(
            |(encoding, wavelengths, half, exr, previews, heatmap, compression, tiled)| JobParams {
                encoding: encoding.map(String::from),
                wavelengths,
                half,
                // At least one output, as the submit route requires.
                exr: exr || (previews.is_empty() && heatmap.is_none()),
                previews: previews.into_iter().map(String::from).collect(),
                heatmap: heatmap.map(String::from),
                compression: compression.map(String::from),
                tiled,
            },
        )
}

#[test]
fn the_job_pipeline_refuses_damaged_textures_cleanly() {
    let model = &tiny_model().model;
    let dir = Scratch::new("fuzz-images");
    let tally = Tally::default();
    let n = AtomicU64::new(0);
    run(
        "texture job pipeline (process_bytes)",
        cases(1024),
        (damaged(), max_pixels(), job_params()),
        &tally,
        |((bytes, name), max, params)| {
            let what = format!(
                "{name} ({} bytes), max_pixels {max}, {params:?}",
                bytes.len()
            );
            let mut opts = params
                .options(max)
                .map_err(|e| TestCaseError::fail(format!("{what}: options {e}")))?;
            // Outputs are not flushed to disk here (a job's are): the bytes are the same.
            opts.durable = false;
            // A coarse sigmoid table for the heat map (the job's default, 32, takes seconds).
            opts.heatmap_res = 4;
            let out = dir
                .0
                .join(format!("out-{}", n.fetch_add(1, Ordering::Relaxed) % 64));
            let _ = std::fs::remove_dir_all(&out);
            let progress = |_: &str, f: f64| assert!((0.0..=1.0).contains(&f), "progress {f}");
            let cancel = AtomicBool::new(false);
            let r = uplift_texture::process_bytes(
                model, &bytes, &name, &out, &opts, &progress, &cancel,
            );
            tally.record(&r);
            match r {
                Ok(report) => {
                    let json = serde_json::to_value(&report).expect("report");
                    prop_assert!(json.is_object(), "{what}");
                    let written = std::fs::read_dir(&out).map(|d| d.count()).unwrap_or(0);
                    let wanted = usize::from(params.exr)
                        + params.previews.len()
                        + usize::from(params.heatmap.is_some());
                    prop_assert!(
                        written >= wanted,
                        "{what}: {written} files, {wanted} wanted"
                    );
                }
                Err(e) => check_error(&e, &what)?,
            }
            Ok(())
        },
    );
}
