//! In-process query speed: RGB → 81-sample spectrum, octree models against the sigmoid table,
//! and rgb2spec's fetch + eval at 4 hero wavelengths or the whole grid (group `fetch+eval`).
//!
//! `cargo bench -p uplift-eval --bench query`. Setup fits the models (about 20 s in all).

use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use uplift_eval::{hero_wavelengths, random_rgb};
use uplift_formats::{builtin, merge};
use uplift_model::model::{FitConfig, Model};
use uplift_sigmoid::SigmoidTable;
use uplift_spectral::colour::{Gamut, RgbSpace};

fn bench(c: &mut Criterion) {
    let space = RgbSpace::new(Gamut::Srgb);
    let points = random_rgb(4096, 7);
    let unconstrained = Model::fit(&FitConfig::default(), &[], &|_, _, _| {}).expect("fit");
    let (chips, report) = builtin("munsell").expect("atlas");
    let (chips, _) = merge(vec![(chips, report)]);
    let munsell = Model::fit(&FitConfig::default(), &chips, &|_, _, _| {}).expect("fit");
    let table = SigmoidTable::fit(&space, 64);

    let mut g = c.benchmark_group("uplift");
    g.throughput(Throughput::Elements(points.len() as u64));
    let mut out = [0f32; 81];
    g.bench_function("sigmoid table 64^3", |b| {
        b.iter(|| {
            for p in &points {
                table.eval_into(black_box(*p), &mut out);
                black_box(&out);
            }
        })
    });
    g.bench_function("octree unconstrained 32^3", |b| {
        b.iter(|| {
            for p in &points {
                black_box(unconstrained.uplift(black_box(*p), &mut out));
                black_box(&out);
            }
        })
    });
    g.bench_function("octree munsell-constrained", |b| {
        b.iter(|| {
            for p in &points {
                black_box(munsell.uplift(black_box(*p), &mut out));
                black_box(&out);
            }
        })
    });
    // Queries concentrated on the constraints (a Munsell page texture): the deepest leaves.
    let at_chips: Vec<[f64; 3]> = (0..munsell.constraints().len() as u32)
        .filter_map(|k| munsell.constraint_rgb(k))
        .map(|p| p.to_array())
        .collect();
    g.throughput(Throughput::Elements(at_chips.len() as u64));
    g.bench_function("octree munsell-constrained, at the chips", |b| {
        b.iter(|| {
            for p in &at_chips {
                black_box(munsell.uplift(black_box(*p), &mut out));
                black_box(&out);
            }
        })
    });
    g.bench_function("sigmoid table 64^3, at the chips", |b| {
        b.iter(|| {
            for p in &at_chips {
                table.eval_into(black_box(*p), &mut out);
                black_box(&out);
            }
        })
    });
    g.finish();

    // rgb2spec's calls: fetch once, then eval at the 4 hero wavelengths of a path sample (a
    // random first wavelength, the others 100 nm apart, wrapping), or the whole 81-sample grid.
    let hero = hero_wavelengths(points.len(), 11);
    let mut g = c.benchmark_group("fetch+eval");
    g.throughput(Throughput::Elements(points.len() as u64));
    let mut four = [0f32; 4];
    g.bench_function("sigmoid table 64^3, fetch + 4 λ", |b| {
        b.iter(|| {
            for (p, l) in points.iter().zip(&hero) {
                table.fetch(black_box(*p)).eval_many(l, &mut four);
                black_box(&four);
            }
        })
    });
    g.bench_function("octree munsell, fetch + 4 λ", |b| {
        b.iter(|| {
            for (p, l) in points.iter().zip(&hero) {
                munsell.fetch(black_box(*p)).eval_many(l, &mut four);
                black_box(&four);
            }
        })
    });
    g.bench_function("sigmoid table 64^3, fetch + 81", |b| {
        b.iter(|| {
            for p in &points {
                table.fetch(black_box(*p)).eval_grid(&mut out);
                black_box(&out);
            }
        })
    });
    g.bench_function("octree munsell, fetch + 81", |b| {
        b.iter(|| {
            for p in &points {
                munsell.fetch(black_box(*p)).eval_grid(&mut out);
                black_box(&out);
            }
        })
    });
    g.throughput(Throughput::Elements(at_chips.len() as u64));
    g.bench_function("sigmoid table 64^3, fetch + 81, at the chips", |b| {
        b.iter(|| {
            for p in &at_chips {
                table.fetch(black_box(*p)).eval_grid(&mut out);
                black_box(&out);
            }
        })
    });
    g.bench_function("octree munsell, fetch + 81, at the chips", |b| {
        b.iter(|| {
            for p in &at_chips {
                munsell.fetch(black_box(*p)).eval_grid(&mut out);
                black_box(&out);
            }
        })
    });
    g.bench_function("octree munsell, fetch + 4 λ, at the chips", |b| {
        b.iter(|| {
            for (p, l) in at_chips.iter().zip(&hero) {
                munsell.fetch(black_box(*p)).eval_many(l, &mut four);
                black_box(&four);
            }
        })
    });
    g.bench_function("sigmoid table 64^3, fetch + 4 λ, at the chips", |b| {
        b.iter(|| {
            for (p, l) in at_chips.iter().zip(&hero) {
                table.fetch(black_box(*p)).eval_many(l, &mut four);
                black_box(&four);
            }
        })
    });
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).measurement_time(std::time::Duration::from_secs(4));
    targets = bench
}
criterion_main!(benches);
