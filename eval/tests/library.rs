//! A studio-sized swatch library (issue 10): 20,000 synthetic smooth reflectances
//! ([`synthetic_library`], fixed seed) fitted with the default settings, which take the direct
//! field at this size. The figures are those `cargo run --release -p uplift-eval --example library`
//! prints; the thresholds are the product's targets for a library.

use std::sync::OnceLock;
use uplift_eval::{
    in_gamut_targets, nearest_distances, random_rgb, reproduction, robustness, round_trip,
    synthetic_library, Target,
};
use uplift_model::model::{FieldKind, FitConfig, Model};
use uplift_spectral::colour::{Colorimeter, Illuminant};
use uplift_spectral::spectrum::N_SAMPLES;

struct Fixture {
    library: Vec<uplift_model::constraints::Constraint>,
    model: Model,
}

fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let library = synthetic_library(20_000, 2026);
        let model = Model::fit(&FitConfig::default(), &library, &|_, _, _| {}).expect("fit");
        Fixture { library, model }
    })
}

/// The swatches the model kept, with their measured spectra and RGB.
fn targets(f: &Fixture) -> Vec<Target<'_>> {
    let kept: std::collections::HashSet<&str> = f
        .model
        .constraints()
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    in_gamut_targets(
        f.model.space(),
        f.library.iter().filter(|c| kept.contains(c.name.as_str())),
    )
}

#[test]
fn a_library_takes_the_direct_field_and_fits_in_memory() {
    let f = fixture();
    assert_eq!(f.model.field_kind(), FieldKind::Direct);
    let r = &f.model.data().report;
    // Every swatch accounted for: kept, merged, a dropped true metamer, or rejected (outside
    // the gamut), and none dropped for lack of room.
    assert_eq!(
        r.constraints_kept + r.merged.len() + r.metamers.len() + r.rejected.len(),
        20_000
    );
    assert_eq!(targets(f).len(), r.constraints_kept);
    assert!(r.constraints_kept > 18_000, "{}", r.constraints_kept);
    // What loading builds: the base grid's spectra, the families and the candidate index.
    let built = f.model.cache_bytes();
    assert!(built < 100_000_000, "{built} bytes built for queries");
}

#[test]
fn exact_and_nearly_exact_rgb_give_the_measured_spectrum() {
    let f = fixture();
    let t = targets(f);
    // RGB moved by 1e-5 per channel: the round-off between two colorimetries. The few swatches
    // with another closer than twice that move are left out: their moved RGB can lie nearer
    // the other swatch, whose spectrum a field exact at both then rightly gives.
    let by = 1e-5;
    let nearest = nearest_distances(&t);
    let moved: Vec<Target> = t
        .iter()
        .zip(&nearest)
        .filter(|(_, &d)| d > 2.0 * by * 3f64.sqrt())
        .map(|(t, _)| t.moved(by))
        .collect();
    // All but 0.2 % (27 of 18,550 today).
    assert!(
        moved.len() * 500 > t.len() * 499,
        "{} of {}",
        moved.len(),
        t.len()
    );
    let judges: Vec<Colorimeter> = ["FL11", "F3.7", "LED-RGB1", "D65"]
        .iter()
        .map(|n| Colorimeter::new(&Illuminant::by_name(n).unwrap()))
        .collect();
    for (set, what) in [(&t, "exact"), (&moved, "moved by 1e-5")] {
        for r in reproduction(&f.model, set, &judges) {
            assert!(
                r.delta_e76.max <= 0.3,
                "{what}, {}: {:?} ({})",
                r.illuminant,
                r.delta_e76,
                r.worst
            );
        }
    }
}

#[test]
fn texels_stay_in_their_swatchs_family() {
    let f = fixture();
    let t = targets(f);
    for name in ["FL11", "F3.7", "LED-RGB1"] {
        let judge = Colorimeter::new(&Illuminant::by_name(name).unwrap());
        let rb = robustness(&f.model, f.model.space(), &t, &judge, 3);
        let own = &rb.texel_decoded.vs_own_family;
        assert!(own.p99 <= 1.0, "{name}: {own:?}");
        // The texels nearer their own swatch than half the way to the next (the rest can lie
        // as near another swatch whose spectrum differs, which no field exact at both follows).
        let near = &rb.texel_decoded.vs_own_family_nearer;
        assert!(near.count > 15_000 && near.max <= 2.0, "{name}: {near:?}");
        assert!(rb.texel_srgb8.vs_own_family.p99 <= 1.0, "{name}");
    }
}

#[test]
fn rgb_is_exact_and_reflectances_bounded() {
    let f = fixture();
    let rt = round_trip(&f.model, f.model.space(), 20_000, 11);
    assert!(rt.delta_e2000.max <= 0.01, "{:?}", rt.delta_e2000);
    assert_eq!(rt.out_of_bounds, 0);
    assert!(rt.min_reflectance >= 0.0 && rt.max_reflectance <= 1.0);
}

/// Saved and loaded, a direct model answers with the same bits, through every entry point.
#[test]
fn a_direct_model_round_trips_through_its_file() {
    let f = fixture();
    let bytes = f.model.to_bytes().unwrap();
    let back = Model::from_bytes(&bytes).unwrap();
    assert_eq!(back.field_kind(), FieldKind::Direct);
    let mut points = random_rgb(3000, 5);
    points.extend((0..500).filter_map(|k| f.model.constraint_rgb(k).map(|p| p.to_array())));
    for x in points {
        let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
        let hit = f.model.uplift(x, &mut a);
        assert_eq!(back.uplift(x, &mut b), hit);
        assert_eq!(a.map(f32::to_bits), b.map(f32::to_bits));
        // fetch + eval agrees with uplift.
        let mut c = [0f32; N_SAMPLES];
        let l = back.fetch(x);
        l.eval_grid(&mut c);
        assert_eq!(a.map(f32::to_bits), c.map(f32::to_bits));
        assert_eq!(l.hit, hit);
        let at = uplift_model::model::eval_samples(&c, 550.0);
        assert!((l.eval(550.0) - at).abs() < 1e-6);
    }
    // A swatch's own RGB hits it.
    let p = f.model.constraint_rgb(7).unwrap().to_array();
    let mut s = [0f32; N_SAMPLES];
    assert_eq!(f.model.uplift(p, &mut s).constraint, Some(7));
}
