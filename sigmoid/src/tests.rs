//! Tests of the sigmoid baseline.

use crate::curve::*;
use crate::table::*;
use glam::DVec3;
use rand::{Rng, SeedableRng};
use std::sync::OnceLock;
use uplift_spectral::colour::RgbSpace;
use uplift_spectral::colour::{delta_e2000, Gamut, Lab};
use uplift_spectral::spectrum::{wavelength, Samples, N_SAMPLES};

fn space() -> &'static RgbSpace {
    static S: OnceLock<RgbSpace> = OnceLock::new();
    S.get_or_init(|| RgbSpace::new(Gamut::Srgb))
}

fn table16() -> &'static SigmoidTable {
    static T: OnceLock<SigmoidTable> = OnceLock::new();
    T.get_or_init(|| SigmoidTable::fit(space(), 16))
}

fn grid_t() -> [f32; N_SAMPLES] {
    std::array::from_fn(|i| normalised_wavelength(wavelength(i)) as f32)
}

/// ΔE2000 (avg, max) of the D65 round trip over `n` random linear RGB values; checks [0, 1].
fn round_trip(table: &SigmoidTable, n: usize, seed: u64) -> (f64, f64) {
    let space = space();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let mut out = [0.0f32; N_SAMPLES];
    let (mut sum, mut max) = (0.0, 0.0f64);
    for _ in 0..n {
        let rgb: [f64; 3] = std::array::from_fn(|_| rng.random::<f64>());
        table.eval_into(rgb, &mut out);
        assert!(
            out.iter().all(|v| (0.0..=1.0).contains(v)),
            "{rgb:?}: {out:?}"
        );
        let spectrum: Samples = std::array::from_fn(|i| out[i] as f64);
        let want = space.lab_of_rgb(DVec3::from_array(rgb));
        let got = Lab::from_xyz(space.light.xyz(&spectrum), space.light.white());
        let de = delta_e2000(want, got);
        sum += de;
        max = max.max(de);
    }
    (sum / n as f64, max)
}

#[test]
fn eval_stays_in_unit_interval_for_any_coefficients() {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let t = grid_t();
    let mut out = [0.0f32; N_SAMPLES];
    let specials = [
        0.0,
        1e300,
        -1e300,
        f64::MAX,
        -f64::MAX,
        f64::INFINITY,
        -f64::INFINITY,
        f64::NAN,
    ];
    for n in 0..20_000 {
        let c: [f64; 3] = std::array::from_fn(|_| {
            if n % 10 == 0 {
                specials[rng.random_range(0..specials.len())]
            } else {
                let mag = 10f64.powf(rng.random_range(-3.0..300.0));
                if rng.random::<bool>() {
                    mag
                } else {
                    -mag
                }
            }
        });
        let s = Sigmoid { c };
        for i in 0..N_SAMPLES {
            let v = s.eval(wavelength(i));
            assert!((0.0..=1.0).contains(&v), "{c:?} at {i}: {v}");
        }
        let lambda = rng.random_range(300.0..900.0);
        assert!((0.0..=1.0).contains(&s.eval(lambda)));
        eval_f32(c.map(|v| v as f32), &t, &mut out);
        assert!(
            out.iter().all(|v| (0.0..=1.0).contains(v)),
            "{c:?}: {out:?}"
        );
    }
}

#[test]
fn stable_form_matches_the_textbook_one() {
    for i in -4000..=4000 {
        let x = i as f64 / 100.0;
        let naive = 0.5 + x / (2.0 * (1.0 + x * x).sqrt());
        assert!((sigmoid(x) - naive).abs() < 1e-15, "{x}");
        assert!((sigmoid(x) + sigmoid(-x) - 1.0).abs() < 1e-15);
    }
    // The dark tail keeps its relative precision where the textbook form cancels.
    let x = -1e6;
    assert!((sigmoid(x) / (0.25 / (x * x)) - 1.0).abs() < 1e-9);
    assert_eq!(sigmoid(f64::NEG_INFINITY), 0.0);
    assert_eq!(sigmoid(f64::INFINITY), 1.0);
    assert_eq!(sigmoid(f64::NAN), 0.5);
    let t = grid_t();
    let mut out = [0.0f32; N_SAMPLES];
    for c in [
        [3.0f32, -2.0, 0.5],
        [-50.0, 40.0, -5.0],
        [200.0, -210.0, 40.0],
    ] {
        eval_f32(c, &t, &mut out);
        let s = Sigmoid {
            c: c.map(|v| v as f64),
        };
        for (i, &o) in out.iter().enumerate() {
            assert!((o as f64 - s.eval(wavelength(i))).abs() < 1e-5, "{c:?} {i}");
        }
    }
}

#[test]
fn fit_reproduces_colour_and_grey() {
    let space = space();
    for target in [
        DVec3::new(0.6, 0.2, 0.1),
        DVec3::splat(0.3),
        DVec3::new(0.05, 0.3, 0.8),
    ] {
        let (s, d) = fit_sigmoid(space, target, [0.0; 3]);
        let back = space.rgb(&s.eval_grid());
        assert!(
            d < 1e-5 && (back - target).length() < 1e-5,
            "{target}: {s:?} {d} {back}"
        );
    }
    let (s, _) = fit_sigmoid(space, DVec3::splat(0.3), [0.0; 3]);
    assert!(s.c[0].abs() < 1e-3 && s.c[1].abs() < 1e-3, "{s:?}");
}

#[test]
fn constants_are_exact() {
    let t = table16();
    let mut out = [0.5f32; N_SAMPLES];
    t.eval_into([0.0; 3], &mut out);
    assert!(out.iter().all(|&v| v == 0.0), "{out:?}");
    t.eval_into([1.0; 3], &mut out);
    assert!(out.iter().all(|&v| v == 1.0), "{out:?}");
    assert!(Sigmoid::constant(0.0).eval_grid().iter().all(|&v| v == 0.0));
    assert!(Sigmoid::constant(1.0).eval_grid().iter().all(|&v| v == 1.0));
    for v in [1e-6, 0.18, 0.5, 0.9] {
        let g = Sigmoid::constant(v).eval_grid();
        assert!(g.iter().all(|s| (s - v).abs() < 1e-12), "{v}");
        t.eval_into([v; 3], &mut out);
        assert!(out.iter().all(|&s| (s as f64 - v).abs() < 1e-6), "{v}");
    }
}

#[test]
fn nan_and_out_of_range_inputs_do_not_panic() {
    let t = table16();
    let mut out = [0.0f32; N_SAMPLES];
    assert_eq!(
        t.coefficients([f64::NAN, 0.5, 2.0]),
        t.coefficients([0.0, 0.5, 1.0])
    );
    t.eval_into([f64::NAN; 3], &mut out);
    assert!(out.iter().all(|&v| v == 0.0));
    t.eval_into([f64::INFINITY, f64::NEG_INFINITY, 0.3], &mut out);
    assert!(out.iter().all(|v| (0.0..=1.0).contains(v)));
    let (s, d) = fit_sigmoid(
        space(),
        DVec3::new(f64::NAN, 0.2, 0.1),
        [f64::NAN, 0.0, 0.0],
    );
    assert!(d.is_finite() && s.c.iter().all(|v| v.is_finite()));
    assert_eq!(
        Sigmoid {
            c: [f64::NAN, 0.0, 0.0]
        }
        .eval(500.0),
        0.5
    );
    assert_eq!(Sigmoid { c: [0.0; 3] }.eval(f64::NAN), 0.5);
}

#[test]
fn small_table_round_trips_under_d65() {
    // Trilinear interpolation of the coefficients is the error here, falling ~4× per doubling
    // of res: measured avg 0.20 at res 16, 0.085 at 24, 0.046 at 32, 0.011 at 64.
    let t = table16();
    assert_eq!(t.res(), 16);
    assert_eq!(t.bytes(), 3 * 16 * 16 * 16 * 3 * 4 + 16 * 8);
    assert!(t.worst_distance() < 1e-5, "{}", t.worst_distance());
    let (avg, max) = round_trip(t, 500, 1);
    assert!(avg < 0.25 && max < 4.0, "avg {avg}, max {max}");
}

#[test]
fn res32_table_round_trips_under_d65_within_a_tenth() {
    let t = SigmoidTable::fit(space(), 32);
    assert!(t.worst_distance() < 1e-5, "{}", t.worst_distance());
    let (avg, max) = round_trip(&t, 500, 1);
    assert!(avg < 0.1, "avg {avg}, max {max}");
}

#[test]
fn table_reproduces_its_nodes() {
    // At a node the lookup returns the fitted entry, whose colour is the node's target.
    let t = table16();
    let space = space();
    let (k, j, i) = (12, 5, 9);
    let z = t.scale[k];
    let rgb = [z * 9.0 / 15.0, z * 5.0 / 15.0, z];
    let e = ((2 * 16 + k) * 16 + j) * 16 + i;
    let want: [f64; 3] = std::array::from_fn(|c| t.data[3 * e + c] as f64);
    let got = t.coefficients(rgb);
    for c in 0..3 {
        assert!(
            (got[c] - want[c]).abs() <= 1e-6 * want[c].abs().max(1.0),
            "{got:?} {want:?}"
        );
    }
    let back = space.rgb(&Sigmoid { c: got }.eval_grid());
    assert!((back - DVec3::from_array(rgb)).length() < 1e-4, "{back}");
}

#[test]
fn fetch_eval_matches_eval_into() {
    let t = table16();
    let mut rng = rand_pcg::Pcg64::seed_from_u64(3);
    let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
    for _ in 0..200 {
        let rgb: [f64; 3] = std::array::from_fn(|_| rng.random::<f64>());
        t.eval_into(rgb, &mut a);
        let l = t.fetch(rgb);
        l.eval_grid(&mut b);
        assert_eq!(a, b);
        let lambdas = [380.0f32, 452.5, 780.0];
        let mut many = [0f32; 3];
        l.eval_many(&lambdas, &mut many);
        let s = t.sigmoid(rgb);
        for (&lambda, &v) in lambdas.iter().zip(&many) {
            assert!(
                (v as f64 - s.eval(lambda as f64)).abs() < 1e-5,
                "{rgb:?} {lambda}"
            );
        }
        assert!((many[0] - a[0]).abs() < 1e-6 && (many[2] - a[80]).abs() < 1e-6);
    }
}

/// `cargo test --release -p uplift-sigmoid --lib -- --ignored --nocapture`
#[test]
#[ignore = "report: fits the res-64 table (seconds in release)"]
fn report_res64() {
    let space = space();
    let start = std::time::Instant::now();
    let t = SigmoidTable::fit(space, 64);
    let secs = start.elapsed().as_secs_f64();
    let (avg, max) = round_trip(&t, 5000, 2);
    println!(
        "res 64: fit {secs:.2} s, {} bytes, failures >1e-6: {}, >1e-4: {}, >1e-3: {}, worst {:.3e}; \
         D65 round trip over 5000: ΔE2000 avg {avg:.4}, max {max:.4}",
        t.bytes(),
        t.failures(1e-6),
        t.failures(1e-4),
        t.failures(1e-3),
        t.worst_distance()
    );
}
