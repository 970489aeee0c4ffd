//! `GET /v1/models/{id}/compare`: one colour's spectrum from the model, from the sigmoid
//! baseline and (when the colour lies in a constraint's neighbourhood) the constraint's own
//! spectrum, and how each looks under a few lights, with the CIEDE2000 differences between them.

use crate::mismatch::LabColour;
use serde::{Deserialize, Serialize};
use uplift_spectral::colour::RgbForm;
use utoipa::{IntoParams, ToSchema};

/// The lights compared when the query names none.
pub const DEFAULT_COMPARE_ILLUMINANTS: &str = "D65,F11,LED-B3,A";

/// Most lights one compare query may name.
pub const MAX_COMPARE_ILLUMINANTS: usize = 8;

/// The pattern of `illuminants`: 1 to [`MAX_COMPARE_ILLUMINANTS`] names.
fn illuminants_pattern() -> String {
    crate::patterns::illuminants_up_to(MAX_COMPARE_ILLUMINANTS)
}

/// Query of `GET /v1/models/{id}/compare`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct CompareQuery {
    /// One colour as `r,g,b`, e.g. `0.2,0.4,0.6` (or `51,102,153` with `encoding=srgb8`).
    #[param(example = "0.2,0.4,0.6")]
    pub rgb: String,
    /// How to read `rgb`: `srgb` (default), `linear` or `srgb8`.
    #[param(inline)]
    pub encoding: Option<RgbForm>,
    /// Lights, comma-separated, 1 to 8 of those the service ships (default `D65,F11,LED-B3,A`).
    #[param(example = "D65,F11,LED-B3,A")]
    pub illuminants: Option<String>,
}

crate::patterns::documented!(
    /// [`CompareQuery`] as documented: `rgb` and `illuminants` with their patterns.
    CompareQueryParams for CompareQuery {
        "rgb" => crate::patterns::colour,
        "illuminants" => illuminants_pattern,
    }
);

/// Where a spectrum comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, ToSchema)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// This model's uplift (what `GET /v1/models/{id}/uplift` answers).
    Model,
    /// The sigmoid baseline: Jakob & Hanika's three coefficients fitted to this colour.
    Sigmoid,
    /// The nearby constraint's stored (measured or solved) spectrum.
    Constraint,
}

/// One method's spectrum.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct MethodSpectrum {
    /// The method.
    pub method: Method,
    /// Reflectance at each of `wavelengths`.
    pub spectrum: Vec<f64>,
}

/// The constraint whose neighbourhood holds the colour.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct NearConstraint {
    /// Its index (as in `constraint_names` of the model's detail).
    pub index: u32,
    /// Its name.
    pub name: String,
    /// Its RGB, linear in the model's gamut.
    pub rgb_linear: [f64; 3],
    /// Largest per-channel difference between the colour and the constraint's RGB (linear).
    pub distance: f64,
    /// Its support radius (the fit's influence, same units as `distance`).
    pub radius: f64,
    /// True when the colour fell in the constraint's own leaf (its family shaped the answer).
    pub in_leaf: bool,
}

/// One method's colour under one light.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct Swatch {
    /// The method.
    pub method: Method,
    /// CIELAB under the light, relative to its own white (CIE 1931 2°, no adaptation).
    pub lab: LabColour,
    /// Display sRGB in [0, 1] (encoded): XYZ under the light, Bradford-adapted to D65, clipped;
    /// as the job previews show it.
    pub srgb: [f64; 3],
    /// True when the display colour had to be clipped into [0, 1].
    pub clipped: bool,
}

/// The CIEDE2000 difference between two methods' colours under one light.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct MethodDifference {
    /// First method.
    pub a: Method,
    /// Second method.
    pub b: Method,
    /// ΔE2000 between their CIELAB colours.
    pub delta_e2000: f64,
}

/// Every method under one light.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct UnderLight {
    /// The light's canonical name.
    pub illuminant: String,
    /// One swatch per method, in the order of `spectra`.
    pub swatches: Vec<Swatch>,
    /// ΔE2000 for each pair of methods.
    pub differences: Vec<MethodDifference>,
}

/// The answer of `GET /v1/models/{id}/compare`.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct CompareResponse {
    /// Model id that answered.
    pub model: String,
    /// The colour, linear in the model's gamut.
    pub rgb_linear: [f64; 3],
    /// Wavelength of each sample, nm (380–780 at 5 nm).
    pub wavelengths: Vec<f64>,
    /// The constraint whose neighbourhood holds the colour, if any.
    pub constraint: Option<NearConstraint>,
    /// Per method (model, sigmoid, then constraint when there is one) its spectrum.
    pub spectra: Vec<MethodSpectrum>,
    /// Per light asked for, the methods' colours and differences.
    pub lights: Vec<UnderLight>,
}
