//! The direct field's candidate index: a regular grid of `2^INDEX_DEPTH` cells per axis, each
//! listing the constraints that can share some point of it (the test in [`filter`]), built per
//! coarse cell by refining the coarse cell's list through the octants; a bitmap of its non-empty
//! cells (256 KB) answers the queries no constraint reaches without reading the index.

use crate::lattice::{cell_of, influence_cells, MAX_DEPTH, SCALE};
use crate::model::build::support;
use crate::model::memory::huge_copy;
use glam::DVec3;
use rayon::prelude::*;

/// A constraint takes a share where its `e` is below this multiple of the nearest one's.
pub(super) const SHARE_RATIO: f64 = 1.5;

/// Depth of the index's coarse cells: each is refined on its own (in parallel).
const COARSE_DEPTH: u32 = 4;

/// Depth of the index's cells (`2^7 = 128` per axis).
pub(super) const INDEX_DEPTH: u32 = 7;

/// Fine cells per coarse cell.
pub(super) const FINE_PER_COARSE: usize = 1 << (3 * (INDEX_DEPTH - COARSE_DEPTH));

/// Relative margin of the index's bounds, far above the rounding of a few operations.
const MARGIN: f64 = 1e-9;

/// Where a constraint is and how far it reaches, in `f32` on purpose: 16 bytes, so a
/// library's sites (300 KB for 18,550) stay near the core, where every query reads several.
/// They decide the shares only: the family a share weighs is evaluated from its own `f64`
/// position, so at a swatch's RGB the value is still its measurement.
#[derive(Clone, Copy, Debug)]
pub(super) struct Site {
    /// Linear RGB of the constraint, rounded to `f32`.
    p: glam::Vec3,
    /// Support radius `r_k` (Euclidean), rounded towards 0.
    radius: f32,
}

// The 16 bytes the sites' layout is chosen for.
const _: () = assert!(std::mem::size_of::<Site>() == 16);

impl Site {
    /// A site at `p` reaching `radius`.
    pub(super) fn new(p: DVec3, radius: f64) -> Site {
        let r = radius as f32;
        Site {
            p: p.as_vec3(),
            radius: if r as f64 > radius { r.next_down() } else { r },
        }
    }

    /// A site of these `f32` numbers, as [`Site::raw`] gives them.
    pub(super) fn from_raw(p: [f32; 3], radius: f32) -> Site {
        Site {
            p: glam::Vec3::from_array(p),
            radius,
        }
    }

    /// Its numbers as held.
    pub(super) fn raw(&self) -> ([f32; 3], f32) {
        (self.p.to_array(), self.radius)
    }

    /// The position, in `f64` for the distances.
    #[inline(always)]
    pub(super) fn p(&self) -> DVec3 {
        self.p.as_dvec3()
    }

    /// The support radius.
    #[inline(always)]
    pub(super) fn radius(&self) -> f64 {
        self.radius as f64
    }
}

/// The candidate index's cells, each a 64-bit record: the count of its candidates in the low
/// 16 bits (`Narrow`) or 32 bits (`Wide`), and either the candidates themselves (up to three
/// `u16` in bits 16–63, `Narrow` only) or where they start in the overflow list (bits 32–63).
/// A query then reads one record, and only a cell of more candidates a second line.
/// `Narrow` serves up to 65,535 constraints (their lists in `u16`: half the bytes, so more of
/// the index stays in cache), `Wide` any number.
pub(super) enum Index {
    Narrow { cells: Vec<u64>, overflow: Vec<u16> },
    Wide { cells: Vec<u64>, overflow: Vec<u32> },
}

/// Candidates a `Narrow` record holds in itself.
pub(super) const INLINE: usize = 3;

impl Index {
    /// The index of the fine cells' lists, given per coarse cell
    /// as each fine cell's count and their lists one after the other.
    /// `narrow` only for fewer than 65,536 constraints.
    fn new(narrow: bool, parts: &[(Vec<u32>, Vec<u32>)]) -> Index {
        let mut cells = Vec::with_capacity(parts.len() * FINE_PER_COARSE);
        let mut overflow = Vec::new();
        let lists = parts.iter().flat_map(|(counts, entries)| {
            counts.iter().scan(0, |at, &c| {
                let list = &entries[*at..*at + c as usize];
                *at += c as usize;
                Some(list)
            })
        });
        for list in lists {
            let n = list.len() as u64;
            if narrow && list.len() <= INLINE {
                let inline = list
                    .iter()
                    .enumerate()
                    .fold(0u64, |r, (i, &k)| r | (k as u64) << (16 * (i + 1)));
                cells.push(n | inline);
            } else {
                cells.push(n | (overflow.len() as u64) << 32);
                overflow.extend_from_slice(list);
            }
        }
        // Read at random by every query: in huge pages where the system has them.
        let cells = huge_copy(&cells);
        if narrow {
            let overflow: Vec<u16> = overflow.iter().map(|&k| k as u16).collect();
            Index::Narrow {
                cells,
                overflow: huge_copy(&overflow),
            }
        } else {
            Index::Wide {
                cells,
                overflow: huge_copy(&overflow),
            }
        }
    }

    /// Bytes of the index.
    pub(super) fn bytes(&self) -> usize {
        match self {
            Index::Narrow { cells, overflow } => cells.len() * 8 + overflow.len() * 2,
            Index::Wide { cells, overflow } => cells.len() * 8 + overflow.len() * 4,
        }
    }
}

/// The effective distance `e = d / √K` (infinite where the support does not reach).
#[inline]
fn effective(d: f64, r: f64) -> f64 {
    let k = support(d, r);
    if k > 0.0 {
        d / k.sqrt()
    } else {
        f64::INFINITY
    }
}

/// Euclidean distances from `p` to the nearest and the farthest point of the box `lo..hi`.
fn box_range(p: DVec3, lo: DVec3, hi: DVec3) -> (f64, f64) {
    let near = (lo - p).max(p - hi).max(DVec3::ZERO).length();
    let far = (p - lo).max(hi - p).length();
    (near, far)
}

/// The constraints of `list` that can share some point of the box `lo..hi` (into `out`).
///
/// At a point `x` of the box, `e_min(x) ≤ e_j(x) ≤ e_j(far_j)` for every `j`, so `e_min ≤ U`,
/// the least of those bounds; constraint k shares only where `e_k(x) < SHARE_RATIO e_min(x)`,
/// and `e_k(x) ≥ e_k(near_k)`. So k is passed over when `e_k(near_k) ≥ SHARE_RATIO U`: the
/// values over the box are the same without it.
fn filter(sites: &[Site], list: &[u32], lo: DVec3, hi: DVec3, out: &mut Vec<u32>) {
    let mut bound = f64::INFINITY;
    for &k in list {
        let s = &sites[k as usize];
        let (_, far) = box_range(s.p(), lo, hi);
        bound = bound.min(effective(far, s.radius()));
    }
    let cut = SHARE_RATIO * bound * (1.0 + MARGIN);
    out.clear();
    out.extend(list.iter().copied().filter(|&k| {
        let s = &sites[k as usize];
        let (near, _) = box_range(s.p(), lo, hi);
        near < s.radius() && effective(near, s.radius()) < cut
    }));
}

/// Index of the fine cell holding lattice point `c` (coarse-major, octant order within).
#[inline]
pub(super) fn fine_index(c: [u32; 3]) -> usize {
    let f = c.map(|v| v >> (MAX_DEPTH - INDEX_DEPTH));
    let levels = INDEX_DEPTH - COARSE_DEPTH;
    let coarse = f.map(|v| v >> levels);
    let n = 1usize << COARSE_DEPTH;
    let mut index = coarse[0] as usize + n * (coarse[1] as usize + n * coarse[2] as usize);
    for level in (0..levels).rev() {
        let octant =
            ((f[0] >> level) & 1) | (((f[1] >> level) & 1) << 1) | (((f[2] >> level) & 1) << 2);
        index = index * 8 + octant as usize;
    }
    index
}

/// The index of `sites` and its bitmap of non-empty cells; a `Wide` index even for few
/// constraints unless `narrow`.
pub(super) fn build_index(sites: &[Site], narrow: bool) -> (Index, Vec<u64>) {
    // Coarse cells each support box overlaps.
    let n = 1usize << COARSE_DEPTH;
    let mut coarse: Vec<Vec<u32>> = vec![Vec::new(); n * n * n];
    for (k, s) in sites.iter().enumerate() {
        // The support box, `p ± r`, rounded outwards to the lattice.
        let reach = (s.radius() * SCALE as f64).ceil() as u32 + 1;
        for c in influence_cells(COARSE_DEPTH, (cell_of(s.p().to_array()), 1), reach, 0) {
            coarse[c as usize].push(k as u32);
        }
    }
    // Each coarse cell refined through the octants to the fine cells' lists.
    let lists: Vec<(Vec<u32>, Vec<u32>)> = coarse
        .par_iter()
        .enumerate()
        .map(|(c, list)| {
            let (x, y, z) = (c % n, (c / n) % n, c / n / n);
            let lo = DVec3::new(x as f64, y as f64, z as f64) / n as f64;
            let mut counts = Vec::with_capacity(FINE_PER_COARSE);
            let mut entries = Vec::new();
            refine(
                sites,
                list,
                lo,
                1.0 / n as f64,
                COARSE_DEPTH,
                &mut counts,
                &mut entries,
            );
            (counts, entries)
        })
        .collect();
    let mut occupied = vec![0u64; lists.len() * FINE_PER_COARSE / 64];
    let counts = lists.iter().flat_map(|(counts, _)| counts);
    for (i, &n) in counts.enumerate() {
        occupied[i / 64] |= ((n > 0) as u64) << (i % 64);
    }
    (
        Index::new(narrow && sites.len() < 1 << 16, &lists),
        occupied,
    )
}

/// Refines `list` over the box at `lo` with edge `size` (depth `depth`) to the fine cells,
/// appending each fine cell's count and entries in octant order.
fn refine(
    sites: &[Site],
    list: &[u32],
    lo: DVec3,
    size: f64,
    depth: u32,
    counts: &mut Vec<u32>,
    entries: &mut Vec<u32>,
) {
    let mut here = Vec::new();
    filter(sites, list, lo, lo + DVec3::splat(size), &mut here);
    if depth == INDEX_DEPTH {
        counts.push(here.len() as u32);
        entries.extend_from_slice(&here);
        return;
    }
    let half = size / 2.0;
    for octant in 0..8u32 {
        let o = DVec3::new(
            (octant & 1) as f64,
            ((octant >> 1) & 1) as f64,
            ((octant >> 2) & 1) as f64,
        );
        if here.is_empty() {
            // No constraint reaches: every fine cell below is empty.
            let cells = 1usize << (3 * (INDEX_DEPTH - depth - 1));
            counts.extend(std::iter::repeat_n(0, cells));
            continue;
        }
        refine(
            sites,
            &here,
            lo + o * half,
            half,
            depth + 1,
            counts,
            entries,
        );
    }
}
