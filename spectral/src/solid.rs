//! The object-colour solid of an RGB space: every linear RGB a reflectance in `[0, 1]` can
//! have under the space's white light. Outside it no spectrum, smooth or not, reproduces the
//! colour, so a fit can only come close; wide gamuts (Rec. 2020, ACES) have cube corners there.
//!
//! With `gᵢ` the RGB of sample `i` alone (`RgbSpace::rgb_weights`), the solid is the zonotope
//! `Z = { Σ ρᵢ gᵢ : 0 ≤ ρᵢ ≤ 1 }`. Its facets are normal to the cross products `n = gᵢ × gⱼ`,
//! and its support in direction `n` is `h(n) = Σₖ max(0, n · gₖ)`. A colour `c` lies in `Z`
//! exactly when `n · c ≤ h(n)` for every such `n` and its opposite.

use crate::colour::RgbSpace;
use crate::spectrum::N_SAMPLES;
use glam::DVec3;

/// The facet planes of an RGB space's object-colour solid.
#[derive(Clone, Debug)]
pub struct ObjectColourSolid {
    /// Unit facet normals and their support values: `c` is inside when `n · c ≤ h` for all.
    planes: Vec<(DVec3, f64)>,
}

impl ObjectColourSolid {
    /// The solid of `space` (about 6,500 planes for 81 samples).
    pub fn new(space: &RgbSpace) -> ObjectColourSolid {
        let w = &space.rgb_weights;
        let g: Vec<DVec3> = (0..N_SAMPLES)
            .map(|i| DVec3::new(w[0][i], w[1][i], w[2][i]))
            .filter(|v| v.length() > 1e-12)
            .collect();
        let mut planes = Vec::with_capacity(g.len() * g.len());
        for i in 0..g.len() {
            for j in i + 1..g.len() {
                let n = g[i].cross(g[j]);
                let len = n.length();
                if len < 1e-14 {
                    continue; // parallel generators give no facet of their own
                }
                let n = n / len;
                let support = |d: DVec3| g.iter().map(|v| d.dot(*v).max(0.0)).sum::<f64>();
                planes.push((n, support(n)));
                planes.push((-n, support(-n)));
            }
        }
        ObjectColourSolid { planes }
    }

    /// How far `rgb` lies outside the solid: 0 inside, else the distance past the farthest
    /// facet plane it crosses (exact off a facet, a lower bound of the Euclidean distance off
    /// an edge or a corner).
    pub fn outside_distance(&self, rgb: DVec3) -> f64 {
        self.planes
            .iter()
            .map(|(n, h)| n.dot(rgb) - h)
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::colour::Gamut;

    #[test]
    fn reflectances_lie_inside_and_beyond_white_lies_outside() {
        let space = RgbSpace::new(Gamut::Srgb);
        let solid = ObjectColourSolid::new(&space);
        // The perfect white is the solid's top corner; anything a reflectance gives is inside.
        assert!(solid.outside_distance(space.rgb(&[1.0; N_SAMPLES])) < 1e-9);
        assert!(solid.outside_distance(DVec3::ZERO) < 1e-12);
        let mut seed = 7u64;
        for _ in 0..200 {
            let rho: Vec<f64> = (0..N_SAMPLES)
                .map(|_| {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    ((seed >> 33) as f64 / (1u64 << 31) as f64).clamp(0.0, 1.0)
                })
                .collect();
            assert!(solid.outside_distance(space.rgb(&rho)) < 1e-9);
        }
        // Brighter than the perfect white, or darker than black: outside, by about the
        // overshoot. (A negative channel alone can be a real colour: a saturated cyan
        // reflectance has negative sRGB red.)
        let d = solid.outside_distance(DVec3::splat(1.1));
        assert!(d > 0.05 && d <= 0.1 * 3f64.sqrt() + 1e-9, "{d}");
        assert!(solid.outside_distance(DVec3::splat(-0.1)) > 0.05);
        assert!(solid.outside_distance(DVec3::new(-0.02, 0.3, 0.3)) < 1e-9);
    }

    #[test]
    fn wide_gamut_corners_are_unreachable_and_srgb_grey_is_not() {
        // Rec. 2020 green (0, 1, 0) is a spectral-locus colour at full brightness: no
        // reflectance reaches it. Mid grey is a reflectance of 0.5 everywhere in every space.
        let rec = ObjectColourSolid::new(&RgbSpace::new(Gamut::Rec2020));
        assert!(rec.outside_distance(DVec3::new(0.0, 1.0, 0.0)) > 0.1);
        let aces = RgbSpace::new(Gamut::AcesCg);
        let solid = ObjectColourSolid::new(&aces);
        assert!(solid.outside_distance(DVec3::splat(0.5)) < 1e-9);
        assert!(solid.outside_distance(DVec3::new(0.0, 1.0, 0.0)) > 0.1);
    }
}
