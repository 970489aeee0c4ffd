//! What a scene model keeps so that each of its colours answers with the full model's bits:
//!
//! - the tree as the full model's wherever a leaf touches a base cell holding a scene colour
//!   (the leaves around every vertex those cells' leaves read, so seams hang alike), and
//!   elsewhere only the ancestors of the kept constraints' leaves;
//! - the constraints whose support reaches a vertex the colours' lookups read (their leaves'
//!   corners, and what hanging corners take from coarser leaves), the constraints owning those
//!   leaves, and those an 8-bit texel snaps to;
//! - as modelled cells, the colours' base cells and the kept constraints' own.
//!
//! Elsewhere inside the modelled cells the field may differ from the full model's (a dropped
//! constraint's support is missing there); outside them the scene's policy answers.

use super::build::{build_shape, fraction, support};
use super::config::Scene;
use super::place::Placement;
use super::seams::{close_over_seams, hanging_vertices};
use super::uplift::to_srgb8;
use crate::hash::KeyMap;
use crate::lattice::{base_cell, box_distance, cell_of, influence_cells, LatticeBox, SCALE};
use crate::tree::Octree;
use rayon::prelude::*;
use std::collections::HashSet;
use uplift_spectral::colour::srgb_decode;

/// What a scene model keeps of the full model ([`plan`]).
pub(super) struct ScenePlan {
    /// Per placed constraint, whether it is kept.
    pub keep: Vec<bool>,
    /// The tree's shape.
    pub shape: Vec<u8>,
    /// The modelled base cells, ascending.
    pub modelled: Vec<u32>,
}

/// The linear RGB each scene colour is looked up at (8-bit texels decoded as lookups do).
pub(super) fn scene_points(scene: &Scene) -> Vec<[f64; 3]> {
    let decode = |q: &[u8; 3]| q.map(|v| srgb_decode(v as f64 / 255.0));
    scene
        .colours
        .iter()
        .copied()
        .chain(scene.texels8.iter().map(decode))
        .collect()
}

/// What a scene model of `scene` keeps, given every placed constraint of the full model.
pub(super) fn plan(
    base_depth: u32,
    graded: bool,
    scene: &Scene,
    placed: &[Placement],
) -> ScenePlan {
    let n = 1u32 << base_depth;
    let unit = SCALE >> base_depth;
    let points = scene_points(scene);
    let mut in_scene = vec![false; (n as usize).pow(3)];
    for p in &points {
        in_scene[base_cell(base_depth, cell_of(*p)) as usize] = true;
    }
    let boxes: Vec<LatticeBox> = placed.iter().map(|p| p.leaf).collect();
    let cell_at = |o: [u32; 3]| o.map(|v| (v / unit).min(n - 1));
    // A node touches (its closed box meets) a scene cell's closed box.
    let touches_scene = |node: LatticeBox| -> bool {
        let c = cell_at(node.0);
        let near = |a: usize| c[a].saturating_sub(1)..=(c[a] + 1).min(n - 1);
        near(2).any(|z| {
            near(1).any(|y| {
                near(0).any(|x| {
                    let cell = x + n * (y + n * z);
                    in_scene[cell as usize]
                        && box_distance(node, ([x * unit, y * unit, z * unit], unit)) == 0
                })
            })
        })
    };
    let region = Octree::from_shape(&build_shape(base_depth, &boxes, graded, &touches_scene))
        .unwrap_or_default();

    // The vertices the scene's lookups read, and those they take through seams.
    let mut needed = vec![false; region.vertices().len()];
    let mut read_leaves = HashSet::new();
    for p in &points {
        let loc = region.locate(*p);
        read_leaves.insert(loc.leaf);
        loc.corners.iter().for_each(|&c| needed[c as usize] = true);
    }
    close_over_seams(&region, base_depth, &mut needed);
    for (v, _) in hanging_vertices(&region, base_depth, &needed) {
        needed[v as usize] = false; // takes its value from its coarse leaf's corners
    }

    // Kept: every constraint whose support reaches a blended vertex (among those the field
    // considers there, its base cell's), those owning a leaf read, those a texel snaps to.
    let mut keep = vec![scene.keep_all_constraints; placed.len()];
    let mut buckets: KeyMap<u32, Vec<u32>> = KeyMap::default();
    for (k, c) in placed.iter().enumerate() {
        let r = (c.radius * SCALE as f64) as u32;
        for cell in influence_cells(base_depth, c.leaf, r, 0) {
            buckets.entry(cell).or_default().push(k as u32);
        }
    }
    let verts = region.vertices();
    let reached: Vec<u32> = (0..verts.len())
        .into_par_iter()
        .filter(|&v| needed[v])
        .flat_map_iter(|v| {
            let pos = verts[v];
            let near = buckets
                .get(&base_cell(base_depth, pos))
                .map(Vec::as_slice)
                .unwrap_or_default();
            near.iter().copied().filter(move |&k| {
                let c = &placed[k as usize];
                support(fraction(box_distance((pos, 0), c.leaf)), c.radius) > 0.0
            })
        })
        .collect();
    reached.into_iter().for_each(|k| keep[k as usize] = true);
    let owner: KeyMap<(u32, u32, u32, u32), usize> = boxes
        .iter()
        .enumerate()
        .map(|(k, &(o, s))| ((o[0], o[1], o[2], s), k))
        .collect();
    for &l in &read_leaves {
        let o = region.leaf_origin(l);
        let size = SCALE >> region.leaf_depth(l);
        if let Some(&k) = owner.get(&(o[0], o[1], o[2], size)) {
            keep[k] = true;
        }
    }
    let texels: HashSet<[u8; 3]> = scene.texels8.iter().copied().collect();
    for (k, c) in placed.iter().enumerate() {
        keep[k] |= texels.contains(&to_srgb8(c.rgb));
    }

    // The tree: the region's, and the way down to each kept constraint's leaf.
    let mut kept_leaves: KeyMap<u32, Vec<LatticeBox>> = KeyMap::default();
    for (b, _) in boxes.iter().zip(&keep).filter(|(_, &k)| k) {
        kept_leaves
            .entry(base_cell(base_depth, b.0))
            .or_default()
            .push(*b);
    }
    let holds_kept_leaf = |node: LatticeBox| -> bool {
        let c = cell_at(node.0);
        kept_leaves
            .get(&(c[0] + n * (c[1] + n * c[2])))
            .is_some_and(|leaves| {
                leaves.iter().any(|&(o, s)| {
                    s < node.1
                        && (0..3).all(|a| node.0[a] <= o[a] && o[a] + s <= node.0[a] + node.1)
                })
            })
    };
    let within = |node: LatticeBox| touches_scene(node) || holds_kept_leaf(node);
    let shape = build_shape(base_depth, &boxes, graded, &within);
    let mut modelled: Vec<u32> = (0..in_scene.len() as u32)
        .filter(|&c| in_scene[c as usize])
        .chain(kept_leaves.keys().copied())
        .collect();
    modelled.sort_unstable();
    modelled.dedup();
    ScenePlan {
        keep,
        shape,
        modelled,
    }
}
