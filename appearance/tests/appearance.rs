//! Appearance constraints and mismatch regions against their definitions: what is returned is
//! reproduced by the returned reflectance, feasible targets are met, infeasible ones refused with
//! a nearest colour on the boundary.

use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use uplift_appearance::{
    smoothest, AppearanceConstraint, AppearanceError, Fallback, Region, Target,
};
use uplift_spectral::colour::{delta_e2000, Colorimeter, Gamut, Illuminant, Lab, RgbSpace};
use uplift_spectral::spectrum::N_SAMPLES;

/// A smooth random reflectance in (0, 1): a few Gaussian bumps on a floor.
fn random_reflectance(rng: &mut Pcg64) -> [f64; N_SAMPLES] {
    let floor = rng.random_range(0.05..0.4);
    let bumps: Vec<(f64, f64, f64)> = (0..rng.random_range(1..4))
        .map(|_| {
            (
                rng.random_range(0.0..80.0),
                rng.random_range(4.0..20.0),
                rng.random_range(0.1..0.5),
            )
        })
        .collect();
    std::array::from_fn(|i| {
        let v: f64 = floor
            + bumps
                .iter()
                .map(|&(c, w, h)| h * (-((i as f64 - c) / w).powi(2)).exp())
                .sum::<f64>();
        v.min(0.95)
    })
}

fn space() -> RgbSpace {
    RgbSpace::new(Gamut::Srgb)
}

fn rgb_delta_e(space: &RgbSpace, a: DVec3, b: DVec3) -> f64 {
    delta_e2000(space.lab_of_rgb(a), space.lab_of_rgb(b))
}

#[test]
fn feasible_targets_are_met_exactly() {
    let space = space();
    let mut rng = Pcg64::seed_from_u64(7);
    for round in 0..20 {
        let truth = random_reflectance(&mut rng);
        let rgb = space.rgb(&truth);
        let lights = ["F11", "LED-B3", "A"];
        let targets: Vec<Target> = lights[..1 + round % 3]
            .iter()
            .map(|&l| {
                let c = Colorimeter::new(&Illuminant::by_name(l).unwrap());
                Target::new(l, c.lab(&truth)).unwrap()
            })
            .collect();
        let c = AppearanceConstraint {
            name: format!("c{round}"),
            rgb,
            targets,
        };
        let s = smoothest(&space, &c, Fallback::Fail).expect("feasible by construction");
        assert!(s.reflectance.iter().all(|v| (0.0..=1.0).contains(v)));
        let de_rgb = rgb_delta_e(&space, space.rgb(&s.reflectance), rgb);
        assert!(de_rgb < 1e-3, "round {round}: RGB ΔE2000 {de_rgb}");
        for t in &s.targets {
            assert!(t.delta_e2000 < 0.05, "round {round}: {t:?}");
            assert!(!t.fell_back);
        }
    }
}

#[test]
fn boundary_points_are_reproduced_by_their_reflectances() {
    let space = space();
    let mut rng = Pcg64::seed_from_u64(11);
    for name in ["F11", "LED-B3", "A"] {
        let light = Illuminant::by_name(name).unwrap();
        let c = Colorimeter::new(&light);
        let rgb = space.rgb(&random_reflectance(&mut rng));
        let region = Region::compute(&space, rgb, &light, 200).unwrap();
        assert_eq!(region.boundary.len(), 200);
        for p in &region.boundary {
            assert!(p.reflectance.iter().all(|v| (0.0..=1.0).contains(v)));
            let back = space.rgb(&p.reflectance);
            assert!(
                (back - rgb).abs().max_element() < 1e-4,
                "{name}: {back} vs {rgb}"
            );
            let xyz = c.xyz(&p.reflectance);
            assert!((xyz - DVec3::from_array(p.xyz)).abs().max_element() < 1e-12);
        }
        // A region under a light unlike the white is a body, not a point.
        let e = region.extent();
        assert!(
            e.a[1] - e.a[0] > 0.5 && e.l[1] - e.l[0] > 0.5,
            "{name}: {e:?}"
        );
    }
}

#[test]
fn metamers_lie_inside_and_beyond_the_boundary_is_outside() {
    let space = space();
    let light = Illuminant::by_name("F11").unwrap();
    let c = Colorimeter::new(&light);
    let mut rng = Pcg64::seed_from_u64(3);
    let truth = random_reflectance(&mut rng);
    let rgb = space.rgb(&truth);
    let region = Region::compute(&space, rgb, &light, 200).unwrap();
    // The truth is one of the metamers: inside, and so is the smoothest one.
    assert!(region.locate(c.xyz(&truth)).inside);
    assert!(region.locate(region.centre).inside);
    // A step past any boundary point along its own direction is outside.
    for p in region.boundary.iter().step_by(17) {
        let d = DVec3::from_array(p.direction);
        let out = DVec3::from_array(p.xyz) + 1e-3 * d;
        let at = region.locate(out);
        assert!(!at.inside && at.margin <= -1e-3 + 1e-9, "{at:?}");
    }
}

#[test]
fn unreachable_targets_are_refused_with_the_nearest_colour_on_the_boundary() {
    let space = space();
    let light = Illuminant::by_name("F11").unwrap();
    let mut rng = Pcg64::seed_from_u64(5);
    for round in 0..5 {
        let rgb = space.rgb(&random_reflectance(&mut rng));
        let region = Region::compute(&space, rgb, &light, 64).unwrap();
        // Far outside: 8 a* units beyond the reddest boundary point.
        let reddest = region
            .boundary
            .iter()
            .max_by(|a, b| a.lab.a.total_cmp(&b.lab.a))
            .unwrap();
        let want = Lab {
            a: reddest.lab.a + 8.0,
            ..reddest.lab
        };
        let c = AppearanceConstraint {
            name: format!("far{round}"),
            rgb,
            targets: vec![Target::new("FL11", want).unwrap()],
        };
        let err = smoothest(&space, &c, Fallback::Fail).unwrap_err();
        let AppearanceError::Unreachable(all) = &err else {
            panic!("{err}")
        };
        let u = &all[0];
        assert_eq!(u.constraint, format!("far{round}"));
        assert_eq!(u.illuminant, "F11");
        assert!(u.delta_e2000 > 1.0, "{u:?}");
        let message = err.to_string();
        assert!(message.contains("far") && message.contains("F11") && message.contains("ΔE2000"));
        // The nearest colour lies on the boundary: inside within tolerance, not deep inside.
        let at = region.locate(u.nearest.to_xyz(region.white));
        assert!(
            at.margin.abs() < 2e-3,
            "round {round}: margin {}",
            at.margin
        );
        // With the fallback, the nearest colour is taken, and said so.
        let s = smoothest(&space, &c, Fallback::Nearest).unwrap();
        assert!(s.fell_back && s.targets[0].fell_back);
        assert!(
            delta_e2000(s.targets[0].reached, u.nearest) < 0.05,
            "{:?}",
            s.targets[0]
        );
        let de_rgb = rgb_delta_e(&space, space.rgb(&s.reflectance), rgb);
        assert!(de_rgb < 1e-3, "{de_rgb}");
    }
}

#[test]
fn bad_input_gets_clear_errors() {
    let space = space();
    let lab = Lab {
        l: 50.0,
        a: 0.0,
        b: 0.0,
    };
    let e = Target::new("F99", lab).unwrap_err().to_string();
    assert!(e.contains("F99") && e.contains("known"), "{e}");
    let e = Target::new("F11", Lab { l: 120.0, ..lab })
        .unwrap_err()
        .to_string();
    assert!(e.contains("L*") && e.contains("120"), "{e}");
    assert!(Target::new("F11", Lab { a: f64::NAN, ..lab }).is_err());
    let c = AppearanceConstraint {
        name: "hot".into(),
        rgb: DVec3::splat(2.0),
        targets: vec![Target::new("F11", lab).unwrap()],
    };
    let e = smoothest(&space, &c, Fallback::Fail).unwrap_err();
    assert!(matches!(e, AppearanceError::RgbUnreachable { .. }), "{e}");
    let light = Illuminant::by_name("A").unwrap();
    assert!(Region::compute(&space, DVec3::splat(0.5), &light, 2).is_err());
    assert!(Region::compute(&space, DVec3::new(f64::NAN, 0.1, 0.1), &light, 200).is_err());
    assert!(matches!(
        Region::compute(&space, DVec3::splat(2.0), &light, 200),
        Err(AppearanceError::RgbUnreachable { .. })
    ));
}

#[test]
fn a_channel_at_zero_stays_inside_the_cube() {
    // An 8-bit texel with a 0 channel: its spectrum's RGB must not come back below 0.
    let space = space();
    let c = AppearanceConstraint {
        name: "cyan".into(),
        rgb: DVec3::new(0.0, 0.3, 0.45),
        targets: vec![],
    };
    let s = smoothest(&space, &c, Fallback::Fail).unwrap();
    let rgb = space.rgb(&s.reflectance);
    assert!(rgb.min_element() >= 0.0, "{rgb}");
    assert!((rgb - c.rgb).abs().max_element() < 1e-8, "{rgb}");
}
