//! Scene model against the full model, on a generated 2048 × 2048 8-bit texture (a painted wood
//! grain: a few tens of thousands of distinct colours in one region of the cube), constrained by
//! the Munsell atlas. Prints fit time (paired rounds, `ROUNDS`, default 5), file size by section
//! and cache size of both, and checks that every texel uplifts to the same spectrum, bit for
//! bit, from both (and from the scene model's file); a differing texel is an error.
//!
//! `[ROUNDS=n] cargo run --release -p uplift-texture --example scene_bench [OUT.png]`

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
    let scene = Scene {
        colours: &[],
        texels8: &texels,
        keep_all_constraints: false,
        outside: OutsidePolicy::Sigmoid,
    };
    // Paired rounds (full, then scene), so both meet the same load on a shared machine.
    let rounds: usize = std::env::var("ROUNDS")
        .ok()
        .and_then(|r| r.parse().ok())
        .unwrap_or(5);
    let (mut full_s, mut part_s, mut ratio) = (vec![], vec![], vec![]);
    let mut models = None;
    for _ in 0..rounds.max(1) {
        let t = Instant::now();
        let full = Model::fit(&config, &chips, &|_, _, _| {})?;
        let f = t.elapsed().as_secs_f64();
        let t = Instant::now();
        let part = Model::fit_scene(&config, &chips, &scene, &|_, _, _| {})?;
        let p = t.elapsed().as_secs_f64();
        full_s.push(f);
        part_s.push(p);
        ratio.push(f / p);
        models = Some((full, part));
    }
    let Some((full, part)) = models else {
        return Ok(());
    };
    let (fb, pb) = (full.to_bytes()?, part.to_bytes()?);
    let sc = part.data().report.scene.clone().unwrap_or_default();
    println!(
        "fit seconds, median [range] of {} paired rounds",
        full_s.len()
    );
    println!("| model | fit s | file bytes | cached MB | constraints | modelled cells | nodes |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for (name, m, s, b, cells) in [
        ("full", &full, &full_s, &fb, sc.total_cells),
        ("scene", &part, &part_s, &pb, sc.modelled_cells),
    ] {
        println!(
            "| {name} | {} | {} | {:.1} | {} | {cells} | {} |",
            spread(s),
            b.len(),
            m.cache_bytes() as f64 / 1e6,
            m.constraints().len(),
            m.tree().node_count()
        );
    }
    println!(
        "ratios: fit {} (per round), file {:.1}×, cache {:.1}×",
        spread(&ratio),
        fb.len() as f64 / pb.len() as f64,
        full.cache_bytes() as f64 / part.cache_bytes() as f64
    );
    println!("file sections (bytes): full {:?}", sections(&fb));
    println!("                      scene {:?}", sections(&pb));

    // Every texel, from the scene model as fitted and as loaded from its file, bit for bit.
    let loaded = Model::from_bytes(&pb)?;
    let (mut a, mut b, mut c) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES], [0f32; N_SAMPLES]);
    let (mut differ, mut worst, mut unmodelled) = (0usize, 0f32, 0usize);
    for q in &texels {
        let hit = part.uplift_srgb8(*q, &mut a);
        loaded.uplift_srgb8(*q, &mut c);
        full.uplift_srgb8(*q, &mut b);
        unmodelled += !hit.modelled as usize;
        let same = |x: &[f32], y: &[f32]| x.iter().zip(y).all(|(x, y)| x.to_bits() == y.to_bits());
        differ += !(same(&a, &b) && same(&c, &b)) as usize;
        worst = worst.max(
            a.iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max),
        );
    }
    println!(
        "every texel: {differ} of {} differ in any bit from the full model (largest difference {worst:.2e}); texels outside the region: {unmodelled}",
        texels.len()
    );
    if differ > 0 {
        return Err("a texel's spectrum differs from the full model's".into());
    }
    Ok(())
}

/// `median [min, max]` of `v`.
fn spread(v: &[f64]) -> String {
    let mut s = v.to_vec();
    s.sort_by(f64::total_cmp);
    format!("{:.2} [{:.2}, {:.2}]", s[s.len() / 2], s[0], s[s.len() - 1])
}

/// Each section's tag and length, from a model file's bytes (see `uplift_model::model::file`).
fn sections(b: &[u8]) -> Vec<(String, usize)> {
    let mut out = vec![];
    let mut i = 24; // the header
    while let (Some(tag), Some(len)) = (b.get(i..i + 4), b.get(i + 4..i + 12)) {
        let len = u64::from_le_bytes(len.try_into().unwrap_or([0; 8])) as usize;
        out.push((String::from_utf8_lossy(tag).into_owned(), len));
        i += 12 + len;
    }
    out
}
