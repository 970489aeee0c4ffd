//! The fetch + eval ratios of issue 12 (octree Munsell model against the sigmoid table 64³),
//! measured in pairs: each round times one pass over the queries with each method back to back
//! (the order alternating), and the ratio is taken per round. On a shared machine whose speed
//! drifts within seconds, sequential benchmarks (criterion's groups) compare different moments;
//! paired rounds compare the same moment. The queries are those of `benches/query.rs` (group
//! `fetch+eval`): 4,096 random RGB with hero wavelengths, and the 1,231 chips.
//!
//! `cargo run --release -p uplift-eval --example fetch_ratio [-- ROUNDS [library]]` (default 300
//! rounds). With `library`, the model is the 20,000-swatch synthetic library of issue 10
//! (a direct field), the chips its swatches, and the 81-sample passes also time `uplift`.

use std::hint::black_box;
use std::time::Instant;
use uplift_eval::{hero_wavelengths, random_rgb};
use uplift_formats::{builtin, merge};
use uplift_model::model::{FitConfig, Model};
use uplift_sigmoid::SigmoidTable;
use uplift_spectral::colour::{Gamut, RgbSpace};

/// Nanoseconds per query of one pass of `f` over `n` queries.
fn pass(n: usize, f: &mut dyn FnMut()) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_nanos() as f64 / n as f64
}

/// The `q`-quantile of sorted values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Times `octree` against `sigmoid` in `rounds` paired rounds; prints per-query medians and the
/// per-round ratio's median and 10–90 % range.
fn paired(
    name: &str,
    target: Option<f64>,
    n: usize,
    rounds: usize,
    octree: &mut dyn FnMut(),
    sigmoid: &mut dyn FnMut(),
) {
    // Warm both (caches, page tables) before the first round.
    octree();
    sigmoid();
    let (mut o, mut s, mut ratio) = (Vec::new(), Vec::new(), Vec::new());
    for r in 0..rounds {
        let (to, ts) = if r % 2 == 0 {
            let to = pass(n, octree);
            (to, pass(n, sigmoid))
        } else {
            let ts = pass(n, sigmoid);
            (pass(n, octree), ts)
        };
        o.push(to);
        s.push(ts);
        ratio.push(to / ts);
    }
    for v in [&mut o, &mut s, &mut ratio] {
        v.sort_by(f64::total_cmp);
    }
    println!(
        "{name}: octree {:.1} ns, sigmoid {:.1} ns (medians); ratio median {:.2}× (10–90 %: {:.2}–{:.2}×){}",
        quantile(&o, 0.5),
        quantile(&s, 0.5),
        quantile(&ratio, 0.5),
        quantile(&ratio, 0.1),
        quantile(&ratio, 0.9),
        target.map(|t| format!(", target ≤ {t}×")).unwrap_or_default(),
    );
}

fn main() {
    let rounds: usize = match std::env::args().nth(1) {
        None => 300,
        Some(a) => match a.parse() {
            Ok(v) if v > 0 => v,
            _ => {
                eprintln!("usage: fetch_ratio [ROUNDS] (a positive count, not {a:?})");
                std::process::exit(2);
            }
        },
    };
    let library = std::env::args().nth(2).as_deref() == Some("library");
    let space = RgbSpace::new(Gamut::Srgb);
    let chips = if library {
        uplift_eval::synthetic_library(20_000, 2026)
    } else {
        let (chips, report) = builtin("munsell").expect("the embedded atlas");
        merge(vec![(chips, report)]).0
    };
    let munsell = Model::fit(&FitConfig::default(), &chips, &|_, _, _| {}).expect("fit");
    let table = SigmoidTable::fit(&space, 64);
    let points = random_rgb(4096, 7);
    // As the benchmark: a random first wavelength, the others 100 nm apart, wrapping.
    // (One set per query: the library has more swatches than random points.)
    let hero = hero_wavelengths(points.len().max(chips.len()), 11);
    let at_chips: Vec<[f64; 3]> = (0..munsell.constraints().len() as u32)
        .filter_map(|k| munsell.constraint_rgb(k))
        .map(|p| p.to_array())
        .collect();
    println!(
        "{rounds} paired rounds; {} random RGB, {} chips; {} field",
        points.len(),
        at_chips.len(),
        munsell.field_kind().name()
    );
    let (four, grid) = ([0f32; 4], [0f32; 81]);
    for (set, pts, target4, target81) in [
        ("random", &points, Some(1.5), 1.3),
        ("at the chips", &at_chips, None, 1.6),
    ] {
        let (mut a, mut b) = (four, four);
        paired(
            &format!("fetch + 4 λ, {set}"),
            target4,
            pts.len(),
            rounds,
            &mut || {
                for (p, l) in pts.iter().zip(&hero) {
                    munsell.fetch(black_box(*p)).eval_many(l, &mut a);
                    black_box(&a);
                }
            },
            &mut || {
                for (p, l) in pts.iter().zip(&hero) {
                    table.fetch(black_box(*p)).eval_many(l, &mut b);
                    black_box(&b);
                }
            },
        );
        let (mut a, mut b) = (grid, grid);
        paired(
            &format!("fetch + 81, {set}"),
            Some(target81),
            pts.len(),
            rounds,
            &mut || {
                for p in pts.iter() {
                    munsell.fetch(black_box(*p)).eval_grid(&mut a);
                    black_box(&a);
                }
            },
            &mut || {
                for p in pts.iter() {
                    table.fetch(black_box(*p)).eval_grid(&mut b);
                    black_box(&b);
                }
            },
        );
        if library {
            let (mut a, mut b) = (grid, grid);
            paired(
                &format!("uplift 81, {set}"),
                Some(2.0),
                pts.len(),
                rounds,
                &mut || {
                    for p in pts.iter() {
                        munsell.uplift(black_box(*p), &mut a);
                        black_box(&a);
                    }
                },
                &mut || {
                    for p in pts.iter() {
                        table.fetch(black_box(*p)).eval_grid(&mut b);
                        black_box(&b);
                    }
                },
            );
        }
    }
}
