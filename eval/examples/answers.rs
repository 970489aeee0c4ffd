//! Fingerprints of the answers, so that a change meant to keep them (a refactor, a faster
//! path) can be checked to keep them bit for bit: FNV-1a over the `f32` bits of the spectra at
//! 20,000 random linear RGB (seed 99), and over the model files' sections but the fit report.
//!
//! - the default model (Munsell matt atlas, sRGB, default fit settings): its answers and its file;
//! - the sigmoid baseline table (64³, sRGB);
//! - the 20,000-swatch synthetic library (seed 2026) with the default (direct) field: the
//!   same figure the `library` example prints.
//!
//! `cargo run --release -p uplift-eval --example answers` (about a minute on two cores).

use uplift_eval::{random_rgb, synthetic_library};
use uplift_model::model::{FitConfig, Model};
use uplift_sigmoid::SigmoidTable;
use uplift_spectral::spectrum::N_SAMPLES;

/// FNV-1a over a stream of 64-bit words.
struct Fnv(u64);

impl Fnv {
    fn new() -> Fnv {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn add(&mut self, v: u64) {
        self.0 = (self.0 ^ v).wrapping_mul(0x100_0000_01b3);
    }
}

fn answers(eval: impl Fn([f64; 3], &mut [f32; N_SAMPLES])) -> u64 {
    let mut sum = Fnv::new();
    for rgb in random_rgb(20_000, 99) {
        let mut s = [0f32; N_SAMPLES];
        eval(rgb, &mut s);
        for v in s {
            sum.add(v.to_bits() as u64);
        }
    }
    sum.0
}

/// FNV-1a over a model file's sections, leaving out the fit report (`REPT`): it holds the fit's
/// wall-clock seconds, which differ from run to run.
fn file(b: &[u8]) -> u64 {
    let mut sum = Fnv::new();
    let mut at = 24; // magic, version, payload length, CRC-32
    while at + 12 <= b.len() {
        let tag = &b[at..at + 4];
        let len = u64::from_le_bytes(b[at + 4..at + 12].try_into().unwrap()) as usize;
        let end = (at + 12 + len).min(b.len());
        if tag != b"REPT" {
            for &x in &b[at..end] {
                sum.add(x as u64);
            }
        }
        at = end;
    }
    sum.0
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let munsell = uplift_formats::defaults::fit_default_model(&|_, _, _| {})?;
    println!(
        "munsell answers {:016x}",
        answers(|rgb, s| {
            munsell.uplift(rgb, s);
        })
    );
    println!("munsell file    {:016x}", file(&munsell.to_bytes()?));

    let table = SigmoidTable::fit(munsell.space(), 64);
    println!(
        "sigmoid answers {:016x}",
        answers(|rgb, s| table.eval_into(rgb, s))
    );

    let library = synthetic_library(20_000, 2026);
    let direct = Model::fit(&FitConfig::default(), &library, &|_, _, _| {})?;
    println!(
        "library answers {:016x}",
        answers(|rgb, s| {
            direct.uplift(rgb, s);
        })
    );
    println!("library file    {:016x}", file(&direct.to_bytes()?));
    Ok(())
}
