//! Which constraint owns a leaf, and which leaves lie outside a scene model's region, without a
//! table over every leaf (a library's tree has 4.9 M leaves and 18,550 constraints).

use crate::lattice::{base_cell, Lattice};

/// A leaf owned by no constraint ([`owners::LeafOwners::of`]).
pub(crate) const NONE: u32 = u32::MAX;

/// A leaf outside a scene model's modelled region ([`owners::LeafOwners::of`]).
pub(crate) const UNMODELLED: u32 = u32::MAX - 1;

/// The base cells a scene model covers, one bit per cell; a full model covers them all.
pub(super) struct ModelledCells {
    base_depth: u32,
    /// `None` for a full model.
    bits: Option<Vec<u64>>,
}

impl ModelledCells {
    /// `cells` as [`super::ModelData::modelled_cells`] (indices of base cells, each checked to
    /// be below `8^base_depth`), `None` for a full model.
    pub(super) fn new(base_depth: u32, cells: Option<&[u32]>) -> Self {
        let bits = cells.map(|cells| {
            let mut bits = vec![0u64; (1usize << (3 * base_depth)).div_ceil(64)];
            for &c in cells {
                bits[c as usize / 64] |= 1 << (c % 64);
            }
            bits
        });
        ModelledCells { base_depth, bits }
    }

    /// Whether the base cell holding lattice point `at` is modelled.
    pub(super) fn contains(&self, at: Lattice) -> bool {
        self.bits.as_ref().is_none_or(|bits| {
            let c = base_cell(self.base_depth, at) as usize;
            (bits[c / 64] >> (c % 64)) & 1 != 0
        })
    }
}

/// Per leaf: its constraint, [`NONE`] or [`UNMODELLED`]. The constraints' leaves come first in
/// the tree ([`crate::tree::Octree::cluster`]), so leaf `l` belongs to constraint `owner[l]`
/// when `l < owner.len()` and to none otherwise; a scene model's unmodelled leaves are those in
/// its unmodelled base cells (a leaf never spans two, being at least as deep as the grid).
pub(super) struct LeafOwners {
    owner: Vec<u32>,
    modelled: ModelledCells,
}

impl LeafOwners {
    /// Leaves `0..owner.len()` owned by constraints `owner`, the others by none.
    pub(super) fn new(owner: Vec<u32>, modelled: ModelledCells) -> Self {
        LeafOwners { owner, modelled }
    }

    /// The constraint owning `leaf`, [`NONE`] or [`UNMODELLED`]; `at` is any lattice point of the
    /// leaf.
    #[inline]
    pub(super) fn of(&self, leaf: u32, at: Lattice) -> u32 {
        match self.owner.get(leaf as usize) {
            Some(&k) => k,
            None if self.modelled.contains(at) => NONE,
            None => UNMODELLED,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::SCALE;

    #[test]
    fn the_first_leaves_are_owned_and_unmodelled_cells_say_so() {
        let full = LeafOwners::new(vec![4, 9], ModelledCells::new(2, None));
        assert_eq!(full.of(0, [0; 3]), 4);
        assert_eq!(full.of(1, [SCALE - 1; 3]), 9);
        assert_eq!(full.of(2, [0; 3]), NONE);
        // Base depth 2: cell 0 at the origin modelled, cell 63 (the far corner) not.
        let scene = LeafOwners::new(vec![7], ModelledCells::new(2, Some(&[0, 5])));
        assert_eq!(scene.of(0, [0; 3]), 7);
        assert_eq!(scene.of(3, [1; 3]), NONE);
        assert_eq!(scene.of(3, [SCALE - 1; 3]), UNMODELLED);
        // Cell 5 is (1, 1, 0) in `x + 4 (y + 4 z)`; cell 1 is (1, 0, 0).
        let cells = ModelledCells::new(2, Some(&[0, 5]));
        assert!(cells.contains([SCALE / 4, SCALE / 4, 0]));
        assert!(!cells.contains([SCALE / 4, 0, 0]));
    }
}
