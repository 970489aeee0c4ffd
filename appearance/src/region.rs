//! The metamer mismatch region: every colour, under a second light, of the reflectances in
//! [0, 1] that share one RGB under the model's white.
//!
//! The region is convex in XYZ (the image of a convex polytope under a linear map), so it is
//! known by its support function `h(c) = max c · W r` subject to `M r = rgb`, `0 ≤ r ≤ 1` (`W`
//! the light's XYZ weights, `M` the space's RGB weights): one linear program per direction `c`,
//! whose optimal `r` is the boundary point's reflectance. Directions are spread evenly in
//! CIELAB around the region's centre (the colour of the smoothest metamer) and mapped to XYZ by
//! the Jacobian's transpose, so the boundary is sampled evenly as the eye sees it.

use crate::directions::fibonacci_sphere;
use crate::program::{self, Outcome, Program};
use crate::rows::{colour_rows, roughness};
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
}

/// Colours within this XYZ distance outside the sampled support still count as inside (the
/// solver's tolerance).
const ON_BOUNDARY: f64 = 1e-6;

impl Region {
    /// The region of linear `rgb` (in `space`) under `illuminant`, sampled in `directions`
    /// directions.
    pub fn compute(
        space: &RgbSpace,
        rgb: DVec3,
        illuminant: &Illuminant,
        directions: usize,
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
        let unreachable = || AppearanceError::RgbUnreachable {
            name: "query".into(),
            rgb,
        };
        let smooth = match program::solve(Some(&roughness()), &[0.0; N_SAMPLES], &eq) {
            Outcome::Solved(r) => r,
            Outcome::Infeasible => return Err(unreachable()),
            Outcome::Failed(detail) => return Err(solver(detail)),
        };
        let centre = light.xyz(&smooth);
        let j = Lab::jacobian(centre, light.white());
        let mut boundary = Vec::with_capacity(directions);
        let mut support =
            Program::new(None, &[0.0; N_SAMPLES], &eq, false).map_err(|o| match o {
                Outcome::Failed(detail) => solver(detail),
                _ => unreachable(),
            })?;
        for u in fibonacci_sphere(directions) {
            let c = (j[0] * u.x + j[1] * u.y + j[2] * u.z).normalize_or_zero();
            let w = light.weights();
            let q: [f64; N_SAMPLES] =
                std::array::from_fn(|i| -(c.x * w[0][i] + c.y * w[1][i] + c.z * w[2][i]));
            let r = match support.solve(Some(&q)) {
                Outcome::Solved(r) => r,
                Outcome::Infeasible => return Err(unreachable()),
                Outcome::Failed(detail) => return Err(solver(detail)),
            };
            let xyz = light.xyz(&r);
            boundary.push(BoundaryPoint {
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
            boundary,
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

fn solver(detail: String) -> AppearanceError {
    AppearanceError::Solver {
        name: "query".into(),
        detail,
    }
}
