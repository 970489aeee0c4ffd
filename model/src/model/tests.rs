//! Unit tests of the model: RGB exactness, constraints, seams, the file, scene models, settings.

use super::*;
use crate::base_grid::FitOptions;
use crate::constraints::Constraint;
use glam::DVec3;
use uplift_spectral::colour::{delta_e76, Colorimeter, Gamut, Illuminant};
use uplift_spectral::spectrum::N_SAMPLES;

fn chip(name: &str, f: impl Fn(f64) -> f64) -> Constraint {
    Constraint {
        name: name.into(),
        source: "test".into(),
        reflectance: std::array::from_fn(|i| f(uplift_spectral::spectrum::wavelength(i))),
    }
}

fn small(constraints: &[Constraint]) -> Model {
    let config = FitConfig {
        base_depth: 3,
        ..Default::default()
    };
    Model::fit(&config, constraints, &|_, _, _| {}).unwrap()
}

fn bumpy(l: f64) -> f64 {
    0.35 + 0.25 * ((l - 380.0) / 37.0).sin() * ((l - 380.0) / 210.0).cos()
}

#[test]
fn unconstrained_round_trip_is_exact_in_rgb() {
    let m = small(&[]);
    let mut s = [0f32; N_SAMPLES];
    for rgb in [
        [0.2, 0.4, 0.6],
        [0.9, 0.1, 0.05],
        [0.001, 0.002, 0.0],
        [1.0, 1.0, 1.0],
        [0.0, 0.0, 0.0],
    ] {
        m.uplift(rgb, &mut s);
        let back = m.space().rgb_f32(&s);
        assert!(
            (back - DVec3::from_array(rgb)).abs().max_element() < 2e-6,
            "{rgb:?} → {back}"
        );
        assert!(s.iter().all(|v| (0.0..=1.0).contains(v)));
    }
}

#[test]
fn constraint_comes_back_exactly_at_its_rgb() {
    let c = chip("bumpy", bumpy);
    let m = small(std::slice::from_ref(&c));
    assert_eq!(m.constraints().len(), 1);
    let p = m.constraint_rgb(0).unwrap();
    let mut s = [0f32; N_SAMPLES];
    let hit = m.uplift(p.to_array(), &mut s);
    assert_eq!(hit.constraint, Some(0));
    let fl11 = Colorimeter::new(&Illuminant::by_name("FL11").unwrap());
    let de = delta_e76(fl11.lab(&c.reflectance), fl11.lab_f32(&s));
    assert!(de < 0.06, "FL11 ΔE76 {de}");
    // Moving away, the RGB stays exact.
    let q = p + DVec3::new(0.01, -0.004, 0.002);
    m.uplift(q.to_array(), &mut s);
    assert!((m.space().rgb_f32(&s) - q).abs().max_element() < 2e-6);
}

#[test]
fn uplift_is_continuous_across_coarse_fine_faces() {
    // Two close constraints force deep leaves next to coarse ones.
    let a = chip("a", bumpy);
    let b = chip("b", |l| (bumpy(l) * 1.02).min(1.0));
    let m = small(&[a, b]);
    let depths = m.tree().depth_histogram();
    assert!(depths.len() > 6, "{depths:?}");
    // Walk finely through the refined region: neighbouring queries must be close.
    let p = m.constraint_rgb(0).unwrap();
    let dir = DVec3::new(0.37, 0.52, -0.21).normalize();
    let (mut prev, mut s) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
    let step = 1e-6;
    let mut worst: f32 = 0.0;
    for k in 0..200_000 {
        let x = (p - dir * 0.1 + dir * (k as f64 * step)).clamp(DVec3::ZERO, DVec3::ONE);
        m.uplift(x.to_array(), &mut s);
        if k > 0 {
            let d = s
                .iter()
                .zip(&prev)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f32::max);
            worst = worst.max(d);
        }
        prev = s;
    }
    assert!(
        worst < 2e-3,
        "largest jump between queries 1e-6 apart: {worst}"
    );
}

#[test]
fn file_round_trip_and_damage() {
    let m = small(&[chip("bumpy", bumpy)]);
    let bytes = m.to_bytes().unwrap();
    let back = Model::from_bytes(&bytes).unwrap();
    let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
    for rgb in [[0.3, 0.2, 0.1], [0.7, 0.7, 0.2]] {
        m.uplift(rgb, &mut a);
        back.uplift(rgb, &mut b);
        assert_eq!(a, b);
    }
    assert!(matches!(
        Model::from_bytes(&bytes[..bytes.len() / 2]),
        Err(ModelError::Truncated(_))
    ));
    assert!(matches!(
        Model::from_bytes(&bytes[..10]),
        Err(ModelError::Truncated(_))
    ));
    let mut flipped = bytes.clone();
    let last = flipped.len() - 7;
    flipped[last] ^= 0x40;
    assert!(matches!(
        Model::from_bytes(&flipped),
        Err(ModelError::Checksum)
    ));
    assert!(matches!(
        Model::from_bytes(b"P6 not a model at all"),
        Err(ModelError::NotAModel)
    ));
    let mut version = bytes.clone();
    version[8] = 99;
    assert!(matches!(
        Model::from_bytes(&version),
        Err(ModelError::Version { found: 99 })
    ));
    let mut extra = bytes;
    extra.push(0);
    assert!(Model::from_bytes(&extra).is_err());
}

#[test]
fn scene_model_matches_the_full_model_inside_and_falls_back_outside() {
    let given = [
        chip("a", bumpy),
        chip("b", |l| (bumpy(l) * 0.6).min(1.0)),
        chip("c", |l| 0.8 - 0.5 * bumpy(l)),
    ];
    let config = FitConfig {
        base_depth: 4,
        ..Default::default()
    };
    let full = Model::fit(&config, &given, &|_, _, _| {}).unwrap();
    let pa = full.constraint_rgb(0).unwrap();
    // A scene around constraint "a": colours within 0.02 of it.
    let colours: Vec<[f64; 3]> = crate::samples::random_rgb(500, 5)
        .into_iter()
        .map(|r| {
            (pa + (DVec3::from_array(r) - 0.5) * 0.04)
                .clamp(DVec3::ZERO, DVec3::ONE)
                .to_array()
        })
        .collect();
    for outside in [OutsidePolicy::Sigmoid, OutsidePolicy::Error] {
        let scene = Scene {
            colours: &colours,
            texels8: &[],
            keep_all_constraints: false,
            outside,
        };
        let m = Model::fit_scene(&config, &given, &scene, &|_, _, _| {}).unwrap();
        let rep = m.data().report.scene.clone().unwrap();
        assert!(rep.modelled_cells < rep.total_cells / 8, "{rep:?}");
        assert!(m.constraints().len() < given.len());
        let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
        for c in &colours {
            let hit = m.uplift(*c, &mut a);
            full.uplift(*c, &mut b);
            assert!(hit.modelled);
            assert!(
                a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits()),
                "{c:?}"
            );
        }
        // Far away: outside the region.
        let far = (DVec3::ONE - pa)
            .clamp(DVec3::splat(0.05), DVec3::splat(0.95))
            .to_array();
        let hit = m.uplift(far, &mut a);
        assert!(!hit.modelled);
        let checked = m.query(RgbInput::Linear(far));
        match outside {
            OutsidePolicy::Sigmoid => assert!(!checked.unwrap().hit.modelled),
            OutsidePolicy::Error => assert!(matches!(checked, Err(QueryError::Unmodelled(_)))),
        }
        match outside {
            OutsidePolicy::Sigmoid => {
                assert!((m.space().rgb_f32(&a) - DVec3::from_array(far)).length() < 1e-4)
            }
            OutsidePolicy::Error => assert!(a.iter().all(|v| *v == 0.0)),
        }
        // The file keeps the region and the policy.
        let back = Model::from_bytes(&m.to_bytes().unwrap()).unwrap();
        assert_eq!(back.outside_policy(), outside);
        assert!(!back.uplift(far, &mut a).modelled);
    }
}

/// Every texel of a scene answers with the full model's bits (from the fit and from its file),
/// though the scene model keeps a few of many crowded constraints: texels in a block of
/// 8-bit colours around one of them, crossing base cells, and texels that snap to a chip, with
/// long supports and with supports too short to reach the texels snapping to their chip.
#[test]
fn scene_texels_have_the_full_models_bits() {
    // Chips 48.. are near twins of chips 16..24 (0.4 % darker), so those leaves are far smaller
    // than an 8-bit step.
    let given: Vec<Constraint> = (0..56)
        .map(|k| {
            let (j, dim) = if k < 48 { (k, 1.0) } else { (k - 32, 0.996) };
            let (c, w) = (420.0 + 6.5 * j as f64, 18.0 + (j % 5) as f64 * 9.0);
            let (lo, hi) = (0.05 + 0.01 * (j % 7) as f64, 0.55 + 0.05 * (j % 8) as f64);
            chip(&format!("c{k}"), move |l| {
                dim * (lo + (hi - lo) / (1.0 + (-(l - c) / w).exp()))
            })
        })
        .collect();
    // The default support, and one too short to reach the texels a chip's 8-bit value decodes
    // to (they still snap to it).
    for influence in [FitConfig::default().influence, 0.0005] {
        let config = FitConfig {
            base_depth: 4,
            influence,
            ..Default::default()
        };
        let full = Model::fit(&config, &given, &|_, _, _| {}).unwrap();
        let centre = to_srgb8(full.constraint_rgb(20).unwrap());
        let mut texels: Vec<[u8; 3]> = (0..full.constraints().len() as u32)
            .map(|k| to_srgb8(full.constraint_rgb(k).unwrap()))
            .filter(|q| (0..3).all(|a| q[a].abs_diff(centre[a]) < 40))
            .collect();
        for d in 0..1000u32 {
            let step = |v: u32| (v % 10) as i32 * 7 - 32;
            let off = [step(d), step(d / 10), step(d / 100)];
            texels.push(std::array::from_fn(|a| {
                (centre[a] as i32 + off[a]).clamp(0, 255) as u8
            }));
        }
        let scene = Scene {
            colours: &[],
            texels8: &texels,
            keep_all_constraints: false,
            outside: OutsidePolicy::Sigmoid,
        };
        let m = Model::fit_scene(&config, &given, &scene, &|_, _, _| {}).unwrap();
        let back = Model::from_bytes(&m.to_bytes().unwrap()).unwrap();
        let rep = m.data().report.scene.clone().unwrap();
        assert!(rep.modelled_cells < rep.total_cells / 4, "{rep:?}");
        assert!(m.constraints().len() < full.constraints().len());
        let (mut a, mut b, mut c) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES], [0f32; N_SAMPLES]);
        let mut snapped = 0;
        for q in &texels {
            let hit = m.uplift_srgb8(*q, &mut a);
            back.uplift_srgb8(*q, &mut c);
            let want = full.uplift_srgb8(*q, &mut b);
            assert!(hit.modelled);
            snapped += want.constraint.is_some() as usize;
            let name = |m: &Model, h: Hit| {
                h.constraint
                    .and_then(|k| m.constraint_name(k).map(String::from))
            };
            assert_eq!(name(&m, hit), name(&full, want), "{q:?}");
            for (s, t) in [(&a, &b), (&c, &b)] {
                assert!(
                    s.iter().zip(t).all(|(x, y)| x.to_bits() == y.to_bits()),
                    "{q:?}"
                );
            }
        }
        assert!(snapped > 0, "some texels snap to a chip");
    }
}

#[test]
fn bad_settings_are_errors() {
    for config in [
        FitConfig {
            base_depth: 0,
            ..Default::default()
        },
        FitConfig {
            base_depth: 9,
            ..Default::default()
        },
        FitConfig {
            influence: 0.0,
            ..Default::default()
        },
        FitConfig {
            fit: FitOptions {
                threshold: f64::NAN,
                max_iters: 5,
            },
            ..Default::default()
        },
    ] {
        assert!(matches!(
            Model::fit(&config, &[], &|_, _, _| {}),
            Err(ModelError::Config(_))
        ));
    }
}

#[test]
fn fetch_eval_matches_uplift_and_the_interpolated_grid() {
    let m = small(&[chip("bumpy", bumpy)]);
    let p = m.constraint_rgb(0).unwrap().to_array();
    // Nine wavelengths (not a multiple of four), NaN and both ends of the range among them.
    let lambdas: Vec<f32> = vec![
        380.0,
        382.5,
        f32::NAN,
        431.7,
        555.0,
        699.99,
        780.0,
        300.0,
        900.0,
    ];
    let (mut grid, mut want) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
    for rgb in [p, [0.2, 0.4, 0.6], [0.0; 3], [1.0; 3], [0.9, 0.05, 0.3]] {
        let hit = m.uplift(rgb, &mut want);
        let l = m.fetch(rgb);
        assert_eq!(l.hit, hit);
        l.eval_grid(&mut grid);
        assert_eq!(grid, want, "{rgb:?}");
        let mut many = vec![0f32; lambdas.len()];
        l.eval_many(&lambdas, &mut many);
        for (&lambda, &v) in lambdas.iter().zip(&many) {
            assert_eq!(v.to_bits(), l.eval(lambda).to_bits(), "{rgb:?} at {lambda}");
            if !lambda.is_nan() {
                let s = uplift_spectral::spectrum::sample_at(&want, lambda as f64);
                assert!((v - s).abs() < 2e-6, "{rgb:?} at {lambda}: {v} vs {s}");
            }
        }
        // At the grid's own wavelengths the value is the sample.
        for (i, w) in want.iter().enumerate() {
            let v = l.eval(uplift_spectral::spectrum::wavelength(i) as f32);
            assert!((v - w).abs() < 2e-6, "{i}: {v} vs {w}");
        }
    }
    assert!(m.fetch([0.3; 3]).eval(f32::NAN).is_nan());
}

#[test]
fn fetch_srgb8_keeps_the_snap_and_query_checks_its_input() {
    let m = small(&[chip("bumpy", bumpy)]);
    let q = to_srgb8(m.constraint_rgb(0).unwrap());
    let mut want = [0f32; N_SAMPLES];
    let hit = m.uplift_srgb8(q, &mut want);
    assert_eq!(hit.constraint, Some(0));
    let l = m.query(RgbInput::Srgb8(q)).unwrap();
    assert!(matches!(l.source, Source::Spectrum(_)));
    let mut grid = [0f32; N_SAMPLES];
    l.eval_grid(&mut grid);
    assert_eq!(grid, want);
    assert!((l.eval(560.0) - uplift_spectral::spectrum::sample_at(&want, 560.0)).abs() < 1e-6);
    // Encoded floats go through the transfer curve, linear ones do not.
    let enc = [0.2, 0.4, 0.6];
    let lin = uplift_spectral::colour::Encoding::Srgb.rgb_to_linear(enc);
    let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
    m.query(RgbInput::Srgb(enc)).unwrap().eval_grid(&mut a);
    m.uplift(lin, &mut b);
    assert_eq!(a, b);
    m.query(RgbInput::Linear(lin)).unwrap().eval_grid(&mut a);
    assert_eq!(a, b);
    for bad in [[f64::NAN, 0.0, 0.0], [0.0, 1.5, 0.0], [0.0, 0.0, -0.1]] {
        assert!(matches!(
            m.query(RgbInput::Linear(bad)),
            Err(QueryError::Rgb(_))
        ));
        assert!(m.query(RgbInput::Srgb(bad)).is_err());
    }
    assert_eq!(
        m.query(RgbInput::Linear([0.0, 1.5, 0.0]))
            .unwrap_err()
            .to_string(),
        "channel g = 1.5 lies outside [0, 1]"
    );
    // Corners rebuilt from their parts read the same; bad indices are refused.
    let Source::Corners(c) = m.fetch([0.3, 0.5, 0.7]).source else {
        panic!("a full model answers from its corners");
    };
    let again = m.corners(c.index(), c.weight()).unwrap();
    assert_eq!(again.eval(500.0), c.eval(500.0));
    assert!(m.corners([u32::MAX; 8], c.weight()).is_none());
}

#[test]
fn wide_gamut_fits_report_the_corners_no_reflectance_reaches() {
    let fit = |gamut| {
        let config = FitConfig {
            gamut,
            base_depth: 2,
            ..Default::default()
        };
        Model::fit(&config, &[], &|_, _, _| {})
            .unwrap()
            .summary()
            .report
    };
    let srgb = fit(Gamut::Srgb);
    assert_eq!((srgb.base_failures, srgb.base_unreachable), (0, 0));
    let aces = fit(Gamut::AcesCg);
    // Of the 5³ base points, the saturated corners and edges of AP1 lie outside the solid; the
    // fit misses exactly those by more than the threshold (and by no more than they lie out).
    assert!(aces.base_unreachable > 10, "{aces:?}");
    assert!(aces.base_unreachable <= aces.base_failures);
    assert!(
        aces.base_unreachable_worst > 0.1
            && aces.base_unreachable_worst <= aces.base_worst_distance + 1e-6
    );
}

#[test]
fn every_gamut_survives_the_file() {
    for gamut in Gamut::ALL {
        let config = FitConfig {
            gamut,
            base_depth: 1,
            ..Default::default()
        };
        let m = Model::fit(&config, &[], &|_, _, _| {}).unwrap();
        let back = Model::from_bytes(&m.to_bytes().unwrap()).unwrap();
        assert_eq!(back.data().config.gamut, gamut);
        assert_eq!(
            back.summary().report.base_unreachable,
            m.summary().report.base_unreachable
        );
    }
}

/// `Auto` caches the field of a small set and of any scene model; `Direct` is refused for a
/// scene model; a direct model keeps its kind through its file, and a cached model's file has
/// no field code (the bytes earlier releases wrote and read).
#[test]
fn the_field_kind_is_resolved_at_the_fit_and_stored() {
    let chips: Vec<Constraint> = (0..6)
        .map(|k| {
            chip(&format!("c{k}"), move |l| {
                0.2 + 0.1 * k as f64 + 0.05 * ((l - 380.0) / 40.0).sin()
            })
        })
        .collect();
    let cached = small(&chips);
    assert_eq!(cached.field_kind(), FieldKind::Cached);
    assert_eq!(
        FieldKind::Auto.resolve(FieldKind::DIRECT_ABOVE + 1, false),
        FieldKind::Direct
    );
    assert_eq!(
        FieldKind::Auto.resolve(FieldKind::DIRECT_ABOVE + 1, true),
        FieldKind::Cached
    );
    let config = FitConfig {
        base_depth: 3,
        field: FieldKind::Direct,
        ..Default::default()
    };
    let direct = Model::fit(&config, &chips, &|_, _, _| {}).unwrap();
    assert_eq!(direct.field_kind(), FieldKind::Direct);
    assert_eq!(
        direct.tree().leaves().len(),
        8 * 8 * 8,
        "the base grid alone"
    );
    let bytes = direct.to_bytes().unwrap();
    let back = Model::from_bytes(&bytes).unwrap();
    assert_eq!(back.field_kind(), FieldKind::Direct);
    // With its tables, mapped from a file: the field and cache are read, not built.
    let dir = std::env::temp_dir().join(format!("uplift-direct-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut mapped = Vec::new();
    for (name, m) in [("cached", &cached), ("direct", &direct)] {
        let path = dir.join(format!("{name}.uplift"));
        m.save_as(&path, super::FileForm::WithCache).unwrap();
        let loaded = Model::load(&path).unwrap();
        assert!(loaded.cache_from_file() && loaded.cache_mapped(), "{name}");
        assert_eq!(loaded.field_kind(), m.field_kind());
        let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
        for i in 0..729 {
            let x = [i % 9, (i / 9) % 9, i / 81].map(|v| v as f64 / 8.0);
            assert_eq!(
                m.uplift(x, &mut a),
                loaded.uplift(x, &mut b),
                "{name} {x:?}"
            );
            assert_eq!(a, b, "{name} {x:?}");
        }
        mapped.push(loaded);
    }
    std::fs::remove_dir_all(&dir).unwrap();
    // Each chip comes back at its RGB, hit, from either field.
    for m in [&cached, &direct, &back, &mapped[0], &mapped[1]] {
        for k in 0..chips.len() as u32 {
            let p = m.constraint_rgb(k).unwrap();
            let mut s = [0f32; N_SAMPLES];
            assert_eq!(m.uplift(p.to_array(), &mut s).constraint, Some(k));
        }
    }
    // The cached model's configuration section ends where it always did.
    let plain = cached.to_bytes().unwrap();
    let with_code = direct.to_bytes().unwrap();
    let conf_len = |b: &[u8]| u64::from_le_bytes(b[28..36].try_into().unwrap());
    assert_eq!(conf_len(&with_code), conf_len(&plain) + 1);
    let scene = Scene {
        colours: &[[0.2, 0.3, 0.4]],
        texels8: &[],
        keep_all_constraints: false,
        outside: OutsidePolicy::Sigmoid,
    };
    assert!(matches!(
        Model::fit_scene(&config, &chips, &scene, &|_, _, _| {}),
        Err(ModelError::Config(_))
    ));
}
