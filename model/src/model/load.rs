//! Rebuilding a model from its stored data (what loading does), and what it tells of itself.

use super::config::{FieldKind, OutsidePolicy};
use super::file::Prebuilt;
use super::loaded::{Model, ModelData};
use super::owners::UNMODELLED;
use super::place::placed_spectrum;
use super::report::{AppearanceRecord, ByteCounts, FitReport, ModelSummary};
use super::row::Stored;
use super::types::{ModelError, StoredConstraint, FORMAT_VERSION};
use super::vertex_cache::VertexCache;
use super::{build, direct, lookup, owners, uplift};
use crate::base_grid::grid_index;
use crate::family::{Family, PackedFamily};
use crate::hash::KeyMap;
use crate::lattice::{cell_box, cell_of, corner_offset, MAX_DEPTH};
use crate::moments::Mese;
use crate::tree::Octree;
use glam::DVec3;
use rayon::prelude::*;
use uplift_spectral::colour::{check_rgb, RgbSpace};
use uplift_spectral::spectrum::{Samples, N_SAMPLES};

impl Model {
    /// Rebuilds the runtime model (tree, cached spectra, families) from stored data, checking it.
    pub fn from_data(data: ModelData) -> Result<Model, ModelError> {
        Model::from_data_with(data, Prebuilt::default())
    }

    /// As [`Model::from_data`], taking what `prebuilt` holds (a file's `TABL` and `DFLD`
    /// sections) when it is of this build and this tree, else building it.
    pub(super) fn from_data_with(
        data: ModelData,
        prebuilt: Prebuilt<'_>,
    ) -> Result<Model, ModelError> {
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
        // The tree already clustered, with its cache, from the file; else from its shape.
        let (mut tree, stored) = match prebuilt
            .tables
            .and_then(|t| t.take(&data.shape, prebuilt.map))
        {
            Some((tree, spectra)) => (tree, Some(spectra)),
            None => (
                Octree::from_shape(&data.shape)
                    .ok_or_else(|| bad("tree shape does not decode".into()))?,
                None,
            ),
        };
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
        // Checked here; evaluated only when the cache is built.
        let bounded =
            |c: &[f64; 3]| c[0].is_nan() || c[0] <= 0.0 || c[0] >= 1.0 || Mese::new(c).is_ok();
        if !data.base_coeffs.par_iter().all(bounded) {
            return Err(bad("a base vertex has unbounded coefficients".into()));
        }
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
        let stored_field = prebuilt.direct.filter(|_| is_direct);
        let mut families = Vec::with_capacity(data.constraints.len());
        let mut swatches = Vec::new();
        let mut owned: Vec<(u32, u32)> = Vec::with_capacity(data.constraints.len());
        let mut boxes = Vec::with_capacity(data.constraints.len());
        for (k, c) in data.constraints.iter().enumerate() {
            if stored_field.is_some() {
                check_constraint(c)?;
                continue; // its family is stored
            }
            check_constraint(c)?;
            let stored = c
                .representation
                .spectrum()
                .map_err(|e| bad(format!("constraint {}: {e}", c.name)))?;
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
        if stored.is_none() {
            drop(tree.cluster(&owned_leaves));
        } else if owned_leaves.iter().enumerate().any(|(i, &l)| l != i as u32) {
            return Err(bad(
                "its stored tables do not put the constraints' leaves first".into(),
            ));
        }
        let owners = owners::LeafOwners::new(owned.iter().map(|&(_, k)| k).collect(), modelled);
        let cache_from_file = stored.is_some();
        let spectra = match stored {
            Some(spectra) => spectra,
            None => {
                // A direct field's tree is the base grid, its vertices the base's spectra.
                let cached = if is_direct {
                    &[][..]
                } else {
                    &data.constraints[..]
                };
                let base: Vec<Samples> = data.base_coeffs.par_iter().map(base_spectrum).collect();
                let needed = needed_vertices(&tree, depth, &owners);
                VertexCache::built(build::vertex_spectra(
                    &tree, depth, &base, cached, &families, &boxes, &needed,
                ))
            }
        };
        let direct = match (is_direct, stored_field) {
            (false, _) => None,
            (true, None) => Some(direct::DirectField::new(&space, swatches)),
            (true, Some(body)) => Some(direct::DirectField::read(
                body,
                &space,
                data.constraints.len(),
            )?),
        };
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
            cache_from_file,
        };
        model.snap = uplift::snap_table(&model);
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

    /// Records what the appearance constraints asked and got, keeping those of the constraints
    /// the fit kept (the others are in the report's rejections).
    pub fn record_appearance(&mut self, records: Vec<AppearanceRecord>) {
        let kept: std::collections::HashSet<&str> = self
            .data
            .constraints
            .iter()
            .map(|c| c.name.as_str())
            .collect();
        let records = records
            .into_iter()
            .filter(|r| kept.contains(r.name.as_str()))
            .collect();
        self.data.report.appearance = records;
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

    /// Whether loading took the vertex cache from the file ([`super::FileForm::WithCache`])
    /// instead of building it.
    pub fn cache_from_file(&self) -> bool {
        self.cache_from_file
    }

    /// Whether the vertex cache is read in place from the mapped model file ([`Model::load`]
    /// of a file with its tables).
    pub fn cache_mapped(&self) -> bool {
        self.spectra.is_mapped()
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

/// A stored constraint's RGB lies in the cube, its support radius in (0, 0.5] and its leaf
/// within the lattice.
fn check_constraint(c: &StoredConstraint) -> Result<(), ModelError> {
    if check_rgb(c.rgb).is_err()
        || c.radius.is_nan()
        || c.radius <= 0.0
        || c.radius > 0.5
        || c.depth as u32 > MAX_DEPTH
    {
        return Err(ModelError::Inconsistent(format!(
            "constraint {} lies outside the cube or its support radius is not in (0, 0.5]",
            c.name
        )));
    }
    Ok(())
}

/// Whether each vertex of `tree` is a corner of a modelled leaf, or one such a corner takes its
/// value from across a seam (the others are not built).
fn needed_vertices(tree: &Octree, base_depth: u32, owners: &owners::LeafOwners) -> Vec<bool> {
    let mut needed = vec![false; tree.vertices().len()];
    for (l, leaf) in tree.leaves().iter().enumerate() {
        if owners.of(l as u32, tree.leaf_origin(l as u32)) != UNMODELLED {
            for &c in &leaf.corners {
                needed[c as usize] = true;
            }
        }
    }
    super::seams::close_over_seams(tree, base_depth, &mut needed);
    needed
}

/// The spectrum of a base vertex: black at `c_0 ≤ 0`, white at `c_0 ≥ 1`, zeros for an unfitted
/// vertex (NaN), else its bounded MESE (checked bounded before).
fn base_spectrum(c: &[f64; 3]) -> Samples {
    if c[0].is_nan() || c[0] <= 0.0 {
        [0.0; N_SAMPLES]
    } else if c[0] >= 1.0 {
        [1.0; N_SAMPLES]
    } else {
        Mese::new(c).map_or([0.0; N_SAMPLES], |m| m.eval_grid())
    }
}
