//! The uplift model: an adaptive octree over linear RGB with one spectrum per vertex, fitted
//! offline, stored compactly, queried like rgb2spec (load, fetch, eval).
//!
//! ```text
//! let model = Model::load(path)?;               // load: rebuilds the cached vertex spectra
//! let hit = model.uplift([0.2, 0.4, 0.6], &mut spectrum);   // fetch + eval: 81 samples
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
//!    its own leaf (so its measured spectrum comes back exactly at its RGB), blended into the base
//!    with weights `K_k = smoothstep(1 − d_k/R_k)` that fall from 1 on its leaf to 0 at distance
//!    `R_k` (at most the gap to the next constraint's leaf, so leaves never share a corner);
//! 3. *seams*: a vertex on the face or edge of a coarser leaf (hanging) takes the coarse leaf's
//!    interpolation, so both sides agree and the uplift is continuous across every face.
//!
//! **Stored vs cached.** The file holds the base coefficients, the constraints (moments at their
//! sufficient count, or samples) and the tree's shape; loading rebuilds the `f32` vertex spectra.

use crate::colour::{check_rgb, srgb_decode, srgb_encode, Gamut, RgbError, RgbSpace};
use crate::constraints::Constraint;
use crate::family::{bounded_mix, Family};
use crate::fit::{fit_grid_where, grid_index, with_prior_chains, FitOptions};
use crate::moments::Mese;
use crate::represent::{judges, sufficient, Representation};
use crate::spectrum::{Samples, N_SAMPLES};
use crate::tree::{cell_of, trilinear_weights, Lattice, Octree, MAX_DEPTH, SCALE};
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

/// First bytes of every model file.
pub const MAGIC: [u8; 8] = *b"UPLIFTOC";
/// Version of the layout after the magic; bumped on any change.
pub const FORMAT_VERSION: u32 = 2;
/// Constraints whose RGBs lie closer than this (linear RGB, per channel) are true metamers here.
pub const METAMER_DISTANCE: f64 = 4.0 / SCALE as f64;
/// Sentinel for "no constraint" in the per-leaf table.
const NONE: u32 = u32::MAX;
/// Sentinel for "outside the modelled region" in the per-leaf table.
const UNMODELLED: u32 = u32::MAX - 1;

/// Index `x + n(y + n z)` of the base cell holding lattice point `c`.
fn base_cell(base_depth: u32, c: Lattice) -> u32 {
    let n = 1u32 << base_depth;
    let b = c.map(|v| (v >> (MAX_DEPTH - base_depth)).min(n - 1));
    b[0] + n * (b[1] + n * b[2])
}

/// Base cells met by a box dilated by `r` lattice units and then by `extra` base cells.
fn influence_cells(
    base_depth: u32,
    b: (Lattice, u32),
    r: u32,
    extra: u32,
) -> impl Iterator<Item = u32> {
    let n = 1u32 << base_depth;
    let unit = SCALE >> base_depth;
    let lo =
        b.0.map(|v| (v.saturating_sub(r) / unit).saturating_sub(extra));
    let hi =
        b.0.map(|v| (((v + b.1 + r).min(SCALE - 1)) / unit + extra).min(n - 1));
    (lo[2]..=hi[2]).flat_map(move |z| {
        (lo[1]..=hi[1]).flat_map(move |y| (lo[0]..=hi[0]).map(move |x| x + n * (y + n * z)))
    })
}

/// Settings of a fit, stored in the model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FitConfig {
    /// Primaries of the RGB cube.
    pub gamut: Gamut,
    /// Depth of the regular base grid (`2^depth` cells per axis).
    pub base_depth: u32,
    /// Vertex fitting threshold and iteration cap.
    pub fit: FitOptions,
    /// Sufficient-coefficient threshold: worst ΔE76 over all shipped illuminants.
    pub coefficient_threshold: f64,
    /// Largest coefficient count tried before storing exact samples.
    pub coefficient_cap: usize,
    /// Largest influence radius of a constraint, linear RGB (per channel).
    pub influence: f64,
    /// Names preferred when true metamers collide (else the first in input order is kept).
    pub prefer: Vec<String>,
    /// Deepest constraint leaf. Below [`MAX_DEPTH`] the tree cannot always separate constraints:
    /// with `max_depth == base_depth` it is the thesis's regular grid, and a constraint whose
    /// cell would share a corner with an earlier one's is dropped and reported. For comparisons.
    #[serde(default = "default_max_depth")]
    pub max_depth: u32,
}

fn default_max_depth() -> u32 {
    MAX_DEPTH
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            gamut: Gamut::Srgb,
            base_depth: 5,
            fit: FitOptions::default(),
            coefficient_threshold: 0.05,
            coefficient_cap: 31,
            influence: 1.0 / 16.0,
            prefer: vec![],
            max_depth: MAX_DEPTH,
        }
    }
}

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
pub struct FitReport {
    /// Base grid vertices fitted.
    pub base_vertices: usize,
    /// Base vertices whose fitting distance exceeds the threshold.
    pub base_failures: usize,
    /// Largest base fitting distance (linear RGB).
    pub base_worst_distance: f64,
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
    /// Seconds for the base fit.
    pub base_seconds: f64,
    /// Seconds for everything.
    pub seconds: f64,
}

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
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelData {
    /// The fit's settings.
    pub config: FitConfig,
    /// Three coefficients per base vertex (`x + (n+1)(y + (n+1) z)`); `c_0 ≤ 0` is black, `≥ 1` white.
    #[serde(with = "sparse")]
    pub base_coeffs: Vec<[f64; 3]>,
    /// Fitting distance per base vertex.
    #[serde(with = "sparse")]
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

/// What a scene model answers for colours outside the region it models.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutsidePolicy {
    /// A sigmoid (Jakob & Hanika) fitted to the colour on the spot: right RGB, slower query.
    #[default]
    Sigmoid,
    /// No spectrum: the checked queries fail with [`Unmodelled`], the spectrum is all zeros.
    Error,
}

/// A colour outside a scene model's modelled region, under [`OutsidePolicy::Error`].
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("rgb {0:?} lies outside the region this scene model covers")]
pub struct Unmodelled(pub [f64; 3]);

/// A scene to fit for: the colours it uses (linear RGB of the model's gamut).
pub struct Scene<'a> {
    /// Distinct colours of the scene's textures.
    pub colours: &'a [[f64; 3]],
    /// 8-bit sRGB texels among them (they snap to constraint families).
    pub texels8: &'a [[u8; 3]],
    /// Keep every given constraint instead of those the colours touch.
    pub keep_all_constraints: bool,
    /// Answer outside the modelled region.
    pub outside: OutsidePolicy,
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
}

/// Stage names passed to progress callbacks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Fitting the base grid.
    Base,
    /// Representing and placing constraints.
    Constraints,
    /// Building the tree and its vertex spectra.
    Tree,
}

/// Progress callback: stage, done, total.
pub type Progress<'a> = &'a (dyn Fn(Stage, usize, usize) + Sync);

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

/// A loaded model with its cached vertex spectra.
pub struct Model {
    data: ModelData,
    space: Arc<RgbSpace>,
    tree: Octree,
    spectra: Vec<Stored>,
    /// Per leaf: its constraint, [`NONE`], or [`UNMODELLED`].
    leaf_constraint: Vec<u32>,
    families: Vec<Family>,
    snap: HashMap<[u8; 3], u32>,
}

/// L∞ distance between two closed lattice boxes, in lattice units (0 when they touch).
fn box_distance(a: (Lattice, u32), b: (Lattice, u32)) -> u32 {
    (0..3)
        .map(|i| {
            let (a0, a1) = (a.0[i], a.0[i] + a.1);
            let (b0, b1) = (b.0[i], b.0[i] + b.1);
            b0.saturating_sub(a1).max(a0.saturating_sub(b1))
        })
        .max()
        .unwrap_or(0)
}

/// The lattice box (origin, size) of the depth-`d` cell containing `p`.
fn cell_box(p: DVec3, depth: u32) -> (Lattice, u32) {
    let s = MAX_DEPTH - depth;
    let c = cell_of(p.to_array());
    (c.map(|v| (v >> s) << s), SCALE >> depth)
}

/// Rounds a linear RGB to 8-bit sRGB.
pub fn to_srgb8(p: DVec3) -> [u8; 3] {
    p.to_array()
        .map(|v| (srgb_encode(v.clamp(0.0, 1.0)) * 255.0).round() as u8)
}

fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// A valid, in-gamut constraint being placed.
struct Candidate {
    name: String,
    source: String,
    /// Linear RGB of the measurement.
    p: DVec3,
    measured: Samples,
}

/// A stored spectrum moved within its metameric family onto the measurement's RGB `p`, so the
/// constraint's RGB is exact even when its moments round the shape (as far as `[0, 1]` allows).
pub fn placed_spectrum(space: &RgbSpace, stored: &Samples, p: DVec3) -> Samples {
    let fam = Family::new(space, stored);
    bounded_mix(stored, &fam.at(p)).0
}

impl Model {
    /// Fits a model of the whole cube: the constraints (possibly none), then the base grid.
    pub fn fit(
        config: &FitConfig,
        constraints: &[Constraint],
        progress: Progress,
    ) -> Result<Model, ModelError> {
        Self::fit_inner(config, constraints, None, progress)
    }

    /// Fits a model of no more than a scene needs: only the base cells its colours fall in, and
    /// the constraints whose influence reaches them (or all, by flag), are modelled and fitted;
    /// the rest of the cube stays coarse and unfitted and answers by `scene.outside`. Inside, the
    /// answers equal the full model's: constraints are placed against the whole set and base
    /// vertices are fitted along the same prior chains.
    pub fn fit_scene(
        config: &FitConfig,
        constraints: &[Constraint],
        scene: &Scene,
        progress: Progress,
    ) -> Result<Model, ModelError> {
        Self::fit_inner(config, constraints, Some(scene), progress)
    }

    fn fit_inner(
        config: &FitConfig,
        constraints: &[Constraint],
        scene: Option<&Scene>,
        progress: Progress,
    ) -> Result<Model, ModelError> {
        let start = Instant::now();
        if !(1..=8).contains(&config.base_depth) {
            return Err(ModelError::Config(format!(
                "base depth {} must be within 1..=8",
                config.base_depth
            )));
        }
        if !(config.fit.threshold > 0.0 && config.fit.threshold.is_finite()) {
            return Err(ModelError::Config(format!(
                "threshold {} must be positive",
                config.fit.threshold
            )));
        }
        if !(config.influence > 0.0 && config.influence <= 0.5) {
            return Err(ModelError::Config(format!(
                "influence {} must be in (0, 0.5]",
                config.influence
            )));
        }
        if !(4..=64).contains(&config.coefficient_cap) {
            return Err(ModelError::Config(format!(
                "coefficient cap {} must be within 4..=64",
                config.coefficient_cap
            )));
        }
        if let Some(sc) = scene {
            if let Some(c) = sc.colours.iter().find(|c| check_rgb(**c).is_err()) {
                return Err(ModelError::Config(format!(
                    "scene colour {c:?} is not a linear RGB in [0, 1]"
                )));
            }
        }
        let space = RgbSpace::shared(config.gamut);
        let depth = config.base_depth;
        let cells = 1u32 << depth;
        let mut report = FitReport {
            constraints_given: constraints.len(),
            ..Default::default()
        };

        // Base cells the scene's colours fall in.
        let scene_cells: Option<std::collections::HashSet<u32>> = scene.map(|sc| {
            let mut set: std::collections::HashSet<u32> = sc
                .colours
                .iter()
                .map(|c| base_cell(depth, cell_of(*c)))
                .collect();
            set.extend(
                sc.texels8
                    .iter()
                    .map(|q| base_cell(depth, cell_of(q.map(|v| srgb_decode(v as f64 / 255.0))))),
            );
            set
        });
        let keep_all = scene.is_none_or(|sc| sc.keep_all_constraints);
        let keep = |b: (Lattice, u32), r: u32| -> bool {
            let Some(set) = &scene_cells else { return true };
            keep_all || influence_cells(depth, b, r, 1).any(|c| set.contains(&c))
        };
        let stored = place_constraints(config, &space, constraints, &mut report, progress, &keep);

        // Modelled cells: the scene's, and wherever a kept constraint reaches.
        let modelled: Option<Vec<u32>> = scene_cells.map(|mut set| {
            for c in &stored {
                let b = cell_box(DVec3::from_array(c.rgb), c.depth as u32);
                set.extend(influence_cells(
                    depth,
                    b,
                    (c.radius * SCALE as f64) as u32,
                    0,
                ));
            }
            let mut v: Vec<u32> = set.into_iter().collect();
            v.sort_unstable();
            v
        });
        let mask = modelled.as_ref().map(|cells_in| {
            let side = cells as usize + 1;
            let mut want = vec![false; side * side * side];
            for &c in cells_in {
                let (x, y, z) = (c % cells, (c / cells) % cells, c / cells / cells);
                for k in 0..8u32 {
                    want[grid_index(cells, x + (k & 1), y + ((k >> 1) & 1), z + ((k >> 2) & 1))] =
                        true;
                }
            }
            with_prior_chains(cells, &want)
        });

        let base_start = Instant::now();
        let grid = fit_grid_where(&space, cells, &config.fit, mask.as_deref(), &|d, t| {
            progress(Stage::Base, d, t)
        });
        report.base_vertices = grid.fitted();
        report.base_failures = grid.failures(config.fit.threshold);
        report.base_worst_distance = grid.distance.iter().cloned().fold(0.0, f64::max);
        report.base_rounds = grid.rounds;
        report.base_seconds = base_start.elapsed().as_secs_f64();
        if let (Some(sc), Some(m)) = (scene, &modelled) {
            report.scene = Some(SceneReport {
                colours: sc.colours.len() + sc.texels8.len(),
                modelled_cells: m.len(),
                total_cells: (cells as usize).pow(3),
                fitted_vertices: grid.fitted(),
                constraints_touched: stored.len(),
                full_model: None,
            });
        }

        progress(Stage::Tree, 0, 1);
        let shape = build_shape(depth, &stored, config.max_depth >= MAX_DEPTH);
        let data = ModelData {
            config: config.clone(),
            base_coeffs: grid.coeffs,
            base_distance: grid.distance.iter().map(|&d| d as f32).collect(),
            shape,
            constraints: stored,
            modelled_cells: modelled,
            outside: scene.map(|s| s.outside).unwrap_or_default(),
            report,
        };
        let mut model = Model::from_data(data)?;
        find_rounding_collisions(&mut model);
        model.data.report.seconds = start.elapsed().as_secs_f64();
        progress(Stage::Tree, 1, 1);
        Ok(model)
    }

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
        let tree = Octree::from_shape(&data.shape)
            .ok_or_else(|| bad("tree shape does not decode".into()))?;
        if tree.leaves().iter().any(|l| (l.depth as u32) < depth) {
            return Err(bad("tree is coarser than its base grid".into()));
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
                if c[0].is_nan() {
                    Ok([0.0; N_SAMPLES])
                } else if c[0] <= 0.0 {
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
        let modelled_set: Option<std::collections::HashSet<u32>> = data
            .modelled_cells
            .as_ref()
            .map(|v| v.iter().copied().collect());
        if let Some(set) = &modelled_set {
            for &c in set {
                let (x, y, z) = (c % cells, (c / cells) % cells, c / cells / cells);
                if c >= cells * cells * cells
                    || (0..8u32).any(|k| {
                        unfitted
                            [grid_index(cells, x + (k & 1), y + ((k >> 1) & 1), z + ((k >> 2) & 1))]
                    })
                {
                    return Err(bad(format!("modelled cell {c} lacks fitted corners")));
                }
            }
        }
        let mut leaf_constraint: Vec<u32> = tree
            .leaves()
            .iter()
            .enumerate()
            .map(|(l, _)| {
                let cell = base_cell(depth, tree.leaf_origin(l as u32));
                match &modelled_set {
                    Some(set) if !set.contains(&cell) => UNMODELLED,
                    _ => NONE,
                }
            })
            .collect();

        // Constraint families and leaves.
        let mut families = Vec::with_capacity(data.constraints.len());
        let mut boxes = Vec::with_capacity(data.constraints.len());
        for (k, c) in data.constraints.iter().enumerate() {
            let stored = c
                .representation
                .spectrum()
                .map_err(|e| bad(format!("constraint {}: {e}", c.name)))?;
            if check_rgb(c.rgb).is_err() || !(c.radius > 0.0) || c.depth as u32 > MAX_DEPTH {
                return Err(bad(format!(
                    "constraint {} lies outside the cube or has no radius",
                    c.name
                )));
            }
            let p = DVec3::from_array(c.rgb);
            let mut fam = Family::new(&space, &placed_spectrum(&space, &stored, p));
            fam.p = p;
            let b = cell_box(p, c.depth as u32);
            let (leaf, origin) = tree.leaf_of_cell(cell_of(c.rgb));
            if origin != b.0
                || tree.leaves()[leaf as usize].depth != c.depth
                || leaf_constraint[leaf as usize] != NONE
            {
                return Err(bad(format!("constraint {} does not own its leaf", c.name)));
            }
            leaf_constraint[leaf as usize] = k as u32;
            families.push(fam);
            boxes.push(b);
        }

        let mut needed = vec![false; tree.vertices().len()];
        for (l, leaf) in tree.leaves().iter().enumerate() {
            if leaf_constraint[l] != UNMODELLED {
                for &c in &leaf.corners {
                    needed[c as usize] = true;
                }
            }
        }
        let spectra = vertex_spectra(
            &tree,
            depth,
            &base,
            &data.constraints,
            &families,
            &boxes,
            &needed,
        );
        let mut model = Model {
            data,
            space,
            tree,
            spectra,
            leaf_constraint,
            families,
            snap: HashMap::new(),
        };
        model.snap = snap_table(&model);
        Ok(model)
    }

    /// Linear RGB → spectrum on the standard grid (into `out`); RGB must be in `[0, 1]`.
    #[inline]
    pub fn uplift(&self, rgb: [f64; 3], out: &mut [f32; N_SAMPLES]) -> Hit {
        let loc = self.tree.locate(rgb);
        let k = self.leaf_constraint[loc.leaf as usize];
        if k == UNMODELLED {
            return self.outside(rgb, out);
        }
        let leaf = &self.tree.leaves()[loc.leaf as usize];
        blend8(&self.spectra, &leaf.corners, &trilinear_weights(loc.t), out);
        Hit {
            constraint: (k != NONE).then_some(k),
            modelled: true,
        }
    }

    /// Checked form of [`Model::uplift`]: rejects NaN and values outside `[0, 1]`.
    pub fn uplift_checked(
        &self,
        rgb: [f64; 3],
        out: &mut [f32; N_SAMPLES],
    ) -> Result<Hit, RgbError> {
        Ok(self.uplift(check_rgb(rgb)?, out))
    }

    /// An 8-bit sRGB texel → spectrum. A texel whose value is a constraint's rounded RGB uplifts
    /// into that constraint's metameric family (as far as it stays a valid reflectance there).
    pub fn uplift_srgb8(&self, q: [u8; 3], out: &mut [f32; N_SAMPLES]) -> Hit {
        let x = q.map(|v| srgb_decode(v as f64 / 255.0));
        let hit = self.uplift(x, out);
        let Some(&k) = self.snap.get(&q).filter(|_| hit.modelled) else {
            return hit;
        };
        let here: Samples = std::array::from_fn(|i| out[i] as f64);
        let (mixed, _) = bounded_mix(&here, &self.families[k as usize].at(DVec3::from_array(x)));
        for (o, v) in out.iter_mut().zip(mixed) {
            *o = v as f32;
        }
        Hit {
            constraint: Some(k),
            modelled: true,
        }
    }

    /// The answer outside a scene model's region, by its [`OutsidePolicy`].
    #[cold]
    fn outside(&self, rgb: [f64; 3], out: &mut [f32; N_SAMPLES]) -> Hit {
        match self.data.outside {
            OutsidePolicy::Sigmoid => {
                let (sig, _) =
                    crate::sigmoid::fit_sigmoid(&self.space, DVec3::from_array(rgb), [0.0; 3]);
                for (o, v) in out.iter_mut().zip(sig.eval_grid()) {
                    *o = v as f32;
                }
            }
            OutsidePolicy::Error => out.fill(0.0),
        }
        Hit {
            constraint: None,
            modelled: false,
        }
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
        self.families.get(k as usize).map(|f| f.p)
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

    /// Bytes of the cached vertex spectra in memory.
    pub fn cache_bytes(&self) -> usize {
        self.spectra.len() * std::mem::size_of::<Stored>()
    }

    /// Serialises to the file layout: magic, version (u32 LE), payload length (u64 LE),
    /// CRC-32 of the payload (u32 LE), payload (bincode 2, standard config).
    pub fn to_bytes(&self) -> Result<Vec<u8>, ModelError> {
        let payload = bincode::serde::encode_to_vec(&self.data, bincode::config::standard())
            .map_err(|e| ModelError::Inconsistent(format!("cannot encode: {e}")))?;
        let mut out = Vec::with_capacity(payload.len() + 24);
        out.extend_from_slice(&MAGIC);
        out.extend_from_slice(&FORMAT_VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
        out.extend_from_slice(&payload);
        Ok(out)
    }

    /// Parses the file layout written by [`Model::to_bytes`], checking everything.
    pub fn from_bytes(bytes: &[u8]) -> Result<Model, ModelError> {
        if bytes.len() < 8 || bytes[..8] != MAGIC {
            return Err(ModelError::NotAModel);
        }
        let header = bytes
            .get(8..24)
            .ok_or_else(|| ModelError::Truncated("header".into()))?;
        let version = u32::from_le_bytes([header[0], header[1], header[2], header[3]]);
        if version != FORMAT_VERSION {
            return Err(ModelError::Version { found: version });
        }
        let mut len8 = [0u8; 8];
        len8.copy_from_slice(&header[4..12]);
        let len = u64::from_le_bytes(len8);
        let crc = u32::from_le_bytes([header[12], header[13], header[14], header[15]]);
        let payload = &bytes[24..];
        if (payload.len() as u64) < len {
            return Err(ModelError::Truncated(format!(
                "payload has {} of {len} bytes",
                payload.len()
            )));
        }
        if payload.len() as u64 > len {
            return Err(ModelError::Inconsistent(format!(
                "{} bytes after the payload",
                payload.len() as u64 - len
            )));
        }
        if crc32fast::hash(payload) != crc {
            return Err(ModelError::Checksum);
        }
        let config = bincode::config::standard().with_limit::<{ 1 << 30 }>();
        let (data, used): (ModelData, usize) =
            bincode::serde::decode_from_slice(payload, config)
                .map_err(|e| ModelError::Inconsistent(format!("payload does not decode: {e}")))?;
        if used != payload.len() {
            return Err(ModelError::Inconsistent(
                "payload has trailing bytes".into(),
            ));
        }
        Model::from_data(data)
    }

    /// Writes the model to `path` atomically (temporary file, then rename); returns bytes written.
    pub fn save(&self, path: &Path) -> Result<usize, ModelError> {
        let bytes = self.to_bytes()?;
        let io = |e| ModelError::Io {
            path: path.display().to_string(),
            source: e,
        };
        let mut tmp_name = path.file_name().unwrap_or_default().to_os_string();
        tmp_name.push(format!(".{}.partial", std::process::id()));
        let tmp = path.with_file_name(tmp_name);
        std::fs::write(&tmp, &bytes).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)?;
        Ok(bytes.len())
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
            vertices: self.tree.vertices().len(),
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

    /// Reads a model from `path`.
    pub fn load(path: &Path) -> Result<Model, ModelError> {
        let bytes = std::fs::read(path).map_err(|e| ModelError::Io {
            path: path.display().to_string(),
            source: e,
        })?;
        Model::from_bytes(&bytes)
    }
}

/// Checks and places the constraints (gamut, duplicates, metamers, leaf depth, radius), then
/// represents those `keep(box, radius)` accepts. Placement always uses every valid constraint, so
/// a scene model places the constraints it keeps exactly as the full model does.
fn place_constraints(
    config: &FitConfig,
    space: &RgbSpace,
    constraints: &[Constraint],
    report: &mut FitReport,
    progress: Progress,
    keep: &(dyn Fn((Lattice, u32), u32) -> bool + Sync),
) -> Vec<StoredConstraint> {
    let mut kept: Vec<Candidate> = vec![];
    for c in constraints {
        let reject = |reason: String| Rejection {
            name: c.name.clone(),
            reason,
        };
        if let Some((i, v)) = c
            .reflectance
            .iter()
            .enumerate()
            .find(|(_, v)| !(0.0..=1.0).contains(*v))
        {
            report.rejected.push(reject(format!(
                "reflectance {v} at {} nm is not in [0, 1]",
                crate::spectrum::wavelength(i)
            )));
            continue;
        }
        let p = space.rgb(&c.reflectance);
        if check_rgb(p.to_array()).is_err() {
            report.rejected.push(reject(format!(
                "outside the {} gamut (linear rgb {:.4} {:.4} {:.4}); a wider gamut keeps it",
                config.gamut.name(),
                p.x,
                p.y,
                p.z
            )));
            continue;
        }
        kept.push(Candidate {
            name: c.name.clone(),
            source: c.source.clone(),
            p,
            measured: c.reflectance,
        });
    }

    // Same RGB: identical spectra merge; different ones are true metamers (keep the preferred,
    // else the first in input order).
    let preferred = |name: &str| config.prefer.iter().any(|p| p == name);
    let mut alive = vec![true; kept.len()];
    let order = spatial_order(&kept);
    for (a_pos, &a) in order.iter().enumerate() {
        for &b in &order[a_pos + 1..] {
            if kept[b].p.x - kept[a].p.x >= METAMER_DISTANCE {
                break;
            }
            if !alive[a] || !alive[b] {
                continue;
            }
            let d = (kept[a].p - kept[b].p).abs().max_element();
            if d < METAMER_DISTANCE {
                let (first, second) = if a < b { (a, b) } else { (b, a) };
                if kept[first]
                    .measured
                    .iter()
                    .zip(&kept[second].measured)
                    .all(|(x, y)| (x - y).abs() <= 1e-9)
                {
                    alive[second] = false;
                    report
                        .merged
                        .push((kept[second].name.clone(), kept[first].name.clone()));
                    continue;
                }
                let (keep, drop) = if preferred(&kept[second].name) && !preferred(&kept[first].name)
                {
                    (second, first)
                } else {
                    (first, second)
                };
                alive[drop] = false;
                report.metamers.push(Metamer {
                    kept: kept[keep].name.clone(),
                    dropped: kept[drop].name.clone(),
                    distance: d,
                });
            }
        }
    }
    let kept: Vec<Candidate> = kept
        .into_iter()
        .zip(alive)
        .filter(|(_, a)| *a)
        .map(|(p, _)| p)
        .collect();

    // Leaf depth: the cell holding p must stay clear of every other constraint's cell (h ≤ nn/3),
    // and the measured spectrum's family must be a valid reflectance on the cell's corners.
    let nn = nearest_distances(&kept);
    let depths: Vec<u32> = kept
        .par_iter()
        .zip(&nn)
        .map(|(c, &d)| {
            let fam = Family::new(space, &c.measured);
            let mut depth = config.base_depth;
            while depth < MAX_DEPTH && (1.0 / (1u64 << depth) as f64) > d / 3.0 {
                depth += 1;
            }
            while depth < MAX_DEPTH && !corners_fit(&fam, c.p, depth) {
                depth += 1;
            }
            depth.min(config.max_depth.max(config.base_depth))
        })
        .collect();
    // Depth-limited trees (the regular-grid comparison, the thesis's rule): a voxel holds one
    // seed, so a constraint whose cell an earlier one already seeds is dropped. Seeded voxels may
    // share corners; a shared corner carries one of the families (the thesis stores one
    // representation per seed there and picks by entry at render time, which a vertex cache
    // cannot), so neighbouring seeds are honoured only approximately.
    let (kept, depths): (Vec<Candidate>, Vec<u32>) = if config.max_depth >= MAX_DEPTH {
        (kept, depths)
    } else {
        let mut owner: HashMap<Lattice, usize> = HashMap::new();
        let mut out: (Vec<Candidate>, Vec<u32>) = (vec![], vec![]);
        for (c, d) in kept.into_iter().zip(depths) {
            let (o, _) = cell_box(c.p, d);
            if let Some(&other) = owner.get(&o) {
                let reason = format!("shares its voxel with {} at depth {d}", out.0[other].name);
                report.rejected.push(Rejection {
                    name: c.name.clone(),
                    reason,
                });
                continue;
            }
            owner.insert(o, out.0.len());
            out.0.push(c);
            out.1.push(d);
        }
        out
    };
    let boxes: Vec<(Lattice, u32)> = kept
        .iter()
        .zip(&depths)
        .map(|(c, &d)| cell_box(c.p, d))
        .collect();
    // Supports overlap: a constraint's family reaches `influence` whatever its neighbours, and
    // where supports overlap the field shares the point among them (see `blend_families`).
    let radii: Vec<f64> = vec![config.influence; kept.len()];
    let chosen: Vec<usize> = (0..kept.len())
        .filter(|&k| keep(boxes[k], (radii[k] * SCALE as f64) as u32))
        .collect();

    // Representation (sufficient moments or samples) of the kept ones.
    let judges = judges();
    let total = chosen.len();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let represented: Vec<crate::represent::Represented> = chosen
        .par_iter()
        .map(|&k| {
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
            if n % 64 == 0 {
                progress(Stage::Constraints, n, total);
            }
            sufficient(
                &kept[k].measured,
                &judges,
                config.coefficient_threshold,
                config.coefficient_cap,
            )
        })
        .collect();
    progress(Stage::Constraints, total, total);
    let mut stored = Vec::with_capacity(total);
    for (&k, r) in chosen.iter().zip(represented) {
        let c = &kept[k];
        let count = r.representation.coefficient_count().unwrap_or(0);
        *report.coefficient_histogram.entry(count).or_default() += 1;
        if report
            .worst_representation
            .as_ref()
            .is_none_or(|w| r.worst_delta_e > w.1)
        {
            report.worst_representation = Some((
                c.name.clone(),
                r.worst_delta_e,
                r.worst_illuminant.to_string(),
            ));
        }
        stored.push(StoredConstraint {
            name: c.name.clone(),
            source: c.source.clone(),
            representation: r.representation,
            rgb: c.p.to_array(),
            depth: depths[k] as u8,
            radius: radii[k],
        });
    }
    report.constraints_kept = stored.len();
    stored
}

/// Indices sorted by red channel, for sweep-and-prune neighbour searches.
fn spatial_order(kept: &[Candidate]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..kept.len()).collect();
    order.sort_by(|&a, &b| kept[a].p.x.total_cmp(&kept[b].p.x));
    order
}

/// L∞ distance from each constraint's RGB to its nearest neighbour's (∞ when alone).
fn nearest_distances(kept: &[Candidate]) -> Vec<f64> {
    let order = spatial_order(kept);
    let mut nn = vec![f64::INFINITY; kept.len()];
    for (i, &a) in order.iter().enumerate() {
        for &b in &order[i + 1..] {
            let dx = kept[b].p.x - kept[a].p.x;
            if dx >= nn[a] {
                break;
            }
            let d = (kept[a].p - kept[b].p).abs().max_element();
            nn[a] = nn[a].min(d);
            nn[b] = nn[b].min(d);
        }
        for &b in order[..i].iter().rev() {
            let dx = kept[a].p.x - kept[b].p.x;
            if dx >= nn[a] {
                break;
            }
            let d = (kept[a].p - kept[b].p).abs().max_element();
            nn[a] = nn[a].min(d);
        }
    }
    nn
}

/// L∞ lattice gap from each box to the nearest other box (`SCALE` when alone).
fn nearest_box_gaps(boxes: &[(Lattice, u32)]) -> Vec<u32> {
    let mut order: Vec<usize> = (0..boxes.len()).collect();
    order.sort_by_key(|&i| boxes[i].0[0]);
    let largest = boxes.iter().map(|b| b.1).max().unwrap_or(0);
    (0..order.len())
        .into_par_iter()
        .map(|i| {
            let a = boxes[order[i]];
            let mut gap = SCALE;
            // Later origins: the x gap grows with the origin.
            for &b in &order[i + 1..] {
                if boxes[b].0[0].saturating_sub(a.0[0] + a.1) >= gap {
                    break;
                }
                gap = gap.min(box_distance(a, boxes[b]));
            }
            // Earlier origins: bound the x gap with the largest box size.
            for &b in order[..i].iter().rev() {
                if a.0[0].saturating_sub(boxes[b].0[0] + largest) >= gap {
                    break;
                }
                gap = gap.min(box_distance(a, boxes[b]));
            }
            (order[i], gap)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold(vec![SCALE; boxes.len()], |mut acc, (k, g)| {
            acc[k] = g;
            acc
        })
}

/// Whether the family is a valid reflectance on all 8 corners of the depth-`d` cell holding `p`.
fn corners_fit(fam: &Family, p: DVec3, depth: u32) -> bool {
    let (o, size) = cell_box(p, depth);
    (0..8u32).all(|c| {
        let v = [
            o[0] + (c & 1) * size,
            o[1] + ((c >> 1) & 1) * size,
            o[2] + ((c >> 2) & 1) * size,
        ];
        fam.fits_at(DVec3::from_array(v.map(|x| x as f64 / SCALE as f64)))
    })
}

/// Distance (linear RGB, L∞) from a constraint's leaf within which the tree is graded.
const ROBUST_DISTANCE: f64 = 2.0 / 255.0;
/// Largest cell size near a constraint, as a multiple of its distance from the constraint's leaf.
const GRADING: f64 = 1.0;

/// The tree: regular to `base_depth`; around each constraint, cells touching its leaf as small
/// as the leaf and, when `graded`, cells within [`ROBUST_DISTANCE`] of it no larger than their
/// distance from it; its own leaf never split.
fn build_shape(base_depth: u32, constraints: &[StoredConstraint], graded: bool) -> Vec<u8> {
    let boxes: Vec<(Lattice, u32)> = constraints
        .iter()
        .map(|c| cell_box(DVec3::from_array(c.rgb), c.depth as u32))
        .collect();
    // Grading reaches [`ROBUST_DISTANCE`], or the gap to the nearest other constraint's leaf if
    // that is closer: beyond it the neighbour's own grading samples the field.
    let robust = (ROBUST_DISTANCE * SCALE as f64) as u32;
    let reach: Vec<u32> = if graded {
        nearest_box_gaps(&boxes)
            .into_iter()
            .map(|g| g.min(robust))
            .collect()
    } else {
        vec![0; boxes.len()]
    };
    let geo: Vec<((Lattice, u32), u32)> = boxes.into_iter().zip(reach).collect();
    // Bucket constraints by the base cells their graded box (at least the cells touching the
    // leaf) overlaps.
    let cells = 1u32 << base_depth;
    let unit = SCALE >> base_depth;
    let mut buckets: HashMap<u32, Vec<usize>> = HashMap::new();
    for (k, &(b, r)) in geo.iter().enumerate() {
        for cell in influence_cells(base_depth, b, r.max(1), 0) {
            buckets.entry(cell).or_default().push(k);
        }
    }
    let split = |o: Lattice, d: u32| -> bool {
        if d < base_depth {
            return true;
        }
        let b = o.map(|v| v / unit);
        let Some(list) = buckets.get(&(b[0] + cells * (b[1] + cells * b[2]))) else {
            return false;
        };
        let size = SCALE >> d;
        let node = (o, size);
        if list.iter().any(|&k| geo[k].0 == node) {
            return false;
        }
        list.iter().any(|&k| {
            let (bx, reach) = geo[k];
            let dist = box_distance(node, bx);
            // Graded: cells near a constraint no larger than their distance from its leaf, so
            // the field is sampled finely where its family must hold.
            (dist == 0 && size > bx.1)
                || (dist < reach && size as f64 > (bx.1.max(dist) as f64) * GRADING)
        })
    };
    Octree::build(&split).shape()
}

/// Spectra of every vertex: base, constraint families blended in, hanging vertices resolved.
fn vertex_spectra(
    tree: &Octree,
    base_depth: u32,
    base: &[Samples],
    constraints: &[StoredConstraint],
    families: &[Family],
    boxes: &[(Lattice, u32)],
    needed: &[bool],
) -> Vec<Stored> {
    let n = 1usize << base_depth;
    let unit = SCALE >> base_depth;
    let side = n + 1;
    let base_at = |v: Lattice| -> Samples {
        let cell = v.map(|x| ((x / unit) as usize).min(n - 1));
        let t =
            std::array::from_fn(|a| ((v[a] - cell[a] as u32 * unit) as f64 / unit as f64) as f32);
        let w = trilinear_weights(t);
        let mut out = [0.0; N_SAMPLES];
        for (c, &wc) in w.iter().enumerate() {
            if wc == 0.0 {
                continue;
            }
            let (dx, dy, dz) = (c & 1, (c >> 1) & 1, (c >> 2) & 1);
            let s = &base[(cell[0] + dx) + side * ((cell[1] + dy) + side * (cell[2] + dz))];
            for i in 0..N_SAMPLES {
                out[i] += wc as f64 * s[i];
            }
        }
        out
    };

    // Constraints by the base cells their support (leaf box dilated by R_k) overlaps.
    let mut buckets: HashMap<u32, Vec<u32>> = HashMap::new();
    for (k, c) in constraints.iter().enumerate() {
        let r = (c.radius * SCALE as f64) as u32;
        for cell in influence_cells(base_depth, boxes[k], r, 0) {
            buckets.entry(cell).or_default().push(k as u32);
        }
    }

    let verts = tree.vertices();
    let mut spectra = vec![[0u16; N_SAMPLES]; verts.len()];
    spectra
        .par_iter_mut()
        .enumerate()
        .filter(|(v, _)| needed[*v])
        .for_each(|(v, out)| {
            let pos = verts[v];
            let b = base_at(pos);
            let near = buckets
                .get(&base_cell(base_depth, pos))
                .map(Vec::as_slice)
                .unwrap_or_default();
            let x = DVec3::from_array(pos.map(|c| c as f64 / SCALE as f64));
            let value = blend_families(
                &b,
                x,
                near.iter().map(|&k| {
                    let c = &constraints[k as usize];
                    let d = box_distance((pos, 0), boxes[k as usize]) as f64 / SCALE as f64;
                    (&families[k as usize], d, c.radius)
                }),
            );
            *out = quantize(&value);
        });

    // Seams: hanging vertices take the interpolation of the coarsest leaf they lie on.
    let mut min_depth = vec![u8::MAX; verts.len()];
    for l in tree.leaves() {
        for &c in &l.corners {
            min_depth[c as usize] = min_depth[c as usize].min(l.depth);
        }
    }
    let mut order: Vec<u32> = (0..verts.len() as u32)
        .filter(|&v| needed[v as usize] && min_depth[v as usize] as u32 > base_depth)
        .collect();
    order.sort_by_key(|&v| min_depth[v as usize]);
    for v in order {
        let pos = verts[v as usize];
        let coarse = tree
            .leaves_around(pos)
            .into_iter()
            .filter(|&l| !tree.leaves()[l as usize].corners.contains(&v))
            .min_by_key(|&l| tree.leaves()[l as usize].depth);
        let Some(l) = coarse else { continue };
        let leaf = tree.leaves()[l as usize];
        let o = tree.leaf_origin(l);
        let size = (SCALE >> leaf.depth) as f64;
        let t = std::array::from_fn(|a| ((pos[a] - o[a]) as f64 / size) as f32);
        let mut value = [0f32; N_SAMPLES];
        blend8(&spectra, &leaf.corners, &trilinear_weights(t), &mut value);
        spectra[v as usize] = quantize(&value.map(|x| x as f64));
    }
    spectra
}

/// Falloff of a constraint's support: 1 up to half its radius `r`, then smoothly to 0 at `r`.
fn support(d: f64, r: f64) -> f64 {
    smoothstep(2.0 * (1.0 - d / r))
}

/// Power of the inverse-distance weights that share a point among the constraints covering it.
const SHEPARD_POWER: i32 = 5;

/// The field at `x` given the base spectrum `b` there and the constraints whose support may
/// cover `x`, each as (family, L∞ distance from `x` to its leaf, support radius):
///
/// `value = (1 − T) b + T Σ_k φ_k F̃_k(x)`,  `T = max_k K_k`,  `φ_k = (K_k / d_k^p) / Σ_j (K_j / d_j^p)`
///
/// with `K_k` the [`support`] falloff and `F̃_k(x)` the family member moved towards `b` as far as
/// `[0, 1]` requires ([`bounded_mix`]). The `φ_k` are a partition of unity over the constraints
/// (Shepard's inverse-distance weights with compact support), so between close constraints the
/// field blends their families instead of dipping to the base; the base takes over only where
/// every support fades. On a constraint's own leaf (`d_k = 0`) the value is its family alone.
/// Every term has RGB `x` and lies in `[0, 1]`, so the value does too.
fn blend_families<'a>(
    b: &Samples,
    x: DVec3,
    near: impl Iterator<Item = (&'a Family, f64, f64)>,
) -> Samples {
    let mut cover: f64 = 0.0;
    let mut weighted: Vec<(&Family, f64)> = vec![];
    for (fam, d, r) in near {
        let k = support(d, r);
        if k <= 0.0 {
            continue;
        }
        if d == 0.0 {
            return bounded_mix(b, &fam.at(x)).0;
        }
        cover = cover.max(k);
        weighted.push((fam, k / d.powi(SHEPARD_POWER)));
    }
    if weighted.is_empty() {
        return *b;
    }
    // Terms below 1e-5 of the largest change the value by less than the 16-bit cache resolves.
    let largest = weighted.iter().map(|w| w.1).fold(0.0, f64::max);
    weighted.retain(|w| w.1 >= 1e-5 * largest);
    let total: f64 = weighted.iter().map(|w| w.1).sum();
    let mut value: Samples = b.map(|v| (1.0 - cover) * v);
    for (fam, w) in weighted {
        let member = bounded_mix(b, &fam.at(x)).0;
        let phi = cover * w / total;
        for (o, m) in value.iter_mut().zip(member) {
            *o += phi * m;
        }
    }
    value
}

/// A cached vertex spectrum: reflectance in 16-bit fixed point, `v / 65535` (steps of 1.5e-5).
///
/// Half the bytes of `f32` (random queries are bound by memory traffic, not arithmetic), exact
/// bounds by construction, and an RGB error below 1e-6 after averaging over 81 samples.
pub type Stored = [u16; N_SAMPLES];

/// Largest stored value, reflectance 1.
const UNIT: f32 = 65535.0;

/// Rounds a spectrum in `[0, 1]` to [`Stored`].
fn quantize(s: &Samples) -> Stored {
    s.map(|v| (v.clamp(0.0, 1.0) * UNIT as f64).round() as u16)
}

/// `out = Σ w_c · spectra[corners[c]]`: the trilinear blend of a leaf's corner spectra.
#[inline]
fn blend8(spectra: &[Stored], corners: &[u32; 8], w: &[f32; 8], out: &mut [f32; N_SAMPLES]) {
    let w = w.map(|x| x / UNIT);
    let c: [&Stored; 8] = std::array::from_fn(|i| &spectra[corners[i] as usize]);
    for i in 0..N_SAMPLES {
        let v = |k: usize| c[k][i] as f32;
        out[i] = (w[0] * v(0) + w[1] * v(1))
            + (w[2] * v(2) + w[3] * v(3))
            + ((w[4] * v(4) + w[5] * v(5)) + (w[6] * v(6) + w[7] * v(7)));
    }
}

/// 8-bit sRGB value → constraint honoured there (the nearest when several round to it).
fn snap_table(model: &Model) -> HashMap<[u8; 3], u32> {
    let mut best: HashMap<[u8; 3], (u32, f64)> = HashMap::new();
    for (k, f) in model.families.iter().enumerate() {
        let q = to_srgb8(f.p);
        let centre = DVec3::from_array(q.map(|v| srgb_decode(v as f64 / 255.0)));
        let d = (f.p - centre).length();
        let e = best.entry(q).or_insert((k as u32, d));
        if d < e.1 {
            *e = (k as u32, d);
        }
    }
    best.into_iter().map(|(q, (k, _))| (q, k)).collect()
}

fn find_rounding_collisions(model: &mut Model) {
    let mut groups: BTreeMap<[u8; 3], Vec<u32>> = BTreeMap::new();
    for (k, f) in model.families.iter().enumerate() {
        groups.entry(to_srgb8(f.p)).or_default().push(k as u32);
    }
    let names = |k: u32| model.data.constraints[k as usize].name.clone();
    let collisions = groups
        .into_iter()
        .filter(|(_, ks)| ks.len() > 1)
        .map(|(q, ks)| RoundingCollision {
            rgb8: q,
            names: ks.iter().map(|&k| names(k)).collect(),
            honoured: model.snap.get(&q).map(|&k| names(k)).unwrap_or_default(),
        })
        .collect();
    model.data.report.rounding_collisions = collisions;
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::colour::{delta_e76, Colorimeter, Illuminant};

    fn chip(name: &str, f: impl Fn(f64) -> f64) -> Constraint {
        Constraint {
            name: name.into(),
            source: "test".into(),
            reflectance: std::array::from_fn(|i| f(crate::spectrum::wavelength(i))),
        }
    }

    fn small(constraints: &[Constraint]) -> Model {
        let config = FitConfig {
            base_depth: 3,
            ..Default::default()
        };
        Model::fit(&config, constraints, &|_, _, _| {}).unwrap()
    }

    fn bumpy(l: f64) -> f64 {
        0.35 + 0.25 * ((l - 380.0) / 37.0).sin() * ((l - 380.0) / 210.0).cos()
    }

    #[test]
    fn unconstrained_round_trip_is_exact_in_rgb() {
        let m = small(&[]);
        let mut s = [0f32; N_SAMPLES];
        for rgb in [
            [0.2, 0.4, 0.6],
            [0.9, 0.1, 0.05],
            [0.001, 0.002, 0.0],
            [1.0, 1.0, 1.0],
            [0.0, 0.0, 0.0],
        ] {
            m.uplift(rgb, &mut s);
            let back = m.space().rgb_f32(&s);
            assert!(
                (back - DVec3::from_array(rgb)).abs().max_element() < 2e-6,
                "{rgb:?} → {back}"
            );
            assert!(s.iter().all(|v| (0.0..=1.0).contains(v)));
        }
    }

    #[test]
    fn constraint_comes_back_exactly_at_its_rgb() {
        let c = chip("bumpy", bumpy);
        let m = small(std::slice::from_ref(&c));
        assert_eq!(m.constraints().len(), 1);
        let p = m.constraint_rgb(0).unwrap();
        let mut s = [0f32; N_SAMPLES];
        let hit = m.uplift(p.to_array(), &mut s);
        assert_eq!(hit.constraint, Some(0));
        let fl11 = Colorimeter::new(&Illuminant::by_name("FL11").unwrap());
        let de = delta_e76(fl11.lab(&c.reflectance), fl11.lab_f32(&s));
        assert!(de < 0.06, "FL11 ΔE76 {de}");
        // Moving away, the RGB stays exact.
        let q = p + DVec3::new(0.01, -0.004, 0.002);
        m.uplift(q.to_array(), &mut s);
        assert!((m.space().rgb_f32(&s) - q).abs().max_element() < 2e-6);
    }

    #[test]
    fn uplift_is_continuous_across_coarse_fine_faces() {
        // Two close constraints force deep leaves next to coarse ones.
        let a = chip("a", bumpy);
        let b = chip("b", |l| (bumpy(l) * 1.02).min(1.0));
        let m = small(&[a, b]);
        let depths = m.tree().depth_histogram();
        assert!(depths.len() > 6, "{depths:?}");
        // Walk finely through the refined region: neighbouring queries must be close.
        let p = m.constraint_rgb(0).unwrap();
        let dir = DVec3::new(0.37, 0.52, -0.21).normalize();
        let (mut prev, mut s) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
        let step = 1e-6;
        let mut worst: f32 = 0.0;
        for k in 0..200_000 {
            let x = (p - dir * 0.1 + dir * (k as f64 * step)).clamp(DVec3::ZERO, DVec3::ONE);
            m.uplift(x.to_array(), &mut s);
            if k > 0 {
                let d = s
                    .iter()
                    .zip(&prev)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f32::max);
                worst = worst.max(d);
            }
            prev = s;
        }
        assert!(
            worst < 2e-3,
            "largest jump between queries 1e-6 apart: {worst}"
        );
    }

    #[test]
    fn file_round_trip_and_damage() {
        let m = small(&[chip("bumpy", bumpy)]);
        let bytes = m.to_bytes().unwrap();
        let back = Model::from_bytes(&bytes).unwrap();
        let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
        for rgb in [[0.3, 0.2, 0.1], [0.7, 0.7, 0.2]] {
            m.uplift(rgb, &mut a);
            back.uplift(rgb, &mut b);
            assert_eq!(a, b);
        }
        assert!(matches!(
            Model::from_bytes(&bytes[..bytes.len() / 2]),
            Err(ModelError::Truncated(_))
        ));
        assert!(matches!(
            Model::from_bytes(&bytes[..10]),
            Err(ModelError::Truncated(_))
        ));
        let mut flipped = bytes.clone();
        let last = flipped.len() - 7;
        flipped[last] ^= 0x40;
        assert!(matches!(
            Model::from_bytes(&flipped),
            Err(ModelError::Checksum)
        ));
        assert!(matches!(
            Model::from_bytes(b"P6 not a model at all"),
            Err(ModelError::NotAModel)
        ));
        let mut version = bytes.clone();
        version[8] = 99;
        assert!(matches!(
            Model::from_bytes(&version),
            Err(ModelError::Version { found: 99 })
        ));
        let mut extra = bytes;
        extra.push(0);
        assert!(Model::from_bytes(&extra).is_err());
    }

    #[test]
    fn scene_model_matches_the_full_model_inside_and_falls_back_outside() {
        let given = [
            chip("a", bumpy),
            chip("b", |l| (bumpy(l) * 0.6).min(1.0)),
            chip("c", |l| 0.8 - 0.5 * bumpy(l)),
        ];
        let config = FitConfig {
            base_depth: 4,
            ..Default::default()
        };
        let full = Model::fit(&config, &given, &|_, _, _| {}).unwrap();
        let pa = full.constraint_rgb(0).unwrap();
        // A scene around constraint "a": colours within 0.02 of it.
        let colours: Vec<[f64; 3]> = crate::evaluate::random_rgb(500, 5)
            .into_iter()
            .map(|r| {
                (pa + (DVec3::from_array(r) - 0.5) * 0.04)
                    .clamp(DVec3::ZERO, DVec3::ONE)
                    .to_array()
            })
            .collect();
        for outside in [OutsidePolicy::Sigmoid, OutsidePolicy::Error] {
            let scene = Scene {
                colours: &colours,
                texels8: &[],
                keep_all_constraints: false,
                outside,
            };
            let m = Model::fit_scene(&config, &given, &scene, &|_, _, _| {}).unwrap();
            let rep = m.data().report.scene.clone().unwrap();
            assert!(rep.modelled_cells < rep.total_cells / 8, "{rep:?}");
            assert!(m.constraints().len() < given.len());
            let (mut a, mut b) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
            for c in &colours {
                let hit = m.uplift(*c, &mut a);
                full.uplift(*c, &mut b);
                assert!(hit.modelled);
                let d = a
                    .iter()
                    .zip(&b)
                    .map(|(x, y)| (x - y).abs())
                    .fold(0.0, f32::max);
                assert!(d <= 1e-4, "{c:?}: {d}");
            }
            // Far away: outside the region.
            let far = (DVec3::ONE - pa)
                .clamp(DVec3::splat(0.05), DVec3::splat(0.95))
                .to_array();
            let hit = m.uplift(far, &mut a);
            assert!(!hit.modelled);
            match outside {
                OutsidePolicy::Sigmoid => {
                    assert!((m.space().rgb_f32(&a) - DVec3::from_array(far)).length() < 1e-4)
                }
                OutsidePolicy::Error => assert!(a.iter().all(|v| *v == 0.0)),
            }
            // The file keeps the region and the policy.
            let back = Model::from_bytes(&m.to_bytes().unwrap()).unwrap();
            assert_eq!(back.outside_policy(), outside);
            assert!(!back.uplift(far, &mut a).modelled);
        }
    }

    #[test]
    fn bad_settings_are_errors() {
        for config in [
            FitConfig {
                base_depth: 0,
                ..Default::default()
            },
            FitConfig {
                base_depth: 9,
                ..Default::default()
            },
            FitConfig {
                influence: 0.0,
                ..Default::default()
            },
            FitConfig {
                fit: FitOptions {
                    threshold: f64::NAN,
                    max_iters: 5,
                },
                ..Default::default()
            },
        ] {
            assert!(matches!(
                Model::fit(&config, &[], &|_, _, _| {}),
                Err(ModelError::Config(_))
            ));
        }
    }
}

/// Serialises a per-vertex array whose unfitted entries are NaN (scene models) as a bitmask of
/// the fitted ones plus their values, so a scene model's file holds no more than it fitted.
mod sparse {
    use serde::{Deserialize, Deserializer, Serialize, Serializer};

    /// A value that may be "not fitted".
    pub trait Entry: Copy + Serialize + for<'de> Deserialize<'de> {
        /// The "not fitted" value.
        const NONE: Self;
        /// Whether this is the "not fitted" value.
        fn is_none(&self) -> bool;
    }
    impl Entry for [f64; 3] {
        const NONE: Self = [f64::NAN; 3];
        fn is_none(&self) -> bool {
            self[0].is_nan()
        }
    }
    impl Entry for f32 {
        const NONE: Self = f32::NAN;
        fn is_none(&self) -> bool {
            self.is_nan()
        }
    }

    #[derive(Serialize, Deserialize)]
    struct Packed<T> {
        len: u64,
        fitted: Vec<u64>,
        values: Vec<T>,
    }

    pub fn serialize<T: Entry, S: Serializer>(v: &[T], s: S) -> Result<S::Ok, S::Error> {
        let mut fitted = vec![0u64; v.len().div_ceil(64)];
        let mut values = Vec::with_capacity(v.len());
        for (i, x) in v.iter().enumerate() {
            if !x.is_none() {
                fitted[i / 64] |= 1 << (i % 64);
                values.push(*x);
            }
        }
        Packed {
            len: v.len() as u64,
            fitted,
            values,
        }
        .serialize(s)
    }

    pub fn deserialize<'de, T: Entry, D: Deserializer<'de>>(d: D) -> Result<Vec<T>, D::Error> {
        let p = Packed::<T>::deserialize(d)?;
        let len = usize::try_from(p.len).map_err(serde::de::Error::custom)?;
        if len > 1 << 28 || p.fitted.len() != len.div_ceil(64) {
            return Err(serde::de::Error::custom("sparse array: bad length"));
        }
        let mut out = vec![T::NONE; len];
        let mut values = p.values.into_iter();
        for (i, slot) in out.iter_mut().enumerate() {
            if p.fitted[i / 64] >> (i % 64) & 1 == 1 {
                *slot = values
                    .next()
                    .ok_or_else(|| serde::de::Error::custom("sparse array: too few values"))?;
            }
        }
        if values.next().is_some() {
            return Err(serde::de::Error::custom("sparse array: too many values"));
        }
        Ok(out)
    }
}
