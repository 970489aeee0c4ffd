//! The renderer's calls raced against the anchor, Jakob & Hanika's rgb2spec (the `rgb2spec`
//! crate, its 64³ table for sRGB), in paired rounds: each round times one pass over the queries
//! with every contestant back to back (the order rotating), and each contestant's ratio to
//! rgb2spec is taken per round. On a shared machine whose speed drifts within seconds,
//! sequential benchmarks (criterion's groups) compare different moments; paired rounds compare
//! the same moment.
//!
//! The calls: fetch once, then evaluate at the 4 hero wavelengths of a path sample (a random
//! first wavelength, the others 100 nm apart, wrapping), or at the 81 grid wavelengths. The
//! queries: 4,096 random linear RGB, and every constraint's own RGB ("at the chips").
//! Contestants: the Munsell model (octree), the unconstrained model, this project's sigmoid
//! table 64³, and rgb2spec.
//!
//! `cargo run --release -p uplift-eval --example fetch_ratio [-- ROUNDS [library]]` (default 300
//! rounds). With `library`, the constrained model is the 20,000-swatch synthetic library of
//! issue 10 (a direct field) and the chips its swatches.

use std::hint::black_box;
use std::time::Instant;
use uplift_eval::{hero_wavelengths, random_rgb};
use uplift_formats::{builtin, merge};
use uplift_model::model::{FitConfig, Model};
use uplift_sigmoid::SigmoidTable;
use uplift_spectral::colour::{Gamut, RgbSpace};

/// One method's pass over the queries.
type Pass<'a> = Box<dyn FnMut() + 'a>;

/// Nanoseconds per query of one pass of `f` over `n` queries.
fn time(n: usize, f: &mut Pass<'_>) -> f64 {
    let t = Instant::now();
    f();
    t.elapsed().as_nanos() as f64 / n as f64
}

/// The `q`-quantile of sorted values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Times every contestant against the anchor (the first) in `rounds` paired rounds; prints each
/// one's per-query median and its per-round ratio to the anchor (median, 10–90 %).
fn race(title: &str, n: usize, rounds: usize, contestants: &mut [(&str, Pass<'_>)]) {
    // Warm every one (caches, page tables) before the first round.
    for (_, f) in contestants.iter_mut() {
        f();
    }
    let k = contestants.len();
    let mut ns = vec![Vec::with_capacity(rounds); k];
    for r in 0..rounds {
        let mut round = vec![0.0; k];
        for j in 0..k {
            let c = (r + j) % k;
            round[c] = time(n, &mut contestants[c].1);
        }
        for (c, t) in round.into_iter().enumerate() {
            ns[c].push(t);
        }
    }
    println!("{title}");
    for (c, (name, _)) in contestants.iter().enumerate() {
        let mut t = ns[c].clone();
        t.sort_by(f64::total_cmp);
        let mut ratio: Vec<f64> = ns[c].iter().zip(&ns[0]).map(|(a, b)| a / b).collect();
        ratio.sort_by(f64::total_cmp);
        println!(
            "  {name:<28} {:7.1} ns   {:.2}× rgb2spec (10–90 %: {:.2}–{:.2}×)",
            quantile(&t, 0.5),
            quantile(&ratio, 0.5),
            quantile(&ratio, 0.1),
            quantile(&ratio, 0.9),
        );
    }
}

fn main() {
    let rounds: usize = match std::env::args().nth(1) {
        None => 300,
        Some(a) => match a.parse() {
            Ok(v) if v > 0 => v,
            _ => {
                eprintln!("usage: fetch_ratio [ROUNDS [library]] (a positive count, not {a:?})");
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
    let constrained = Model::fit(&FitConfig::default(), &chips, &|_, _, _| {}).expect("fit");
    let plain = Model::fit(&FitConfig::default(), &[], &|_, _, _| {}).expect("fit");
    let table = SigmoidTable::fit(&space, 64);
    let anchor = rgb2spec::optimize::optimize(rgb2spec::optimize::gamut::Gamut::SRGB, 64)
        .expect("rgb2spec's 64³ sRGB table");
    let points = random_rgb(4096, 7);
    // One hero set per query (the library has more swatches than random points).
    let hero = hero_wavelengths(points.len().max(chips.len()), 11);
    let grid: Vec<f32> = (0..81).map(|i| 380.0 + 5.0 * i as f32).collect();
    let at_chips: Vec<[f64; 3]> = (0..constrained.constraints().len() as u32)
        .filter_map(|k| constrained.constraint_rgb(k))
        .map(|p| p.to_array())
        .collect();
    let kind = constrained.field_kind().name();
    println!(
        "{rounds} paired rounds; {} random RGB, {} chips; constrained model: {} ({kind} field)",
        points.len(),
        at_chips.len(),
        if library {
            "20,000-swatch library"
        } else {
            "Munsell"
        },
    );
    let name = if library {
        "library model"
    } else {
        "Munsell model"
    };
    for (set, pts) in [("random RGB", &points), ("at the chips", &at_chips)] {
        // rgb2spec takes f32 RGB (as a renderer holds it): converted once, outside the timing.
        let pts32: Vec<[f32; 3]> = pts.iter().map(|p| p.map(|v| v as f32)).collect();
        for (what, lambdas) in [("4 hero λ", None), ("81 samples", Some(&grid))] {
            // Each contestant writes into its own buffer.
            let mut outs = vec![[0f32; 81]; 4];
            let [o_anchor, o_model, o_plain, o_table] = &mut outs[..] else {
                unreachable!("four buffers")
            };
            // Ours evaluate the whole grid with `eval_grid` (the C library's `uplift_eval_grid`).
            let whole = lambdas.is_some();
            let wl = |i: usize| -> &[f32] { lambdas.map_or(&hero[i][..], |g| &g[..]) };
            let mut contestants: Vec<(&str, Pass<'_>)> = vec![
                (
                    "rgb2spec (crate)",
                    Box::new(|| {
                        for (i, p) in pts32.iter().enumerate() {
                            let c = anchor.fetch(black_box(*p));
                            for (o, &l) in o_anchor.iter_mut().zip(wl(i)) {
                                *o = rgb2spec::eval_precise(c, l);
                            }
                            black_box(&o_anchor);
                        }
                    }),
                ),
                (
                    name,
                    Box::new(|| {
                        for (i, p) in pts.iter().enumerate() {
                            let l = constrained.fetch(black_box(*p));
                            if whole {
                                l.eval_grid(o_model);
                            } else {
                                l.eval_many(wl(i), o_model);
                            }
                            black_box(&o_model);
                        }
                    }),
                ),
                (
                    "unconstrained model",
                    Box::new(|| {
                        for (i, p) in pts.iter().enumerate() {
                            let l = plain.fetch(black_box(*p));
                            if whole {
                                l.eval_grid(o_plain);
                            } else {
                                l.eval_many(wl(i), o_plain);
                            }
                            black_box(&o_plain);
                        }
                    }),
                ),
                (
                    "sigmoid table 64³ (ours)",
                    Box::new(|| {
                        for (i, p) in pts.iter().enumerate() {
                            let l = table.fetch(black_box(*p));
                            if whole {
                                l.eval_grid(o_table);
                            } else {
                                l.eval_many(wl(i), o_table);
                            }
                            black_box(&o_table);
                        }
                    }),
                ),
            ];
            race(
                &format!("fetch + {what}, {set}"),
                pts.len(),
                rounds,
                &mut contestants,
            );
        }
    }
}
