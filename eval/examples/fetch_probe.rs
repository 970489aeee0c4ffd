//! Where fetch time goes (a probe, not a benchmark): fetch alone vs fetch + eval, random and at
//! the chips. `cargo run --release -p uplift-eval --example fetch_probe`.
use std::hint::black_box;
use std::time::Instant;
use uplift_eval::random_rgb;
use uplift_formats::{builtin, merge};
use uplift_model::model::{FitConfig, Model};

fn time(name: &str, n: usize, f: impl Fn()) {
    f();
    let reps = 200;
    let t = Instant::now();
    for _ in 0..reps {
        f();
    }
    println!(
        "{name}: {:.1} ns",
        t.elapsed().as_nanos() as f64 / (reps * n) as f64
    );
}

fn main() {
    let (chips, report) = builtin("munsell").expect("atlas");
    let (chips, _) = merge(vec![(chips, report)]);
    let m = Model::fit(&FitConfig::default(), &chips, &|_, _, _| {}).expect("fit");
    let points = random_rgb(4096, 7);
    let at: Vec<[f64; 3]> = (0..m.constraints().len() as u32)
        .filter_map(|k| m.constraint_rgb(k))
        .map(|p| p.to_array())
        .collect();
    let depths: Vec<u8> = at
        .iter()
        .map(|p| m.tree().leaf_depth(m.tree().locate(*p).leaf))
        .collect();
    println!(
        "{}",
        std::fs::read_to_string("/proc/self/smaps_rollup")
            .unwrap_or_default()
            .lines()
            .filter(|l| l.contains("AnonHuge"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    println!(
        "nodes {}, leaves {}, chip leaf depth max {}",
        m.tree().node_count(),
        m.tree().leaves().len(),
        depths.iter().max().unwrap()
    );
    // Random colours split by where their lookup ends: a grid-level leaf (the fast path, one
    // table) or a deeper leaf (the walk down the tree, then the leaf table).
    let grid_depth = m.tree().grid_depth() as u8;
    let (plain, deep): (Vec<[f64; 3]>, Vec<[f64; 3]>) = points
        .iter()
        .partition(|p| m.tree().leaf_depth(m.tree().locate(**p).leaf) == grid_depth);
    println!(
        "random: {} in grid-level leaves, {} deeper",
        plain.len(),
        deep.len()
    );
    for (name, pts) in [
        ("random", &points),
        ("random grid-level", &plain),
        ("random deeper", &deep),
        ("chips", &at),
    ] {
        time(&format!("{name} locate"), pts.len(), || {
            for p in pts.iter() {
                black_box(m.tree().locate(black_box(*p)));
            }
        });
        time(&format!("{name} fetch"), pts.len(), || {
            for p in pts.iter() {
                black_box(m.fetch(black_box(*p)).hit);
            }
        });
        time(&format!("{name} fetch+eval(550)"), pts.len(), || {
            for p in pts.iter() {
                black_box(m.fetch(black_box(*p)).eval(550.0));
            }
        });
        let hero = [412.0f32, 512.0, 612.0, 712.0];
        time(&format!("{name} fetch+4λ"), pts.len(), || {
            let mut four = [0f32; 4];
            for p in pts.iter() {
                m.fetch(black_box(*p)).eval_many(&hero, &mut four);
                black_box(&four);
            }
        });
        time(&format!("{name} fetch+4λ, no prefetch"), pts.len(), || {
            let mut four = [0f32; 4];
            for p in pts.iter() {
                let l = m.fetch(black_box(*p));
                for (o, &h) in four.iter_mut().zip(&hero) {
                    *o = l.eval(h);
                }
                black_box(&four);
            }
        });
        time(&format!("{name} fetch+grid"), pts.len(), || {
            let mut out = [0f32; 81];
            for p in pts.iter() {
                m.fetch(black_box(*p)).eval_grid(&mut out);
                black_box(&out);
            }
        });
        let looks: Vec<_> = pts.iter().map(|p| m.fetch(*p)).collect();
        let tiny = looks
            .iter()
            .filter(|l| match &l.source {
                uplift_model::model::Source::Corners(c) => {
                    c.weight().iter().any(|&w| w != 0.0 && w.abs() < 1e-30)
                }
                _ => false,
            })
            .count();
        println!("{name}: {tiny} lookups with tiny weights");
        time(
            &format!("{name} grid only (lookups precomputed)"),
            pts.len(),
            || {
                let mut out = [0f32; 81];
                for l in looks.iter() {
                    l.eval_grid(&mut out);
                    black_box(&out);
                }
            },
        );
        time(
            &format!("{name} 4λ only, one lookup repeated"),
            pts.len(),
            || {
                let mut four = [0f32; 4];
                for _ in looks.iter() {
                    black_box(&looks[0]).eval_many(&hero, &mut four);
                    black_box(&four);
                }
            },
        );
        time(
            &format!("{name} 4λ only (lookups precomputed)"),
            pts.len(),
            || {
                let mut four = [0f32; 4];
                for l in looks.iter() {
                    l.eval_many(&hero, &mut four);
                    black_box(&four);
                }
            },
        );
        time(
            &format!("{name} grid only, one lookup repeated"),
            pts.len(),
            || {
                let mut out = [0f32; 81];
                for _ in looks.iter() {
                    black_box(&looks[0]).eval_grid(&mut out);
                    black_box(&out);
                }
            },
        );
    }
}
