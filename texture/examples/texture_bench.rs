//! Texture pipeline benchmark (not a test): a generated 8-bit PNG (a smooth gradient field plus
//! noise) → spectral EXR + three previews with the default model.
//!
//! ```text
//! cargo run --release -p uplift-texture --example texture_bench -- [--size 4096] [--noise 0.5]
//!     [--compression piz|zip|zips|rle|none] [--float] [--wavelengths 400:700:10] [--strip-rows N]
//!     [--whole] [--tiled] [--heatmap FL11] [--no-exr] [--no-durable] [--dry-run] [--input FILE] [--keep]
//! /usr/bin/time -v target/release/examples/texture_bench …      # peak RSS
//! ```
//!
//! `--noise 2.5` gives photographic noise (at 4096², 5.0 M distinct colours of 16.8 M texels);
//! the default 0.5 a gradient with light noise (1.35 M). For other fields and colour counts
//! (6.8 M at 4096²), generate an input with the `texture_gen` example and pass it by `--input`. `--whole` decodes the PNG
//! whole instead of streaming it (the pipeline before strips). The input is generated row by row
//! into a temporary directory (removed afterwards unless `--keep`), so that generating it does
//! not count in the peak memory; `--input FILE` uses a file instead. The default model is loaded
//! from (or fitted into) the cache directory first, outside the timing.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;
use std::time::Instant;
use uplift_durable::cache::{cache_dir, load_or_make};
use uplift_formats::defaults::{default_model_file_name, fit_default_model, save_default_model};
use uplift_spectral::spectrum::WavelengthGrid;
use uplift_texture::{estimate, process_texture, ExrCompression, TextureOptions};

fn main() {
    let mut size = 4096u32;
    let mut opts = TextureOptions::default();
    let mut keep = false;
    let mut heatmap = None;
    let mut noise = 0.5f64;
    let mut input: Option<PathBuf> = None;
    let mut dry_run = false;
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
            "--wavelengths" => {
                opts.wavelengths = args
                    .next()
                    .and_then(|v| WavelengthGrid::parse(&v).ok())
                    .expect("--wavelengths start:end:step")
            }
            "--strip-rows" => {
                opts.strip_rows = Some(
                    args.next()
                        .and_then(|v| v.parse().ok())
                        .expect("--strip-rows N"),
                )
            }
            "--whole" => opts.stream = false,
            "--tiled" => opts.tiled = true,
            "--no-durable" => opts.durable = false,
            "--float" => opts.half = false,
            "--heatmap" => heatmap = args.next(),
            "--keep" => keep = true,
            "--no-exr" => opts.spectral_exr = false,
            "--dry-run" => dry_run = true,
            "--input" => input = args.next().map(PathBuf::from),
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
    opts.max_pixels = u32::MAX as u64;

    let t = Instant::now();
    let (model, path, fitted) = load_or_make(
        &cache_dir(),
        &default_model_file_name(),
        |p| uplift_model::Model::load(p).ok(),
        || fit_default_model(&|_, _, _| {}),
        save_default_model,
    )
    .expect("default model");
    eprintln!(
        "model {} ({}) in {:.1} s",
        path.display(),
        if fitted { "fitted now" } else { "cached" },
        t.elapsed().as_secs_f64()
    );

    let dir = std::env::temp_dir().join(format!("texture-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let input = match input {
        Some(p) => p,
        None => {
            let p = dir.join("bench.png");
            let t = Instant::now();
            generate(&p, size, noise);
            let in_bytes = std::fs::metadata(&p).map(|m| m.len()).unwrap_or(0);
            eprintln!(
                "input {size}×{size} PNG (noise {noise}), {:.1} MB, generated in {:.1} s",
                in_bytes as f64 / 1e6,
                t.elapsed().as_secs_f64()
            );
            p
        }
    };

    let never = AtomicBool::new(false);
    if dry_run {
        let bytes = std::fs::read(&input).expect("read input");
        let t = Instant::now();
        let e = estimate(&model, &bytes, "bench.png", &opts, &never).expect("estimate");
        println!(
            "dry run in {:.2} s: {}×{}, about {:.1} s, {:.1} MB in all (sampled {} rows)",
            t.elapsed().as_secs_f64(),
            e.width,
            e.height,
            e.seconds,
            e.total_bytes() as f64 / 1e6,
            e.sampled_rows
        );
        for (n, b) in &e.outputs {
            println!("  {n} ≈ {:.1} MB", *b as f64 / 1e6);
        }
    }
    let out = dir.join("out");
    let cpu0 = cpu_seconds();
    let t = Instant::now();
    let eta = EtaLog::default();
    let report = process_texture(&model, &input, &out, &opts, &eta, &never).expect("process");
    let total = t.elapsed().as_secs_f64();
    let cpu = cpu_seconds().zip(cpu0).map(|(b, a)| b - a);
    let tm = report.timings;
    println!(
        "{}×{} px, {} distinct colours, {} constrained texels",
        report.width, report.height, report.distinct_colours, report.constrained_texels
    );
    if let Some(cpu) = cpu {
        println!("pipeline CPU (user + sys) {cpu:.2} s");
    }
    println!(
        "total {:.2} s: decode {:.2} s, distinct {:.2} s, uplift {:.2} s, encode {:.2} s \
         (compression {:?}, {}, {} bands, stream {}, durable {})",
        total,
        tm.decode_s,
        tm.distinct_s,
        tm.uplift_s,
        tm.encode_s,
        opts.compression,
        if opts.half { "half" } else { "float" },
        opts.wavelengths.len(),
        opts.stream,
        opts.durable
    );
    // How honest the time left was: elapsed + eta_s, the predicted total, as the run went.
    if let Ok(seen) = eta.0.lock() {
        let predicted: Vec<String> = seen
            .iter()
            .map(|(t, f, e)| format!("{:.0}% {:.1} s", 100.0 * f, t + e))
            .collect();
        println!("predicted totals (at % done): {}", predicted.join(", "));
    }
    for o in &report.outputs {
        let b = std::fs::metadata(o).map(|m| m.len()).unwrap_or(0);
        println!(
            "  {} {:.1} MB, {:.2} bytes/texel",
            o.display(),
            b as f64 / 1e6,
            b as f64 / report.pixels as f64
        );
    }
    if let Some(hm) = &report.heatmap {
        println!(
            "  heat map {}: mean ΔE00 {:.3}, max {:.3}",
            hm.illuminant, hm.mean, hm.max
        );
    }
    let d65 = report
        .outputs
        .iter()
        .find(|o| o.to_string_lossy().ends_with(".D65.png"));
    if let Some(d65) = d65 {
        let (off, worst) = compare_rows(&input, d65);
        println!("  D65 preview vs input: {off} texels off by more than 1 level (worst {worst})");
    }
    if !keep {
        let _ = std::fs::remove_dir_all(&dir);
    } else {
        eprintln!("kept {}", dir.display());
    }
}

/// Writes a `size`² 8-bit RGB PNG row by row: a smooth field (red along x, green along y, blue a
/// product of sines) plus xorshift noise of ±7.5·`noise` levels.
fn generate(path: &Path, size: u32, noise: f64) {
    let f = BufWriter::new(std::fs::File::create(path).expect("create input"));
    let mut e = png::Encoder::new(f, size, size);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    let mut w = e.write_header().expect("png header");
    let mut sw = w.stream_writer().expect("png stream");
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    let mut row = vec![0u8; size as usize * 3];
    for y in 0..size {
        for x in 0..size {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let n = |k: u32| ((state >> (8 * k)) & 15) as f64 - 7.5;
            let (u, v) = (x as f64 / size as f64, y as f64 / size as f64);
            let r = 255.0 * u;
            let g = 255.0 * v;
            let b = 127.5 + 110.0 * (6.0 * u + 4.0 * v).sin() * (3.0 * v).cos();
            let i = x as usize * 3;
            row[i] = (r + noise * n(0)).round().clamp(0.0, 255.0) as u8;
            row[i + 1] = (g + noise * n(1)).round().clamp(0.0, 255.0) as u8;
            row[i + 2] = (b + noise * n(2)).round().clamp(0.0, 255.0) as u8;
        }
        sw.write_all(&row).expect("png row");
    }
    sw.finish().expect("png end");
    w.finish().expect("png finish");
}

/// How closely the D65 preview reproduces the input (the model is RGB-exact where its vertex
/// fits are): texels off by more than one 8-bit level in any channel, and the worst difference.
/// Both PNGs are read row by row.
fn compare_rows(a: &Path, b: &Path) -> (usize, i32) {
    let open = |p: &Path| {
        let d = png::Decoder::new(std::io::BufReader::new(
            std::fs::File::open(p).expect("open"),
        ));
        d.read_info().expect("png info")
    };
    let (mut ra, mut rb) = (open(a), open(b));
    let (ca, cb) = (
        ra.info().color_type.samples(),
        rb.info().color_type.samples(),
    );
    let mut off = 0usize;
    let mut worst = 0i32;
    let mut la = vec![0u8; ra.output_line_size(ra.info().width).unwrap_or(0)];
    let mut lb = vec![0u8; rb.output_line_size(rb.info().width).unwrap_or(0)];
    while let (Ok(Some(_)), Ok(Some(_))) = (ra.read_row(&mut la), rb.read_row(&mut lb)) {
        for (p, q) in la.chunks(ca).zip(lb.chunks(cb)) {
            let d = (0..3)
                .map(|c| (p[c] as i32 - q[c] as i32).abs())
                .max()
                .unwrap_or(0);
            worst = worst.max(d);
            off += (d > 1) as usize;
        }
    }
    (off, worst)
}

/// User + system CPU seconds of this process so far, from `/proc/self/stat` (Linux; clock ticks
/// of 1/100 s), or `None` elsewhere.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // The fields after the command name, which is in parentheses and may contain spaces.
    let rest = &stat[stat.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| f.get(i).and_then(|v| v.parse::<f64>().ok());
    // utime and stime are fields 14 and 15 of the line, 12 and 13 after the name and state.
    Some((ticks(11)? + ticks(12)?) / 100.0)
}

/// Records (seconds so far, fraction, eta_s) at the first report past each tenth of the run.
#[derive(Default)]
struct EtaLog(
    std::sync::Mutex<Vec<(f64, f64, f64)>>,
    std::sync::OnceLock<Instant>,
);

impl uplift_texture::Progress for EtaLog {
    fn update(&self, u: uplift_texture::Update) {
        let start = *self.1.get_or_init(Instant::now);
        if let (Ok(mut seen), Some(eta)) = (self.0.lock(), u.eta_s) {
            let tenth = (u.fraction * 10.0).floor();
            if seen.last().is_none_or(|l| (l.1 * 10.0).floor() < tenth) {
                seen.push((start.elapsed().as_secs_f64(), u.fraction, eta));
            }
        }
    }
}
