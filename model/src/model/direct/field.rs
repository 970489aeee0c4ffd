//! The direct field: the constraint families evaluated at the query instead of cached on a
//! graded tree's vertices. For libraries of many thousands of swatches, where the cache would
//! take gigabytes (a 20,000-swatch library: 6.5 M vertices, 1.05 GB of spectra); here a model
//! holds the base grid's vertex spectra, the families and a candidate index.
//!
//! With `b(x)` the base field (the regular grid's spectra, interpolated), `F_k` constraint k's
//! metameric family ([`crate::family`]), `d_k = |x − p_k|` (Euclidean) and
//! `K_k = support(d_k, r_k)`:
//!
//! `value(x) = b(x) + Σ_k α_k (F_k(x) − b(x))`,   `α_k = K_k ψ_k / Σ_j ψ_j`,
//! `ψ_k = 1 − smoothstep((e_k / e_min − 1) / (SHARE_RATIO − 1))`,   `e_k = d_k / √K_k`,
//!
//! with `e_min` the least `e_k`. Only constraints nearly as near as the nearest (in the distance
//! `e`, which grows as a support fades) share a point, so around a swatch its own family holds
//! exactly until another swatch is nearly as close, and between close swatches the field blends
//! their families instead of dipping to the base. Every weight is continuous in `x` (a share
//! reaches 0 before its constraint leaves the sharing set), so the field is too. The distance
//! is Euclidean, as neighbourhoods are measured: a query nearer swatch A than half the way to
//! A's nearest neighbour is then nearer A than any other swatch, in the field's terms too. (The
//! fit's support radius, found as an L∞ distance, is taken as the ball's radius: the ball lies
//! in the box the fit gave.)
//!
//! Each support radius is the fit's, capped at the radius within which the family stays inside
//! `[0, 1]` (closed form, `F_k` being affine: `min_i min(S_i, 1 − S_i) / |D_i|` with `D_i`
//! sample i's gradient in RGB), so every term has RGB `x` and is a valid reflectance, and so is
//! the value. At `x = p_k` the value is `F_k(p_k)`, the measured spectrum.
//!
//!
//! The candidates a query weighs come from the index ([`super::index`]).

use super::index::{build_index, fine_index, Index, Site, INLINE, SHARE_RATIO};

mod stored;
use crate::family::{CompactFamily, Family, WeightRows};
use crate::lattice::{cell_of, MAX_DEPTH};
use crate::model::build::{smoothstep, support};
use glam::DVec3;
use uplift_spectral::colour::RgbSpace;
use uplift_spectral::spectrum::N_SAMPLES;

/// The most a site's squared distance can differ from 0 at its own RGB: three axes each
/// rounded to `f32` by at most half an ulp below 1 (2⁻²⁵).
const SITE_ROUNDING_SQUARED: f64 = 3.0 / (1u64 << 50) as f64;

/// A constraint as the direct field takes it: its family, support radius and leaf depth.
pub(in crate::model) struct Swatch {
    member: CompactFamily,
    radius: f64,
    depth: u8,
}

impl Swatch {
    /// Constraint `family` of `space` with the fit's support radius (capped here at the
    /// family's valid radius) and leaf depth.
    pub(in crate::model) fn new(
        space: &RgbSpace,
        family: &Family,
        radius: f64,
        depth: u8,
    ) -> Swatch {
        Swatch {
            member: CompactFamily::new(space, &family.s, family.p),
            radius: radius.min(valid_radius(family)).max(f64::MIN_POSITIVE),
            depth,
        }
    }
}

/// The constraints' sites and the candidate index (see the module documentation).
pub(in crate::model) struct DirectField {
    /// The constraint held at each index of the tables below (they are in the index's cell order).
    order: Vec<u32>,
    /// Where each constraint is held (the inverse of `order`).
    rank: Vec<u32>,
    sites: Vec<Site>,
    /// Per constraint, `MAX_DEPTH` less the depth of its leaf: the lattice points sharing
    /// `cell_of(p) >> shift` with its RGB `p` are its leaf's.
    leaf_shifts: Vec<u8>,
    /// The constraints' families.
    members: Vec<CompactFamily>,
    weights: WeightRows,
    /// The candidate index: one record per fine cell (coarse-major, octant order within).
    index: Index,
    /// One bit per fine cell, set where its list is not empty (256 KB, so mostly in cache): a
    /// query no constraint reaches answers with the base without reading the index.
    occupied: Vec<u64>,
}

/// Candidates in reach a query keeps from its first pass for its second (more: found again).
const NEAR: usize = 16;

/// The radius (Euclidean) around `f.p` within which the family stays inside `[0, 1]`.
pub(in crate::model) fn valid_radius(f: &Family) -> f64 {
    let mut r = f64::INFINITY;
    for i in 0..N_SAMPLES {
        let spread: f64 = (0..3).map(|j| f.d[j][i].powi(2)).sum::<f64>().sqrt();
        if spread > 0.0 {
            let room = f.s[i].min(1.0 - f.s[i]).max(0.0);
            r = r.min(room / spread);
        }
    }
    r
}

impl DirectField {
    /// The field of `swatches` (in constraint order) in `space`.
    pub(in crate::model) fn new(space: &RgbSpace, swatches: Vec<Swatch>) -> DirectField {
        Self::build(space, swatches, true)
    }

    /// [`DirectField::new`], with a `Wide` index even for few constraints unless `narrow`.
    fn build(space: &RgbSpace, swatches: Vec<Swatch>, narrow: bool) -> DirectField {
        // Held in the index's cell order, so that a cell's candidates (neighbours in RGB) lie
        // near each other in memory: `order[i]` is the constraint held at `i`.
        let mut held: Vec<(u32, Swatch)> = (0..).zip(swatches).collect();
        held.sort_by_key(|(_, w)| fine_index(cell_of(w.member.p.to_array())));
        let (order, held): (Vec<u32>, Vec<Swatch>) = held.into_iter().unzip();
        let mut rank = vec![0u32; order.len()];
        for (i, &k) in order.iter().enumerate() {
            rank[k as usize] = i as u32;
        }
        let sites: Vec<Site> = held
            .iter()
            .map(|w| Site::new(w.member.p, w.radius))
            .collect();
        let leaf_shifts = held
            .iter()
            .map(|w| (MAX_DEPTH - (w.depth as u32).min(MAX_DEPTH)) as u8)
            .collect();
        let members = held.into_iter().map(|w| w.member).collect();
        let (index, occupied) = build_index(&sites, narrow);
        DirectField {
            order,
            rank,
            sites,
            leaf_shifts,
            members,
            weights: WeightRows::new(space),
            index,
            occupied,
        }
    }

    /// Bytes the field holds (sites, families and index).
    pub(in crate::model) fn bytes(&self) -> usize {
        (self.order.len() + self.rank.len()) * 4
            + self.sites.len() * std::mem::size_of::<Site>()
            + self.leaf_shifts.len()
            + self.members.len() * std::mem::size_of::<CompactFamily>()
            + self.index.bytes()
            + self.occupied.len() * 8
    }

    /// Whether `x` lies in the leaf of held constraint `k` (the cell of its placed depth, which
    /// holds no other constraint).
    #[inline]
    fn leaf_holds(&self, k: u32, x: DVec3) -> bool {
        let shift = self.leaf_shifts[k as usize] as u32;
        let (c, o) = (
            cell_of(x.to_array()),
            cell_of(self.members[k as usize].p.to_array()),
        );
        (0..3).all(|a| c[a] >> shift == o[a] >> shift)
    }

    /// Constraint `k`'s family member at `x`.
    pub(in crate::model) fn member_at(
        &self,
        k: u32,
        x: DVec3,
    ) -> uplift_spectral::spectrum::Samples {
        self.members[self.rank[k as usize] as usize].at(&self.weights, x)
    }

    /// Whether no constraint reaches `x` (the value is the base).
    #[inline]
    pub(in crate::model) fn is_base_at(&self, x: [f64; 3]) -> bool {
        self.is_empty_cell(fine_index(cell_of(x)))
    }

    /// Whether fine cell `i` lists no constraint.
    #[inline(always)]
    fn is_empty_cell(&self, i: usize) -> bool {
        (self.occupied[i / 64] >> (i % 64)) & 1 == 0
    }

    /// The field at `x` (clamped into the cube) into `value`; `base` writes the base spectrum
    /// at `x` into its argument, and is called only where the base takes a share. Returns the
    /// nearest constraint (least `e`) when `x` lies in its leaf (the cell of its placed depth,
    /// which holds no other constraint), as a cached field's hit.
    ///
    /// Two passes over the candidates: the least `e` (compared as `d² / K` by cross-multiplying,
    /// without a division), then the shares of those within [`SHARE_RATIO`] of it.
    #[inline]
    pub(in crate::model) fn eval(
        &self,
        x: [f64; 3],
        base: impl FnOnce(&mut [f32; N_SAMPLES]),
        value: &mut [f32; N_SAMPLES],
    ) -> Option<u32> {
        let x = DVec3::from_array(x).clamp(DVec3::ZERO, DVec3::ONE);
        let i = fine_index(cell_of(x.to_array()));
        if self.is_empty_cell(i) {
            base(value);
            return None;
        }
        match &self.index {
            Index::Narrow { cells, overflow } => {
                let r = cells[i];
                let n = (r & 0xffff) as usize;
                let inline: [u16; INLINE] = std::array::from_fn(|j| (r >> (16 * (j + 1))) as u16);
                let list = if n <= INLINE {
                    &inline[..n]
                } else {
                    let at = (r >> 32) as usize;
                    &overflow[at..at + n]
                };
                self.eval_over(list, x, base, value)
            }
            Index::Wide { cells, overflow } => {
                let r = cells[i];
                let (n, at) = ((r & 0xffff_ffff) as usize, (r >> 32) as usize);
                self.eval_over(&overflow[at..at + n], x, base, value)
            }
        }
    }

    /// `(d_k, K_k)` of held constraint `k` at `x`, if its support reaches `x`.
    #[inline(always)]
    fn reach(&self, k: u32, x: DVec3) -> Option<(f64, f64)> {
        let s = &self.sites[k as usize];
        let (d2, r) = ((x - s.p()).length_squared(), s.radius());
        (d2 < r * r).then(|| {
            let d = d2.sqrt();
            (d, support(d, r))
        })
    }

    /// [`DirectField::eval`] over the candidates `list` of the cell holding `x`.
    #[inline(always)]
    fn eval_over<T: Copy + Into<u32>>(
        &self,
        list: &[T],
        x: DVec3,
        base: impl FnOnce(&mut [f32; N_SAMPLES]),
        value: &mut [f32; N_SAMPLES],
    ) -> Option<u32> {
        // The least e² = d² / K as the pair (d², K), and the constraint whose leaf holds x;
        // the candidates in reach kept for the shares (up to NEAR of them, else found again).
        let (mut best_d2, mut best_k) = (f64::INFINITY, 0.0);
        let mut nearest = u32::MAX;
        let mut near = [(0u32, 0.0, 0.0); NEAR];
        let mut in_reach = 0;
        for &k in list {
            let k: u32 = k.into();
            let Some((d, kk)) = self.reach(k, x) else {
                continue;
            };
            // Its family is likely to be read below: start loading it now.
            self.members[k as usize].prefetch();
            if in_reach < NEAR {
                near[in_reach] = (k, d, kk);
            }
            in_reach += 1;
            let d2 = d * d;
            // Less than the best so far (all of them, while `best_k` is 0).
            if d2 * best_k < best_d2 * kk {
                (best_d2, best_k, nearest) = (d2, kk, k);
            }
        }
        let hit = (nearest != u32::MAX && self.leaf_holds(nearest, x))
            .then(|| self.order[nearest as usize]);
        if best_k == 0.0 {
            base(value);
            return hit;
        }
        // The sites are rounded to f32 (by at most 2⁻²⁵ an axis), so at the constraint's own
        // RGB `best_d2` is within that rounding of 0: there its `f64` position decides.
        if best_d2 <= SITE_ROUNDING_SQUARED && x == self.members[nearest as usize].p {
            // At the constraint's RGB: its family alone, the measured spectrum.
            *value = [0.0; N_SAMPLES];
            self.members[nearest as usize].add_member(&self.weights, x, 1.0, value);
            return hit;
        }
        let e_min = (best_d2 / best_k).sqrt();
        if in_reach <= NEAR {
            self.share(near[..in_reach].iter().copied(), x, e_min, base, value);
        } else {
            let again = list.iter().filter_map(|&k| {
                let k: u32 = k.into();
                self.reach(k, x).map(|(d, kk)| (k, d, kk))
            });
            self.share(again, x, e_min, base, value);
        }
        hit
    }

    /// The value at `x` from the candidates in reach, `(k, d_k, K_k)`, the least `e` being
    /// `e_min`: the shares ψ_k from `t = e_k / e_min`, the sum `Σ ψ_k K_k F_k` with `Σ ψ_k` and
    /// `Σ ψ_k K_k`, and the base's share `1 − Σ ψ_k K_k / Σ ψ_k`.
    #[inline(always)]
    fn share(
        &self,
        in_reach: impl Iterator<Item = (u32, f64, f64)>,
        x: DVec3,
        e_min: f64,
        base: impl FnOnce(&mut [f32; N_SAMPLES]),
        value: &mut [f32; N_SAMPLES],
    ) {
        let limit = SHARE_RATIO * SHARE_RATIO * e_min * e_min;
        let mut acc = [0f32; N_SAMPLES];
        let (mut psi_sum, mut cover) = (0.0, 0.0);
        for (k, d, kk) in in_reach {
            // e_k < SHARE_RATIO e_min, as d_k² < SHARE_RATIO² e_min² K_k.
            if d * d >= limit * kk {
                continue;
            }
            let t = d / kk.sqrt() / e_min;
            let psi = 1.0 - smoothstep((t - 1.0) / (SHARE_RATIO - 1.0));
            if psi <= 0.0 {
                continue;
            }
            psi_sum += psi;
            cover += psi * kk;
            self.members[k as usize].add_member(&self.weights, x, (psi * kk) as f32, &mut acc);
        }
        let inv = (1.0 / psi_sum) as f32;
        let keep = (1.0 - cover / psi_sum) as f32;
        if keep > 0.0 {
            base(value);
        } else {
            *value = [0.0; N_SAMPLES];
        }
        for i in 0..N_SAMPLES {
            value[i] = (keep * value[i] + inv * acc[i]).clamp(0.0, 1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lattice::SCALE;
    use crate::model::direct::index::*;
    use crate::samples::{random_rgb, synthetic_library};
    use uplift_spectral::colour::Gamut;

    fn swatches(space: &RgbSpace, families: &[Family]) -> Vec<Swatch> {
        families
            .iter()
            .map(|f| Swatch::new(space, f, 1.0 / 16.0, 14))
            .collect()
    }

    /// A direct field over `n` library swatches of `space` (in-gamut ones), radius 1/16 each.
    fn field(space: &RgbSpace, n: usize) -> (DirectField, Vec<Family>) {
        let families: Vec<Family> = synthetic_library(n, 7)
            .iter()
            .map(|c| Family::new(space, &c.reflectance))
            .filter(|f| f.p.min_element() > 0.0 && f.p.max_element() < 1.0)
            .collect();
        (
            DirectField::new(space, swatches(space, &families)),
            families,
        )
    }

    /// The index's lists give the bits the whole constraint set gives, at random points, at
    /// points just either side of fine-cell faces, and next to the swatches: the index changes
    /// nothing, so the field is the continuous one the formula defines. Both layouts of the
    /// index (narrow with inline lists, wide) give the same.
    #[test]
    fn index_lists_give_the_field_of_every_constraint() {
        let space = RgbSpace::new(Gamut::Srgb);
        let (field, families) = field(&space, 1500);
        let all: Vec<u32> = (0..families.len() as u32).collect();
        let base = [0.25f32; N_SAMPLES];
        let cell = 1.0 / (1u32 << INDEX_DEPTH) as f64;
        let mut points = random_rgb(3000, 3);
        for (i, f) in families.iter().enumerate().take(400) {
            let step = [1e-6, 1e-4, 3e-3][i % 3];
            points.push((f.p + DVec3::new(step, -step, 0.5 * step)).to_array());
            // Either side of the face below the swatch's cell, on the x axis.
            let face = (f.p.x / cell).floor() * cell;
            points.push([face - 1e-9, f.p.y, f.p.z]);
            points.push([face + 1e-9, f.p.y, f.p.z]);
        }
        let wide = DirectField::build(&space, swatches(&space, &families), false);
        assert!(matches!(field.index, Index::Narrow { .. }));
        assert!(matches!(wide.index, Index::Wide { .. }));
        let mut shared = 0;
        for x in points {
            let x = DVec3::from_array(x).clamp(DVec3::ZERO, DVec3::ONE);
            let (mut want, mut got) = ([0f32; N_SAMPLES], [0f32; N_SAMPLES]);
            let hit_all = field.eval_over(&all, x, |b| *b = base, &mut want);
            let hit = field.eval(x.to_array(), |b| *b = base, &mut got);
            assert_eq!(hit, hit_all, "{x}");
            let mut from_wide = [0f32; N_SAMPLES];
            assert_eq!(wide.eval(x.to_array(), |b| *b = base, &mut from_wide), hit);
            assert_eq!(from_wide.map(f32::to_bits), got.map(f32::to_bits));
            assert!(
                want.iter()
                    .zip(&got)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "{x}"
            );
            shared += (got != base) as usize;
        }
        assert!(shared > 1000, "{shared} points reached by constraints");
    }

    /// At a swatch's RGB the value is its measured spectrum; everywhere the value lies in
    /// [0, 1] and mixes only the base and members of the query's RGB, so a base of the query's
    /// RGB (as the model's is) gives the query's RGB.
    #[test]
    fn exact_at_the_swatches_rgb_exact_and_bounded_everywhere() {
        let space = RgbSpace::new(Gamut::Srgb);
        let (field, families) = field(&space, 600);
        for (k, f) in families.iter().enumerate() {
            let mut v = [0f32; N_SAMPLES];
            let hit = field.eval(f.p.to_array(), |_| panic!("no base at a swatch"), &mut v);
            assert_eq!(hit, Some(k as u32));
            let worst = v
                .iter()
                .zip(&f.s)
                .map(|(a, b)| (*a as f64 - b).abs())
                .fold(0.0, f64::max);
            assert!(worst < 1e-6, "{worst:e}");
        }
        for x in random_rgb(4000, 8) {
            // A base of the query's RGB: a grey, or the nearest swatch's member.
            let p = DVec3::from_array(x);
            let mut v = [0f32; N_SAMPLES];
            let grey = Family::new(&space, &[0.5; N_SAMPLES]);
            let base = crate::family::bounded_mix(&[0.5; N_SAMPLES], &grey.at(p)).0;
            let base_rgb = space.rgb(&base);
            field.eval(x, |b| *b = base.map(|v| v as f32), &mut v);
            assert!(v.iter().all(|s| (0.0..=1.0).contains(s)));
            let rgb = space.rgb(&v.map(f64::from));
            // The members have the query's RGB, so the value's lies between the base's and
            // the query's (on the query where the members take the whole share).
            let along = p - base_rgb;
            let t =
                ((rgb - base_rgb).dot(along) / along.length_squared().max(1e-300)).clamp(0.0, 1.0);
            let off = (rgb - (base_rgb + t * along)).abs().max_element();
            assert!(
                off < 2e-5,
                "{x:?}: {rgb} off the segment {base_rgb} → {p} by {off:e}"
            );
        }
    }

    /// Every family stays inside [0, 1] within its valid radius (in any direction), and leaves
    /// it just beyond, in the direction of its tightest sample.
    #[test]
    fn the_valid_radius_is_where_a_family_stays_a_reflectance() {
        let space = RgbSpace::new(Gamut::Srgb);
        let inside = |m: uplift_spectral::spectrum::Samples| {
            m.iter().all(|v| (-1e-12..=1.0 + 1e-12).contains(v))
        };
        for c in synthetic_library(300, 9) {
            let f = Family::new(&space, &c.reflectance);
            let r = valid_radius(&f);
            assert!(r > 0.0 && r.is_finite());
            for corner in 0..8u32 {
                let dir = DVec3::new(
                    if corner & 1 == 0 { -1.0 } else { 1.0 },
                    if corner & 2 == 0 { -1.0 } else { 1.0 },
                    if corner & 4 == 0 { -1.0 } else { 1.0 },
                )
                .normalize();
                assert!(inside(f.at(f.p + dir * r * (1.0 - 1e-9))));
            }
            // The tightest sample's direction: towards the bound it is nearer.
            let gradient = |i: usize| DVec3::new(f.d[0][i], f.d[1][i], f.d[2][i]);
            let room = |i: usize| f.s[i].min(1.0 - f.s[i]) / gradient(i).length();
            let i = (0..N_SAMPLES)
                .filter(|&i| gradient(i).length() > 0.0)
                .min_by(|&a, &b| room(a).total_cmp(&room(b)))
                .unwrap();
            let towards = if f.s[i] < 0.5 { -1.0 } else { 1.0 };
            let u = gradient(i).normalize() * towards;
            assert!(inside(f.at(f.p + u * r * (1.0 - 1e-9))));
            assert!(!inside(f.at(f.p + u * r * (1.0 + 1e-6))));
        }
    }

    #[test]
    fn fine_index_is_coarse_major_in_octant_order() {
        let step = SCALE >> INDEX_DEPTH;
        let mut seen = vec![false; 1 << (3 * INDEX_DEPTH)];
        for z in 0..1u32 << INDEX_DEPTH {
            for y in 0..1u32 << INDEX_DEPTH {
                for x in 0..1u32 << INDEX_DEPTH {
                    let i = fine_index([x * step, y * step + step / 2, z * step]);
                    assert!(!seen[i]);
                    seen[i] = true;
                }
            }
        }
        // The first coarse cell's first octant holds its first 64 fine cells.
        let first: Vec<usize> = (0..2u32)
            .flat_map(|z| (0..2u32).flat_map(move |y| (0..2u32).map(move |x| [x, y, z])))
            .map(|c| fine_index(c.map(|v| v * step)))
            .collect();
        assert_eq!(first, (0..8).collect::<Vec<_>>());
    }
}
