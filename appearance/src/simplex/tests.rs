//! The simplex against Clarabel on random and degenerate programs, and its refusals.

use super::*;
use crate::program::{Outcome, Program};
use crate::rows::colour_rows;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use uplift_spectral::colour::{Colorimeter, Gamut, Illuminant, RgbSpace};

const LIGHTS: [&str; 3] = ["FL11", "LED-B3", "A"];

fn weights() -> [[f64; N_SAMPLES]; 3] {
    RgbSpace::new(Gamut::Srgb).rgb_weights
}

fn rgb_of(r: &[f64; N_SAMPLES]) -> DVec3 {
    let m = weights();
    DVec3::from_array(std::array::from_fn(|c| {
        (0..N_SAMPLES).map(|i| m[c][i] * r[i]).sum()
    }))
}

/// A random reflectance in [0, 1]: smooth bumps on a floor, or (one time in four) a random
/// block pattern, whose RGB lies near the object-colour solid's surface.
fn random_reflectance(rng: &mut Pcg64) -> [f64; N_SAMPLES] {
    if rng.random_range(0..4) == 0 {
        let (a, b) = (
            rng.random_range(0..N_SAMPLES),
            rng.random_range(0..N_SAMPLES),
        );
        let level = rng.random_range(0.0..0.1);
        return std::array::from_fn(|i| {
            if (a.min(b)..=a.max(b)).contains(&i) {
                1.0 - level
            } else {
                level
            }
        });
    }
    let floor = rng.random_range(0.0..0.5);
    let bumps: Vec<(f64, f64, f64)> = (0..rng.random_range(1..4))
        .map(|_| {
            let centre = rng.random_range(0.0..80.0);
            (
                centre,
                rng.random_range(3.0..25.0),
                rng.random_range(0.1..0.6),
            )
        })
        .collect();
    std::array::from_fn(|i| {
        let bump: f64 = bumps
            .iter()
            .map(|&(c, w, h)| h * (-((i as f64 - c) / w).powi(2)).exp())
            .sum();
        (floor + bump).min(1.0)
    })
}

fn random_direction(rng: &mut Pcg64) -> DVec3 {
    loop {
        let v = DVec3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        if (0.01..=1.0).contains(&v.length_squared()) {
            return v.normalize();
        }
    }
}

fn gain(light: &Colorimeter, c: DVec3) -> [f64; N_SAMPLES] {
    let w = light.weights();
    std::array::from_fn(|i| c.x * w[0][i] + c.y * w[1][i] + c.z * w[2][i])
}

fn value(gain: &[f64; N_SAMPLES], r: &[f64]) -> f64 {
    gain.iter().zip(r).map(|(g, r)| g * r).sum()
}

/// Clarabel's support (with iterative refinement, for its best accuracy).
fn clarabel_support(rgb: DVec3, gain: &[f64; N_SAMPLES]) -> f64 {
    let eq = colour_rows(&weights(), rgb);
    let q = gain.map(|g| -g);
    let Ok(mut program) = Program::new(None, &q, &eq, true) else {
        panic!("set-up")
    };
    match program.solve(None) {
        Outcome::Solved(r) => value(gain, &r),
        other => panic!("Clarabel: {other:?}"),
    }
}

/// The simplex's vertex is a reflectance reproducing `rgb`, and its support is Clarabel's.
fn check(simplex: &mut Simplex, rgb: DVec3, gain: &[f64; N_SAMPLES], what: &str) {
    match simplex.maximise(gain) {
        Ok(r) => check_vertex(&r, rgb, gain, what),
        Err(failure) => panic!("{what}: {failure:?}"),
    }
}

fn check_vertex(r: &[f64; N_SAMPLES], rgb: DVec3, gain: &[f64; N_SAMPLES], what: &str) {
    assert!(r.iter().all(|v| (0.0..=1.0).contains(v)), "{what}: {r:?}");
    let missed = (rgb_of(r) - rgb).abs().max_element();
    assert!(missed <= 1e-9, "{what}: RGB missed by {missed:e}");
    let fractional = r.iter().filter(|&&v| v > 0.0 && v < 1.0).count();
    assert!(
        fractional <= 3,
        "{what}: {fractional} samples inside (0, 1)"
    );
    let (ours, theirs) = (value(gain, r), clarabel_support(rgb, gain));
    assert!(
        (ours - theirs).abs() <= 1e-7,
        "{what}: {ours} vs Clarabel {theirs}"
    );
}

/// The simplex for `rgb`, under Dantzig's rule or Bland's from the start.
fn simplex(rgb: DVec3, bland: bool, what: &str) -> Simplex {
    match Simplex::new(&weights(), rgb, ITERATION_LIMIT) {
        Ok(mut s) => {
            s.bland_after = if bland { 0 } else { DEGENERATE_RUN };
            s
        }
        Err(failure) => panic!("{what}: {rgb} {failure:?}"),
    }
}

#[test]
fn supports_equal_clarabel_for_random_rgb_lights_and_directions() {
    let mut rng = Pcg64::seed_from_u64(30);
    for round in 0..40 {
        let rgb = rgb_of(&random_reflectance(&mut rng));
        // Odd rounds under Bland's rule from the first step.
        let mut simplex = simplex(rgb, round % 2 == 1, &format!("round {round}"));
        for name in LIGHTS {
            let Ok(illuminant) = Illuminant::by_name(name) else {
                panic!("{name}")
            };
            let light = Colorimeter::new(&illuminant);
            for k in 0..25 {
                let c = random_direction(&mut rng);
                check(
                    &mut simplex,
                    rgb,
                    &gain(&light, c),
                    &format!("{round} {name} {k}"),
                );
            }
        }
    }
}

#[test]
fn degenerate_rgb_and_axis_directions_are_solved() {
    let block: [f64; N_SAMPLES] =
        std::array::from_fn(|i| if (24..48).contains(&i) { 1.0 } else { 0.0 });
    let cases = [
        ("white", DVec3::ONE),
        ("grey", DVec3::splat(0.18)),
        ("near black", DVec3::splat(1e-6)),
        ("black", DVec3::ZERO),
        ("a channel at 0", DVec3::new(0.2, 0.0, 0.1)),
        ("the sRGB gamut's red edge", DVec3::new(0.5, 0.0, 0.0)),
        ("block, on the solid's surface", rgb_of(&block)),
    ];
    let axes = [
        DVec3::X,
        DVec3::NEG_X,
        DVec3::Y,
        DVec3::NEG_Y,
        DVec3::Z,
        DVec3::NEG_Z,
    ];
    let mut refused = 0;
    for ((what, rgb), bland) in cases.into_iter().flat_map(|c| [(c, false), (c, true)]) {
        let mut simplex = simplex(rgb, bland, what);
        for name in LIGHTS {
            let Ok(illuminant) = Illuminant::by_name(name) else {
                panic!("{name}")
            };
            let light = Colorimeter::new(&illuminant);
            for c in axes {
                let (g, what) = (gain(&light, c), format!("{what} {name} {c} {bland}"));
                match simplex.maximise(&g) {
                    Ok(r) => check_vertex(&r, rgb, &g, &what),
                    // Bland's rule ignores pivot sizes: at a vertex where every basis is
                    // degenerate it may end on a near-singular one, and must say so.
                    Err(Failure::IllConditioned | Failure::Inaccurate) if bland => refused += 1,
                    Err(failure) => panic!("{what}: {failure:?}"),
                }
            }
        }
    }
    // Most are still solved exactly; the rest go to Clarabel in the region.
    assert!(
        refused < cases.len() * 3 * axes.len() / 4,
        "{refused} refused"
    );
}

#[test]
fn unreachable_rgb_is_refused_as_clarabel_refuses_it() {
    // Beyond the white (the solid's vertex r = 1), below black, and far out.
    for rgb in [
        DVec3::splat(1.0 + 1e-6),
        DVec3::splat(-1e-6),
        DVec3::new(0.5, 0.5, 2.0),
        DVec3::new(3.0, 0.0, 0.0),
    ] {
        let got = Simplex::new(&weights(), rgb, ITERATION_LIMIT).map(|_| ());
        assert_eq!(got, Err(Failure::Infeasible), "{rgb}");
        let eq = colour_rows(&weights(), rgb);
        let clarabel = Program::new(None, &[0.0; N_SAMPLES], &eq, true).map(|mut p| p.solve(None));
        assert!(
            !matches!(clarabel, Ok(Outcome::Solved(_))),
            "{rgb}: Clarabel {clarabel:?}"
        );
    }
}

#[test]
fn a_failed_solve_keeps_the_last_basis() {
    let rgb = DVec3::new(0.3, 0.2, 0.1);
    let Ok(mut simplex) = Simplex::new(&weights(), rgb, ITERATION_LIMIT) else {
        panic!("reachable")
    };
    let Ok(illuminant) = Illuminant::by_name("FL11") else {
        panic!("FL11")
    };
    let light = Colorimeter::new(&illuminant);
    let (x, y) = (gain(&light, DVec3::X), gain(&light, DVec3::NEG_Y));
    let Ok(best) = simplex.maximise(&x) else {
        panic!("solvable")
    };
    simplex.limit = 0; // only what needs no pivot
    assert_eq!(simplex.maximise(&x), Ok(best), "already optimal");
    assert_eq!(simplex.maximise(&y), Err(Failure::IterationLimit));
    assert_eq!(
        simplex.maximise(&x),
        Ok(best),
        "the basis survived the failure"
    );
    simplex.limit = ITERATION_LIMIT;
    check(&mut simplex, rgb, &y, "after the failure");
    assert!(
        Simplex::new(&weights(), rgb, 0).is_err(),
        "phase 1 needs pivots"
    );
}
