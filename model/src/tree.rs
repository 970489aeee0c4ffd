//! An octree over the unit RGB cube with variable leaf sizes: topology, point location and
//! vertices. It holds no spectra; [`crate::model`] attaches one spectrum to every vertex.
//!
//! Positions are fixed-point integers at [`MAX_DEPTH`] bits per axis: a leaf at depth `d` spans
//! `2^(MAX_DEPTH − d)` units, and a vertex is a lattice point of that finest grid. A regular grid
//! with `2^d` cells per axis is the tree refined uniformly to depth `d`.

use crate::hash::KeyMap;

pub use crate::lattice::{cell_of, Lattice, MAX_DEPTH, SCALE};
use crate::lattice::{corner, key};
use rayon::prelude::*;

mod tables;
pub use tables::{Leaf, TreeTables};
use tables::{GRID_MAX_DEPTH, LEAF_BIT};

/// The octree.
///
/// Every leaf is at least `grid_depth` deep (the largest such depth up to `GRID_MAX_DEPTH`), so
/// the tree is a full regular grid down to that level: `grid` holds each grid cell's node, and
/// point location starts there instead of at the root. The vertices of that grid come first, in
/// grid order `x + (n+1)(y + (n+1) z)`, so the corners of a grid-level leaf follow from its cell
/// alone; the others follow in the order leaves visited in Morton (Z) order first use them.
#[derive(Clone, Debug, Default)]
pub struct Octree {
    nodes: Vec<u32>,
    leaves: Vec<Leaf>,
    /// Depth of each leaf (0 = the whole cube).
    depths: Vec<u8>,
    vertices: Vec<Lattice>,
    /// How many vertices there were when [`Octree::drop_positions`] freed their positions.
    dropped_vertices: usize,
    grid_depth: u32,
    grid: Vec<u32>,
}

/// Where a point lies: the leaf, its corner vertices and the point's position inside it.
#[derive(Clone, Copy, Debug)]
pub struct Location {
    /// Index of the leaf.
    pub leaf: u32,
    /// The leaf's corner vertices, as [`Leaf::corners`].
    pub corners: [u32; 8],
    /// Fractional position inside the leaf per axis (each in [0, 1]).
    pub t: [f32; 3],
}

/// Depth above which [`Octree::shape_of`] walks the children of a node in parallel.
const PARALLEL_WALK_DEPTH: u32 = 3;

impl Octree {
    /// A copy of the query tables (the vertices' positions are not among them).
    pub fn tables(&self) -> TreeTables {
        TreeTables {
            nodes: self.nodes.clone(),
            leaves: self.leaves.clone(),
            depths: self.depths.clone(),
            grid: self.grid.clone(),
            grid_depth: self.grid_depth,
            vertices: self.vertex_count(),
        }
    }

    /// The tree of `tables` when they describe the tree of `shape` ([`Octree::shape`]), as
    /// [`TreeTables::check`] says; `None` otherwise. The vertices' positions are not restored
    /// (as after [`Octree::drop_positions`]).
    pub fn from_tables(t: TreeTables, shape: &[u8]) -> Option<Octree> {
        t.check(shape).then(|| Octree {
            nodes: t.nodes,
            leaves: t.leaves,
            depths: t.depths,
            vertices: Vec::new(),
            dropped_vertices: t.vertices,
            grid_depth: t.grid_depth,
            grid: t.grid,
        })
    }

    /// Builds a tree top-down: `split(origin, depth)` says whether the cell at `origin`
    /// (lattice units) and `depth` must be divided. Cells at [`MAX_DEPTH`] are never split.
    pub fn build(split: &(dyn Fn(Lattice, u32) -> bool + Sync)) -> Octree {
        // The shape came from a well-formed walk, so it always decodes.
        Self::from_shape(&Self::shape_of(split)).unwrap_or_default()
    }

    /// The [`Octree::shape`] of the tree [`Octree::build`] makes, without building it. The
    /// subtrees below depth `PARALLEL_WALK_DEPTH` are walked in parallel (a pre-order
    /// subtree's bytes are contiguous, so they are joined in order: the same bytes).
    pub fn shape_of(split: &(dyn Fn(Lattice, u32) -> bool + Sync)) -> Vec<u8> {
        type Split<'a> = &'a (dyn Fn(Lattice, u32) -> bool + Sync);
        fn walk(o: Lattice, d: u32, split: Split, shape: &mut Vec<u8>) {
            if d < MAX_DEPTH && split(o, d) {
                shape.push(1);
                let h = SCALE >> (d + 1);
                if d < PARALLEL_WALK_DEPTH {
                    let parts: Vec<Vec<u8>> = (0..8u32)
                        .into_par_iter()
                        .map(|c| {
                            let mut part = vec![];
                            walk(corner(o, h, c), d + 1, split, &mut part);
                            part
                        })
                        .collect();
                    parts.iter().for_each(|p| shape.extend_from_slice(p));
                } else {
                    for c in 0..8u32 {
                        walk(corner(o, h, c), d + 1, split, shape);
                    }
                }
            } else {
                shape.push(0);
            }
        }
        let mut shape = vec![];
        walk([0; 3], 0, split, &mut shape);
        shape
    }

    /// A tree refined uniformly to `depth` (a regular grid of `2^depth` cells per axis).
    pub fn uniform(depth: u32) -> Octree {
        Self::build(&|_, d| d < depth)
    }

    /// The topology as pre-order bytes: 1 for an internal node (its 8 children follow), 0 for a leaf.
    pub fn shape(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.nodes.len());
        let mut stack = vec![0usize];
        while let Some(n) = stack.pop() {
            let v = self.nodes[n];
            if v & LEAF_BIT != 0 {
                out.push(0);
            } else {
                out.push(1);
                for c in (0..8).rev() {
                    stack.push(v as usize + c);
                }
            }
        }
        out
    }

    /// Rebuilds a tree from [`Octree::shape`] bytes; `None` when they are not a well-formed shape
    /// (wrong length, bytes other than 0/1, or deeper than [`MAX_DEPTH`]).
    pub fn from_shape(shape: &[u8]) -> Option<Octree> {
        let mut t = Octree {
            nodes: vec![0],
            ..Octree::default()
        };
        // Sized up front: a library's tree has millions of vertices, and growing the map
        // rehashes every entry each time it doubles. Vertices number at least about as many as
        // leaves (one new corner per leaf in a regular grid; a third more in a graded library).
        // A well-formed shape has 7 more leaves per internal node, plus one: checked first, so
        // that bad bytes are not given memory.
        let leaves = shape.iter().filter(|&&b| b == 0).count();
        if leaves != 7 * (shape.len() - leaves) + 1 {
            return None;
        }
        t.nodes.reserve(shape.len());
        t.leaves.reserve(leaves);
        t.depths.reserve(leaves);
        let mut vmap: KeyMap<u64, u32> = KeyMap::default();
        vmap.reserve(leaves);
        // Stack of (node index, origin, depth) still to be read, in pre-order.
        let mut stack = vec![(0usize, [0u32; 3], 0u32)];
        let mut pos = 0usize;
        while let Some((n, o, d)) = stack.pop() {
            let b = *shape.get(pos)?;
            pos += 1;
            match b {
                0 => {
                    let size = SCALE >> d;
                    let mut corners = [0u32; 8];
                    for (c, slot) in corners.iter_mut().enumerate() {
                        let c = c as u32;
                        let p = corner(o, size, c);
                        let next = t.vertices.len() as u32;
                        *slot = *vmap.entry(key(p)).or_insert_with(|| {
                            t.vertices.push(p);
                            next
                        });
                    }
                    t.nodes[n] = LEAF_BIT | t.leaves.len() as u32;
                    t.leaves.push(Leaf { corners });
                    t.depths.push(d as u8);
                }
                1 if d < MAX_DEPTH => {
                    let first = t.nodes.len();
                    t.nodes[n] = first as u32;
                    t.nodes.extend([0; 8]);
                    let h = SCALE >> (d + 1);
                    for c in (0..8u32).rev() {
                        let child = corner(o, h, c);
                        stack.push((first + c as usize, child, d + 1));
                    }
                }
                _ => return None,
            }
        }
        if pos != shape.len() {
            return None;
        }
        t.index_grid(&vmap);
        Some(t)
    }

    /// Fills the grid table and numbers the grid's vertices first (see [`Octree`]).
    fn index_grid(&mut self, vmap: &KeyMap<u64, u32>) {
        let g = self
            .depths
            .iter()
            .map(|&d| d as u32)
            .min()
            .unwrap_or(0)
            .min(GRID_MAX_DEPTH);
        let n = 1u32 << g;
        self.grid_depth = g;
        self.grid = vec![0; (n * n * n) as usize];
        // Above depth `g` every node is internal: no leaf is shallower.
        let mut stack = vec![(self.nodes[0], [0u32; 3], 0u32)];
        while let Some((v, o, d)) = stack.pop() {
            if d == g {
                let c = o.map(|x| x >> (MAX_DEPTH - g));
                self.grid[(c[0] + n * (c[1] + n * c[2])) as usize] = v;
                continue;
            }
            let h = SCALE >> (d + 1);
            for c in 0..8u32 {
                stack.push((self.nodes[(v + c) as usize], corner(o, h, c), d + 1));
            }
        }
        // Every grid point is a vertex: the corner of the leaf in that corner of a grid cell.
        let side = n + 1;
        let step = SCALE >> g;
        let mut renumber = vec![u32::MAX; self.vertices.len()];
        let mut next = 0u32;
        for z in 0..side {
            for y in 0..side {
                for x in 0..side {
                    renumber[vmap[&key([x * step, y * step, z * step])] as usize] = next;
                    next += 1;
                }
            }
        }
        self.renumber(renumber, next);
    }

    /// Number of grid vertices (the first vertex indices).
    fn grid_vertices(&self) -> usize {
        let side = (1usize << self.grid_depth) + 1;
        side * side * side
    }

    /// Moves `leaves` to the front: they take the first leaf indices (in the given order), the
    /// node groups on their paths the first node slots, and their corners the first vertex
    /// indices after the grid's, each leaf's together. The working set of queries concentrated on
    /// those leaves (a texture of the constraints' colours) then spans the fewest cache lines.
    /// Returns the new index of every old leaf; the tree's shape is unchanged.
    pub fn cluster(&mut self, leaves: &[u32]) -> Vec<u32> {
        let first_of = |order: &mut Vec<u32>, count: usize, hot: &mut dyn Iterator<Item = u32>| {
            order.resize(count, u32::MAX);
            let mut next = 0u32;
            for i in hot {
                if order[i as usize] == u32::MAX {
                    order[i as usize] = next;
                    next += 1;
                }
            }
            for slot in order.iter_mut().filter(|s| **s == u32::MAX) {
                *slot = next;
                next += 1;
            }
        };
        let mut leaf_new = vec![];
        first_of(
            &mut leaf_new,
            self.leaves.len(),
            &mut leaves.iter().copied(),
        );
        // Node groups (8 children from index 1 + 8 g) met walking down to each leaf.
        let mut path = vec![];
        for &l in leaves {
            let c = self.leaf_origin(l);
            let mut v = self.nodes[0];
            let mut d = 0;
            while v & LEAF_BIT == 0 {
                path.push((v - 1) / 8);
                d += 1;
                let s = MAX_DEPTH - d;
                let child = ((c[0] >> s) & 1) | (((c[1] >> s) & 1) << 1) | (((c[2] >> s) & 1) << 2);
                v = self.nodes[(v + child) as usize];
            }
        }
        let mut group_new = vec![];
        first_of(
            &mut group_new,
            (self.nodes.len() - 1) / 8,
            &mut path.into_iter(),
        );
        let map = |v: u32| {
            if v & LEAF_BIT != 0 {
                LEAF_BIT | leaf_new[(v & !LEAF_BIT) as usize]
            } else {
                1 + 8 * group_new[((v - 1) / 8) as usize]
            }
        };
        let mut nodes = vec![map(self.nodes[0])];
        nodes.resize(self.nodes.len(), 0);
        for (g, &new) in group_new.iter().enumerate() {
            for c in 0..8 {
                nodes[1 + 8 * new as usize + c] = map(self.nodes[1 + 8 * g + c]);
            }
        }
        self.nodes = nodes;
        for v in &mut self.grid {
            *v = map(*v);
        }
        let mut moved = self.leaves.clone();
        let mut depths = self.depths.clone();
        for (l, &new) in leaf_new.iter().enumerate() {
            moved[new as usize] = self.leaves[l];
            depths[new as usize] = self.depths[l];
        }
        self.leaves = moved;
        self.depths = depths;
        // Vertices: the grid's keep their numbers, then the leaves' corners.
        let grid = self.grid_vertices();
        let mut renumber = vec![u32::MAX; self.vertices.len()];
        for (v, slot) in renumber[..grid].iter_mut().enumerate() {
            *slot = v as u32;
        }
        let mut next = grid as u32;
        for &l in leaves {
            for &c in &self.leaves[leaf_new[l as usize] as usize].corners {
                if renumber[c as usize] == u32::MAX {
                    renumber[c as usize] = next;
                    next += 1;
                }
            }
        }
        self.renumber(renumber, next);
        leaf_new
    }

    /// Applies a renumbering given for some vertices (`u32::MAX` elsewhere, `assigned` of them):
    /// the others follow in their current order.
    fn renumber(&mut self, mut renumber: Vec<u32>, assigned: u32) {
        for (next, new) in (assigned..).zip(renumber.iter_mut().filter(|n| **n == u32::MAX)) {
            *new = next;
        }
        let mut vertices = vec![[0u32; 3]; self.vertices.len()];
        for (old, &new) in renumber.iter().enumerate() {
            vertices[new as usize] = self.vertices[old];
        }
        self.vertices = vertices;
        for l in &mut self.leaves {
            for c in &mut l.corners {
                *c = renumber[*c as usize];
            }
        }
    }

    /// The leaves.
    pub fn leaves(&self) -> &[Leaf] {
        &self.leaves
    }

    /// Depth of every leaf, in leaf order.
    pub fn leaf_depths(&self) -> &[u8] {
        &self.depths
    }

    /// Depth of leaf `leaf` (0 = the whole cube).
    pub fn leaf_depth(&self, leaf: u32) -> u8 {
        self.depths[leaf as usize]
    }

    /// Lattice positions of the vertices (empty after [`Octree::drop_positions`]).
    pub fn vertices(&self) -> &[Lattice] {
        &self.vertices
    }

    /// Number of vertices, also after [`Octree::drop_positions`].
    pub fn vertex_count(&self) -> usize {
        self.vertices.len().max(self.dropped_vertices)
    }

    /// Frees the vertices' lattice positions, which only building a model's spectra needs:
    /// queries locate a point through the grid table and the nodes. A library's tree has 6.5 M
    /// vertices, 78 MB of positions. Afterwards [`Octree::vertices`] is empty and
    /// [`Octree::leaf_origin`] must not be called; everything else answers as before.
    pub fn drop_positions(&mut self) {
        self.dropped_vertices = self.vertex_count();
        self.vertices = Vec::new();
    }

    /// Number of nodes, internal and leaves.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Node at the grid cell holding the finest cell `c`, descended to its leaf: the node value
    /// and the leaf's depth.
    #[inline(always)]
    fn descend(&self, c: Lattice) -> (u32, u32) {
        let g = self.grid_depth;
        let n = 1u32 << g;
        let b = c.map(|v| v >> (MAX_DEPTH - g));
        let mut v = self.grid[(b[0] + n * (b[1] + n * b[2])) as usize];
        let mut d = g;
        while v & LEAF_BIT == 0 {
            d += 1;
            let s = MAX_DEPTH - d;
            let child = ((c[0] >> s) & 1) | (((c[1] >> s) & 1) << 1) | (((c[2] >> s) & 1) << 2);
            v = self.nodes[(v + child) as usize];
        }
        (v, d)
    }

    /// Leaf containing the finest cell `c` (coordinates `< SCALE`), with its lattice origin.
    #[inline]
    pub fn leaf_of_cell(&self, c: Lattice) -> (u32, Lattice) {
        let (v, d) = self.descend(c);
        let s = MAX_DEPTH - d;
        (v & !LEAF_BIT, c.map(|v| (v >> s) << s))
    }

    /// Locates a point of the unit cube (clamped into it).
    #[inline]
    pub fn locate(&self, x: [f64; 3]) -> Location {
        self.locate_in(x, cell_of(x))
    }

    /// [`Octree::locate`] of `x` whose finest cell `cell_of(x)` the caller has already.
    #[inline(always)]
    pub fn locate_in(&self, x: [f64; 3], cell: Lattice) -> Location {
        let (v, d) = self.descend(cell);
        let leaf = v & !LEAF_BIT;
        let corners = if d == self.grid_depth {
            self.grid_corners(cell)
        } else {
            self.leaves[leaf as usize].corners
        };
        let t = position(x, cell, d);
        Location { leaf, corners, t }
    }

    /// Depth of the grid table (every leaf is at least this deep).
    pub fn grid_depth(&self) -> u32 {
        self.grid_depth
    }

    /// Index `x + n(y + n z)` of the grid cell holding the finest cell `c`.
    #[inline(always)]
    pub fn grid_cell(&self, c: Lattice) -> usize {
        let g = self.grid_depth;
        let n = 1usize << g;
        let b = c.map(|v| (v >> (MAX_DEPTH - g)) as usize);
        b[0] + n * (b[1] + n * b[2])
    }

    /// Lattice origin of grid cell `cell` (an index of [`Octree::grid_cell`]).
    pub fn grid_cell_origin(&self, cell: usize) -> Lattice {
        let g = self.grid_depth;
        let n = 1usize << g;
        let b = [cell % n, (cell / n) % n, cell / n / n];
        b.map(|v| (v as u32) << (MAX_DEPTH - g))
    }

    /// The leaf filling grid cell `cell` (an index of [`Octree::grid_cell`]), if it is one.
    pub fn grid_leaf(&self, cell: usize) -> Option<u32> {
        let v = *self.grid.get(cell)?;
        (v & LEAF_BIT != 0).then_some(v & !LEAF_BIT)
    }

    /// Corners of the grid cell holding the finest cell `c`: grid vertices, numbered in grid
    /// order (they are the leaf's corners when that cell is a leaf).
    #[inline(always)]
    pub fn grid_corners(&self, c: Lattice) -> [u32; 8] {
        let g = self.grid_depth;
        let side = (1u32 << g) + 1;
        let b = c.map(|v| v >> (MAX_DEPTH - g));
        let v0 = b[0] + side * (b[1] + side * b[2]);
        let (y, z) = (side, side * side);
        [
            v0,
            v0 + 1,
            v0 + y,
            v0 + y + 1,
            v0 + z,
            v0 + z + 1,
            v0 + z + y,
            v0 + z + y + 1,
        ]
    }

    /// Leaves whose closed box contains vertex `v` (up to 8, one per octant around it).
    pub fn leaves_around(&self, v: Lattice) -> Vec<u32> {
        let mut out = Vec::with_capacity(8);
        for oct in 0..8u32 {
            let mut c = [0u32; 3];
            let mut inside = true;
            for a in 0..3 {
                let neg = (oct >> a) & 1 == 0;
                if neg {
                    if v[a] == 0 {
                        inside = false;
                    } else {
                        c[a] = v[a] - 1;
                    }
                } else if v[a] >= SCALE {
                    inside = false;
                } else {
                    c[a] = v[a];
                }
            }
            if inside {
                let (l, _) = self.leaf_of_cell(c);
                if !out.contains(&l) {
                    out.push(l);
                }
            }
        }
        out
    }

    /// Leaves whose closed box meets the closed lattice box `[lo, hi]`.
    pub fn leaves_in(&self, lo: Lattice, hi: Lattice) -> Vec<u32> {
        let mut out = vec![];
        let mut stack = vec![(0usize, [0u32; 3], 0u32)];
        while let Some((n, o, d)) = stack.pop() {
            let size = SCALE >> d;
            if (0..3).any(|a| o[a] > hi[a] || o[a] + size < lo[a]) {
                continue;
            }
            let v = self.nodes[n];
            if v & LEAF_BIT != 0 {
                out.push(v & !LEAF_BIT);
            } else {
                let h = size / 2;
                for c in 0..8u32 {
                    let child = corner(o, h, c);
                    stack.push((v as usize + c as usize, child, d + 1));
                }
            }
        }
        out
    }

    /// Lattice origin of a leaf (its corner 0). Needs the positions ([`Octree::drop_positions`]).
    pub fn leaf_origin(&self, leaf: u32) -> Lattice {
        self.vertices[self.leaves[leaf as usize].corners[0] as usize]
    }

    /// Number of leaves per depth, index = depth.
    pub fn depth_histogram(&self) -> Vec<usize> {
        let mut h = vec![0; MAX_DEPTH as usize + 1];
        for &d in &self.depths {
            h[d as usize] += 1;
        }
        while h.len() > 1 && h[h.len() - 1] == 0 {
            h.pop();
        }
        h
    }
}

/// Position of `x` (clamped into the cube) inside the depth-`d` cell holding the finest cell
/// `cell` (that is `cell_of(x)`), each axis in [0, 1].
#[inline(always)]
pub fn position(x: [f64; 3], cell: Lattice, d: u32) -> [f32; 3] {
    let s = MAX_DEPTH - d;
    // The cell's size is 2^s: multiplying by its reciprocal 2^-s (built from its exponent bits,
    // not divided) is the exact division.
    let inv = f64::from_bits(u64::from(1023 - s) << 52);
    std::array::from_fn(|a| {
        let origin = (cell[a] >> s) << s;
        (((x[a].clamp(0.0, 1.0) * SCALE as f64) - origin as f64) * inv).clamp(0.0, 1.0) as f32
    })
}

/// Trilinear weights of the 8 corners (bit 0 = +x, bit 1 = +y, bit 2 = +z) at `t`.
#[inline]
pub fn trilinear_weights(t: [f32; 3]) -> [f32; 8] {
    let [x, y, z] = t;
    let (ix, iy, iz) = (1.0 - x, 1.0 - y, 1.0 - z);
    [
        ix * iy * iz,
        x * iy * iz,
        ix * y * iz,
        x * y * iz,
        ix * iy * z,
        x * iy * z,
        ix * y * z,
        x * y * z,
    ]
}

#[cfg(test)]
mod tests;
