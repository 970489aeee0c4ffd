//! The loaded model and the stored data it is rebuilt from.

use super::config::{FitConfig, OutsidePolicy};
use super::direct::DirectField;
use super::owners::LeafOwners;
use super::report::FitReport;
use super::types::StoredConstraint;
use super::vertex_cache::VertexCache;
use crate::family::PackedFamily;
use crate::hash::KeyMap;
use crate::tree::Octree;
use std::sync::Arc;
use uplift_spectral::colour::RgbSpace;

/// Everything a model file holds.
#[derive(Clone, Debug)]
pub struct ModelData {
    /// The fit's settings.
    pub config: FitConfig,
    /// Three coefficients per base vertex (`x + (n+1)(y + (n+1) z)`); `c_0 ≤ 0` is black, `≥ 1` white.
    pub base_coeffs: Vec<[f64; 3]>,
    /// Fitting distance per base vertex.
    pub base_distance: Vec<f32>,
    /// Tree topology, [`Octree::shape`].
    pub shape: Vec<u8>,
    /// Constraints in the model.
    pub constraints: Vec<StoredConstraint>,
    /// Base cells modelled (sorted `x + n(y + n z)`), `None` for the whole cube.
    pub modelled_cells: Option<Vec<u32>>,
    /// Answer outside the modelled cells.
    pub outside: OutsidePolicy,
    /// The fit report.
    pub report: FitReport,
}

/// A loaded model with its cached vertex spectra.
pub struct Model {
    pub(super) data: ModelData,
    pub(super) space: Arc<RgbSpace>,
    pub(super) tree: Octree,
    pub(super) spectra: VertexCache,
    /// Per leaf: its constraint, [`NONE`], or [`UNMODELLED`].
    pub(super) owners: LeafOwners,
    /// Grid cells [`Model::fetch`] answers from the cell alone ([`lookup::plain_cells`]).
    pub(super) plain_cells: Vec<u64>,
    /// The constraints' families (none for a direct field, which holds its own).
    pub(super) families: Vec<PackedFamily>,
    pub(super) snap: KeyMap<[u8; 3], u32>,
    /// The constraint field evaluated at the query ([`FieldKind::Direct`]); the tree and its
    /// cache are then the base grid's alone.
    pub(super) direct: Option<DirectField>,
    /// Whether the vertex cache came from the file rather than being built.
    pub(super) cache_from_file: bool,
}
