//! `GET /v1/models/{id}/mismatch`: the metamer mismatch region of one colour under a second
//! light, and where the model's and the sigmoid baseline's answers lie in it.

use serde::{Deserialize, Serialize};
use uplift_spectral::colour::{Lab, RgbForm};
use utoipa::{IntoParams, ToSchema};

/// Query of `GET /v1/models/{id}/mismatch`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct MismatchQuery {
    /// One colour as `r,g,b`, e.g. `0.2,0.4,0.6` (or `51,102,153` with `encoding=srgb8`).
    #[param(example = "0.2,0.4,0.6")]
    pub rgb: String,
    /// How to read `rgb`: `srgb` (default), `linear` or `srgb8`.
    #[param(inline)]
    pub encoding: Option<RgbForm>,
    /// The second light: any illuminant the service ships (`F11`, `FL11`, `LED-B3`, `A`, …).
    #[param(example = "F11")]
    pub illuminant: String,
    /// Directions the boundary is sampled in (default 200, 4 to 2,000).
    #[param(example = 200, minimum = 4, maximum = 2000)]
    pub directions: Option<usize>,
}

crate::patterns::documented!(
    /// [`MismatchQuery`] as documented: `rgb` and `illuminant` with their patterns.
    MismatchQueryParams for MismatchQuery {
        "rgb" => crate::patterns::colour,
        "illuminant" => crate::patterns::illuminant,
    }
);

/// A CIELAB colour, relative to the light's white.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
pub struct LabColour {
    /// L*.
    pub l: f64,
    /// a*.
    pub a: f64,
    /// b*.
    pub b: f64,
}

impl From<Lab> for LabColour {
    fn from(c: Lab) -> LabColour {
        LabColour {
            l: c.l,
            a: c.a,
            b: c.b,
        }
    }
}

/// One boundary point of the region.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct BoundaryPoint {
    /// The unit XYZ direction whose support this point is.
    pub direction: [f64; 3],
    /// XYZ under the light, its white at Y = 1.
    pub xyz: [f64; 3],
    /// CIELAB relative to the light's white.
    pub lab: LabColour,
    /// The reflectance reaching it, 380–780 nm at 5 nm.
    pub reflectance: Vec<f64>,
}

/// A colour under the light and where it lies against the region.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, ToSchema)]
pub struct Placed {
    /// XYZ under the light, its white at Y = 1.
    pub xyz: [f64; 3],
    /// CIELAB relative to the light's white.
    pub lab: LabColour,
    /// Inside (or on) the sampled boundary.
    pub inside: bool,
    /// Depth inside (XYZ units; negative: outside by that much).
    pub margin: f64,
}

/// The region's range in L*, a* and b*: `[min, max]` each.
#[derive(Clone, Copy, Debug, Serialize, Deserialize, ToSchema)]
pub struct Extent {
    /// L* range.
    pub l: [f64; 2],
    /// a* range.
    pub a: [f64; 2],
    /// b* range.
    pub b: [f64; 2],
}

/// The answer of `GET /v1/models/{id}/mismatch`.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct MismatchResponse {
    /// Model id that answered.
    pub model: String,
    /// The light's canonical name.
    pub illuminant: String,
    /// The colour, linear in the model's gamut.
    pub rgb_linear: [f64; 3],
    /// Directions sampled.
    pub directions: usize,
    /// The boundary, one point per direction.
    pub boundary: Vec<BoundaryPoint>,
    /// The region's range.
    pub extent: Extent,
    /// This model's answer under the light.
    pub answer: Placed,
    /// The sigmoid baseline's answer (Jakob & Hanika's coefficients fitted to this colour).
    pub sigmoid: Placed,
}
