//! The emission model's promises (issue 33, item 5): lamps exact at their chromaticity, the
//! chromaticity round trip, non-negativity, continuity, refusals and HDR sizes; and its file.

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::sync::LazyLock;
use uplift_emission::base::{daylight, planck};
use uplift_emission::{builtin_lamps, EmissionError, EmissionModel, Kind, Lamp};
use uplift_spectral::colour::Gamut;
use uplift_spectral::spectrum::N_SAMPLES;

static MODEL: LazyLock<EmissionModel> =
    LazyLock::new(|| EmissionModel::fit(Gamut::Srgb, &builtin_lamps()).expect("builtin fit"));

fn peak(s: &[f64]) -> f64 {
    s.iter().cloned().fold(0.0, f64::max)
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn every_builtin_lamp_comes_back_at_its_chromaticity() {
    let lamps = builtin_lamps();
    for name in [
        "A", "D65", "D50", "F1", "F11", "F12", "F3.15", "LED-B3", "LED-V2",
    ] {
        assert!(lamps.iter().any(|l| l.name == name), "{name} is built in");
    }
    assert_eq!(MODEL.lamps().count(), lamps.len());
    for lamp in &lamps {
        let rgb = MODEL.space().rgb(&lamp.spd);
        // At the lamp's own RGB, and at 1e4 times it: the measurement, scaled.
        for scale in [1.0, 1e4] {
            let s = MODEL.spectrum((rgb * scale).to_array()).unwrap();
            let want: Vec<f64> = lamp.spd.iter().map(|v| v * scale).collect();
            let d = max_diff(&s, &want) / peak(&want);
            assert!(d <= 1e-3, "{}: {d:e}", lamp.name);
            assert!(d <= 1e-12, "exact, not merely close: {}: {d:e}", lamp.name);
        }
    }
}

#[test]
fn ten_thousand_random_rgb_round_trip_in_xy_and_stay_non_negative() {
    let space = MODEL.space();
    let mut rng = Pcg64::seed_from_u64(7);
    for _ in 0..10_000 {
        let size = 10f64.powf(rng.random_range(-3.0..3.0));
        let rgb: [f64; 3] = std::array::from_fn(|_| rng.random::<f64>() * size);
        let s = MODEL.spectrum(rgb).unwrap();
        assert!(s.iter().all(|v| *v >= 0.0), "{rgb:?}");
        let back = space.rgb(&s);
        let (a, b) = (space.xy(back).unwrap(), space.xy(rgb.into()).unwrap());
        let e = (a[0] - b[0]).abs().max((a[1] - b[1]).abs());
        assert!(e < 1e-5, "{rgb:?}: xy error {e:e}");
        let m = peak(&rgb);
        assert!(
            (back - glam::DVec3::from(rgb)).abs().max_element() < 1e-12 * m,
            "{rgb:?}"
        );
    }
}

#[test]
fn the_gamut_corners_and_edges_are_covered() {
    for rgb in [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [1.0, 1.0, 0.0],
        [0.0, 0.3, 0.7],
    ] {
        let s = MODEL.spectrum(rgb).unwrap();
        assert!(s.iter().all(|v| *v >= 0.0));
        let back = MODEL.space().rgb(&s);
        assert!(
            (back - glam::DVec3::from(rgb)).abs().max_element() < 1e-7,
            "{rgb:?}: {back}"
        );
    }
}

#[test]
fn the_spectrum_is_continuous_over_the_chromaticity_plane() {
    // Points 1e-8 apart in rg: spectra (at RGB sum 1) differ by at most 1e-3 of their peak;
    // a jump across a triangle edge would show as a difference of order 1.
    let mut rng = Pcg64::seed_from_u64(11);
    let h = 1e-8;
    for _ in 0..20_000 {
        let (r, g) = (rng.random::<f64>(), rng.random::<f64>());
        let (r, g) = if r + g > 1.0 {
            (1.0 - r, 1.0 - g)
        } else {
            (r, g)
        };
        let t = rng.random_range(0.0..std::f64::consts::TAU);
        let (q, p) = ([r, g, 1.0 - r - g], [r + h * t.cos(), g + h * t.sin()]);
        let (Ok(a), Ok(b)) = (
            MODEL.spectrum(q),
            MODEL.spectrum([p[0], p[1], 1.0 - p[0] - p[1]]),
        ) else {
            continue;
        };
        assert!(max_diff(&a, &b) <= 1e-3 * peak(&a), "{q:?}");
    }
}

#[test]
fn colours_on_the_loci_come_back_as_blackbody_and_daylight() {
    // Away from every lamp's ring: 2,200 K blackbody, 9,500 K and 15,000 K daylight.
    let cases: [(&str, [f64; N_SAMPLES]); 3] = [
        ("planck 2200 K", planck(2200.0)),
        ("daylight 9500 K", daylight(9500.0).unwrap()),
        ("daylight 15000 K", daylight(15000.0).unwrap()),
    ];
    for (name, spd) in cases {
        let rgb = MODEL.space().rgb(&spd);
        let s = MODEL.spectrum(rgb.to_array()).unwrap();
        let d = max_diff(&s, &spd) / peak(&spd);
        assert!(d < 0.01, "{name}: {d:e}");
    }
}

#[test]
fn no_radiance_is_refused_with_a_clear_error() {
    let cases: [([f64; 3], &str); 6] = [
        ([0.0, 0.0, 0.0], "zero"),
        ([0.5, -0.1, 0.2], "negative"),
        ([f64::NAN, 0.1, 0.2], "NaN"),
        ([f64::INFINITY, 0.1, 0.2], "infinite"),
        ([0.1, f64::NEG_INFINITY, 0.2], "infinite"),
        ([f64::MAX, f64::MAX, 1.0], "overflow"),
    ];
    for (rgb, word) in cases {
        let e = MODEL.spectrum(rgb).unwrap_err();
        assert!(matches!(e, EmissionError::Radiance { .. }), "{rgb:?}: {e}");
        assert!(e.to_string().contains(word), "{rgb:?}: {e}");
    }
}

#[test]
fn hdr_values_up_to_a_million_keep_their_rgb() {
    for rgb in [
        [1e6, 1e6, 1e6],
        [1e6, 2.0, 0.5],
        [3e5, 7e5, 1e6],
        [1e-9, 1e6, 1e-9],
    ] {
        let s = MODEL.spectrum(rgb).unwrap();
        let back = MODEL.space().rgb(&s);
        assert!(
            (back - glam::DVec3::from(rgb)).abs().max_element() < 1e-9 * 1e6,
            "{rgb:?}"
        );
        assert!(s.iter().all(|v| v.is_finite() && *v >= 0.0));
    }
}

#[test]
fn the_file_round_trips_and_refuses_damage() {
    let bytes = MODEL.to_bytes();
    let back = EmissionModel::from_bytes(&bytes).unwrap();
    assert_eq!(back.vertices(), MODEL.vertices());
    for rgb in [[0.2, 0.5, 0.1], [3.0, 3.0, 3.0]] {
        let (a, b) = (MODEL.spectrum(rgb).unwrap(), back.spectrum(rgb).unwrap());
        assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
    }
    let mut bad = bytes.clone();
    bad[100] ^= 1;
    assert!(matches!(
        EmissionModel::from_bytes(&bad),
        Err(EmissionError::Checksum)
    ));
    let mut bad = bytes.clone();
    bad[8] = 9;
    assert!(matches!(
        EmissionModel::from_bytes(&bad),
        Err(EmissionError::Version { found: 9 })
    ));
    assert!(matches!(
        EmissionModel::from_bytes(&bytes[..bytes.len() - 1]),
        Err(EmissionError::Truncated(_))
    ));
    assert!(matches!(
        EmissionModel::from_bytes(b"UPLIFTOC...."),
        Err(EmissionError::NotAModel)
    ));
}

#[test]
fn lamps_are_checked_and_conflicts_named() {
    let mut spd = [1.0; N_SAMPLES];
    spd[3] = -1.0;
    assert!(Lamp::new("bad", "t", spd)
        .unwrap_err()
        .to_string()
        .contains("negative"));
    assert!(Lamp::new("nan", "t", [f64::NAN; N_SAMPLES]).is_err());
    assert!(Lamp::new("dark", "t", [0.0; N_SAMPLES]).is_err());
    let f11 = builtin_lamps()
        .into_iter()
        .find(|l| l.name == "F11")
        .unwrap();
    let twin = Lamp {
        name: "F11-twice".into(),
        spd: f11.spd.map(|v| 2.0 * v),
        ..f11.clone()
    };
    let e = EmissionModel::fit(Gamut::Srgb, &[f11, twin]).unwrap_err();
    assert!(
        matches!(e, EmissionError::Conflict { .. }) && e.to_string().contains("F11-twice"),
        "{e}"
    );
    // A model of one file lamp: exact there, and its ring bounds its reach.
    let led = builtin_lamps()
        .into_iter()
        .find(|l| l.name == "LED-B3")
        .unwrap();
    let m = EmissionModel::fit(Gamut::Srgb, std::slice::from_ref(&led)).unwrap();
    assert_eq!(m.lamps().count(), 1);
    assert!(m.vertices().iter().filter(|v| v.kind == Kind::Ring).count() >= 6);
}

#[test]
fn lamps_are_chosen_by_name() {
    let two = uplift_emission::lamps_named("FL11, LED-B3").unwrap();
    assert_eq!(
        two.iter().map(|l| l.name.as_str()).collect::<Vec<_>>(),
        ["F11", "LED-B3"]
    );
    assert_eq!(
        uplift_emission::lamps_named("all").unwrap().len(),
        builtin_lamps().len()
    );
    assert!(uplift_emission::lamps_named("none").unwrap().is_empty());
    for bad in ["E", "F99"] {
        let e = uplift_emission::lamps_named(bad).unwrap_err().to_string();
        assert!(
            e.contains("not a built-in lamp") && e.contains("LED-B3"),
            "{e}"
        );
    }
}
