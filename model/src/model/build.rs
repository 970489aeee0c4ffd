//! Building the field: the tree's shape around the constraints, and the spectrum of every
//! vertex (base, constraint families shared by a partition of unity, seams resolved).

use super::row::{blend8_rows, quantize, quantize_row, Stored};
use super::seams::{hanging_vertices, seam_weights};
use super::types::StoredConstraint;
use crate::family::{bounded_mix, PackedFamily};
use crate::hash::KeyMap;
use crate::lattice::{
    base_cell, box_distance, corner_offset, influence_cells, nearest_box_gaps, Lattice, LatticeBox,
    SCALE,
};
use crate::tree::{trilinear_weights, Octree};
use glam::DVec3;
use rayon::prelude::*;
use uplift_spectral::spectrum::{Samples, N_SAMPLES};

/// Distance (linear RGB, L∞) from a constraint's leaf within which the tree is graded.
const ROBUST_DISTANCE: f64 = 2.0 / 255.0;

/// Largest cell size near a constraint, as a multiple of its distance from the constraint's leaf.
const GRADING: f64 = 1.0;

/// The tree: regular to `base_depth`; around each constraint (its leaf in `boxes`), cells
/// touching its leaf as small as the leaf and, when `graded`, cells within [`ROBUST_DISTANCE`]
/// of it no larger than their distance from it; its own leaf never split. Below the base depth
/// only the nodes `within` accepts are split (a scene model's region; `|_| true` for all).
pub(super) fn build_shape(
    base_depth: u32,
    boxes: &[LatticeBox],
    graded: bool,
    within: &(dyn Fn(LatticeBox) -> bool + Sync),
) -> Vec<u8> {
    // Grading reaches [`ROBUST_DISTANCE`], or the gap to the nearest other constraint's leaf if
    // that is closer: beyond it the neighbour's own grading samples the field.
    let robust = (ROBUST_DISTANCE * SCALE as f64) as u32;
    let reach: Vec<u32> = if graded {
        nearest_box_gaps(boxes)
            .into_iter()
            .map(|g| g.min(robust))
            .collect()
    } else {
        vec![0; boxes.len()]
    };
    let geo: Vec<(LatticeBox, u32)> = boxes.iter().copied().zip(reach).collect();
    // Bucket constraints by the base cells their graded box (at least the cells touching the
    // leaf) overlaps.
    let cells = 1u32 << base_depth;
    let unit = SCALE >> base_depth;
    let mut buckets: KeyMap<u32, Vec<usize>> = KeyMap::default();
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
        }) && within(node)
    };
    Octree::shape_of(&split)
}

/// Spectra of every vertex: base, constraint families blended in, hanging vertices resolved.
pub(super) fn vertex_spectra(
    tree: &Octree,
    base_depth: u32,
    base: &[Samples],
    constraints: &[StoredConstraint],
    families: &[PackedFamily],
    boxes: &[LatticeBox],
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
            let [dx, dy, dz] = corner_offset(c as u32).map(|v| v as usize);
            let s = &base[(cell[0] + dx) + side * ((cell[1] + dy) + side * (cell[2] + dz))];
            for i in 0..N_SAMPLES {
                out[i] += wc as f64 * s[i];
            }
        }
        out
    };

    // Constraints by the base cells their support (leaf box dilated by R_k) overlaps.
    let mut buckets: KeyMap<u32, Vec<u32>> = KeyMap::default();
    for (k, c) in constraints.iter().enumerate() {
        let r = (c.radius * SCALE as f64) as u32;
        for cell in influence_cells(base_depth, boxes[k], r, 0) {
            buckets.entry(cell).or_default().push(k as u32);
        }
    }

    let verts = tree.vertices();
    let hanging = hanging_vertices(tree, base_depth, needed);
    let mut blended = needed.to_vec();
    for &(v, _) in &hanging {
        blended[v as usize] = false;
    }
    let radii: Vec<f64> = constraints.iter().map(|c| c.radius).collect();
    let mut spectra = super::memory::zeroed_rows::<N_SAMPLES>(verts.len());
    // Vertices in runs of consecutive indices (neighbours in the tree's pre-order, so close in
    // space), each run's vertices of one base cell sharing a shortlist of that cell's bucket.
    spectra.par_chunks_mut(BLEND_RUN).enumerate().for_each_init(
        || (Vec::new(), Vec::new(), Vec::new(), Candidates::default()),
        |(run, bounds, short, candidates), (chunk, outs)| {
            let first = chunk * BLEND_RUN;
            run.clear();
            run.extend(
                (first..first + outs.len())
                    .filter(|&v| blended[v])
                    .map(|v| (base_cell(base_depth, verts[v]), v)),
            );
            run.sort_unstable();
            for group in run.chunk_by(|a, b| a.0 == b.0) {
                let near = buckets
                    .get(&group[0].0)
                    .map(Vec::as_slice)
                    .unwrap_or_default();
                let span = lattice_span(group.iter().map(|&(_, v)| verts[v]));
                shortlist(near, span, boxes, &radii, bounds, short);
                candidates.fill(short, boxes, &radii, families);
                for &(_, v) in group {
                    let pos = verts[v];
                    let value = blend_families(&base_at(pos), pos, candidates);
                    outs[v - first] = quantize(&value);
                }
            }
        },
    );
    drop(blended);

    // Seams: a hanging vertex takes the interpolation of the coarsest leaf it lies on. That
    // leaf's corners were settled first: they are either not hanging (blended above) or hanging
    // on a still coarser leaf, so in order of that leaf's depth the vertices of one depth are
    // independent, done in parallel.
    // A level's results are held a bounded slice at a time (a library's level can hold
    // millions of vertices, 164 bytes each).
    const SETTLE_CHUNK: usize = 1 << 16;
    let depth_of = |&(_, l): &(u32, u32)| tree.leaf_depth(l);
    let levels = hanging.chunk_by(|a, b| depth_of(a) == depth_of(b));
    for part in levels.flat_map(|level| level.chunks(SETTLE_CHUNK)) {
        let settled: Vec<(u32, Stored)> = part
            .par_iter()
            .map(|&(v, l)| {
                let leaf = tree.leaves()[l as usize];
                let mut value = [0f32; N_SAMPLES];
                let w = seam_weights(tree, v, l);
                blend8_rows(&spectra, &leaf.corners, &w, &mut value);
                (v, quantize_row(&value))
            })
            .collect();
        for (v, s) in settled {
            spectra[v as usize] = s;
        }
    }
    spectra
}

/// `3t² − 2t³` on `t` clamped into `[0, 1]`.
#[inline]
pub(super) fn smoothstep(t: f64) -> f64 {
    let t = t.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// Falloff of a constraint's support: 1 up to half its radius `r`, then smoothly to 0 at `r`.
#[inline]
pub(super) fn support(d: f64, r: f64) -> f64 {
    smoothstep(2.0 * (1.0 - d / r))
}

/// Consecutive vertex indices blended together, sharing shortlists of candidate constraints.
const BLEND_RUN: usize = 128;

/// Per axis, the smallest and largest coordinate of `points` (a box around them).
fn lattice_span(points: impl Iterator<Item = Lattice>) -> [[u32; 2]; 3] {
    points.fold([[u32::MAX, 0]; 3], |s, p| {
        std::array::from_fn(|a| [s[a][0].min(p[a]), s[a][1].max(p[a])])
    })
}

/// A lattice length as a fraction of the cube's edge (the unit of support radii).
pub(super) fn fraction(lattice_units: u32) -> f64 {
    lattice_units as f64 / SCALE as f64
}

/// L∞ distance from the box `b` to the nearest and to the farthest point of `span`, as a
/// fraction of the cube.
fn span_distances(span: &[[u32; 2]; 3], b: LatticeBox) -> (f64, f64) {
    let (mut near, mut far) = (0u32, 0u32);
    for (a, &[lo, hi]) in span.iter().enumerate() {
        let (b0, b1) = (b.0[a], b.0[a] + b.1);
        near = near.max(b0.saturating_sub(hi).max(lo.saturating_sub(b1)));
        far = far.max(b0.saturating_sub(lo).max(hi.saturating_sub(b1)));
    }
    (fraction(near), fraction(far))
}

/// Relative margin on the bounds of [`shortlist`], far above the rounding of a few operations.
const SHORTLIST_MARGIN: f64 = 1e-9;

/// The constraints of `near` (in its order) that can change [`blend_families`] at some point of
/// `span`, into `out`; blending over them gives the same bits as over all of `near`. `bounds` is
/// scratch space.
///
/// Every point's own distances lie between the nearest and the farthest over the span, and
/// [`support`] and the weight `K / d^p` fall with distance. So a constraint `j` is passed over
/// when, everywhere in the span, its support does not reach (`K_j = 0`), or its weight stays
/// below the cut (`1e-5` of the largest, which some `i` reaching the whole span bounds from below
/// by `K_i(far_i) / far_i^p`) and its falloff cannot raise the cover `T` above what the kept ones
/// give (`K_i(far_i) = 1` for one of them, or more than `j` can reach). Constraints whose leaf
/// the span touches are always kept: a point on a leaf takes that family alone.
fn shortlist(
    near: &[u32],
    span: [[u32; 2]; 3],
    boxes: &[LatticeBox],
    radii: &[f64],
    bounds: &mut Vec<SpanBound>,
    out: &mut Vec<u32>,
) {
    bounds.clear();
    bounds.extend(near.iter().map(|&k| {
        let (nearest, far) = span_distances(&span, boxes[k as usize]);
        let r = radii[k as usize];
        SpanBound {
            nearest,
            most: support(nearest, r),
            least: support(far, r),
            far,
            weighs: false,
        }
    }));
    // A lower bound, over the span, of the largest weight.
    let weight_floor = bounds
        .iter()
        .filter(|b| b.far > 0.0)
        .map(|b| b.least / b.far.powi(SHEPARD_POWER))
        .fold(0.0, f64::max);
    let weight_cut = 1e-5 * weight_floor * (1.0 - SHORTLIST_MARGIN);
    // Which may pass the cut, and a lower bound, over the span, of the cover those give.
    let mut cover_floor: f64 = 0.0;
    for b in bounds.iter_mut() {
        b.weighs = b.nearest == 0.0
            || (b.most > 0.0 && b.most / b.nearest.powi(SHEPARD_POWER) >= weight_cut);
        if b.weighs {
            cover_floor = cover_floor.max(b.least);
        }
    }
    let cover_cut = cover_floor * (1.0 - SHORTLIST_MARGIN);
    out.clear();
    out.extend(near.iter().zip(bounds.iter()).filter_map(|(&k, b)| {
        let covers = cover_floor < 1.0 && b.most > 0.0 && b.most >= cover_cut;
        (b.weighs || covers).then_some(k)
    }));
}

/// A constraint's distance and falloff bounds over a span of points (see [`shortlist`]).
#[derive(Clone, Copy, Debug)]
struct SpanBound {
    /// Distance to the nearest point of the span.
    nearest: f64,
    /// Distance to the farthest point.
    far: f64,
    /// The falloff at the nearest point (the most any point gets).
    most: f64,
    /// The falloff at the farthest point (the least any point gets).
    least: f64,
    /// Whether its weight may pass the cut somewhere in the span.
    weighs: bool,
}

/// Power of the inverse-distance weights that share a point among the constraints covering it.
const SHEPARD_POWER: i32 = 5;

/// The constraints a group of vertices blends (its [`shortlist`]), one array per field, with
/// per-vertex scratch: each vertex's scan of them runs in vector lanes, in order, instead of
/// fetching each constraint's box and radius from the whole table.
#[derive(Default)]
struct Candidates<'a> {
    /// Per axis, the low and high faces of each candidate's leaf box (lattice units).
    lo: [Vec<u32>; 3],
    hi: [Vec<u32>; 3],
    /// Support radius.
    radius: Vec<f64>,
    family: Vec<&'a PackedFamily>,
    /// At the vertex being blended: L∞ distance to each leaf, falloff `K` and weight `K / d^p`.
    distance: Vec<f64>,
    falloff: Vec<f64>,
    weight: Vec<f64>,
    /// The candidates whose weight passes the cut.
    kept: Vec<u32>,
}

impl<'a> Candidates<'a> {
    /// The constraints `list` (indices into the other arguments), in its order.
    fn fill(
        &mut self,
        list: &[u32],
        boxes: &[LatticeBox],
        radii: &[f64],
        families: &'a [PackedFamily],
    ) {
        for a in 0..3 {
            self.lo[a].clear();
            self.lo[a].extend(list.iter().map(|&k| boxes[k as usize].0[a]));
            self.hi[a].clear();
            self.hi[a].extend(list.iter().map(|&k| {
                let (o, size) = boxes[k as usize];
                o[a] + size
            }));
        }
        self.radius.clear();
        self.radius.extend(list.iter().map(|&k| radii[k as usize]));
        self.family.clear();
        self.family
            .extend(list.iter().map(|&k| &families[k as usize]));
        let n = list.len();
        self.distance.resize(n, 0.0);
        self.falloff.resize(n, 0.0);
        self.weight.resize(n, 0.0);
    }

    /// Fills `distance`, `falloff` and `weight` at lattice point `pos`, as [`box_distance`],
    /// [`support`] and `K / d^p` give them one at a time (the same operations, so the same bits),
    /// in AVX2's four lanes where the CPU has it (detected at run time).
    fn scan(&mut self, pos: Lattice) {
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is present.
            return unsafe { self.scan_avx2(pos) };
        }
        self.scan_any(pos)
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn scan_avx2(&mut self, pos: Lattice) {
        self.scan_any(pos)
    }

    /// The loop of [`Candidates::scan`]: no branch, so it vectorizes.
    #[inline(always)]
    fn scan_any(&mut self, pos: Lattice) {
        let n = self.radius.len();
        let (lo, hi) = (&self.lo, &self.hi);
        let (d_out, k_out, w_out) = (
            &mut self.distance[..n],
            &mut self.falloff[..n],
            &mut self.weight[..n],
        );
        for i in 0..n {
            // `box_distance` from the point: per axis the gap below or above the box.
            let mut gap = 0u32;
            for a in 0..3 {
                let below = lo[a][i].max(pos[a]) - pos[a];
                let above = pos[a].max(hi[a][i]) - hi[a][i];
                gap = gap.max(below.max(above));
            }
            let d = fraction(gap);
            let k = support(d, self.radius[i]);
            d_out[i] = d;
            k_out[i] = k;
            w_out[i] = k / d.powi(SHEPARD_POWER);
        }
    }
}

/// The field at lattice point `pos` given the base spectrum `b` there and the constraints whose
/// support may cover it (`candidates`, each with its family, leaf and support radius):
///
/// `value = (1 − T) b + T Σ_k φ_k F̃_k(x)`,  `T = max_k K_k`,  `φ_k = (K_k / d_k^p) / Σ_j (K_j / d_j^p)`
///
/// with `d_k` the L∞ distance from `x` to constraint k's leaf, `K_k` the [`support`] falloff and
/// `F̃_k(x)` the family member moved towards `b` as far as `[0, 1]` requires ([`bounded_mix`]).
/// The `φ_k` are a partition of unity over the constraints (Shepard's inverse-distance weights
/// with compact support), so between close constraints the field blends their families instead
/// of dipping to the base; the base takes over only where every support fades. On a
/// constraint's own leaf (`d_k = 0`) the value is its family alone. Every term has RGB `x` and
/// lies in `[0, 1]`, so the value does too.
fn blend_families(b: &Samples, pos: Lattice, candidates: &mut Candidates) -> Samples {
    let x = DVec3::from_array(pos.map(fraction));
    candidates.scan(pos);
    let c = &mut *candidates;
    let n = c.radius.len();
    if let Some(i) = (0..n).find(|&i| c.distance[i] == 0.0 && c.falloff[i] > 0.0) {
        return bounded_mix(b, &c.family[i].at(x)).0;
    }
    let cover = c.falloff.iter().copied().fold(0.0, f64::max);
    if cover <= 0.0 {
        return *b;
    }
    // Terms below 1e-5 of the largest change the value by less than the 16-bit cache resolves.
    // Whether a support reaches the point is as good as random from one constraint to the next,
    // so the cut does not branch on it: every index is written, and the count of kept ones
    // advances by the test's outcome (a support that does not reach the point has `K_k = 0`, so
    // weight 0, or NaN on its own leaf; neither passes the cut).
    let largest = c.weight.iter().copied().fold(0.0, f64::max);
    let cut = 1e-5 * largest;
    c.kept.resize(n, 0);
    let mut kept = 0;
    for i in 0..n {
        c.kept[kept] = i as u32;
        kept += (c.weight[i] >= cut) as usize;
    }
    let kept = &c.kept[..kept];
    let total: f64 = kept.iter().map(|&i| c.weight[i as usize]).sum();
    // Summed in `f32` (see [`PackedFamily`]): the result is cached in 16 bits.
    let b32 = b.map(|v| v as f32);
    let mut value = b.map(|v| ((1.0 - cover) * v) as f32);
    for &i in kept {
        let phi = cover * c.weight[i as usize] / total;
        c.family[i as usize].add_bounded(&b32, x, phi as f32, &mut value);
    }
    value.map(f64::from)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::family::Family;
    use rand::{Rng, SeedableRng};
    use uplift_spectral::colour::{Gamut, RgbSpace};

    /// Blending over a span's shortlist gives the bits of blending over the whole bucket, for
    /// points anywhere in the span, with crowded constraints of mixed radii (some touching the
    /// span, some whose support just reaches it, most far).
    #[test]
    fn shortlist_blends_the_same_bits_as_the_whole_bucket() {
        let space = RgbSpace::new(Gamut::Srgb);
        let mut rng = rand::rngs::StdRng::seed_from_u64(3);
        let unit = SCALE >> 9;
        let mut kept = 0;
        let mut all = 0;
        for case in 0..90 {
            let n = [6, 12, 60][case % 3];
            // Points in a small cube at `lo`; constraints at L∞ offsets from it, mostly near and
            // narrow, every sixth far (twenty times as far) and wide: where a near support is
            // fading, a far constraint with a tiny weight can still cover more.
            let lo: [u32; 3] = std::array::from_fn(|_| rng.random_range(SCALE / 4..SCALE / 2));
            let size = unit * rng.random_range(1..6);
            let reach = unit * [2, 8, 30][case / 3 % 3];
            let (boxes, radii): (Vec<LatticeBox>, Vec<f64>) = (0..n)
                .map(|k| {
                    let far = k % 6 == 0;
                    let r = if far { 20 * reach } else { reach };
                    let o =
                        lo.map(|c| (c + size / 2 + rng.random_range(0..2 * r)).saturating_sub(r));
                    let d = r as f64 / SCALE as f64;
                    let radius = if far {
                        rng.random_range(0.2..0.4)
                    } else {
                        d * rng.random_range(1.0..2.5)
                    };
                    ((o, unit), radius)
                })
                .unzip();
            let families: Vec<PackedFamily> = (0..n)
                .map(|k| {
                    let s: Samples = std::array::from_fn(|i| {
                        0.1 + 0.8 / (1.0 + (-(i as f64 - 10.0 - k as f64) / 5.0).exp())
                    });
                    PackedFamily::from(&Family::new(&space, &s))
                })
                .collect();
            let near: Vec<u32> = (0..n as u32).collect();
            let points: Vec<Lattice> = (0..30)
                .map(|_| std::array::from_fn(|a| lo[a] + rng.random_range(0..=size)))
                .collect();
            let span = lattice_span(points.iter().copied());
            let mut short = Vec::new();
            shortlist(&near, span, &boxes, &radii, &mut Vec::new(), &mut short);
            kept += short.len();
            all += near.len();
            let base: Samples = std::array::from_fn(|i| 0.3 + 0.002 * i as f64);
            let (mut whole, mut listed) = (Candidates::default(), Candidates::default());
            whole.fill(&near, &boxes, &radii, &families);
            listed.fill(&short, &boxes, &radii, &families);
            for &pos in &points {
                let want = blend_families(&base, pos, &mut whole);
                let got = blend_families(&base, pos, &mut listed);
                assert!(
                    want.iter()
                        .zip(&got)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "case {case} at {pos:?}"
                );
            }
        }
        assert!(
            kept < all,
            "the shortlists pass over some ({kept} of {all})"
        );
    }
}
