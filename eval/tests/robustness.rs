//! Constraints that hold next to the chip: the field around the 1,231 in-gamut Munsell matt
//! chips, queried where real textures query it: RGB moved by small offsets, 8-bit texels decoded
//! to float and through the 8-bit entry point, and between the closest pairs.
//!
//! "Own family" is the chip's metameric family at the queried RGB, what a perfect field around a
//! lone chip returns. The figures are those of `uplift eval` (the same [`robustness`] harness),
//! under FL11 (ΔE76); the thresholds are the product's targets.

use glam::DVec3;
use std::sync::OnceLock;
use uplift_eval::{
    continuity, in_gamut_targets, reproduction, robustness, round_trip, Robustness, Target,
};
use uplift_formats::{builtin, merge, Constraint};
use uplift_model::family::Family;
use uplift_model::model::{FitConfig, Model};
use uplift_spectral::colour::{
    check_rgb, delta_e2000, delta_e76, Colorimeter, Illuminant, RgbSpace,
};
use uplift_spectral::spectrum::N_SAMPLES;

struct Fixture {
    chips: Vec<Constraint>,
    model: Model,
    fl11: Colorimeter,
    robust: Robustness,
}

fn in_gamut(space: &RgbSpace, chips: &[Constraint]) -> Vec<Constraint> {
    chips
        .iter()
        .filter(|c| check_rgb(space.rgb(&c.reflectance).to_array()).is_ok())
        .cloned()
        .collect()
}

fn targets<'a>(chips: &'a [Constraint], space: &RgbSpace) -> Vec<Target<'a>> {
    in_gamut_targets(space, chips)
}

/// The default Munsell model, fitted once for every test here.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let (chips, report) = builtin("munsell").expect("atlas");
        let (chips, _) = merge(vec![(chips, report)]);
        let model = Model::fit(&FitConfig::default(), &chips, &|_, _, _| {}).expect("fit");
        let chips = in_gamut(model.space(), &chips);
        assert_eq!(chips.len(), 1231);
        assert_eq!(model.constraints().len(), 1231, "no chip dropped");
        let fl11 = Colorimeter::new(&Illuminant::by_name("FL11").unwrap());
        let robust = robustness(
            &model,
            model.space(),
            &targets(&chips, model.space()),
            &fl11,
            3,
        );
        Fixture {
            chips,
            model,
            fl11,
            robust,
        }
    })
}

#[test]
fn exact_rgb_gives_the_measured_spectrum_under_every_illuminant() {
    let f = fixture();
    let judges: Vec<Colorimeter> = Illuminant::all().iter().map(Colorimeter::new).collect();
    let repro = reproduction(&f.model, &targets(&f.chips, f.model.space()), &judges);
    for r in &repro {
        let e = &r.delta_e76;
        assert!(
            e.avg <= 0.05 && e.max <= 0.3,
            "{}: {e:?} ({})",
            r.illuminant,
            r.worst
        );
    }
    let at0 = &f.robust.offsets[0].1.vs_measured;
    assert!(at0.avg <= 0.05 && at0.max <= 0.3, "{at0:?}");
}

#[test]
fn random_offsets_stay_in_the_chips_own_family() {
    let f = fixture();
    // (offset, largest ΔE76 against the own family over the queries nearer their chip than half
    // the distance to its nearest neighbour, the same over all queries; p99 over all)
    for (offset, max, max_all, p99) in [
        (0.0005, 0.5, 0.5, 0.2),
        (0.001, 1.0, 1.0, 0.3),
        (0.002, 1.5, 2.5, 0.5),
    ] {
        let (_, n) = f
            .robust
            .offsets
            .iter()
            .find(|(r, _)| *r == offset)
            .expect("offset measured");
        let own = &n.vs_own_family;
        let nearer = &n.vs_own_family_nearer;
        assert!(
            nearer.max <= max,
            "offset {offset}, own neighbourhood: {nearer:?}"
        );
        assert!(nearer.count >= own.count * 9 / 10, "{nearer:?} of {own:?}");
        assert!(
            own.max <= max_all && own.p99 <= p99,
            "offset {offset}: {own:?}, worst {}",
            n.worst
        );
        // Only a chip whose nearest neighbour lies within the offset may leave its family.
        assert!(own.above_1 <= 1, "offset {offset}: {own:?}");
    }
}

#[test]
fn eight_bit_texels_uplift_near_the_chip_both_ways() {
    let f = fixture();
    let decoded = &f.robust.texel_decoded.vs_measured;
    assert!(
        decoded.avg <= 0.35 && decoded.max <= 1.2,
        "decoded: {decoded:?}"
    );
    let srgb8 = &f.robust.texel_srgb8.vs_measured;
    assert!(srgb8.max <= 1.0, "srgb8: {srgb8:?}");
}

#[test]
fn midpoints_of_the_closest_pairs_blend_the_two_families() {
    let f = fixture();
    let space = f.model.space();
    let p: Vec<DVec3> = f.chips.iter().map(|c| space.rgb(&c.reflectance)).collect();
    let mut pairs: Vec<(f64, usize, usize)> = vec![];
    for a in 0..p.len() {
        for b in a + 1..p.len() {
            pairs.push(((p[a] - p[b]).abs().max_element(), a, b));
        }
    }
    pairs.sort_by(|x, y| x.0.total_cmp(&y.0));
    let mut s = [0f32; N_SAMPLES];
    let mut base = [0f32; N_SAMPLES];
    let unconstrained = Model::fit(&FitConfig::default(), &[], &|_, _, _| {}).unwrap();
    let j = &f.fl11;
    let mut dips = 0;
    for &(d, a, b) in pairs.iter().take(25) {
        let x = (p[a] + p[b]) / 2.0;
        f.model.uplift(x.to_array(), &mut s);
        unconstrained.uplift(x.to_array(), &mut base);
        let fa = j.lab(&Family::new(space, &f.chips[a].reflectance).at(x));
        let fb = j.lab(&Family::new(space, &f.chips[b].reflectance).at(x));
        let got = j.lab_f32(&s);
        let (ea, eb, ab) = (delta_e76(got, fa), delta_e76(got, fb), delta_e76(fa, fb));
        // On the span of the two families: no farther from both than they are apart.
        assert!(
            ea + eb <= 1.1 * ab + 0.3,
            "{} / {} ({d:.2e} apart): {ea:.3} + {eb:.3} vs {ab:.3}",
            f.chips[a].name,
            f.chips[b].name
        );
        // Not the base: where the base lies off the families' span, the field does not.
        let lb = j.lab_f32(&base);
        let base_excess = delta_e76(lb, fa) + delta_e76(lb, fb) - ab;
        if base_excess > 1.0 && ea + eb - ab > base_excess / 4.0 {
            eprintln!(
                "dip: {} / {} ({d:.2e} apart): field {ea:.3} + {eb:.3} from the families {ab:.3} apart; base off by {base_excess:.3}",
                f.chips[a].name, f.chips[b].name
            );
            dips += 1;
        }
        assert!((space.rgb_f32(&s) - x).abs().max_element() < 1e-5);
    }
    assert_eq!(dips, 0, "midpoints that fell back towards the base");
}

#[test]
fn rgb_bounds_continuity_and_round_trip_hold_everywhere() {
    let f = fixture();
    let space = f.model.space();
    // RGB exact and bounded at every offset query around every chip.
    let mut s = [0f32; N_SAMPLES];
    for c in &f.chips {
        let p = space.rgb(&c.reflectance);
        for dir in [DVec3::X, -DVec3::Y, DVec3::Z, DVec3::ONE.normalize()] {
            for r in [0.0005, 0.001, 0.002, 1.0 / 255.0] {
                let x = (p + dir * r).clamp(DVec3::ZERO, DVec3::ONE);
                f.model.uplift(x.to_array(), &mut s);
                assert!(
                    s.iter().all(|v| (0.0..=1.0).contains(v)),
                    "{} at {x}",
                    c.name
                );
                let back = space.rgb_f32(&s);
                assert!(
                    (back - x).abs().max_element() < 1e-5,
                    "{} at {x}: {back}",
                    c.name
                );
            }
        }
    }
    let cont = continuity(&f.model, &f.fl11, 40, 1.0 / 1024.0, 11);
    assert!(cont.delta_e2000.max <= 1.0, "{:?}", cont.delta_e2000);
    let rt = round_trip(&f.model, space, 3000, 5);
    assert!(rt.delta_e2000.max <= 0.01, "{:?}", rt.delta_e2000);
    assert_eq!(rt.out_of_bounds, 0);
    // A CIEDE2000 sanity check of the metric itself on one chip.
    let c = &f.chips[0];
    f.model.uplift(space.rgb(&c.reflectance).to_array(), &mut s);
    assert!(delta_e2000(f.fl11.lab(&c.reflectance), f.fl11.lab_f32(&s)) < 0.3);
}
