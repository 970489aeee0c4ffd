//! The RGB of an emission spectrum in a model's space, and its chromaticity.
//!
//! A reflectance's RGB is taken under the space's white light; an emission is a light, so its RGB
//! is `M⁻¹ Σ x̄ȳz̄(λ) E(λ) / Σ ȳ(λ) S(λ)` with `S` the space's white light: the white light itself
//! (as stored, D65 for sRGB) has RGB (1, 1, 1), as Mitsuba's RGB emitters assume.

use glam::DVec3;
use uplift_spectral::colour::{Gamut, RgbSpace, CIE1931};
use uplift_spectral::spectrum::N_SAMPLES;

/// A point of the chromaticity plane of a model's RGB space: `(r, g) = (R, G) / (R + G + B)`.
pub type Chroma = [f64; 2];

/// Emission → linear RGB of one space, and the chromaticities it is modelled over.
#[derive(Clone, Debug)]
pub struct EmissionSpace {
    /// The primaries.
    pub gamut: Gamut,
    /// `weights[c][i]`: contribution of emission sample `i` to channel `c`.
    pub weights: [[f64; N_SAMPLES]; 3],
    /// Linear RGB → CIE XYZ (the reflectance side's matrix).
    pub rgb_to_xyz: glam::DMat3,
}

impl EmissionSpace {
    /// The space of `gamut`, normalised so its white light has RGB (1, 1, 1).
    pub fn new(gamut: Gamut) -> EmissionSpace {
        let space = RgbSpace::new(gamut);
        let white = gamut.white_light();
        let cmf = &*CIE1931;
        let norm: f64 = (0..N_SAMPLES).map(|i| cmf[i][1] * white.spd[i]).sum();
        let columns: Vec<DVec3> = (0..N_SAMPLES)
            .map(|i| space.xyz_to_rgb * DVec3::from_array(cmf[i]) / norm)
            .collect();
        let weights = std::array::from_fn(|c| std::array::from_fn(|i| columns[i][c]));
        EmissionSpace {
            gamut,
            weights,
            rgb_to_xyz: space.rgb_to_xyz,
        }
    }

    /// Linear RGB of an emission spectrum on the 5 nm grid.
    pub fn rgb(&self, spectrum: &[f64; N_SAMPLES]) -> DVec3 {
        let w = &self.weights;
        let mut v = DVec3::ZERO;
        for (i, &e) in spectrum.iter().enumerate() {
            v += e * DVec3::new(w[0][i], w[1][i], w[2][i]);
        }
        v
    }

    /// CIE 1931 xy of a linear RGB of this space (`None` for black).
    pub fn xy(&self, rgb: DVec3) -> Option<[f64; 2]> {
        let xyz = self.rgb_to_xyz * rgb;
        let sum = xyz.x + xyz.y + xyz.z;
        (sum.abs() > 0.0 && sum.is_finite()).then(|| [xyz.x / sum, xyz.y / sum])
    }

    /// Relative luminance `Y` of a linear RGB of this space (the white light's is 1).
    pub fn luminance(&self, rgb: DVec3) -> f64 {
        (self.rgb_to_xyz * rgb).y
    }
}

/// `(r, g)` and the size `R + G + B` of an RGB (`None` when the size is not positive and finite).
pub fn chroma_of(rgb: DVec3) -> Option<(Chroma, f64)> {
    let sum = rgb.x + rgb.y + rgb.z;
    (sum > 0.0 && sum.is_finite()).then(|| ([rgb.x / sum, rgb.y / sum], sum))
}
