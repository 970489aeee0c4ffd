//! What the model endpoints say: `GET /v1/models` and `GET /v1/models/{id}`.

use serde::{Deserialize, Serialize};
use utoipa::ToSchema;

/// Sizes of a model by kind, bytes.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ModelBytes {
    /// Base grid coefficients (f64).
    pub base_coefficients: usize,
    /// Constraint moments or samples.
    pub constraint_spectra: usize,
    /// Tree topology.
    pub tree_shape: usize,
    /// Vertex spectra cached in memory (f32, 81 per vertex).
    pub cached_spectra: usize,
}

/// What `GET /v1/models` says about each model.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ModelInfo {
    /// Model id, used in URLs.
    pub id: String,
    /// True for the model the id `default` names.
    pub default: bool,
    /// File name the model was loaded from (no directory).
    pub file: Option<String>,
    /// Model file format version.
    pub format_version: u32,
    /// RGB primaries of the cube (`srgb`, `p3`, `rec2020`).
    pub gamut: String,
    /// Cells per axis of the regular base grid.
    pub base_cells: u32,
    /// Constraints honoured.
    pub constraints: usize,
    /// Tree nodes.
    pub nodes: usize,
    /// Tree leaves.
    pub leaves: usize,
    /// Vertices (one cached spectrum each).
    pub vertices: usize,
    /// Leaves per depth.
    pub depth_histogram: Vec<usize>,
    /// Sizes by kind.
    pub bytes: ModelBytes,
    /// Fit settings, as stored in the model.
    #[schema(value_type = Object)]
    pub config: serde_json::Value,
    /// Fit report: base fit quality, constraints kept and rejected, metamers, timings.
    #[schema(value_type = Object)]
    pub report: serde_json::Value,
}

/// `GET /v1/models`.
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ModelList {
    /// Every model served, the default first.
    pub models: Vec<ModelInfo>,
}

/// `GET /v1/models/{id}`: the listing entry plus the constraints' names (index = constraint).
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
pub struct ModelDetail {
    /// The listing entry.
    #[serde(flatten)]
    pub info: ModelInfo,
    /// Names of the constraints, as `constraints` in uplift responses gives them.
    pub constraint_names: Vec<String>,
    /// Each constraint's RGB, linear in the model's gamut (where its spectrum comes back
    /// exactly), in the order of `constraint_names`.
    #[serde(default)]
    pub constraint_rgb: Vec<[f64; 3]>,
}
