//! The renderer's call at the chips for an instruction count (a probe, not a benchmark): fetch +
//! 4 hero wavelengths, fetch alone, and rgb2spec's fetch + 4, each in its own never-inlined
//! function over the 1,231 Munsell chips × 50, so that callgrind can count one of them:
//!
//! ```text
//! cargo build --release -p uplift-eval --example fetch_count
//! valgrind --tool=callgrind --toggle-collect='*model_hero*' \
//!     target/release/examples/fetch_count /tmp/munsell.uplift
//! ```
//!
//! Instructions per query are the collected count over 61,550. The model file is written on the
//! first run (a fit) and loaded after, as a renderer would hold it.

use std::hint::black_box;
use std::path::Path;
use uplift_eval::hero_wavelengths;
use uplift_formats::{builtin, merge};
use uplift_model::model::{FitConfig, Model};

/// Passes over the chips.
const REPS: usize = 50;

#[inline(never)]
fn model_hero(m: &Model, pts: &[[f64; 3]], hero: &[[f32; 4]]) -> f32 {
    // As fetch_ratio calls it: the wavelengths as a slice, an 81-sample buffer.
    let mut out = [0f32; 81];
    let mut sum = 0.0;
    for _ in 0..REPS {
        for (p, h) in pts.iter().zip(hero) {
            m.fetch(black_box(*p)).eval_many(&h[..], &mut out);
            sum += black_box(&out)[0];
        }
    }
    sum
}

#[inline(never)]
fn model_fetch(m: &Model, pts: &[[f64; 3]]) -> usize {
    let mut n = 0;
    for _ in 0..REPS {
        for p in pts {
            n += usize::from(black_box(m.fetch(black_box(*p))).hit.modelled);
        }
    }
    n
}

#[inline(never)]
fn anchor_hero(t: &rgb2spec::RGB2Spec, pts: &[[f32; 3]], hero: &[[f32; 4]]) -> f32 {
    let mut sum = 0.0;
    for _ in 0..REPS {
        for (p, h) in pts.iter().zip(hero) {
            let c = t.fetch(black_box(*p));
            let out = h.map(|l| rgb2spec::eval_precise(c, l));
            sum += black_box(out)[0];
        }
    }
    sum
}

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "/tmp/munsell.uplift".into());
    let path = Path::new(&path);
    let m = match Model::load(path) {
        Ok(m) => m,
        Err(_) => {
            let (chips, report) = builtin("munsell").expect("the embedded atlas");
            let chips = merge(vec![(chips, report)]).0;
            let m = Model::fit(&FitConfig::default(), &chips, &|_, _, _| {}).expect("fit");
            m.save(path).expect("the model file");
            m
        }
    };
    let pts: Vec<[f64; 3]> = (0..m.constraints().len() as u32)
        .filter_map(|k| m.constraint_rgb(k))
        .map(|p| p.to_array())
        .collect();
    let hero = hero_wavelengths(pts.len(), 11);
    let which = std::env::args().nth(2).unwrap_or_default();
    if which.is_empty() || which == "model" {
        println!("model fetch + 4: {}", model_hero(&m, &pts, &hero));
        println!("model fetch: {}", model_fetch(&m, &pts));
    }
    if which.is_empty() || which == "rgb2spec" {
        let t = rgb2spec::optimize::optimize(rgb2spec::optimize::gamut::Gamut::SRGB, 64)
            .expect("rgb2spec's 64³ sRGB table");
        let pts32: Vec<[f32; 3]> = pts.iter().map(|p| p.map(|v| v as f32)).collect();
        println!("rgb2spec fetch + 4: {}", anchor_hero(&t, &pts32, &hero));
    }
    println!("{} chips × {REPS}", pts.len());
}
