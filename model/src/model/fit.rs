//! The fit pipeline: validate, place and represent the constraints, fit the base grid where it
//! is needed, shape the tree, and build the runtime model.

use super::build::build_shape;
use super::config::{FieldKind, FitConfig, Progress, Scene, Stage};
use super::loaded::{Model, ModelData};
use super::place::{place_constraints, Placement};
use super::report::{FitReport, SceneReport};
use super::scene;
use super::types::ModelError;
use super::uplift::find_rounding_collisions;
use crate::base_grid::{fit_grid_where, grid_index, with_prior_chains, GridFit};
use crate::constraints::Constraint;
use crate::lattice::{cell_box, corner_offset, LatticeBox, MAX_DEPTH};
use crate::tree::Octree;
use glam::DVec3;
use std::time::Instant;
use uplift_spectral::colour::{check_rgb, RgbSpace};
use uplift_spectral::solid::ObjectColourSolid;

impl Model {
    /// Fits a model of the whole cube: the constraints (possibly none), then the base grid.
    pub fn fit(
        config: &FitConfig,
        constraints: &[Constraint],
        progress: Progress,
    ) -> Result<Model, ModelError> {
        Self::fit_inner(config, constraints, None, progress)
    }

    /// Fits a model of no more than a scene needs: the constraints whose support reaches what
    /// its colours' lookups read (or all, by flag), and as modelled cells the base cells its
    /// colours fall in and the kept constraints' own; the rest of the cube stays coarse and
    /// unfitted and answers by `scene.outside`. Each scene colour answers with the full model's
    /// bits: constraints are placed against the whole set, the tree around the colours is the
    /// full model's, and base vertices are fitted along the same prior chains (`scene::plan`).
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
        config.validate()?;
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

        // A scene model keeps what its colours' answers read (`scene::plan`), decided once
        // every constraint is placed.
        let mut plan = None;
        let mut select = |placed: &[Placement]| -> Vec<bool> {
            let Some(sc) = scene else {
                return vec![true; placed.len()];
            };
            let p = scene::plan(depth, config.max_depth >= MAX_DEPTH, sc, placed);
            let keep = p.keep.clone();
            plan = Some(p);
            keep
        };
        let stored = place_constraints(
            config,
            &space,
            constraints,
            &mut report,
            progress,
            &mut select,
        );
        let (scene_shape, modelled) = match plan {
            Some(p) => (Some(p.shape), Some(p.modelled)),
            None => (None, None),
        };
        let mask = modelled.as_ref().map(|cells_in| {
            let side = cells as usize + 1;
            let mut want = vec![false; side * side * side];
            for &c in cells_in {
                let (x, y, z) = (c % cells, (c / cells) % cells, c / cells / cells);
                for k in 0..8u32 {
                    let o = corner_offset(k);
                    want[grid_index(cells, x + o[0], y + o[1], z + o[2])] = true;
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
        (report.base_unreachable, report.base_unreachable_worst) = unreachable(&space, &grid);
        report.base_rounds = grid.rounds;
        report.base_seconds = base_start.elapsed().as_secs_f64();
        if let (Some(sc), Some(m)) = (scene, &modelled) {
            report.scene = Some(SceneReport {
                colours: scene::scene_points(sc).len(),
                modelled_cells: m.len(),
                total_cells: (cells as usize).pow(3),
                fitted_vertices: grid.fitted(),
                constraints_touched: stored.len(),
                full_model: None,
            });
        }

        progress(Stage::Tree, 0, 1);
        let field = config.field.resolve(stored.len(), scene.is_some());
        if field == FieldKind::Direct && scene.is_some() {
            return Err(ModelError::Config(
                "the direct field is for full models; a scene model caches its field".into(),
            ));
        }
        let shape = match (field, scene_shape) {
            (FieldKind::Direct, _) => Octree::uniform(depth).shape(),
            (_, Some(shape)) => shape,
            _ => {
                let boxes: Vec<LatticeBox> = stored
                    .iter()
                    .map(|c| cell_box(DVec3::from_array(c.rgb), c.depth as u32))
                    .collect();
                build_shape(depth, &boxes, config.max_depth >= MAX_DEPTH, &|_| true)
            }
        };
        let data = ModelData {
            config: FitConfig {
                field,
                ..config.clone()
            },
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
}

/// Fitted vertices of `grid` outside the object-colour solid of `space`, and the farthest
/// distance outside.
fn unreachable(space: &RgbSpace, grid: &GridFit) -> (usize, f64) {
    use rayon::prelude::*;
    let solid = ObjectColourSolid::new(space);
    let side = grid.cells + 1;
    let n = grid.cells as f64;
    let outside: Vec<f64> = (0..grid.distance.len())
        .into_par_iter()
        .filter(|&i| !grid.distance[i].is_nan())
        .map(|i| {
            let i = i as u32;
            let (x, y, z) = (i % side, (i / side) % side, i / side / side);
            solid.outside_distance(DVec3::new(x as f64, y as f64, z as f64) / n)
        })
        .filter(|&d| d > 1e-9)
        .collect();
    (outside.len(), outside.iter().cloned().fold(0.0, f64::max))
}
