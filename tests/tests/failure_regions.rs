//! Where uplifting methods fail (thesis 4.2.1, 3.1.5, 4.4): near black, near white, the gamut
//! boundary, crowded constraints, true metamers, spectra needing many coefficients, and broken
//! input. Each case ends in a correct model or a clear error, never a panic or a wrong model.

use glam::DVec3;
use uplift_formats::{builtin, read_csv, read_path, Constraint};
use uplift_model::model::{to_srgb8, FitConfig, Model};
use uplift_spectral::colour::{delta_e76, Colorimeter, Illuminant, RgbSpace};
use uplift_spectral::spectrum::{wavelength, Samples, N_SAMPLES};

fn judges() -> Vec<Colorimeter> {
    ["FL11", "FL2", "A", "D65", "LED-B1"]
        .iter()
        .map(|n| Colorimeter::new(&Illuminant::by_name(n).unwrap()))
        .collect()
}

fn constraint(name: &str, reflectance: Samples) -> Constraint {
    Constraint {
        name: name.into(),
        source: "test".into(),
        reflectance,
    }
}

fn fit(constraints: &[Constraint]) -> Model {
    Model::fit(
        &FitConfig {
            base_depth: 4,
            ..Default::default()
        },
        constraints,
        &|_, _, _| {},
    )
    .expect("fit")
}

/// Every kept constraint comes back at its RGB within `tol` ΔE76 under every judge, also as an
/// 8-bit texel within `tol8`; queries around it stay in [0, 1] and change little between
/// neighbouring points.
fn assert_honoured(model: &Model, given: &[Constraint], tol: f64, tol8: f64) {
    let judges = judges();
    let mut s = [0f32; N_SAMPLES];
    for (k, c) in model.constraints().iter().enumerate() {
        let measured = &given
            .iter()
            .find(|g| g.name == c.name)
            .expect("kept constraint was given")
            .reflectance;
        let p = model.constraint_rgb(k as u32).unwrap();
        let hit = model.uplift(p.to_array(), &mut s);
        assert_eq!(hit.constraint, Some(k as u32), "{} owns its leaf", c.name);
        for j in &judges {
            let de = delta_e76(j.lab(measured), j.lab_f32(&s));
            assert!(de < tol, "{} under {}: ΔE76 {de}", c.name, j.illuminant);
        }
        model.uplift_srgb8(to_srgb8(p), &mut s);
        let fl11 = &judges[0];
        let de8 = delta_e76(fl11.lab(measured), fl11.lab_f32(&s));
        assert!(
            de8 < tol8,
            "{} as 8-bit texel under FL11: ΔE76 {de8}",
            c.name
        );
        // A small cloud around the constraint: bounded, exact RGB, continuous.
        let mut prev: Option<[f32; N_SAMPLES]> = None;
        for i in 0..400 {
            let t = i as f64 / 399.0 - 0.5;
            let x = (p + DVec3::new(0.013, -0.007, 0.004) * t).clamp(DVec3::ZERO, DVec3::ONE);
            model.uplift(x.to_array(), &mut s);
            assert!(
                s.iter().all(|v| (0.0..=1.0).contains(v)),
                "{} near {x}: out of bounds",
                c.name
            );
            assert!(
                (model.space().rgb_f32(&s) - x).abs().max_element() < 1e-5,
                "{} near {x}: RGB drifts",
                c.name
            );
            if let Some(q) = prev {
                let jump = s
                    .iter()
                    .zip(&q)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f32::max);
                assert!(jump < 0.05, "{} near {x}: jump {jump}", c.name);
            }
            prev = Some(s);
        }
    }
}

/// A "metameric black": a wiggle of `amplitude` with its RGB projected out exactly,
/// `w − Gᵀ (G Gᵀ)⁻¹ G w`, so adding it changes a spectrum but not its RGB.
fn metameric_black(space: &RgbSpace, amplitude: f64) -> Samples {
    let g = &space.rgb_weights;
    let w: Samples = std::array::from_fn(|i| amplitude * (i as f64 / 4.0).sin());
    let mut ggt = glam::DMat3::ZERO;
    for a in 0..3 {
        for b in 0..3 {
            let v: f64 = (0..N_SAMPLES).map(|i| g[a][i] * g[b][i]).sum();
            ggt.col_mut(b)[a] = v;
        }
    }
    let coef = ggt.inverse() * space.rgb(&w);
    std::array::from_fn(|i| w[i] - (coef.x * g[0][i] + coef.y * g[1][i] + coef.z * g[2][i]))
}

fn munsell() -> Vec<Constraint> {
    builtin("munsell").expect("built-in Munsell atlas").0
}

fn lum(c: &Constraint) -> f64 {
    RgbSpace::shared(uplift_spectral::colour::Gamut::Srgb)
        .light
        .xyz(&c.reflectance)
        .y
}

#[test]
fn near_black_chips_are_honoured() {
    let mut chips = munsell();
    chips.sort_by(|a, b| lum(a).total_cmp(&lum(b)));
    let dark: Vec<Constraint> = chips.into_iter().take(24).collect();
    assert!(lum(&dark[0]) < 0.05, "{}", lum(&dark[0]));
    let model = fit(&dark);
    let r = &model.data().report;
    assert_eq!(r.constraints_kept + r.rejected.len(), dark.len());
    assert!(r.constraints_kept >= 20, "{:?}", r.rejected);
    assert_honoured(&model, &dark, 0.1, 1.5);
    // Darker than any chip: a synthetic near-black constraint.
    let deep = constraint(
        "deep-black",
        std::array::from_fn(|i| 0.002 + 0.004 * (i as f64 / 80.0)),
    );
    let model = fit(std::slice::from_ref(&deep));
    assert_eq!(model.constraints().len(), 1);
    assert_honoured(&model, &[deep], 0.1, 1.5);
}

#[test]
fn near_white_is_honoured() {
    let white = constraint(
        "near-white",
        std::array::from_fn(|i| 0.985 - 0.02 * ((i as f64 - 40.0) / 12.0).powi(2).min(1.0)),
    );
    let paper = constraint(
        "paper",
        std::array::from_fn(|i| if i < 10 { 0.80 } else { 0.93 }),
    );
    let given = [white, paper];
    let model = fit(&given);
    assert_eq!(model.constraints().len(), 2);
    assert_honoured(&model, &given, 0.1, 1.5);
    // And the white corner itself is the perfect white.
    let mut s = [0f32; N_SAMPLES];
    model.uplift([1.0; 3], &mut s);
    assert!(s.iter().all(|v| (v - 1.0).abs() < 1e-6));
}

#[test]
fn gamut_boundary_kept_inside_and_reported_outside() {
    let space = RgbSpace::shared(uplift_spectral::colour::Gamut::Srgb);
    let chips = munsell();
    // The in-gamut chip closest to a face of the cube, and one outside.
    let inside = chips
        .iter()
        .filter(|c| {
            space.rgb(&c.reflectance).min_element() >= 0.0
                && space.rgb(&c.reflectance).max_element() <= 1.0
        })
        .min_by(|a, b| {
            space
                .rgb(&a.reflectance)
                .min_element()
                .total_cmp(&space.rgb(&b.reflectance).min_element())
        })
        .unwrap()
        .clone();
    let outside = chips
        .iter()
        .find(|c| space.rgb(&c.reflectance).min_element() < -0.01)
        .unwrap()
        .clone();
    let given = [inside.clone(), outside.clone()];
    let model = fit(&given);
    let r = &model.data().report;
    assert_eq!(model.constraints().len(), 1);
    assert_eq!(r.rejected.len(), 1);
    assert_eq!(r.rejected[0].name, outside.name);
    assert!(
        r.rejected[0].reason.contains("outside the srgb gamut"),
        "{}",
        r.rejected[0].reason
    );
    assert_honoured(&model, &[inside], 0.1, 1.5);
    // A wider gamut keeps the outside chip.
    let wide = Model::fit(
        &FitConfig {
            base_depth: 4,
            gamut: uplift_spectral::colour::Gamut::Rec2020,
            ..Default::default()
        },
        &given,
        &|_, _, _| {},
    )
    .unwrap();
    assert_eq!(
        wide.constraints().len(),
        2,
        "{:?}",
        wide.data().report.rejected
    );
}

#[test]
fn constraints_1e4_apart_are_both_honoured() {
    let space = RgbSpace::shared(uplift_spectral::colour::Gamut::Srgb);
    let a: Samples =
        std::array::from_fn(|i| 0.3 + 0.3 * ((wavelength(i) - 380.0) / 90.0).sin().abs());
    // b: a different shape (a metameric black added) whose RGB lies 1e-4 from a's.
    let black = metameric_black(&space, 0.05);
    let b: Samples = std::array::from_fn(|i| a[i] + black[i] + 1e-4);
    let d = (space.rgb(&b) - space.rgb(&a)).abs().max_element();
    assert!((d - 1e-4).abs() < 1e-8, "{d}");
    let given = [constraint("a", a), constraint("b", b)];
    let model = fit(&given);
    assert_eq!(model.constraints().len(), 2, "{:?}", model.data().report);
    assert!(model.constraints().iter().all(|c| c.depth >= 12));
    let judges = judges();
    let mut s = [0f32; N_SAMPLES];
    for (k, g) in given.iter().enumerate() {
        model.uplift(model.constraint_rgb(k as u32).unwrap().to_array(), &mut s);
        for j in &judges {
            assert!(delta_e76(j.lab(&g.reflectance), j.lab_f32(&s)) < 0.1);
        }
    }
}

#[test]
fn true_metamers_are_reported_and_one_kept_by_rule() {
    let space = RgbSpace::shared(uplift_spectral::colour::Gamut::Srgb);
    let a: Samples = std::array::from_fn(|i| 0.25 + 0.2 * (i as f64 / 80.0));
    let wiggle = metameric_black(&space, 0.08);
    let b: Samples = std::array::from_fn(|i| a[i] + wiggle[i]);
    assert!((space.rgb(&a) - space.rgb(&b)).abs().max_element() < 1e-9);
    let fl11 = Colorimeter::new(&Illuminant::by_name("FL11").unwrap());
    assert!(
        delta_e76(fl11.lab(&a), fl11.lab(&b)) > 0.5,
        "a real metamer pair"
    );
    let given = [constraint("first", a), constraint("second", b)];
    let model = fit(&given);
    let r = &model.data().report;
    assert_eq!(model.constraints().len(), 1);
    assert_eq!(r.metamers.len(), 1);
    assert_eq!(
        (r.metamers[0].kept.as_str(), r.metamers[0].dropped.as_str()),
        ("first", "second")
    );
    let preferring = Model::fit(
        &FitConfig {
            base_depth: 4,
            prefer: vec!["second".into()],
            ..Default::default()
        },
        &given,
        &|_, _, _| {},
    )
    .unwrap();
    assert_eq!(preferring.constraints()[0].name, "second");
    assert_honoured(&preferring, &given, 0.1, 1.5);
}

#[test]
fn spectra_beyond_21_coefficients_are_kept_exactly() {
    // Narrow emission-like peaks: no 21-coefficient moment set reaches them.
    let spiky: Samples = std::array::from_fn(|i| if i % 11 == 5 { 0.85 } else { 0.08 });
    let model = fit(&[constraint("spiky", spiky)]);
    let c = &model.constraints()[0];
    assert!(
        c.representation.coefficient_count().is_none_or(|n| n > 21),
        "{:?}",
        c.representation.coefficient_count()
    );
    assert_honoured(&model, &[constraint("spiky", spiky)], 0.1, 1.5);
}

#[test]
fn invalid_values_are_rejected_not_fitted() {
    let mut nan: Samples = [0.4; N_SAMPLES];
    nan[7] = f64::NAN;
    let mut neg: Samples = [0.4; N_SAMPLES];
    neg[7] = -0.3;
    let mut over: Samples = [0.4; N_SAMPLES];
    over[70] = 1.4;
    let ok: Samples = [0.4; N_SAMPLES];
    let model = fit(&[
        constraint("nan", nan),
        constraint("neg", neg),
        constraint("over", over),
        constraint("ok", ok),
    ]);
    let r = &model.data().report;
    assert_eq!(model.constraints().len(), 1);
    let names: Vec<&str> = r.rejected.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(names, ["nan", "neg", "over"]);
    assert!(r
        .rejected
        .iter()
        .all(|x| x.reason.contains("not in [0, 1]")));
}

#[test]
fn empty_and_malformed_files_are_errors() {
    assert!(read_csv("", "empty.csv").is_err());
    assert!(read_csv("name,380,385\n", "header.csv").is_err());
    assert!(read_csv("this is not,a spectrum\nat,all\n", "junk.csv").is_err());
    let missing = std::path::Path::new("/nonexistent/constraints.csv");
    let e = read_path(missing).unwrap_err().to_string();
    assert!(e.contains("/nonexistent/constraints.csv"), "{e}");
}

#[test]
fn full_munsell_atlas_keeps_every_in_gamut_chip() {
    let chips = munsell();
    let (chips, _) = uplift_formats::merge(vec![(chips, Default::default())]);
    let model = Model::fit(&FitConfig::default(), &chips, &|_, _, _| {}).unwrap();
    let r = &model.data().report;
    let space = model.space();
    let in_gamut = chips
        .iter()
        .filter(|c| {
            uplift_spectral::colour::check_rgb(space.rgb(&c.reflectance).to_array()).is_ok()
        })
        .count();
    assert_eq!(
        r.constraints_kept + r.metamers.len(),
        in_gamut,
        "{:?}",
        r.rejected
    );
    assert!(r.metamers.is_empty());
    assert!(model.to_bytes().unwrap().len() < 8_000_000);
    // Reproduction of every kept chip under FL11, exact RGB.
    let fl11 = Colorimeter::new(&Illuminant::by_name("FL11").unwrap());
    let mut s = [0f32; N_SAMPLES];
    let mut worst: f64 = 0.0;
    for (k, c) in model.constraints().iter().enumerate() {
        let measured = &chips.iter().find(|g| g.name == c.name).unwrap().reflectance;
        model.uplift(model.constraint_rgb(k as u32).unwrap().to_array(), &mut s);
        worst = worst.max(delta_e76(fl11.lab(measured), fl11.lab_f32(&s)));
    }
    assert!(worst < 0.5, "worst FL11 ΔE76 {worst}");
}
