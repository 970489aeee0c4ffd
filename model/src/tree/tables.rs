//! A tree's query tables as they are held in memory (its node encoding, leaves and grid table),
//! and the check that lets a stored tree be taken back without rebuilding it from its shape
//! (which numbers every vertex through a hash map: most of a large model's load).

use crate::lattice::{corner, MAX_DEPTH, SCALE};

/// A leaf: its 8 corner vertices (bit 0 = +x, bit 1 = +y, bit 2 = +z). Its depth is kept apart
/// ([`super::Octree::leaf_depth`]), so a leaf is 32 bytes, two to a cache line: a library's tree
/// has millions, and a query reads one.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Leaf {
    /// Vertex indices of the corners.
    pub corners: [u32; 8],
}

/// Node encoding: leaves have the top bit set and hold a leaf index; internal nodes hold the index
/// of the first of their 8 consecutive children.
pub(super) const LEAF_BIT: u32 = 1 << 31;

/// Deepest level of the grid table [`super::Octree::locate`] starts from (`8^6` entries, 1 MiB).
pub(super) const GRID_MAX_DEPTH: u32 = 6;

/// What point location reads: [`super::Octree`]'s nodes, leaves, leaf depths, grid table and grid depth,
/// and its vertex count. Owned, as a file's reader fills them.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct TreeTables {
    /// Node encoding as [`super::Octree`]'s (leaves: top bit and leaf index; else first child).
    pub nodes: Vec<u32>,
    /// The leaves' corners.
    pub leaves: Vec<Leaf>,
    /// Each leaf's depth.
    pub depths: Vec<u8>,
    /// The grid table's nodes.
    pub grid: Vec<u32>,
    /// The grid table's depth.
    pub grid_depth: u32,
    /// Number of vertices.
    pub vertices: usize,
}

impl TreeTables {
    /// Whether these are the tables of the tree `shape` describes ([`super::Octree::shape`]):
    /// the same topology node by node, every index in bounds, each leaf's depth and each grid
    /// cell's node as the walk finds them, and the grid as deep as the shallowest leaf allows.
    pub fn check(&self, shape: &[u8]) -> bool {
        self.walk(shape).is_some()
    }

    fn walk(&self, shape: &[u8]) -> Option<()> {
        let t = self;
        let g = t.grid_depth;
        let n = 1usize << g.min(GRID_MAX_DEPTH);
        let side = n + 1;
        if g > GRID_MAX_DEPTH
            || t.grid.len() != n * n * n
            || t.leaves.len() != t.depths.len()
            || t.vertices < side * side * side
            || t.nodes.is_empty()
            || t.leaves
                .iter()
                .any(|l| l.corners.iter().any(|&c| c as usize >= t.vertices))
        {
            return None;
        }
        let mut leaf_seen = vec![false; t.leaves.len()];
        let mut group_seen = vec![false; t.nodes.len() / 8 + 1];
        // Pre-order, children 0..8, as the shape lists them: (node value, origin, depth).
        let mut stack = vec![(t.nodes[0], [0u32; 3], 0u32)];
        let mut pos = 0usize;
        let mut least_depth = u32::MAX;
        while let Some((v, o, d)) = stack.pop() {
            let is_leaf = v & LEAF_BIT != 0;
            if *shape.get(pos)? != u8::from(!is_leaf) {
                return None;
            }
            pos += 1;
            if d == g {
                let c = o.map(|x| (x >> (MAX_DEPTH - g)) as usize);
                if t.grid[c[0] + n * (c[1] + n * c[2])] != v {
                    return None;
                }
            }
            if is_leaf {
                let l = (v & !LEAF_BIT) as usize;
                if l >= t.leaves.len() || leaf_seen[l] || t.depths[l] as u32 != d {
                    return None;
                }
                leaf_seen[l] = true;
                least_depth = least_depth.min(d);
                continue;
            }
            let first = v as usize;
            if d >= MAX_DEPTH
                || first == 0
                || !(first - 1).is_multiple_of(8)
                || first + 8 > t.nodes.len()
                || std::mem::replace(&mut group_seen[(first - 1) / 8], true)
            {
                return None;
            }
            let h = SCALE >> (d + 1);
            for c in (0..8u32).rev() {
                stack.push((t.nodes[first + c as usize], corner(o, h, c), d + 1));
            }
        }
        // Every node and leaf reached once; the grid as deep as the shallowest leaf allows.
        if pos != shape.len()
            || leaf_seen.iter().any(|s| !s)
            || t.nodes.len() != 1 + 8 * group_seen.iter().filter(|s| **s).count()
            || g != least_depth.min(GRID_MAX_DEPTH)
        {
            return None;
        }
        Some(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::tree::Octree;

    fn graded() -> Octree {
        Octree::build(&|o, d| d < 2 || (d < 5 && o[0] == 0 && o[1] < SCALE / 4))
    }

    #[test]
    fn tables_come_back_as_the_same_tree() {
        let mut t = graded();
        t.cluster(&[3, 1, 7]);
        let back = Octree::from_tables(t.tables(), &t.shape()).expect("tables");
        assert_eq!(back.tables(), t.tables());
        for x in [
            [0.01, 0.02, 0.3],
            [0.9, 0.5, 0.1],
            [1.0, 1.0, 1.0],
            [0.0, 0.1, 0.0],
        ] {
            let (a, b) = (t.locate(x), back.locate(x));
            assert_eq!((a.leaf, a.corners, a.t), (b.leaf, b.corners, b.t));
        }
    }

    #[test]
    fn tables_that_disagree_with_the_shape_or_point_out_of_bounds_are_refused() {
        let t = graded();
        let shape = t.shape();
        let mut other = shape.clone();
        other[0] = 0;
        assert!(Octree::from_tables(t.tables(), &other).is_none());
        let mut bad = t.tables();
        bad.leaves[0].corners[3] = bad.vertices as u32;
        assert!(Octree::from_tables(bad, &shape).is_none());
        let mut bad = t.tables();
        bad.nodes[1] = bad.nodes[9];
        assert!(Octree::from_tables(bad, &shape).is_none());
        let mut bad = t.tables();
        bad.depths[2] += 1;
        assert!(Octree::from_tables(bad, &shape).is_none());
        let mut bad = t.tables();
        bad.grid.swap(0, 1);
        assert!(Octree::from_tables(bad, &shape).is_none());
        let mut bad = t.tables();
        bad.nodes.push(0);
        assert!(Octree::from_tables(bad, &shape).is_none());
    }
}
