//! The C API's cost over the Rust API: the same fetch + 4 λ and fetch + 81 through
//! `uplift_fetch`/`uplift_eval_many`/`uplift_eval_grid` and through `Model::fetch`.
//!
//! `cargo bench -p uplift-capi --bench overhead -- --measurement-time 2 --warm-up-time 1`. Setup fits
//! the Munsell model (about 6 s) and writes it to a temporary file for `uplift_model_load`.
//!
//! Times are the benchmark thread's CPU time (Linux; wall time elsewhere): on a shared machine
//! wall time also counts the slices other processes run in, which swamps a few-ns difference.

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{black_box, criterion_group, criterion_main, Criterion, Throughput};
use uplift::*;
use uplift_formats::{builtin, merge};
use uplift_model::model::FitConfig;
use uplift_model::samples::random_rgb;
use uplift_model::Model;

/// The calling thread's CPU time, ns (`CLOCK_THREAD_CPUTIME_ID`).
#[cfg(target_os = "linux")]
fn thread_ns() -> u64 {
    #[repr(C)]
    struct Timespec {
        sec: i64,
        nsec: i64,
    }
    extern "C" {
        fn clock_gettime(clock: i32, ts: *mut Timespec) -> i32;
    }
    const CLOCK_THREAD_CPUTIME_ID: i32 = 3;
    let mut ts = Timespec { sec: 0, nsec: 0 };
    // SAFETY: a valid clock id and a writable timespec.
    let rc = unsafe { clock_gettime(CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    assert_eq!(rc, 0, "clock_gettime(CLOCK_THREAD_CPUTIME_ID)");
    ts.sec as u64 * 1_000_000_000 + ts.nsec as u64
}

#[cfg(not(target_os = "linux"))]
fn thread_ns() -> u64 {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START
        .get_or_init(std::time::Instant::now)
        .elapsed()
        .as_nanos() as u64
}

/// Criterion's measurement by [`thread_ns`], shown as durations.
struct ThreadTime;

impl Measurement for ThreadTime {
    type Intermediate = u64;
    type Value = u64;
    fn start(&self) -> u64 {
        thread_ns()
    }
    fn end(&self, start: u64) -> u64 {
        thread_ns() - start
    }
    fn add(&self, a: &u64, b: &u64) -> u64 {
        a + b
    }
    fn zero(&self) -> u64 {
        0
    }
    fn to_f64(&self, v: &u64) -> f64 {
        *v as f64
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        static WALL: WallTime = WallTime;
        WALL.formatter()
    }
}

fn bench(c: &mut Criterion<ThreadTime>) {
    let (chips, report) = builtin("munsell").expect("atlas");
    let (chips, _) = merge(vec![(chips, report)]);
    let model = Model::fit(&FitConfig::default(), &chips, &|_, _, _| {}).expect("fit");
    let path = std::env::temp_dir().join(format!("uplift-overhead-{}.uplift", std::process::id()));
    model.save(&path).expect("save");
    let cpath = std::ffi::CString::new(path.to_string_lossy().as_bytes()).expect("path");
    let mut status = UpliftStatus::UPLIFT_OK;
    // SAFETY: a valid C string and status slot.
    let cmodel = unsafe { uplift_model_load(cpath.as_ptr(), &mut status) };
    assert!(!cmodel.is_null(), "{status:?}");
    let _ = std::fs::remove_file(&path);

    let points: Vec<[f32; 3]> = random_rgb(4096, 7)
        .into_iter()
        .map(|p| p.map(|v| v as f32))
        .collect();
    // A run-time slice on both sides: with a fixed-size array the Rust call's only call site
    // passes length 4, and LLVM compiles `Lookup::eval_many` for exactly 4 wavelengths (unrolled,
    // no length checks), which no caller through the C ABI can get (10–20 ns of the old gap).
    let hero = [412.0f32, 512.0, 612.0, 712.0];
    let lambdas: &[f32] = black_box(&hero[..]);
    let mut g = c.benchmark_group("capi");
    g.throughput(Throughput::Elements(points.len() as u64));
    let mut four = [0f32; 4];
    let mut grid = [0f32; 81];
    g.bench_function("rust, checked query + 4 λ", |b| {
        b.iter(|| {
            for p in &points {
                let rgb = uplift_model::model::RgbInput::Linear(p.map(f64::from));
                if let Ok(l) = model.query(black_box(rgb)) {
                    l.eval_many(lambdas, black_box(&mut four[..]));
                }
                black_box(&four);
            }
        })
    });
    // SAFETY (both C loops): a loaded model, valid pointers, a lookup filled before use.
    let mut lookup: UpliftLookup = unsafe { std::mem::zeroed() };
    g.bench_function("C, uplift_fetch + uplift_eval_many 4 λ", |b| {
        b.iter(|| {
            for p in &points {
                unsafe {
                    if uplift_fetch(cmodel, black_box(p).as_ptr(), UPLIFT_LINEAR, &mut lookup)
                        == UpliftStatus::UPLIFT_OK
                    {
                        uplift_eval_many(
                            &lookup,
                            lambdas.as_ptr(),
                            lambdas.len(),
                            four.as_mut_ptr(),
                        );
                    }
                }
                black_box(&four);
            }
        })
    });
    g.bench_function("rust, checked query + 81", |b| {
        b.iter(|| {
            for p in &points {
                let rgb = uplift_model::model::RgbInput::Linear(p.map(f64::from));
                if let Ok(l) = model.query(black_box(rgb)) {
                    l.eval_grid(&mut grid);
                }
                black_box(&grid);
            }
        })
    });
    g.bench_function("C, uplift_fetch + uplift_eval_grid", |b| {
        b.iter(|| {
            for p in &points {
                unsafe {
                    if uplift_fetch(cmodel, black_box(p).as_ptr(), UPLIFT_LINEAR, &mut lookup)
                        == UpliftStatus::UPLIFT_OK
                    {
                        uplift_eval_grid(&lookup, grid.as_mut_ptr());
                    }
                }
                black_box(&grid);
            }
        })
    });
    // One colour again and again: everything in cache, so the difference is the calls' own cost.
    let hot = vec![[0.3f32, 0.5, 0.7]; points.len()];
    g.bench_function("rust, checked query + 4 λ, one colour (cache-hot)", |b| {
        b.iter(|| {
            for p in &hot {
                let rgb = uplift_model::model::RgbInput::Linear(p.map(f64::from));
                if let Ok(l) = model.query(black_box(rgb)) {
                    l.eval_many(lambdas, black_box(&mut four[..]));
                }
                black_box(&four);
            }
        })
    });
    g.bench_function(
        "C, uplift_fetch + uplift_eval_many 4 λ, one colour (cache-hot)",
        |b| {
            b.iter(|| {
                for p in &hot {
                    unsafe {
                        if uplift_fetch(cmodel, black_box(p).as_ptr(), UPLIFT_LINEAR, &mut lookup)
                            == UpliftStatus::UPLIFT_OK
                        {
                            uplift_eval_many(
                                &lookup,
                                lambdas.as_ptr(),
                                lambdas.len(),
                                four.as_mut_ptr(),
                            );
                        }
                    }
                    black_box(&four);
                }
            })
        },
    );
    g.finish();
    // SAFETY: loaded above, freed once.
    unsafe { uplift_model_free(cmodel) };
}

criterion_group! {
    name = benches;
    config = Criterion::default().with_measurement(ThreadTime);
    targets = bench
}
criterion_main!(benches);
