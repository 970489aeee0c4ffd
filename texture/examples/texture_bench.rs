//! Texture pipeline benchmark (not a test): a 4096 × 4096 8-bit PNG with many distinct colours
//! (a smooth gradient field plus noise) → spectral EXR + three previews with the default model.
//!
//! ```text
//! cargo run --release -p texture --example texture_bench [-- --size 4096 --noise 0.5 --compression rle
//!     --float --heatmap FL11 --no-exr --no-durable --keep]
//! /usr/bin/time -v target/release/examples/texture_bench      # peak RSS
//! ```
//!
//! The input is generated into a temporary directory (removed afterwards unless `--keep`); the
//! default model is loaded from (or fitted into) the cache directory first, outside the timing.

use formats::defaults::{cache_dir, default_model};
use std::sync::atomic::AtomicBool;
use std::time::Instant;
use texture::{process_texture, ExrCompression, TextureOptions};

fn main() {
    let mut size = 4096u32;
    let mut opts = TextureOptions::default();
    let mut keep = false;
    let mut heatmap = None;
    let mut noise = 0.5f64;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--size" => size = args.next().and_then(|v| v.parse().ok()).expect("--size N"),
            "--compression" => {
                opts.compression = args
                    .next()
                    .and_then(|v| ExrCompression::parse(&v))
                    .expect("--compression none|rle|zips|zip|piz")
            }
            "--no-durable" => opts.durable = false,
            "--float" => opts.half = false,
            "--heatmap" => heatmap = args.next(),
            "--keep" => keep = true,
            "--no-exr" => opts.spectral_exr = false,
            "--noise" => {
                noise = args
                    .next()
                    .and_then(|v| v.parse().ok())
                    .expect("--noise AMPLITUDE")
            }
            other => panic!("unknown argument {other}"),
        }
    }
    opts.heatmap = heatmap;

    let t = Instant::now();
    let (model, path, fitted) = default_model(&cache_dir(), &|_, _, _| {}).expect("default model");
    eprintln!(
        "model {} ({}) in {:.1} s",
        path.display(),
        if fitted { "fitted now" } else { "cached" },
        t.elapsed().as_secs_f64()
    );

    let dir = std::env::temp_dir().join(format!("texture-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let input = dir.join("bench.png");
    let t = Instant::now();
    let (w, h) = (size, size);
    let mut rgb = vec![0u8; (w * h * 3) as usize];
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for y in 0..h {
        for x in 0..w {
            // xorshift noise of ±7.5·noise levels on a smooth field.
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let n = |k: u32| ((state >> (8 * k)) & 15) as f64 - 7.5;
            let (u, v) = (x as f64 / w as f64, y as f64 / h as f64);
            let r = 255.0 * u;
            let g = 255.0 * v;
            let b = 127.5 + 110.0 * (6.0 * u + 4.0 * v).sin() * (3.0 * v).cos();
            let i = ((y * w + x) * 3) as usize;
            rgb[i] = (r + noise * n(0)).round().clamp(0.0, 255.0) as u8;
            rgb[i + 1] = (g + noise * n(1)).round().clamp(0.0, 255.0) as u8;
            rgb[i + 2] = (b + noise * n(2)).round().clamp(0.0, 255.0) as u8;
        }
    }
    {
        use image::ImageEncoder;
        let f = std::io::BufWriter::new(std::fs::File::create(&input).expect("create input"));
        image::codecs::png::PngEncoder::new(f)
            .write_image(&rgb, w, h, image::ExtendedColorType::Rgb8)
            .expect("encode input");
    }
    drop(rgb);
    let in_bytes = std::fs::metadata(&input).map(|m| m.len()).unwrap_or(0);
    eprintln!(
        "input {w}×{h} PNG, {:.1} MB, generated in {:.1} s",
        in_bytes as f64 / 1e6,
        t.elapsed().as_secs_f64()
    );

    let out = dir.join("out");
    let never = AtomicBool::new(false);
    let t = Instant::now();
    // When the spectral EXR is done (progress reaches 0.9 with the default three previews).
    let exr_done = std::sync::Mutex::new(None);
    let progress = |_: &str, f: f64| {
        if let Ok(mut d) = exr_done.lock() {
            if f >= 0.9 && d.is_none() {
                *d = Some(t.elapsed().as_secs_f64());
            }
        }
    };
    let report = process_texture(&model, &input, &out, &opts, &progress, &never).expect("process");
    let total = t.elapsed().as_secs_f64();
    let exr_at = exr_done.into_inner().ok().flatten().unwrap_or(total);
    let tm = report.timings;
    println!(
        "{}×{} px, {} distinct colours, {} constrained texels",
        report.width, report.height, report.distinct_colours, report.constrained_texels
    );
    println!(
        "total {:.2} s: decode {:.2} s, distinct {:.2} s, uplift {:.2} s, encode {:.2} s (compression {:?}, durable {})",
        total, tm.decode_s, tm.distinct_s, tm.uplift_s, tm.encode_s, opts.compression, opts.durable
    );
    if opts.spectral_exr {
        let encode_start = tm.decode_s + tm.distinct_s + tm.uplift_s;
        println!(
            "  of which spectral EXR {:.2} s, previews {:.2} s",
            exr_at - encode_start,
            total - exr_at
        );
    }
    for o in &report.outputs {
        let b = std::fs::metadata(o).map(|m| m.len()).unwrap_or(0);
        println!("  {} {:.1} MB", o.display(), b as f64 / 1e6);
    }
    if let Some(hm) = &report.heatmap {
        println!(
            "  heat map {}: mean ΔE00 {:.3}, max {:.3}",
            hm.illuminant, hm.mean, hm.max
        );
    }
    // How closely the D65 preview reproduces the input (the model is RGB-exact where its
    // vertex fits are): texels off by more than one 8-bit level in any channel.
    let d65 = report
        .outputs
        .iter()
        .find(|o| o.to_string_lossy().ends_with(".D65.png"));
    if let (Some(d65), Ok(src)) = (d65, image::open(&input)) {
        if let Ok(prev) = image::open(d65) {
            let (a, b) = (src.to_rgb8(), prev.to_rgb8());
            let mut off = 0usize;
            let mut worst = 0i32;
            for (p, q) in a.as_raw().chunks(3).zip(b.as_raw().chunks(3)) {
                let d = (0..3)
                    .map(|c| (p[c] as i32 - q[c] as i32).abs())
                    .max()
                    .unwrap_or(0);
                worst = worst.max(d);
                off += (d > 1) as usize;
            }
            println!(
                "  D65 preview vs input: {off} texels off by more than 1 level (worst {worst})"
            );
        }
    }
    if !keep {
        let _ = std::fs::remove_dir_all(&dir);
    }
}
