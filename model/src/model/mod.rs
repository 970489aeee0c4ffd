//! The uplift model: an adaptive octree over linear RGB with one spectrum per vertex, fitted
//! offline, stored compactly, queried like rgb2spec (load, fetch, eval).
//!
//! ```text
//! let model = Model::load(path)?;               // load: rebuilds the cached vertex spectra
//! let lookup = model.query(RgbInput::Srgb([0.2, 0.4, 0.6]))?;  // fetch (checked)
//! let v = lookup.eval(550.0);                   // eval: one wavelength, or eval_many / eval_grid
//! let hit = model.uplift([0.2, 0.4, 0.6], &mut spectrum);   // fetch + eval_grid: 81 samples
//! ```
//!
//! **Coordinates are linear RGB.** A query interpolates the spectra of its leaf's 8 corners
//! trilinearly. RGB is linear in the spectrum, so when every vertex spectrum has its vertex's RGB,
//! the interpolated spectrum has *exactly* the query's RGB: the D65 round trip is as good as the
//! vertex fits, at any resolution. In sRGB-encoded coordinates the interpolated RGB would be the
//! linear blend of encoded corners and miss the query (see the README for the figures).
//!
//! **What makes the field.** Three layers, each keeping RGB exact:
//! 1. a *base*: the regular grid of depth `base_depth`, 3 moment coefficients per vertex, fitted
//!    outward from mid grey ([`crate::base_grid::fit_grid`]);
//! 2. per constraint `k`, its *metameric family* `F_k(x)` ([`crate::family`]) on the corners of
//!    its own leaf (so its measured spectrum comes back exactly at its RGB; leaves never share a
//!    corner), and around it a support of radius `R_k` (the fit's `influence`) whatever its
//!    neighbours. Where supports overlap, a partition of unity shares the point among the
//!    constraints and the base takes over only where every support fades
//!    (`build::vertex_spectra`); the tree is graded near each constraint so the blend is
//!    sampled finely where texels land;
//! 3. *seams*: a vertex on the face or edge of a coarser leaf (hanging) takes the coarse leaf's
//!    interpolation, so both sides agree and the uplift is continuous across every face.
//!
//! **Stored vs cached.** The file holds the base coefficients, the constraints (moments at their
//! sufficient count, or samples) and the tree's shape; loading rebuilds the 16-bit vertex spectra.
//!
//! Modules:
//! - [`config`]: fit settings, scene requests, progress stages.
//! - [`report`]: the fit report and the model summary.
//! - [`lookup`]: fetch (RGB → [`Lookup`]) and eval (λ → value), the checked [`Model::query`].
//! - [`fit`]: the fit pipeline (validate, place, fit the base, shape the tree).
//! - [`place`]: constraint checks, metamers, leaf depths, support radii, representations.
//! - [`build`]: the tree's shape and every vertex's spectrum (the field).
//! - `seams`: vertices hanging on a coarser leaf, and what they read.
//! - `scene`: what a scene model keeps (constraints, cells, tree) for its colours' answers.
//! - [`uplift`]: RGB and 8-bit texels → spectra ([`Model::uplift`]), the 8-bit snap table.
//! - [`mod@file`]: the versioned file layout (sections), reading version 2 too.
//! - [`row`]: a vertex's cached spectrum, 16-bit samples in hero order.
//! - [`memory`]: large tables advised for transparent huge pages.

pub mod build;
pub mod config;
mod direct;
pub mod file;
pub mod fit;
mod load;
mod loaded;
pub mod lookup;
pub mod memory;
pub mod mismatch;
mod owners;
pub mod place;
pub mod report;
pub mod row;
mod scene;
mod seams;
#[cfg(test)]
mod tests;
pub mod types;
pub mod uplift;
mod vertex_cache;

pub use config::{FieldKind, FitConfig, OutsidePolicy, Progress, Scene, Stage};
pub use file::FileForm;
pub use loaded::{Model, ModelData};
pub use lookup::{eval_samples, Corners, Lookup, QueryError, RgbInput, Source};
pub use mismatch::{MismatchError, MismatchReport, Placed};
pub use place::placed_spectrum;
pub use report::{
    AppearanceRecord, ByteCounts, FitReport, FullModelFigures, Metamer, ModelSummary, Rejection,
    RoundingCollision, SceneReport, SourceFit,
};
pub use row::Stored;
pub use types::{
    Hit, ModelError, StoredConstraint, Unmodelled, FORMAT_VERSION, MAGIC, METAMER_DISTANCE,
};
pub use uplift::to_srgb8;
pub use vertex_cache::VertexCache;
