//! Unit tests of the model: RGB exactness, constraints, seams, the file, scene models, settings.

use super::*;
use crate::colour::{delta_e76, Colorimeter, Illuminant};
use crate::constraints::Constraint;
use crate::fit::FitOptions;

fn chip(name: &str, f: impl Fn(f64) -> f64) -> Constraint {
    Constraint {
        name: name.into(),
        source: "test".into(),
        reflectance: std::array::from_fn(|i| f(crate::spectrum::wavelength(i))),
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
    let colours: Vec<[f64; 3]> = crate::evaluate::random_rgb(500, 5)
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
            let d = a
                .iter()
                .zip(&b)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f32::max);
            assert!(d <= 1e-4, "{c:?}: {d}");
        }
        // Far away: outside the region.
        let far = (DVec3::ONE - pa)
            .clamp(DVec3::splat(0.05), DVec3::splat(0.95))
            .to_array();
        let hit = m.uplift(far, &mut a);
        assert!(!hit.modelled);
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
