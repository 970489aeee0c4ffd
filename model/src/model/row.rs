//! A vertex's cached spectrum (a *row*): 81 samples in 16-bit fixed point, laid out in *hero
//! order* so that a spectral renderer's four hero wavelengths read one 16-byte block per corner.
//!
//! Hero wavelengths are a quarter of the range (100 nm, 20 samples) apart: `{a, a + 100, a +
//! 200, a + 300}` with `a` in 380–480 nm. Each lies between samples `j + 20 g` and `j + 1 + 20 g`
//! (`g = 0..4`, one `j` for all four), so the row stores sample `s < 80` at position
//! `4 (s mod 20) + s div 20` and sample 80 last:
//!
//! ```text
//! position  0   1   2   3   4   5   6   7   8  …  76  77  78  79  80
//! sample    0  20  40  60   1  21  41  61   2  …  19  39  59  79  80
//! ```
//!
//! Positions `4j … 4j + 8` are then the four lower samples and the four upper ones of a hero set
//! at `j < 19` (`eval_hero`): one load per corner instead of four pairs spread over the row
//! (fewer cache lines, which is what a random query waits for). Reading 81 samples blends the rows
//! in this order and then puts the samples back in wavelength order (`blend8`); the values are
//! those of the plain layout, bit for bit.

use uplift_spectral::spectrum::{Samples, LAMBDA_MIN, LAMBDA_STEP, N_SAMPLES};

/// A cached vertex spectrum in hero order: reflectance in 16-bit fixed point, `v / 65535`
/// (steps of 1.5e-5).
///
/// Half the bytes of `f32` (random queries are bound by memory traffic, not arithmetic), exact
/// bounds by construction, and an RGB error below 1e-6 after averaging over 81 samples.
pub type Stored = [u16; N_SAMPLES];

/// Largest stored value, reflectance 1.
pub(super) const UNIT: f32 = 65535.0;

/// Samples between hero wavelengths: a quarter of the 80 steps of 380–780 nm.
const HERO_STRIDE: usize = 20;

/// Where sample `s` (0–80) sits in a row.
#[inline(always)]
const fn position(s: usize) -> usize {
    if s == N_SAMPLES - 1 {
        s
    } else {
        4 * (s % HERO_STRIDE) + s / HERO_STRIDE
    }
}

/// Position of `lambda_nm` between the 5 nm samples: lower sample and fraction towards the next.
/// Clamped to 380–780 nm; NaN gives a NaN fraction (so a NaN value).
#[inline(always)]
pub(super) fn sample_position(lambda_nm: f32) -> (usize, f32) {
    let x = ((lambda_nm - LAMBDA_MIN as f32) * (1.0 / LAMBDA_STEP as f32))
        .clamp(0.0, (N_SAMPLES - 1) as f32);
    // `x` is in [0, 80] or NaN (which truncates to 0): through `i32`, the cheaper conversion.
    let i = (x as i32 as usize).min(N_SAMPLES - 2);
    (i, x - i as f32)
}

/// Rounds a spectrum in `[0, 1]` (wavelength order) to a row.
pub(super) fn quantize(s: &Samples) -> Stored {
    let mut row = [0u16; N_SAMPLES];
    for (i, &v) in s.iter().enumerate() {
        row[position(i)] = quantize_value(v);
    }
    row
}

/// Rounds values already in row order (a blend of rows, [`blend8_rows`]) to a row.
pub(super) fn quantize_row(v: &[f32; N_SAMPLES]) -> Stored {
    v.map(|x| quantize_value(x as f64))
}

#[inline(always)]
fn quantize_value(v: f64) -> u16 {
    (v.clamp(0.0, 1.0) * UNIT as f64).round() as u16
}

/// `out = Σ w_c · spectra[corners[c]]` in wavelength order: the trilinear blend of a leaf's
/// corner spectra, 81 samples.
#[inline]
pub(super) fn blend8(
    spectra: &[Stored],
    corners: &[u32; 8],
    w: &[f32; 8],
    out: &mut [f32; N_SAMPLES],
) {
    let mut rows = [0f32; N_SAMPLES];
    blend8_rows(spectra, corners, w, &mut rows);
    to_wavelength_order(&rows, out);
}

/// [`blend8`] left in row order (for a blend that is stored again: the seams).
///
/// The same arithmetic at every vector width (a product per corner, then a fixed tree of sums):
/// on x86-64 CPUs with AVX2 (detected at run time) the loop runs 8 samples at a time, with the
/// same values as the SSE2 build everywhere else.
#[inline]
pub(super) fn blend8_rows(
    spectra: &[Stored],
    corners: &[u32; 8],
    w: &[f32; 8],
    out: &mut [f32; N_SAMPLES],
) {
    let w = w.map(|x| x / UNIT);
    let c: [&Stored; 8] = std::array::from_fn(|i| &spectra[corners[i] as usize]);
    #[cfg(target_arch = "x86_64")]
    if std::is_x86_feature_detected!("avx2") {
        // SAFETY: the CPU has AVX2 (checked just above).
        return unsafe { blend8_avx2(&c, &w, out) };
    }
    blend8_body(&c, &w, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn blend8_avx2(c: &[&Stored; 8], w: &[f32; 8], out: &mut [f32; N_SAMPLES]) {
    blend8_body(c, w, out)
}

/// The loop of [`blend8_rows`], compiled once per instruction set.
#[inline(always)]
fn blend8_body(c: &[&Stored; 8], w: &[f32; 8], out: &mut [f32; N_SAMPLES]) {
    for i in 0..N_SAMPLES {
        let v = |k: usize| c[k][i] as f32;
        out[i] = (w[0] * v(0) + w[1] * v(1))
            + (w[2] * v(2) + w[3] * v(3))
            + ((w[4] * v(4) + w[5] * v(5)) + (w[6] * v(6) + w[7] * v(7)));
    }
}

/// Row order → wavelength order: `out[j + 20 g] = row[4 j + g]`, a 20 × 4 transpose, and the
/// last sample in place.
#[inline(always)]
fn to_wavelength_order(row: &[f32; N_SAMPLES], out: &mut [f32; N_SAMPLES]) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // Five 4 × 4 blocks: rows j = 4b … 4b + 4 of the row order become the columns
        // 20 g + 4b … 20 g + 4b + 4 of the wavelength order.
        for b in 0..HERO_STRIDE / 4 {
            // SAFETY: SSE is in the x86-64 baseline; every load reads `row[16b .. 16b + 16]`
            // and every store writes `out[20g + 4b .. 20g + 4b + 4]`, all below 80.
            unsafe {
                let r = row.as_ptr().add(16 * b);
                let (r0, r1) = (_mm_loadu_ps(r), _mm_loadu_ps(r.add(4)));
                let (r2, r3) = (_mm_loadu_ps(r.add(8)), _mm_loadu_ps(r.add(12)));
                let (t0, t1) = (_mm_unpacklo_ps(r0, r1), _mm_unpackhi_ps(r0, r1));
                let (t2, t3) = (_mm_unpacklo_ps(r2, r3), _mm_unpackhi_ps(r2, r3));
                let o = out.as_mut_ptr().add(4 * b);
                _mm_storeu_ps(o, _mm_movelh_ps(t0, t2));
                _mm_storeu_ps(o.add(HERO_STRIDE), _mm_movehl_ps(t2, t0));
                _mm_storeu_ps(o.add(2 * HERO_STRIDE), _mm_movelh_ps(t1, t3));
                _mm_storeu_ps(o.add(3 * HERO_STRIDE), _mm_movehl_ps(t3, t1));
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    for g in 0..4 {
        for j in 0..HERO_STRIDE {
            out[HERO_STRIDE * g + j] = row[4 * j + g];
        }
    }
    out[N_SAMPLES - 1] = row[N_SAMPLES - 1];
}

/// The value at `lambda_nm` (linear between the 5 nm samples, clamped to 380–780 nm) of the
/// corners `c` blended with `weight`.
#[inline(always)]
pub(super) fn eval_at(c: &[&Stored; 8], weight: &[f32; 8], lambda_nm: f32) -> f32 {
    let (i, f) = sample_position(lambda_nm);
    let (a, b) = (position(i), position(i + 1));
    let (mut lo, mut hi) = (0.0f32, 0.0f32);
    for k in 0..8 {
        lo += weight[k] * c[k][a] as f32;
        hi += weight[k] * c[k][b] as f32;
    }
    ((1.0 - f) * lo + f * hi) * (1.0 / UNIT)
}

/// [`eval_at`] at four wavelengths whose lower samples share one hero block (`j + 20 g` for one
/// `j < 19`, as hero wavelengths do), reading 16 contiguous bytes per corner; the same values,
/// bit for bit. `None` when the four do not share a block.
///
/// On x86-64 the four sample positions, the block test and the final blend run as SSE2 vectors
/// ([`eval_hero_sse2`]); elsewhere one wavelength at a time ([`eval_hero_scalar`]). Both do the
/// same operations in the same order on each wavelength, so they give the same bits.
#[inline(always)]
pub(super) fn eval_hero(
    c: &[&Stored; 8],
    weight: &[f32; 8],
    lambda_nm: [f32; 4],
) -> Option<[f32; 4]> {
    #[cfg(target_arch = "x86_64")]
    {
        eval_hero_sse2(c, weight, lambda_nm)
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        eval_hero_scalar(c, weight, lambda_nm)
    }
}

/// [`eval_hero`] one wavelength at a time, as [`sample_position`] and [`eval_at`] do.
#[cfg_attr(
    target_arch = "x86_64",
    allow(dead_code, reason = "the reference of the tests")
)]
#[inline(always)]
fn eval_hero_scalar(c: &[&Stored; 8], weight: &[f32; 8], lambda_nm: [f32; 4]) -> Option<[f32; 4]> {
    let p = lambda_nm.map(sample_position);
    let j = p[0].0 % HERO_STRIDE;
    if j + 1 == HERO_STRIDE || p.iter().any(|&(i, _)| i % HERO_STRIDE != j) {
        return None;
    }
    // Lanes 0–3: the lower samples j + 20 g; lanes 4–7: the upper ones, j + 1 + 20 g.
    let blocks: [&[u16; 8]; 8] = std::array::from_fn(|k| hero_block(c[k], j));
    let acc = block_sums(&blocks, weight);
    Some(p.map(|(i, f)| {
        let g = i / HERO_STRIDE;
        ((1.0 - f) * acc[g] + f * acc[4 + g]) * (1.0 / UNIT)
    }))
}

/// [`eval_hero`] in SSE2 vectors (part of every x86-64 CPU), one lane per wavelength, with the
/// operations of [`sample_position`] and [`eval_hero_scalar`] lane by lane: the clamp as
/// `max(0, x)` then `min(80, x)` (which keep a NaN, as `f32::clamp` does), the sample below as a
/// truncation of `x` limited to 0–79 (a NaN at 0), and `i / 20` as `(205 i) >> 12` (exact below
/// 80). Each lane takes its block sums by its `g` through bit masks, no arithmetic.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
fn eval_hero_sse2(c: &[&Stored; 8], weight: &[f32; 8], lambda_nm: [f32; 4]) -> Option<[f32; 4]> {
    use std::arch::x86_64::*;
    // SAFETY: SSE2 is in the x86-64 baseline. The loads and stores are unaligned, of the four
    // wavelengths and of `out`; a block of a row is read at `4 j` with `j < 19` (tested before),
    // so its 8 samples end by the 80th of the row's 81.
    unsafe {
        let zero = _mm_setzero_ps();
        let l = _mm_loadu_ps(lambda_nm.as_ptr());
        let x = _mm_mul_ps(
            _mm_sub_ps(l, _mm_set1_ps(LAMBDA_MIN as f32)),
            _mm_set1_ps(1.0 / LAMBDA_STEP as f32),
        );
        // `f32::clamp(0, 80)`: `if x < 0 { 0 }`, then `if x > 80 { 80 }`; NaN passes both.
        let x = _mm_min_ps(_mm_set1_ps((N_SAMPLES - 1) as f32), _mm_max_ps(zero, x));
        // The lower sample: NaN → 0 (`max` gives its second operand for a NaN), at most 79.
        let below = _mm_min_ps(_mm_max_ps(x, zero), _mm_set1_ps((N_SAMPLES - 2) as f32));
        let i = _mm_cvttps_epi32(below);
        let f = _mm_sub_ps(x, _mm_cvtepi32_ps(i));
        // The block of the first wavelength, on the path to the rows' loads: from its own lane,
        // in scalar steps (shorter than the vector ones).
        let j = _mm_cvttss_si32(below) as usize % HERO_STRIDE;
        // i < 80 sits in the low 16 bits of its lane: 16-bit products are the lane's.
        let g = _mm_srli_epi32::<12>(_mm_mullo_epi16(i, _mm_set1_epi32(205)));
        let r = _mm_sub_epi32(i, _mm_mullo_epi16(g, _mm_set1_epi32(HERO_STRIDE as i32)));
        let same = _mm_cmpeq_epi32(r, _mm_shuffle_epi32::<0>(r));
        if j + 1 == HERO_STRIDE || _mm_movemask_ps(_mm_castsi128_ps(same)) != 0b1111 {
            return None;
        }
        let blocks: [&[u16; 8]; 8] = std::array::from_fn(|k| &*c[k].as_ptr().add(4 * j).cast());
        let acc = block_sums(&blocks, weight);
        let (lo, hi) = (
            _mm_loadu_ps(acc.as_ptr()),
            _mm_loadu_ps(acc.as_ptr().add(4)),
        );
        // Lane k takes lo[g_k] and hi[g_k]: the broadcast of each m where g_k = m.
        let pick = |v: __m128| {
            let is = |m: i32| _mm_castsi128_ps(_mm_cmpeq_epi32(g, _mm_set1_epi32(m)));
            _mm_or_ps(
                _mm_or_ps(
                    _mm_and_ps(is(0), _mm_shuffle_ps::<0x00>(v, v)),
                    _mm_and_ps(is(1), _mm_shuffle_ps::<0x55>(v, v)),
                ),
                _mm_or_ps(
                    _mm_and_ps(is(2), _mm_shuffle_ps::<0xaa>(v, v)),
                    _mm_and_ps(is(3), _mm_shuffle_ps::<0xff>(v, v)),
                ),
            )
        };
        let v = _mm_mul_ps(
            _mm_add_ps(
                _mm_mul_ps(_mm_sub_ps(_mm_set1_ps(1.0), f), pick(lo)),
                _mm_mul_ps(f, pick(hi)),
            ),
            _mm_set1_ps(1.0 / UNIT),
        );
        let mut out = [0f32; 4];
        _mm_storeu_ps(out.as_mut_ptr(), v);
        Some(out)
    }
}

/// Positions `4j … 4j + 8` of `row` (`j < 19`, checked by the caller: `4j + 8 ≤ 80`).
#[cfg_attr(
    target_arch = "x86_64",
    allow(dead_code, reason = "the reference of the tests")
)]
#[inline(always)]
fn hero_block(row: &Stored, j: usize) -> &[u16; 8] {
    const LAST: usize = 4 * (HERO_STRIDE - 2);
    let start = (4 * j).min(LAST);
    let (block, _) = row[start..]
        .split_first_chunk::<8>()
        .expect("a row has 81 samples, a block ends by the 80th");
    block
}

/// `Σ_k weight[k] · blocks[k][m]` for the 8 lanes `m`, summed in order of `k` (the order of
/// [`eval_at`], so the same bits).
#[inline(always)]
fn block_sums(blocks: &[&[u16; 8]; 8], weight: &[f32; 8]) -> [f32; 8] {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::*;
        // SSE2, part of every x86-64 CPU: 8 u16 → two vectors of 4 f32 per corner.
        // SAFETY: SSE2 is in the x86-64 baseline; each `b` is 16 readable bytes (a `[u16; 8]`)
        // and `out` 32 writable ones, loaded and stored unaligned.
        unsafe {
            let zero = _mm_setzero_si128();
            let (mut lo, mut hi) = (_mm_setzero_ps(), _mm_setzero_ps());
            for (b, &w) in blocks.iter().zip(weight) {
                let v = _mm_loadu_si128(b.as_ptr().cast());
                let w = _mm_set1_ps(w);
                lo = _mm_add_ps(
                    lo,
                    _mm_mul_ps(w, _mm_cvtepi32_ps(_mm_unpacklo_epi16(v, zero))),
                );
                hi = _mm_add_ps(
                    hi,
                    _mm_mul_ps(w, _mm_cvtepi32_ps(_mm_unpackhi_epi16(v, zero))),
                );
            }
            let mut out = [0f32; 8];
            _mm_storeu_ps(out.as_mut_ptr(), lo);
            _mm_storeu_ps(out.as_mut_ptr().add(4), hi);
            out
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        let mut acc = [0f32; 8];
        for (b, &w) in blocks.iter().zip(weight) {
            for m in 0..8 {
                acc[m] += w * b[m] as f32;
            }
        }
        acc
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A row's samples in wavelength order, as reflectances.
    fn samples(row: &Stored) -> [f32; N_SAMPLES] {
        let v = row.map(|x| x as f32 * (1.0 / UNIT));
        let mut out = [0f32; N_SAMPLES];
        to_wavelength_order(&v, &mut out);
        out
    }

    /// Every sample has exactly one position below 80, sample 80 is last, and a hero block's
    /// lanes are the samples the layout promises.
    #[test]
    fn hero_order_is_a_permutation_with_contiguous_blocks() {
        let mut seen = [false; N_SAMPLES];
        for s in 0..N_SAMPLES {
            assert!(!seen[position(s)], "sample {s}");
            seen[position(s)] = true;
        }
        assert_eq!(position(80), 80);
        for j in 0..HERO_STRIDE - 1 {
            for g in 0..4 {
                assert_eq!(position(j + 20 * g), 4 * j + g);
                assert_eq!(position(j + 1 + 20 * g), 4 * j + 4 + g);
            }
        }
    }

    fn random_rows(rng: &mut rand::rngs::StdRng) -> Vec<Stored> {
        (0..8)
            .map(|_| quantize(&std::array::from_fn(|_| rng.random::<f64>())))
            .collect()
    }

    /// Eight random corner rows, their weights and a hero set (4 wavelengths 100 nm apart,
    /// wrapping within 380–780).
    fn random_hero_case(rng: &mut rand::rngs::StdRng) -> (Vec<Stored>, [f32; 8], [f32; 4]) {
        let rows = random_rows(rng);
        let w: [f32; 8] = std::array::from_fn(|_| rng.random::<f32>() / 8.0);
        let l0 = 380.0 + 400.0 * rng.random::<f32>();
        let lambda = std::array::from_fn(|k| 380.0 + (l0 - 380.0 + 100.0 * k as f32) % 400.0);
        (rows, w, lambda)
    }

    /// A row read back in wavelength order is the spectrum it was rounded from (to the step),
    /// and the 81-sample blend and the per-wavelength evaluation agree at the samples.
    #[test]
    fn rows_read_back_in_wavelength_order() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(7);
        for _ in 0..50 {
            let s: Samples = std::array::from_fn(|_| rng.random::<f64>());
            let back = samples(&quantize(&s));
            for i in 0..N_SAMPLES {
                assert!(
                    (back[i] as f64 - s[i]).abs() <= 0.5 / UNIT as f64 + 1e-7,
                    "{i}"
                );
            }
            let rows = random_rows(&mut rng);
            let corners: [u32; 8] = std::array::from_fn(|k| k as u32);
            let mut w: [f32; 8] = std::array::from_fn(|_| rng.random::<f32>());
            let total: f32 = w.iter().sum();
            w.iter_mut().for_each(|x| *x /= total);
            let mut grid = [0f32; N_SAMPLES];
            blend8(&rows, &corners, &w, &mut grid);
            let c: [&Stored; 8] = std::array::from_fn(|k| &rows[k]);
            for (i, &g) in grid.iter().enumerate() {
                let l = LAMBDA_MIN as f32 + LAMBDA_STEP as f32 * i as f32;
                assert!((eval_at(&c, &w, l) - g).abs() < 1e-5, "sample {i}");
            }
        }
    }

    /// The hero block gives the bits of the per-wavelength path for every hero set it takes,
    /// and declines the sets that straddle block 19 or do not share a block.
    #[test]
    fn hero_blocks_give_the_bits_of_single_wavelengths() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(11);
        let (mut taken, mut declined) = (0, 0);
        for n in 0..4000 {
            let (rows, w, mut lambda) = random_hero_case(&mut rng);
            let c: [&Stored; 8] = std::array::from_fn(|k| &rows[k]);
            match n % 8 {
                0 => lambda[2] += 7.0,  // not a hero set
                1 => lambda[3] = 780.0, // the end of the range (sample 79, fraction 1)
                2 => lambda[1] = f32::NAN,
                _ => {}
            }
            match eval_hero(&c, &w, lambda) {
                Some(v) => {
                    taken += 1;
                    for k in 0..4 {
                        let one = eval_at(&c, &w, lambda[k]);
                        assert!(
                            v[k].to_bits() == one.to_bits() || (v[k].is_nan() && one.is_nan()),
                            "{lambda:?}"
                        );
                    }
                }
                None => declined += 1,
            }
        }
        assert!(
            taken > 2000 && declined > 400,
            "{taken} taken, {declined} declined"
        );
    }

    /// The SSE2 hero path gives the scalar path's answer (`None` or the same bits, NaN for NaN)
    /// for hero sets, sets that are not, the ends of the range, values outside it and NaN.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn the_vector_hero_path_gives_the_scalar_bits() {
        let mut rng = rand::rngs::StdRng::seed_from_u64(23);
        let edges = [
            380.0,
            379.9,
            480.0,
            475.0,
            479.99,
            780.0,
            779.0,
            781.0,
            0.0,
            -0.0,
            1e9,
            f32::INFINITY,
            f32::NEG_INFINITY,
            f32::NAN,
        ];
        let (mut some, mut none) = (0, 0);
        for n in 0..20_000 {
            let (rows, w, mut lambda) = random_hero_case(&mut rng);
            let c: [&Stored; 8] = std::array::from_fn(|k| &rows[k]);
            if n % 3 == 0 {
                lambda[rng.random_range(0..4)] = edges[rng.random_range(0..edges.len())];
            }
            if n % 7 == 0 {
                lambda.swap(0, rng.random_range(1..4));
            }
            let (v, s) = (
                eval_hero_sse2(&c, &w, lambda),
                eval_hero_scalar(&c, &w, lambda),
            );
            match (v, s) {
                (Some(v), Some(s)) => {
                    some += 1;
                    for k in 0..4 {
                        assert!(
                            v[k].to_bits() == s[k].to_bits() || (v[k].is_nan() && s[k].is_nan()),
                            "{lambda:?}: {v:?} against {s:?}"
                        );
                    }
                }
                (None, None) => none += 1,
                _ => panic!("{lambda:?}: {v:?} against {s:?}"),
            }
        }
        assert!(
            some > 10_000 && none > 1_000,
            "{some} taken, {none} declined"
        );
    }
}
