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
//!    outward from mid grey ([`crate::fit::fit_grid`]);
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
//! - [`query`]: RGB and 8-bit texels → spectra.
//! - [`mod@file`]: the versioned file layout (sections), reading version 2 too.
//! - [`row`]: a vertex's cached spectrum, 16-bit samples in hero order.
//! - [`memory`]: large tables advised for transparent huge pages.

pub mod build;
pub mod config;
mod direct;
pub mod file;
pub mod fit;
pub mod lookup;
pub mod memory;
mod owners;
pub mod place;
pub mod query;
pub mod report;
pub mod row;
#[cfg(test)]
mod tests;

pub use config::{FieldKind, FitConfig, OutsidePolicy, Progress, Scene, Stage};
pub use file::{FORMAT_VERSION, MAGIC};
pub use lookup::{eval_samples, Corners, Lookup, QueryError, RgbInput, Source};
pub use place::placed_spectrum;
pub use query::to_srgb8;
pub use report::{
    ByteCounts, FitReport, FullModelFigures, Metamer, ModelSummary, Rejection, RoundingCollision,
    SceneReport,
};
pub use row::Stored;

use crate::colour::{check_rgb, RgbSpace};
use crate::family::{Family, PackedFamily};
use crate::fit::grid_index;
use crate::hash::KeyMap;
use crate::lattice::{cell_box, cell_of, corner_offset, MAX_DEPTH, SCALE};
use crate::moments::Mese;
use crate::represent::Representation;
use crate::spectrum::{Samples, N_SAMPLES};
use crate::tree::Octree;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// Constraints whose RGBs lie closer than this (linear RGB, per channel) are true metamers here.
pub const METAMER_DISTANCE: f64 = 4.0 / SCALE as f64;

/// A leaf owned by no constraint ([`owners::LeafOwners::of`]).
const NONE: u32 = u32::MAX;

/// A leaf outside a scene model's modelled region ([`owners::LeafOwners::of`]).
const UNMODELLED: u32 = u32::MAX - 1;

/// A constraint as stored.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StoredConstraint {
    /// Name (unique in the model).
    pub name: String,
    /// Where it came from (file or built-in set).
    pub source: String,
    /// Its spectrum.
    pub representation: Representation,
    /// Linear RGB of the measurement: where it is placed and comes back exactly.
    pub rgb: [f64; 3],
    /// Depth of its leaf.
    pub depth: u8,
    /// Influence radius `R_k`.
    pub radius: f64,
}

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

/// Failures of fitting, loading or saving a model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("not an uplift model file (magic bytes differ)")]
    NotAModel,
    #[error("model format version {found}; this build reads version {FORMAT_VERSION}")]
    Version { found: u32 },
    #[error("model file truncated: {0}")]
    Truncated(String),
    #[error("model file corrupted: checksum mismatch")]
    Checksum,
    #[error("model file inconsistent: {0}")]
    Inconsistent(String),
    #[error("invalid fit settings: {0}")]
    Config(String),
}

/// Which constraint's leaf a query fell into, if any.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Hit {
    /// Index of the constraint (see [`Model::constraint_name`]).
    pub constraint: Option<u32>,
    /// False when the colour lies outside a scene model's modelled region (the answer then
    /// follows the model's [`OutsidePolicy`]).
    pub modelled: bool,
}

/// A colour outside a scene model's modelled region, under [`OutsidePolicy::Error`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("rgb {0:?} lies outside the region this scene model covers")]
pub struct Unmodelled(pub [f64; 3]);

/// A loaded model with its cached vertex spectra.
pub struct Model {
    data: ModelData,
    space: Arc<RgbSpace>,
    tree: Octree,
    spectra: Vec<Stored>,
    /// Per leaf: its constraint, [`NONE`], or [`UNMODELLED`].
    owners: owners::LeafOwners,
    /// Grid cells [`Model::fetch`] answers from the cell alone ([`lookup::plain_cells`]).
    plain_cells: Vec<u64>,
    /// The constraints' families (none for a direct field, which holds its own).
    families: Vec<PackedFamily>,
    snap: KeyMap<[u8; 3], u32>,
    /// The constraint field evaluated at the query ([`FieldKind::Direct`]); the tree and its
    /// cache are then the base grid's alone.
    direct: Option<direct::DirectField>,
}

impl Model {
    /// Rebuilds the runtime model (tree, cached spectra, families) from stored data, checking it.
    pub fn from_data(data: ModelData) -> Result<Model, ModelError> {
        let bad = |m: String| ModelError::Inconsistent(m);
        let depth = data.config.base_depth;
        if !(1..=8).contains(&depth) {
            return Err(bad(format!("base depth {depth}")));
        }
        let side = (1usize << depth) + 1;
        if data.base_coeffs.len() != side * side * side
            || data.base_distance.len() != data.base_coeffs.len()
        {
            return Err(bad(format!(
                "{} base vertices for depth {depth}",
                data.base_coeffs.len()
            )));
        }
        let mut tree = Octree::from_shape(&data.shape)
            .ok_or_else(|| bad("tree shape does not decode".into()))?;
        if tree.leaf_depths().iter().any(|&d| (d as u32) < depth) {
            return Err(bad("tree is coarser than its base grid".into()));
        }
        let is_direct = match data.config.field {
            FieldKind::Direct => true,
            FieldKind::Cached => false,
            FieldKind::Auto => return Err(bad("the field kind was not resolved".into())),
        };
        if is_direct
            && (data.modelled_cells.is_some()
                || tree.leaf_depths().iter().any(|&d| d as u32 != depth))
        {
            return Err(bad(
                "a direct field belongs to a full model on its regular base grid".into(),
            ));
        }
        let space = RgbSpace::shared(data.config.gamut);

        // Base spectra on the regular grid (unfitted vertices of scene models: NaN, kept as zeros).
        let unfitted: Vec<bool> = data.base_coeffs.iter().map(|c| c[0].is_nan()).collect();
        if data.modelled_cells.is_none() && unfitted.iter().any(|u| *u) {
            return Err(bad("a full model has unfitted base vertices".into()));
        }
        let base: Vec<Samples> = data
            .base_coeffs
            .par_iter()
            .map(|c| {
                if c[0].is_nan() || c[0] <= 0.0 {
                    Ok([0.0; N_SAMPLES])
                } else if c[0] >= 1.0 {
                    Ok([1.0; N_SAMPLES])
                } else {
                    Mese::new(c).map(|m| m.eval_grid()).map_err(|_| ())
                }
            })
            .collect::<Result<_, ()>>()
            .map_err(|_| bad("a base vertex has unbounded coefficients".into()))?;

        // Which leaves are modelled: those in modelled base cells, whose base corners are fitted.
        let cells = 1u32 << depth;
        if let Some(modelled) = &data.modelled_cells {
            for &c in modelled {
                let (x, y, z) = (c % cells, (c / cells) % cells, c / cells / cells);
                if c >= cells * cells * cells
                    || (0..8u32).any(|k| {
                        let o = corner_offset(k);
                        unfitted[grid_index(cells, x + o[0], y + o[1], z + o[2])]
                    })
                {
                    return Err(bad(format!("modelled cell {c} lacks fitted corners")));
                }
            }
        }
        let modelled = owners::ModelledCells::new(depth, data.modelled_cells.as_deref());

        // Constraint families and leaves.
        let mut families = Vec::with_capacity(data.constraints.len());
        let mut swatches = Vec::new();
        let mut owned: Vec<(u32, u32)> = Vec::with_capacity(data.constraints.len());
        let mut boxes = Vec::with_capacity(data.constraints.len());
        for (k, c) in data.constraints.iter().enumerate() {
            let stored = c
                .representation
                .spectrum()
                .map_err(|e| bad(format!("constraint {}: {e}", c.name)))?;
            if check_rgb(c.rgb).is_err()
                || c.radius.is_nan()
                || c.radius <= 0.0
                || c.radius > 0.5
                || c.depth as u32 > MAX_DEPTH
            {
                return Err(bad(format!(
                    "constraint {} lies outside the cube or its support radius is not in (0, 0.5]",
                    c.name
                )));
            }
            let p = DVec3::from_array(c.rgb);
            let mut fam = Family::new(&space, &placed_spectrum(&space, &stored, p));
            fam.p = p;
            if is_direct {
                // No leaf of its own: the field is evaluated at the query.
                swatches.push(direct::Swatch::new(&space, &fam, c.radius, c.depth));
                continue;
            }
            families.push(PackedFamily::from(&fam));
            let b = cell_box(p, c.depth as u32);
            let (leaf, origin) = tree.leaf_of_cell(cell_of(c.rgb));
            if origin != b.0 || tree.leaf_depth(leaf) != c.depth || !modelled.contains(origin) {
                return Err(bad(format!("constraint {} does not own its leaf", c.name)));
            }
            owned.push((leaf, k as u32));
            boxes.push(b);
        }

        // One constraint per leaf (two in one leaf: the second does not own it).
        owned.sort_unstable();
        if let Some(w) = owned.windows(2).find(|w| w[0].0 == w[1].0) {
            let name = &data.constraints[w[1].1 as usize].name;
            return Err(bad(format!("constraint {name} does not own its leaf")));
        }
        // The constraints' leaves hold the corners texel-heavy queries read: keep each together,
        // first in the tree, which lets the owners be a table over those leaves alone.
        let owned_leaves: Vec<u32> = owned.iter().map(|&(l, _)| l).collect();
        drop(tree.cluster(&owned_leaves));
        let owners = owners::LeafOwners::new(owned.iter().map(|&(_, k)| k).collect(), modelled);

        let mut needed = vec![false; tree.vertices().len()];
        for (l, leaf) in tree.leaves().iter().enumerate() {
            if owners.of(l as u32, tree.leaf_origin(l as u32)) != UNMODELLED {
                for &c in &leaf.corners {
                    needed[c as usize] = true;
                }
            }
        }
        // A direct field's tree is the base grid, its vertices the base's spectra.
        let cached = if is_direct {
            &[][..]
        } else {
            &data.constraints[..]
        };
        let spectra =
            build::vertex_spectra(&tree, depth, &base, cached, &families, &boxes, &needed);
        let direct = is_direct.then(|| direct::DirectField::new(&space, swatches));
        // A direct field's fetch reads its own index, not these.
        let plain_cells = if is_direct {
            Vec::new()
        } else {
            lookup::plain_cells(&tree, &owners)
        };
        // Positions served the build; a loaded model's queries do not read them.
        tree.drop_positions();
        let mut model = Model {
            data,
            space,
            tree,
            spectra,
            plain_cells,
            owners,
            families,
            snap: KeyMap::default(),
            direct,
        };
        model.snap = query::snap_table(&model);
        Ok(model)
    }

    /// What this model answers outside its modelled region (only scene models have one).
    pub fn outside_policy(&self) -> OutsidePolicy {
        self.data.outside
    }

    /// Whether every colour of the cube is modelled (not a scene model).
    pub fn is_full(&self) -> bool {
        self.data.modelled_cells.is_none()
    }

    /// Name of constraint `k`.
    pub fn constraint_name(&self, k: u32) -> Option<&str> {
        self.data
            .constraints
            .get(k as usize)
            .map(|c| c.name.as_str())
    }

    /// The stored constraints.
    pub fn constraints(&self) -> &[StoredConstraint] {
        &self.data.constraints
    }

    /// Linear RGB of constraint `k` (where its spectrum comes back exactly).
    pub fn constraint_rgb(&self, k: u32) -> Option<DVec3> {
        self.data
            .constraints
            .get(k as usize)
            .map(|c| DVec3::from_array(c.rgb))
    }

    /// The RGB space of the cube.
    pub fn space(&self) -> &RgbSpace {
        &self.space
    }

    /// The fit report, for callers that add what they learnt before fitting (merged inputs).
    pub fn report_mut(&mut self) -> &mut FitReport {
        &mut self.data.report
    }

    /// Stored data (settings, report).
    pub fn data(&self) -> &ModelData {
        &self.data
    }

    /// The tree.
    pub fn tree(&self) -> &Octree {
        &self.tree
    }

    /// Bytes of what loading builds for queries: the cached vertex spectra, and a direct
    /// field's families and candidate index.
    pub fn cache_bytes(&self) -> usize {
        let direct = self.direct.as_ref().map_or(0, |d| d.bytes());
        self.spectra.len() * std::mem::size_of::<Stored>() + direct
    }

    /// How the constraint field is held (never [`FieldKind::Auto`] in a fitted model).
    pub fn field_kind(&self) -> FieldKind {
        self.data.config.field
    }

    /// What `uplift inspect` and the service show about the model.
    pub fn summary(&self) -> ModelSummary {
        let d = &self.data;
        let stored = d
            .constraints
            .iter()
            .map(|c| c.representation.len())
            .sum::<usize>();
        ModelSummary {
            format_version: FORMAT_VERSION,
            gamut: d.config.gamut,
            base_cells: 1 << d.config.base_depth,
            constraints: d.constraints.len(),
            nodes: self.tree.node_count(),
            leaves: self.tree.leaves().len(),
            vertices: self.tree.vertex_count(),
            depth_histogram: self.tree.depth_histogram(),
            bytes: ByteCounts {
                base_coefficients: d.base_coeffs.iter().filter(|c| !c[0].is_nan()).count() * 3 * 8,
                constraint_spectra: stored * 8,
                tree_shape: d.shape.len(),
                cached_spectra: self.cache_bytes(),
            },
            config: d.config.clone(),
            report: d.report.clone(),
        }
    }
}
