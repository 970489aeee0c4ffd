//! The fixed-point lattice the octree lives on, and the box geometry the model builds with.
//!
//! Positions are integers at [`MAX_DEPTH`] bits per axis: a cell at depth `d` spans
//! `2^(MAX_DEPTH − d)` units, and a vertex is a point of that finest lattice. A box is an
//! `(origin, size)` pair of a cube of the lattice; distances between boxes are L∞, in lattice units.

use glam::DVec3;
use rayon::prelude::*;

/// Deepest level a leaf may have (cells of 2⁻²⁰ ≈ 9.5e-7 per axis).
pub const MAX_DEPTH: u32 = 20;
/// Fixed-point units per axis.
pub const SCALE: u32 = 1 << MAX_DEPTH;

/// Integer position on the finest lattice, `0..=SCALE` per axis.
pub type Lattice = [u32; 3];

/// A cube of the lattice: origin and edge length.
pub type LatticeBox = (Lattice, u32);

/// Packs a lattice position into a hash key (21 bits per axis).
#[inline]
pub fn key(p: Lattice) -> u64 {
    (p[0] as u64) | ((p[1] as u64) << 21) | ((p[2] as u64) << 42)
}

/// Converts a point of the unit cube to the finest cell containing it (coordinates `< SCALE`).
#[inline]
pub fn cell_of(x: [f64; 3]) -> Lattice {
    // Clamped as a float, then truncated: the cell of `floor(v · SCALE)` limited to the lattice,
    // with NaN at 0 (a float→integer `as` maps NaN to 0). Fewer instructions than clamping the
    // integer, on the path of every query.
    #[cfg(target_arch = "x86_64")]
    {
        // SSE2 (the x86-64 baseline), the same steps: `max(v, 0)` gives 0 for a NaN (its second
        // operand), then `min(v, SCALE − 1)`, then a truncation, in range by then. Two channels
        // in one vector, the third beside them; no saturating conversion to test for NaN.
        use std::arch::x86_64::*;
        // SAFETY: SSE2 is in the x86-64 baseline; the loads read `x`, three `f64`s.
        unsafe {
            let (scale, zero) = (_mm_set1_pd(SCALE as f64), _mm_setzero_pd());
            let top = _mm_set1_pd((SCALE - 1) as f64);
            let fit = |v: __m128d| _mm_min_pd(_mm_max_pd(_mm_mul_pd(v, scale), zero), top);
            let xy = _mm_cvttpd_epi32(fit(_mm_loadu_pd(x.as_ptr())));
            let z = _mm_cvttsd_si32(fit(_mm_load_sd(x.as_ptr().add(2))));
            [
                _mm_cvtsi128_si32(xy) as u32,
                _mm_cvtsi128_si32(_mm_shuffle_epi32::<1>(xy)) as u32,
                z as u32,
            ]
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    x.map(|v| (v * SCALE as f64).clamp(0.0, (SCALE - 1) as f64) as i32 as u32)
}

/// Offset of cube corner `c` (bit 0 = +x, bit 1 = +y, bit 2 = +z) in units of the edge.
#[inline]
pub fn corner_offset(c: u32) -> [u32; 3] {
    [c & 1, (c >> 1) & 1, (c >> 2) & 1]
}

/// Corner `c` of the cube at `origin` with edge `size`.
#[inline]
pub fn corner(origin: Lattice, size: u32, c: u32) -> Lattice {
    let o = corner_offset(c);
    [
        origin[0] + o[0] * size,
        origin[1] + o[1] * size,
        origin[2] + o[2] * size,
    ]
}

/// L∞ distance between two closed lattice boxes, in lattice units (0 when they touch).
pub fn box_distance(a: LatticeBox, b: LatticeBox) -> u32 {
    (0..3)
        .map(|i| {
            let (a0, a1) = (a.0[i], a.0[i] + a.1);
            let (b0, b1) = (b.0[i], b.0[i] + b.1);
            b0.saturating_sub(a1).max(a0.saturating_sub(b1))
        })
        .max()
        .unwrap_or(0)
}

/// The lattice box of the depth-`d` cell containing `p`.
pub fn cell_box(p: DVec3, depth: u32) -> LatticeBox {
    let s = MAX_DEPTH - depth;
    let c = cell_of(p.to_array());
    (c.map(|v| (v >> s) << s), SCALE >> depth)
}

/// Index `x + n(y + n z)` of the base cell holding lattice point `c`.
pub fn base_cell(base_depth: u32, c: Lattice) -> u32 {
    let n = 1u32 << base_depth;
    let b = c.map(|v| (v >> (MAX_DEPTH - base_depth)).min(n - 1));
    b[0] + n * (b[1] + n * b[2])
}

/// Base cells met by a box dilated by `r` lattice units and then by `extra` base cells.
pub fn influence_cells(
    base_depth: u32,
    b: LatticeBox,
    r: u32,
    extra: u32,
) -> impl Iterator<Item = u32> {
    let n = 1u32 << base_depth;
    let unit = SCALE >> base_depth;
    let lo =
        b.0.map(|v| (v.saturating_sub(r) / unit).saturating_sub(extra));
    let hi = b.0.map(|v| {
        ((v.saturating_add(b.1).saturating_add(r).min(SCALE - 1)) / unit + extra).min(n - 1)
    });
    (lo[2]..=hi[2]).flat_map(move |z| {
        (lo[1]..=hi[1]).flat_map(move |y| (lo[0]..=hi[0]).map(move |x| x + n * (y + n * z)))
    })
}

/// L∞ lattice gap from each box to the nearest other box (`SCALE` when alone).
pub fn nearest_box_gaps(boxes: &[LatticeBox]) -> Vec<u32> {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boxes_touching_are_at_distance_zero_and_corners_span_the_cube() {
        let a = ([0, 0, 0], 4);
        assert_eq!(box_distance(a, ([4, 0, 0], 4)), 0);
        assert_eq!(box_distance(a, ([7, 2, 0], 1)), 3);
        let c: Vec<Lattice> = (0..8).map(|k| corner([1, 2, 3], 2, k)).collect();
        assert_eq!(c[0], [1, 2, 3]);
        assert_eq!(c[7], [3, 4, 5]);
        assert_eq!(c[5], [3, 2, 5]);
        assert_ne!(key([1, 0, 0]), key([0, 1, 0]));
    }

    #[test]
    fn a_point_falls_in_the_cell_of_its_truncated_coordinates_clamped_to_the_lattice() {
        // The definition: floor(v · SCALE) limited to 0..SCALE, NaN at 0.
        let reference = |v: f64| -> u32 {
            if v.is_nan() {
                0
            } else {
                (v * SCALE as f64).floor().clamp(0.0, (SCALE - 1) as f64) as u32
            }
        };
        let edges = [
            f64::NAN,
            f64::NEG_INFINITY,
            -1.0,
            -0.0,
            0.0,
            f64::MIN_POSITIVE,
            0.5 / SCALE as f64,
            1.0 / SCALE as f64,
            0.3,
            0.5,
            1.0 - f64::EPSILON,
            1.0,
            1.0 + 1e-9,
            7.0,
            f64::INFINITY,
        ];
        for &v in &edges {
            assert_eq!(
                cell_of([v, 0.25, v]),
                [reference(v), SCALE / 4, reference(v)]
            );
            assert_eq!(cell_of([0.5, v, 0.0]), [SCALE / 2, reference(v), 0]);
        }
        let mut v = -0.01;
        while v < 1.01 {
            assert_eq!(cell_of([v; 3]), [reference(v); 3], "{v}");
            v += 0.000_731;
        }
    }
}
