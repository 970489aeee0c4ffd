//! How far a colour can move under another light: the metamer mismatch region of an RGB, with
//! this model's answer and the sigmoid baseline's placed in it.

use super::loaded::Model;
use super::lookup::{QueryError, RgbInput};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use uplift_appearance::{AppearanceError, BoundaryPoint, Extent, Region};
use uplift_spectral::colour::{Colorimeter, Illuminant, Lab};
use uplift_spectral::spectrum::N_SAMPLES;

/// The mismatch region of one RGB under one light, and two answers placed in it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct MismatchReport {
    /// The light.
    pub illuminant: String,
    /// The RGB, linear in the model's gamut.
    pub rgb_linear: [f64; 3],
    /// Directions sampled.
    pub directions: usize,
    /// The boundary: per direction the XYZ (white at Y = 1), CIELAB and reflectance reaching it.
    pub boundary: Vec<BoundaryPoint>,
    /// The region's range in L*, a*, b*.
    pub extent: Extent,
    /// This model's answer under the light.
    pub answer: Placed,
    /// The sigmoid baseline's answer (Jakob & Hanika's three coefficients fitted to this RGB).
    pub sigmoid: Placed,
}

/// A colour under the light and where it lies against the region.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Placed {
    /// XYZ under the light, its white at Y = 1.
    pub xyz: [f64; 3],
    /// CIELAB relative to the light's white.
    pub lab: Lab,
    /// Inside (or on) the sampled boundary.
    pub inside: bool,
    /// Depth inside the region (XYZ units; negative: outside by that much).
    pub margin: f64,
}

/// Why a mismatch region could not be had.
#[derive(Debug, thiserror::Error)]
pub enum MismatchError {
    /// The RGB is not a colour the model takes.
    #[error(transparent)]
    Query(#[from] QueryError),
    /// An unknown light, a bad direction count, an RGB no reflectance has.
    #[error(transparent)]
    Region(#[from] AppearanceError),
}

impl Model {
    /// The mismatch region of `input` under `illuminant`, sampled in `directions` directions,
    /// with this model's and the sigmoid baseline's answers placed in it.
    pub fn mismatch(
        &self,
        input: RgbInput,
        illuminant: &Illuminant,
        directions: usize,
    ) -> Result<MismatchReport, MismatchError> {
        let lookup = self.query(input)?;
        let mut answer = [0f32; N_SAMPLES];
        lookup.eval_grid(&mut answer);
        let rgb = input.linear().map_err(QueryError::from)?;
        let space = self.space();
        let region = Region::compute(space, DVec3::from_array(rgb), illuminant, directions)?;
        let light = Colorimeter::new(illuminant);
        let place = |xyz: DVec3| {
            let at = region.locate(xyz);
            Placed {
                xyz: xyz.to_array(),
                lab: region.lab(xyz),
                inside: at.inside,
                margin: at.margin,
            }
        };
        let (sig, _) = uplift_sigmoid::fit_sigmoid(space, DVec3::from_array(rgb), [0.0; 3]);
        Ok(MismatchReport {
            illuminant: illuminant.name.to_string(),
            rgb_linear: rgb,
            directions,
            extent: region.extent(),
            answer: place(light.xyz_f32(&answer)),
            sigmoid: place(light.xyz(&sig.eval_grid())),
            boundary: region.boundary,
        })
    }
}
