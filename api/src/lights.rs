//! The light routes: `GET /v1/lights`, `GET /v1/lights/{id}` and
//! `/v1/lights/{id}/spectrum` (`GET` one radiance, `POST` a batch): emission models, which map
//! unbounded linear RGB radiance to emission spectra.

use crate::uplift::Wavelengths;
use serde::{Deserialize, Serialize};
use utoipa::{IntoParams, ToSchema};

/// What `GET /v1/lights` says about each emission model.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LightInfo {
    /// Emission model id (file stem), used in URLs.
    pub id: String,
    /// File name it was loaded from (no directory).
    pub file: String,
    /// RGB primaries the radiance is read in (`srgb`, `p3`, `rec2020`).
    pub gamut: String,
    /// Names of the measured lamps it reproduces exactly (up to scale).
    pub lamps: Vec<String>,
    /// Vertices over the chromaticity plane (lamps, rings, loci, smooth lattice).
    pub vertices: usize,
    /// Triangles over the vertices.
    pub triangles: usize,
}

/// `GET /v1/lights`: every emission model served (empty when none is).
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LightList {
    /// The emission models, in the order given.
    pub lights: Vec<LightInfo>,
}

/// Query of `GET /v1/lights/{id}/spectrum`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct LightQuery {
    /// One linear RGB radiance as `r,g,b` in the model's primaries: finite, each ≥ 0, not all
    /// 0, unbounded above (HDR), e.g. `1,1,1` (the space's white light) or `2e4,1.5e4,9e3`.
    #[param(example = "1,1,1")]
    pub rgb: String,
    /// Wavelengths as `start:end:step` in nm (default `380:780:5`).
    #[param(example = "380:780:5")]
    pub wavelengths: Option<String>,
}

crate::patterns::documented!(
    /// [`LightQuery`] as documented: `rgb` and `wavelengths` with their patterns.
    LightQueryParams for LightQuery {
        "rgb" => crate::patterns::radiance,
        "wavelengths" => crate::patterns::grid,
    }
);

/// `POST /v1/lights/{id}/spectrum` body.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
#[schema(example = json!({"rgb": [[1.0, 1.0, 1.0], [2000.0, 1500.0, 900.0]], "wavelengths": {"start": 380, "end": 780, "step": 5}}))]
pub struct LightRequest {
    /// Linear RGB radiances, each `[r, g, b]` in the model's primaries: each value ≥ 0, not
    /// all 0 (black has no chromaticity), unbounded above.
    #[schema(schema_with = radiance_array)]
    pub rgb: Vec<[f64; 3]>,
    /// Wavelengths of the returned spectra (default 380:780:5).
    #[serde(default)]
    pub wavelengths: Option<Wavelengths>,
}

/// Answer of both spectrum routes.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct LightResponse {
    /// Emission model id that answered.
    pub light: String,
    /// Wavelength of each spectrum sample, nm.
    pub wavelengths: Vec<f64>,
    /// One emission spectrum per radiance, sampled at `wavelengths`: ≥ 0, its RGB the
    /// radiance's (at a lamp's chromaticity, that lamp's measured spectrum scaled).
    pub spectra: Vec<Vec<f64>>,
    /// Per radiance: the relative luminance `Y` of its RGB (the white light's `(1, 1, 1)` is 1).
    pub luminance: Vec<f64>,
}

/// The schema of `LightRequest::rgb`: arrays of three numbers, each ≥ 0.
fn radiance_array() -> utoipa::openapi::schema::Array {
    use utoipa::openapi::schema::{ArrayBuilder, ObjectBuilder, SchemaType, Type};
    let value = ObjectBuilder::new()
        .schema_type(SchemaType::Type(Type::Number))
        .minimum(Some(0.0));
    let triple = ArrayBuilder::new()
        .items(value)
        .min_items(Some(3))
        .max_items(Some(3));
    ArrayBuilder::new()
        .items(triple)
        .description(Some(
            "Linear RGB radiances, each [r, g, b]: ≥ 0, not all 0, unbounded above",
        ))
        .build()
}
