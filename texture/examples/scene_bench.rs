//! Scene model against the full model, on a generated 2048 × 2048 8-bit texture (a painted wood
//! grain: a few tens of thousands of distinct colours in one region of the cube), constrained by
//! the Munsell atlas. Prints fit time, file size and cache size of both, and checks that every
//! texel uplifts to the same spectrum from both.
//!
//! `cargo run --release -p uplift-texture --example scene_bench [OUT.png]`

use std::time::Instant;
use uplift_formats::{builtin, merge};
use uplift_model::model::{FitConfig, Model, OutsidePolicy, Scene};
use uplift_spectral::spectrum::N_SAMPLES;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let (w, h) = (2048u32, 2048u32);
    let mut img = image::RgbImage::new(w, h);
    let mut seed = 0x9e3779b97f4a7c15u64;
    let mut noise = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed % 1000) as f64 / 1000.0
    };
    for y in 0..h {
        for x in 0..w {
            let (u, v) = (x as f64 / w as f64, y as f64 / h as f64);
            let grain =
                (40.0 * (u + 0.15 * (7.0 * v).sin()) + 3.0 * (13.0 * v).sin()).sin() * 0.5 + 0.5;
            let r = 120.0 + 70.0 * grain + 20.0 * v + 24.0 * noise();
            let g = 70.0 + 45.0 * grain + 10.0 * u + 18.0 * noise();
            let b = 35.0 + 20.0 * grain + 12.0 * noise();
            img.put_pixel(x, y, image::Rgb([r as u8, g as u8, b as u8]));
        }
    }
    if let Some(path) = std::env::args().nth(1) {
        img.save(&path)?;
    }
    let mut texels: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    texels.sort_unstable();
    texels.dedup();
    println!("texture {w}×{h}: {} distinct colours", texels.len());

    let (chips, report) = builtin("munsell")?;
    let (chips, _) = merge(vec![(chips, report)]);
    let config = FitConfig::default();
    let t = Instant::now();
    let full = Model::fit(&config, &chips, &|_, _, _| {})?;
    let full_s = t.elapsed().as_secs_f64();
    let scene = Scene {
        colours: &[],
        texels8: &texels,
        keep_all_constraints: false,
        outside: OutsidePolicy::Sigmoid,
    };
    let t = Instant::now();
    let part = Model::fit_scene(&config, &chips, &scene, &|_, _, _| {})?;
    let part_s = t.elapsed().as_secs_f64();
    let (fb, pb) = (full.to_bytes()?.len(), part.to_bytes()?.len());
    let sc = part.data().report.scene.clone().unwrap_or_default();
    println!("| model | fit s | file bytes | cached MB | constraints | modelled cells |");
    println!("|---|---:|---:|---:|---:|---:|");
    println!(
        "| full | {full_s:.2} | {fb} | {:.1} | {} | {} |",
        full.cache_bytes() as f64 / 1e6,
        full.constraints().len(),
        sc.total_cells
    );
    println!(
        "| scene | {part_s:.2} | {pb} | {:.1} | {} | {} |",
        part.cache_bytes() as f64 / 1e6,
        part.constraints().len(),
        sc.modelled_cells
    );
    println!(
        "ratios: fit {:.1}×, file {:.1}×, cache {:.1}×",
        full_s / part_s,
        fb as f64 / pb as f64,
        full.cache_bytes() as f64 / part.cache_bytes() as f64
    );

    let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
    let mut worst = 0f32;
    let mut unmodelled = 0;
    for q in &texels {
        let hit = part.uplift_srgb8(*q, &mut a);
        full.uplift_srgb8(*q, &mut b);
        unmodelled += !hit.modelled as usize;
        worst = worst.max(
            a.iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max),
        );
    }
    println!("every texel: largest difference scene vs full {worst:.2e}; texels outside the region: {unmodelled}");
    Ok(())
}
