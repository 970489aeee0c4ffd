//! What a fit did and what a model holds: the report stored with the model and the summary
//! `uplift inspect` and the service show.

use super::config::FitConfig;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use uplift_spectral::colour::Gamut;

pub use uplift_appearance::Reached;

/// A constraint left out of the model, and why.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Rejection {
    /// Constraint name.
    pub name: String,
    /// Reason, in words.
    pub reason: String,
}

/// Two constraints with (nearly) the same RGB but different spectra: only one can be honoured.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Metamer {
    /// The one kept.
    pub kept: String,
    /// The one left out.
    pub dropped: String,
    /// Their RGB distance (linear, per channel max).
    pub distance: f64,
}

/// Constraints that round to the same 8-bit sRGB value: a texture can honour one of them there.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RoundingCollision {
    /// The shared 8-bit sRGB value.
    pub rgb8: [u8; 3],
    /// The constraints that round to it.
    pub names: Vec<String>,
    /// The one an 8-bit texel of that value uplifts to (nearest to the value).
    pub honoured: String,
}

/// What a fit did, stored in the model and shown by `uplift inspect`.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct FitReport {
    /// Base grid vertices fitted.
    pub base_vertices: usize,
    /// Base vertices whose fitting distance exceeds the threshold.
    pub base_failures: usize,
    /// Largest base fitting distance (linear RGB).
    pub base_worst_distance: f64,
    /// Fitted base vertices outside the object-colour solid ([`uplift_spectral::solid`]): no reflectance
    /// in [0, 1] has their RGB, so their fitting distance cannot reach zero.
    pub base_unreachable: usize,
    /// How far the farthest of them lies outside the solid (linear RGB).
    pub base_unreachable_worst: f64,
    /// Outward fitting rounds.
    pub base_rounds: u32,
    /// Constraints given.
    pub constraints_given: usize,
    /// Constraints in the model.
    pub constraints_kept: usize,
    /// Left out: outside the gamut or invalid.
    pub rejected: Vec<Rejection>,
    /// True metamers (one of each pair left out).
    pub metamers: Vec<Metamer>,
    /// Exact duplicates merged into an earlier constraint: `(merged, kept)`.
    pub merged: Vec<(String, String)>,
    /// For scene models: what is modelled.
    pub scene: Option<SceneReport>,
    /// 8-bit rounding collisions among kept constraints.
    pub rounding_collisions: Vec<RoundingCollision>,
    /// Histogram of stored coefficient counts (`0` = exact samples).
    pub coefficient_histogram: BTreeMap<usize, usize>,
    /// Largest representation error (ΔE76, worst illuminant) and its constraint.
    pub worst_representation: Option<(String, f64, String)>,
    /// Constraints made from appearance targets (an RGB and its colours under other lights):
    /// what each asked for and what its solved spectrum gives.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub appearance: Vec<AppearanceRecord>,
    /// Per constraint source (file or built-in set): what its reader did and how well the
    /// model honours its entries. Filled by the caller that read the files (`uplift fit`).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub sources: Vec<SourceFit>,
    /// Seconds for the base fit.
    pub base_seconds: f64,
    /// Seconds for everything.
    pub seconds: f64,
}

/// How one constraint source fared: its entries read, extended, kept, merged and rejected, and
/// the worst colour difference between the model's answer and a kept entry's measured spectrum.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct SourceFit {
    /// The file path or `builtin:<set>`.
    pub source: String,
    /// Entries its reader found (delivered or skipped).
    pub entries: usize,
    /// Entries its reader skipped (unreadable, out of range, repeated names), merges aside.
    pub skipped: usize,
    /// Entries measured over less than 380–780 nm and extended to it.
    pub extended: usize,
    /// The range those extended entries were measured over, nm.
    pub measured_nm: Option<[f64; 2]>,
    /// Entries the model holds.
    pub kept: usize,
    /// Entries merged into an identical earlier spectrum.
    pub merged: usize,
    /// Entries left out by the fit (outside the gamut, a shared voxel, a true metamer), and why.
    pub rejected: Vec<Rejection>,
    /// The kept entry whose model answer at its own RGB differs most from its measured spectrum
    /// under FL11, and that ΔE76.
    pub worst_fl11: Option<(String, f64)>,
}

/// A constraint made from appearance targets: its name and source, and per target the colour
/// asked for and the colour its spectrum takes.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct AppearanceRecord {
    /// Constraint name.
    pub name: String,
    /// The file (and line) it came from.
    pub source: String,
    /// Linear RGB asked for under the model's white.
    pub rgb: [f64; 3],
    /// The targets.
    pub targets: Vec<Reached>,
}

/// Coverage of a scene model.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct SceneReport {
    /// Distinct colours the scene uses.
    pub colours: usize,
    /// Base cells modelled, of `total_cells`.
    pub modelled_cells: usize,
    /// Base cells of the cube.
    pub total_cells: usize,
    /// Base vertices fitted.
    pub fitted_vertices: usize,
    /// Constraints the scene's colours touch (kept), of those given.
    pub constraints_touched: usize,
    /// The same figures for the full model of the same constraints, when measured.
    pub full_model: Option<FullModelFigures>,
}

/// Size and cost of a full model, for comparison with a scene model.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct FullModelFigures {
    /// Fit seconds.
    pub seconds: f64,
    /// File bytes.
    pub file_bytes: usize,
    /// Tree nodes.
    pub nodes: usize,
    /// Cached spectra bytes.
    pub cached_bytes: usize,
    /// Scene colours whose spectrum from the scene model differs in any bit from the full
    /// model's (0: each is identical).
    #[serde(default)]
    pub colours_differing: usize,
}

/// Stored and in-memory sizes by kind.
#[derive(Clone, Debug, Serialize)]
pub struct ByteCounts {
    /// Base grid coefficients (f64).
    pub base_coefficients: usize,
    /// Constraint moments or samples.
    pub constraint_spectra: usize,
    /// Tree topology.
    pub tree_shape: usize,
    /// Vertex spectra cached in memory (16-bit fixed point, 81 per vertex).
    pub cached_spectra: usize,
}

/// Parameters, counts and sizes of a model.
#[derive(Clone, Debug, Serialize)]
pub struct ModelSummary {
    /// File format version.
    pub format_version: u32,
    /// RGB primaries.
    pub gamut: Gamut,
    /// Cells per axis of the base grid.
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
    pub bytes: ByteCounts,
    /// Fit settings.
    pub config: FitConfig,
    /// Fit report.
    pub report: FitReport,
}
