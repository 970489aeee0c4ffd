//! The metamer mismatch region: every colour, under a second light, of the reflectances in
//! [0, 1] that share one RGB under the model's white.
//!
//! The region is convex in XYZ (the image of a convex polytope under a linear map), so it is
//! known by its support function `h(c) = max c · W r` subject to `M r = rgb`, `0 ≤ r ≤ 1` (`W`
//! the light's XYZ weights, `M` the space's RGB weights): one linear program per direction `c`,
//! whose optimal `r` is the boundary point's reflectance. Directions are spread evenly in
//! CIELAB around the region's centre (the colour of the smoothest metamer) and mapped to XYZ by
//! the Jacobian's transpose, so the boundary is sampled evenly as the eye sees it.
//!
//! Each program is solved exactly by the simplex of `simplex`, the directions visited
//! neighbour after neighbour so that each starts from the last one's optimal basis; Clarabel
//! (`program`) stands in for any direction the simplex fails on.

use crate::directions::{fibonacci_sphere, neighbour_chain};
use crate::program::{self, Equality, Outcome, Program};
use crate::rows::{colour_rows, roughness};
use crate::simplex::{Simplex, ITERATION_LIMIT};
use crate::target::AppearanceError;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use uplift_spectral::colour::{Colorimeter, Illuminant, Lab, RgbSpace};
use uplift_spectral::spectrum::N_SAMPLES;

/// Direction counts accepted.
pub const MIN_DIRECTIONS: usize = 4;
/// Direction counts accepted.
pub const MAX_DIRECTIONS: usize = 2_000;
/// The default direction count.
pub const DEFAULT_DIRECTIONS: usize = 200;

/// One point on the region's boundary.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct BoundaryPoint {
    /// The unit XYZ direction whose support this point is.
    pub direction: [f64; 3],
    /// XYZ under the light, its white at Y = 1.
    pub xyz: [f64; 3],
    /// CIELAB relative to the light's white.
    pub lab: Lab,
    /// The reflectance reaching it, on the 5 nm grid.
    pub reflectance: Vec<f64>,
}

/// The region's range along L*, a* and b* (over the boundary points).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Extent {
    /// `[min, max]` of L*.
    pub l: [f64; 2],
    /// `[min, max]` of a*.
    pub a: [f64; 2],
    /// `[min, max]` of b*.
    pub b: [f64; 2],
}

/// Where a colour lies against the region.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// Inside (or on) the sampled boundary.
    pub inside: bool,
    /// `min_c (h(c) − c · xyz)` over the sampled directions: ≥ 0 inside, its depth in XYZ units;
    /// negative outside, by how far.
    pub margin: f64,
}

/// The mismatch region of one RGB under one light.
#[derive(Clone, Debug)]
pub struct Region {
    /// The light.
    pub illuminant: &'static str,
    /// XYZ of the light's white (Y = 1).
    pub white: DVec3,
    /// XYZ of the smoothest metamer under the light.
    pub centre: DVec3,
    /// The boundary, one point per direction.
    pub boundary: Vec<BoundaryPoint>,
    /// Directions whose support the simplex failed on, found by Clarabel instead.
    pub fallbacks: usize,
}

/// Which solver finds the support in each direction.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SupportSolver {
    /// The exact bounded-variable simplex, warm-started from one direction to the next, with
    /// Clarabel for any direction it fails on.
    #[default]
    Simplex,
    /// Clarabel's interior-point method in every direction (the reference).
    Clarabel,
}

/// Colours within this XYZ distance outside the sampled support still count as inside (the
/// solver's tolerance).
const ON_BOUNDARY: f64 = 1e-6;

impl Region {
    /// The region of linear `rgb` (in `space`) under `illuminant`, sampled in `directions`
    /// directions, each support found by the simplex.
    pub fn compute(
        space: &RgbSpace,
        rgb: DVec3,
        illuminant: &Illuminant,
        directions: usize,
    ) -> Result<Region, AppearanceError> {
        Region::compute_with(space, rgb, illuminant, directions, SupportSolver::Simplex)
    }

    /// [`Region::compute`] with the supports found by `solver`.
    pub fn compute_with(
        space: &RgbSpace,
        rgb: DVec3,
        illuminant: &Illuminant,
        directions: usize,
        solver: SupportSolver,
    ) -> Result<Region, AppearanceError> {
        let limit = match solver {
            SupportSolver::Simplex => Some(ITERATION_LIMIT),
            SupportSolver::Clarabel => None,
        };
        Region::sample(space, rgb, illuminant, directions, limit)
    }

    /// The region, by the simplex with `limit` pivots per solve, or by Clarabel alone (`None`).
    fn sample(
        space: &RgbSpace,
        rgb: DVec3,
        illuminant: &Illuminant,
        directions: usize,
        limit: Option<usize>,
    ) -> Result<Region, AppearanceError> {
        if !(MIN_DIRECTIONS..=MAX_DIRECTIONS).contains(&directions) {
            return Err(AppearanceError::Directions {
                min: MIN_DIRECTIONS,
                max: MAX_DIRECTIONS,
                given: directions,
            });
        }
        if !rgb.is_finite() {
            return Err(AppearanceError::Rgb(rgb));
        }
        let light = Colorimeter::new(illuminant);
        let eq = colour_rows(&space.rgb_weights, rgb);
        let smooth = solved(
            program::solve(Some(&roughness()), &[0.0; N_SAMPLES], &eq),
            rgb,
        )?;
        let centre = light.xyz(&smooth);
        let j = Lab::jacobian(centre, light.white());
        let along: Vec<DVec3> = fibonacci_sphere(directions)
            .map(|u| (j[0] * u.x + j[1] * u.y + j[2] * u.z).normalize_or_zero())
            .collect();
        let mut supports = Supports::new(space, rgb, limit);
        let w = light.weights();
        let mut boundary: Vec<Option<BoundaryPoint>> = vec![None; directions];
        // Neighbours one after another, so that each warm start is close to its optimum.
        for k in neighbour_chain(&along) {
            let c = along[k];
            let gain: [f64; N_SAMPLES] =
                std::array::from_fn(|i| c.x * w[0][i] + c.y * w[1][i] + c.z * w[2][i]);
            let r = solved(supports.maximise(&gain), rgb)?;
            let xyz = light.xyz(&r);
            boundary[k] = Some(BoundaryPoint {
                direction: c.to_array(),
                xyz: xyz.to_array(),
                lab: Lab::from_xyz(xyz, light.white()),
                reflectance: r,
            });
        }
        Ok(Region {
            illuminant: illuminant.name,
            white: light.white(),
            centre,
            boundary: boundary.into_iter().flatten().collect(),
            fallbacks: supports.fallbacks,
        })
    }

    /// The range of L*, a*, b* over the boundary.
    pub fn extent(&self) -> Extent {
        let mut e = Extent {
            l: [f64::INFINITY, f64::NEG_INFINITY],
            a: [f64::INFINITY, f64::NEG_INFINITY],
            b: [f64::INFINITY, f64::NEG_INFINITY],
        };
        for p in &self.boundary {
            for (range, v) in [
                (&mut e.l, p.lab.l),
                (&mut e.a, p.lab.a),
                (&mut e.b, p.lab.b),
            ] {
                range[0] = range[0].min(v);
                range[1] = range[1].max(v);
            }
        }
        e
    }

    /// Where `xyz` (under this light, white at Y = 1) lies against the sampled boundary.
    pub fn locate(&self, xyz: DVec3) -> Placement {
        let margin = self
            .boundary
            .iter()
            .map(|p| {
                let c = DVec3::from_array(p.direction);
                c.dot(DVec3::from_array(p.xyz)) - c.dot(xyz)
            })
            .fold(f64::INFINITY, f64::min);
        Placement {
            inside: margin >= -ON_BOUNDARY,
            margin,
        }
    }

    /// CIELAB of `xyz` under this light.
    pub fn lab(&self, xyz: DVec3) -> Lab {
        Lab::from_xyz(xyz, self.white)
    }
}

/// The reflectance of a solved program, or the error it stands for.
fn solved(outcome: Outcome, rgb: DVec3) -> Result<Vec<f64>, AppearanceError> {
    match outcome {
        Outcome::Solved(r) => Ok(r),
        Outcome::Infeasible => Err(AppearanceError::RgbUnreachable {
            name: "query".into(),
            rgb,
        }),
        Outcome::Failed(detail) => Err(AppearanceError::Solver {
            name: "query".into(),
            detail,
        }),
    }
}

/// The support in one direction after another: the simplex from its last basis, Clarabel for a
/// direction the simplex fails on (and for all of them if it found no first vertex).
struct Supports {
    eq: [Equality; 3],
    simplex: Option<Simplex>,
    /// Whether the simplex was asked for (so that Clarabel's answers count as fallbacks).
    wanted: bool,
    /// Set up on first need.
    clarabel: Option<Program>,
    fallbacks: usize,
}

impl Supports {
    fn new(space: &RgbSpace, rgb: DVec3, limit: Option<usize>) -> Supports {
        Supports {
            eq: colour_rows(&space.rgb_weights, rgb),
            simplex: limit.and_then(|limit| Simplex::new(&space.rgb_weights, rgb, limit).ok()),
            wanted: limit.is_some(),
            clarabel: None,
            fallbacks: 0,
        }
    }

    /// The `r` maximising `gainᵀ r` subject to `M r = rgb`, `0 ≤ r ≤ 1`.
    fn maximise(&mut self, gain: &[f64; N_SAMPLES]) -> Outcome {
        if let Some(Ok(r)) = self.simplex.as_mut().map(|s| s.maximise(gain)) {
            return Outcome::Solved(r.to_vec());
        }
        self.fallbacks += usize::from(self.wanted);
        let mut clarabel = match self.clarabel.take() {
            Some(program) => program,
            None => match Program::new(None, &[0.0; N_SAMPLES], &self.eq, false) {
                Ok(program) => program,
                Err(failed) => return failed,
            },
        };
        let outcome = clarabel.solve(Some(&gain.map(|g| -g))); // minimises −gainᵀ r
        self.clarabel = Some(clarabel);
        outcome
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uplift_spectral::colour::Gamut;

    fn light(name: &str) -> Illuminant {
        match Illuminant::by_name(name) {
            Ok(light) => light,
            Err(e) => panic!("{e}"),
        }
    }

    fn region(rgb: DVec3, light: &Illuminant, limit: Option<usize>) -> Region {
        let space = RgbSpace::new(Gamut::Srgb);
        match Region::sample(&space, rgb, light, 200, limit) {
            Ok(region) => region,
            Err(e) => panic!("{rgb}: {e}"),
        }
    }

    /// The support `c · xyz` of each boundary point.
    fn supports(region: &Region) -> Vec<f64> {
        let h = |p: &BoundaryPoint| DVec3::from_array(p.direction).dot(DVec3::from_array(p.xyz));
        region.boundary.iter().map(h).collect()
    }

    /// Both regions sample the same directions in the same order, to the same supports.
    fn assert_same(ours: &Region, theirs: &Region, tolerance: f64, what: &str) {
        let directions = |r: &Region| r.boundary.iter().map(|p| p.direction).collect::<Vec<_>>();
        assert_eq!(directions(ours), directions(theirs), "{what}");
        for (k, (a, b)) in supports(ours).iter().zip(supports(theirs)).enumerate() {
            assert!(
                (a - b).abs() <= tolerance,
                "{what}, direction {k}: {a} vs {b}"
            );
        }
    }

    #[test]
    fn the_simplex_region_is_clarabels_in_the_same_order() {
        let space = RgbSpace::new(Gamut::Srgb);
        for rgb in [
            DVec3::new(0.3, 0.2, 0.1),
            DVec3::new(0.05, 0.4, 0.6),
            DVec3::splat(0.18),
            DVec3::splat(1e-4),
            DVec3::new(0.2, 0.0, 0.1),
            DVec3::ONE,
            DVec3::new(0.5, 0.0, 0.0),
        ] {
            for name in ["FL11", "LED-B3", "A"] {
                let what = format!("{rgb} {name}");
                let ours = region(rgb, &light(name), Some(ITERATION_LIMIT));
                assert_eq!(ours.fallbacks, 0, "{what}");
                assert_same(&ours, &region(rgb, &light(name), None), 1e-7, &what);
                for p in &ours.boundary {
                    assert!(p.reflectance.iter().all(|v| (0.0..=1.0).contains(v)));
                    let missed = (space.rgb(&p.reflectance) - rgb).abs().max_element();
                    assert!(missed <= 1e-9, "{what}: RGB missed by {missed:e}");
                }
            }
        }
    }

    #[test]
    fn a_simplex_that_cannot_start_hands_every_direction_to_clarabel() {
        let (rgb, light) = (DVec3::new(0.3, 0.2, 0.1), light("FL11"));
        // No pivots allowed: phase 1 cannot even start.
        let ours = region(rgb, &light, Some(0));
        assert_eq!(ours.fallbacks, 200);
        assert_same(&ours, &region(rgb, &light, None), 1e-12, "all fallen back");
    }

    #[test]
    fn a_direction_the_simplex_fails_on_falls_back_alone() {
        let space = RgbSpace::new(Gamut::Srgb);
        let rgb = DVec3::new(0.3, 0.2, 0.1);
        let w = *Colorimeter::new(&light("A")).weights();
        let mut supports = Supports::new(&space, rgb, Some(ITERATION_LIMIT));
        let Outcome::Solved(first) = supports.maximise(&w[0]) else {
            panic!("solvable")
        };
        if let Some(simplex) = supports.simplex.as_mut() {
            simplex.limit = 0; // only what needs no pivot
        }
        let Outcome::Solved(again) = supports.maximise(&w[0]) else {
            panic!("solvable")
        };
        assert_eq!((first, supports.fallbacks), (again, 0));
        let Outcome::Solved(r) = supports.maximise(&w[1]) else {
            panic!("solvable")
        };
        assert_eq!(supports.fallbacks, 1);
        let mut clarabel = Supports::new(&space, rgb, None);
        let Outcome::Solved(theirs) = clarabel.maximise(&w[1]) else {
            panic!("solvable")
        };
        assert_eq!((r, clarabel.fallbacks), (theirs, 0));
    }

    #[test]
    fn an_unreachable_rgb_is_refused_by_both_solvers() {
        for limit in [Some(ITERATION_LIMIT), None] {
            let space = RgbSpace::new(Gamut::Srgb);
            let got = Region::sample(&space, DVec3::splat(2.0), &light("A"), 200, limit);
            assert!(
                matches!(got, Err(AppearanceError::RgbUnreachable { .. })),
                "{:?}",
                got.map(|r| r.centre)
            );
        }
    }
}
