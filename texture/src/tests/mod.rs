//! Tests of the texture pipeline, with the fixtures they share (a small model, scratch
//! directories, PNG encoding).

use super::*;
use crate::pipeline::{write_output, TEST_BUDGET};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::OnceLock;
use uplift_model::model::{FitConfig, Model};
use uplift_spectral::colour::Encoding;
use uplift_spectral::spectrum::{WavelengthGrid, N_SAMPLES};

mod control;
mod inputs;
mod outputs;
mod strips;

/// A small unconstrained model (depth 3), fitted once for all tests.
fn model() -> &'static Model {
    static M: OnceLock<Model> = OnceLock::new();
    M.get_or_init(|| {
        let config = FitConfig {
            base_depth: 3,
            ..Default::default()
        };
        Model::fit(&config, &[], &|_, _, _| {}).expect("fit")
    })
}

struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Dir {
        static N: AtomicUsize = AtomicUsize::new(0);
        let d = std::env::temp_dir().join(format!(
            "octree-texture-{name}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Dir(d)
    }
    fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn png(w: u32, h: u32, data: &[u8], colour: image::ExtendedColorType) -> Vec<u8> {
    use image::ImageEncoder;
    let mut out = vec![];
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(data, w, h, colour)
        .unwrap();
    out
}

/// A 16 × 8 RGB texture with repeated colours: 4 distinct per row pattern, 32 in all.
fn test_rgb8() -> (u32, u32, Vec<u8>) {
    let (w, h) = (16u32, 8u32);
    let mut d = vec![];
    for y in 0..h {
        for x in 0..w {
            let k = (x / 4) as u8;
            d.extend_from_slice(&[30 + 50 * k, (20 * y) as u8 + 40, 200 - 40 * k]);
        }
    }
    (w, h, d)
}

fn no_progress(_: &str, _: f64) {}

/// `n` bytes of xorshift64 noise from `seed` (incompressible test data).
pub(crate) fn noise_bytes(seed: u64, n: usize) -> Vec<u8> {
    let mut state = seed;
    (0..n)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state as u8
        })
        .collect()
}

fn quick() -> TextureOptions {
    TextureOptions {
        durable: false,
        ..Default::default()
    }
}

/// [`process_bytes`] with the test model and [`quick`] options, without progress or cancel.
fn run(bytes: &[u8], name: &str, dir: &Dir) -> Result<TextureReport, TextureError> {
    let never = AtomicBool::new(false);
    process_bytes(model(), bytes, name, &dir.0, &quick(), &no_progress, &never)
}
