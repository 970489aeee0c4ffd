//! Seams: the vertices that hang on a coarser leaf (they take its interpolation, so both sides
//! of a face agree), and the vertices a set of needed ones reads through them.

use crate::lattice::SCALE;
use crate::tree::{trilinear_weights, Octree};
use rayon::prelude::*;

/// The needed vertices that hang on a coarser leaf (lie on its face or edge without being its
/// corner), each with the coarsest such leaf, ordered by that leaf's depth (coarsest first).
pub(super) fn hanging_vertices(tree: &Octree, base_depth: u32, needed: &[bool]) -> Vec<(u32, u32)> {
    // A vertex's coarsest leaf among those it is a corner of: a vertex of the base grid alone
    // (every leaf it touches at the base depth) cannot hang.
    let mut min_depth = vec![u8::MAX; needed.len()];
    for (l, &depth) in tree.leaves().iter().zip(tree.leaf_depths()) {
        for &c in &l.corners {
            min_depth[c as usize] = min_depth[c as usize].min(depth);
        }
    }
    let verts = tree.vertices();
    let mut hanging: Vec<(u32, u32)> = (0..verts.len() as u32)
        .into_par_iter()
        .filter(|&v| needed[v as usize] && min_depth[v as usize] as u32 > base_depth)
        .filter_map(|v| {
            let coarse = tree
                .leaves_around(verts[v as usize])
                .into_iter()
                .filter(|&l| !tree.leaves()[l as usize].corners.contains(&v))
                .min_by_key(|&l| tree.leaf_depth(l))?;
            Some((v, coarse))
        })
        .collect();
    // Keys are distinct (one entry per vertex), so the unstable sort's order is determined.
    hanging.par_sort_unstable_by_key(|&(v, l)| (tree.leaf_depth(l), v));
    hanging
}

/// The weights of leaf `l`'s corners in the value of vertex `v`, which hangs on it.
pub(super) fn seam_weights(tree: &Octree, v: u32, l: u32) -> [f32; 8] {
    let pos = tree.vertices()[v as usize];
    let o = tree.leaf_origin(l);
    let size = (SCALE >> tree.leaf_depth(l)) as f64;
    let t = std::array::from_fn(|a| ((pos[a] - o[a]) as f64 / size) as f32);
    trilinear_weights(t)
}

/// Marks, besides `needed`, every vertex whose value a needed hanging vertex takes (a corner of
/// weight other than 0 of the leaf it hangs on), and theirs in turn.
pub(super) fn close_over_seams(tree: &Octree, base_depth: u32, needed: &mut [bool]) {
    if needed.iter().all(|&n| n) {
        return;
    }
    loop {
        let mut added = false;
        for (v, l) in hanging_vertices(tree, base_depth, needed) {
            let corners = tree.leaves()[l as usize].corners;
            for (c, w) in corners.into_iter().zip(seam_weights(tree, v, l)) {
                if w != 0.0 && !needed[c as usize] {
                    needed[c as usize] = true;
                    added = true;
                }
            }
        }
        if !added {
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::Lattice;

    /// A cell split once beside an unsplit one: the split side's vertices in the middle of the
    /// shared face hang on the unsplit cell, and closing over the seams adds that cell's four
    /// face corners (weights other than 0), not its far ones.
    #[test]
    fn closing_over_seams_adds_the_face_corners_hanging_vertices_read() {
        let h = SCALE / 2;
        // Depth 1 everywhere; the cell at the origin split once more.
        let tree = Octree::build(&|o: Lattice, d| d < 1 || (d == 1 && o == [0, 0, 0]));
        let verts = tree.vertices();
        let q = SCALE / 4;
        let index = |p: Lattice| verts.iter().position(|&v| v == p).unwrap();
        // The centre of the split cell's +x face, on the face of the cell at (h, 0, 0).
        let mid = index([h, q, q]);
        let mut needed = vec![false; verts.len()];
        needed[mid] = true;
        let hanging = hanging_vertices(&tree, 1, &needed);
        assert_eq!(hanging.len(), 1);
        close_over_seams(&tree, 1, &mut needed);
        let marked: Vec<Lattice> = (0..verts.len())
            .filter(|&v| needed[v] && v != mid)
            .map(|v| verts[v])
            .collect();
        assert_eq!(marked.len(), 4, "{marked:?}");
        assert!(marked.iter().all(|p| p[0] == h && p[1] <= h && p[2] <= h));
    }
}
