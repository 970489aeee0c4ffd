//! Texture generator (not a test): an 8-bit sRGB PNG of smooth colour fields plus photographic
//! noise, for the texture benchmarks; the same size, seed and noise give the same bytes.
//!
//! ```text
//! cargo run --release -p uplift-texture --example texture_gen -- --size 4096 --seed 1 \
//!     --noise 6 --out tex.png
//! ```
//!
//! - The fields: per channel, a base level plus four plane waves `a·sin(kx·x + ky·y + φ)` of
//!   random direction, 1 to 6 cycles across the image, amplitude and phase (from `--seed`), the
//!   three channels then mixed a little (as a photograph's are correlated).
//! - The noise: Gaussian, per texel, a luminance part shared by the channels (σ = `--noise`
//!   levels) plus a chroma part per channel (σ / 2), as a camera sensor's.
//!
//! It prints the distinct colour count: at 4096², `--noise 6` gives about 6.8 M distinct colours
//! of 16.8 M texels, `--noise 3` about 4.3 M. Rows are generated and written one at a time, so
//! 8192² and beyond need no more memory than 4096².

use std::io::{BufWriter, Write};
use std::path::PathBuf;
use std::time::Instant;

/// The generator's settings.
struct Settings {
    size: u32,
    seed: u64,
    noise: f64,
    out: PathBuf,
}

fn main() {
    let mut s = Settings {
        size: 4096,
        seed: 1,
        noise: 7.0,
        out: PathBuf::from("texture.png"),
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let value = args.next();
        let bad = || -> ! {
            eprintln!("usage: texture_gen [--size N] [--seed S] [--noise SIGMA] [--out FILE]");
            std::process::exit(2)
        };
        match (a.as_str(), value) {
            ("--size", Some(v)) => s.size = v.parse().unwrap_or_else(|_| bad()),
            ("--seed", Some(v)) => s.seed = v.parse().unwrap_or_else(|_| bad()),
            ("--noise", Some(v)) => s.noise = v.parse().unwrap_or_else(|_| bad()),
            ("--out", Some(v)) => s.out = PathBuf::from(v),
            _ => bad(),
        }
    }
    let t = Instant::now();
    match generate(&s) {
        Ok(distinct) => {
            let bytes = std::fs::metadata(&s.out).map(|m| m.len()).unwrap_or(0);
            println!(
                "{} {}×{} (seed {}, noise {}): {distinct} distinct colours, {:.1} MB, {:.1} s",
                s.out.display(),
                s.size,
                s.size,
                s.seed,
                s.noise,
                bytes as f64 / 1e6,
                t.elapsed().as_secs_f64()
            );
        }
        Err(e) => {
            eprintln!("{}: {e}", s.out.display());
            std::process::exit(1);
        }
    }
}

/// SplitMix64: a small, seedable generator of uniform 64-bit values.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, 1)`.
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Standard normal, by Box–Muller.
    fn normal(&mut self) -> f64 {
        let u = 1.0 - self.unit();
        let v = self.unit();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// One plane wave `amplitude · sin(kx·x + ky·y + phase)`, x and y in texels, split as
/// `sin(a + b) = sin a · cos b + cos a · sin b` so that a row costs one sine per column.
struct Wave {
    amplitude: f64,
    /// `(sin, cos)` of `kx·x` per column.
    columns: Vec<(f64, f64)>,
    ky: f64,
    phase: f64,
}

impl Wave {
    fn random(rng: &mut Rng, size: u32) -> Wave {
        let cycles = 1.0 + 5.0 * rng.unit();
        let angle = std::f64::consts::TAU * rng.unit();
        let k = std::f64::consts::TAU * cycles / size as f64;
        let kx = k * angle.cos();
        let columns = (0..size).map(|x| (kx * x as f64).sin_cos()).collect();
        Wave {
            amplitude: 35.0 + 30.0 * rng.unit(),
            columns,
            ky: k * angle.sin(),
            phase: std::f64::consts::TAU * rng.unit(),
        }
    }

    /// Adds row `y` of the wave to `row`.
    fn add_row(&self, y: u32, row: &mut [f64]) {
        let (sb, cb) = (self.ky * y as f64 + self.phase).sin_cos();
        for (v, &(sa, ca)) in row.iter_mut().zip(&self.columns) {
            *v += self.amplitude * (sa * cb + ca * sb);
        }
    }
}

/// Channel mixing of the fields: each channel mostly itself, a fifth of each other.
const MIX: [[f64; 3]; 3] = [[0.8, 0.1, 0.1], [0.1, 0.8, 0.1], [0.1, 0.1, 0.8]];

/// Writes the PNG row by row; the number of distinct colours in it.
fn generate(s: &Settings) -> Result<usize, Box<dyn std::error::Error>> {
    let mut rng = Rng(s.seed);
    let waves: Vec<Vec<Wave>> = (0..3)
        .map(|_| (0..4).map(|_| Wave::random(&mut rng, s.size)).collect())
        .collect();
    let base: Vec<f64> = (0..3).map(|_| 120.0 + 16.0 * rng.unit()).collect();
    let file = BufWriter::new(std::fs::File::create(&s.out)?);
    let mut e = png::Encoder::new(file, s.size, s.size);
    e.set_color(png::ColorType::Rgb);
    e.set_depth(png::BitDepth::Eight);
    let mut w = e.write_header()?;
    let mut sw = w.stream_writer()?;
    let n = s.size as usize;
    let mut field = vec![vec![0f64; n]; 3];
    let mut row = vec![0u8; 3 * n];
    // Presence bitmap of the 2^24 colours.
    let mut seen = vec![0u64; (1 << 24) / 64];
    for y in 0..s.size {
        for (c, f) in field.iter_mut().enumerate() {
            f.fill(base[c]);
            for wave in &waves[c] {
                wave.add_row(y, f);
            }
        }
        for x in 0..n {
            let raw = [field[0][x], field[1][x], field[2][x]];
            let luma = s.noise * rng.normal();
            let mut key = 0usize;
            for (c, m) in MIX.iter().enumerate() {
                let mixed = m[0] * raw[0] + m[1] * raw[1] + m[2] * raw[2];
                let v = mixed + luma + s.noise * rng.normal();
                let q = v.round().clamp(0.0, 255.0) as u8;
                row[3 * x + c] = q;
                key = key << 8 | q as usize;
            }
            seen[key >> 6] |= 1 << (key & 63);
        }
        sw.write_all(&row)?;
    }
    sw.finish()?;
    w.finish()?;
    Ok(seen.iter().map(|b| b.count_ones() as usize).sum())
}
