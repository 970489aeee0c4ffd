//! rgb2spec-style queries: [`Model::fetch`] finds a colour's leaf once and returns a [`Lookup`]
//! (the 8 corner references and trilinear weights, plus the [`Hit`]); [`Lookup::eval`] and its
//! batch forms then read only the samples they need. [`Model::query`] is the one checked entry
//! point for typed inputs ([`RgbInput`]), called by the service, the CLI, the texture pipeline
//! and the bindings.

use super::config::OutsidePolicy;
use super::direct::DirectField;
use super::loaded::Model;
use super::owners::LeafOwners;
use super::owners::{NONE, UNMODELLED};
use super::row::{blend8, eval_at, eval_hero, sample_position, Stored};
use super::types::{Hit, Unmodelled};
use crate::family::bounded_mix;
use crate::lattice::{cell_of, Lattice};
use crate::tree::{position, trilinear_weights, Octree};
use glam::DVec3;
use uplift_spectral::colour::{check_rgb, srgb_decode, Encoding, RgbError, RgbForm};
use uplift_spectral::spectrum::{Samples, N_SAMPLES};

/// A colour as a caller has it: linear, sRGB-encoded (both in `[0, 1]`), or an 8-bit sRGB texel.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum RgbInput {
    /// Linear RGB of the model's gamut, each channel in `[0, 1]`.
    Linear([f64; 3]),
    /// RGB through the sRGB transfer curve, each channel in `[0, 1]`.
    Srgb([f64; 3]),
    /// An 8-bit sRGB texel; uplifts into a constraint's family when it is that constraint's
    /// rounded RGB (see [`Model::uplift_srgb8`]).
    Srgb8([u8; 3]),
}

impl RgbInput {
    /// A triple read as `form` says: fractions with their encoding, or 8-bit texels (which must
    /// be integers 0..=255).
    pub fn from_form(rgb: [f64; 3], form: RgbForm) -> Result<RgbInput, RgbError> {
        match form {
            RgbForm::Fractions(e) => Ok(RgbInput::encoded(rgb, e)),
            RgbForm::Srgb8 => {
                for (channel, &value) in ["r", "g", "b"].into_iter().zip(&rgb) {
                    if !form.admits(value) {
                        return Err(RgbError::NotByte { channel, value });
                    }
                }
                Ok(RgbInput::Srgb8(rgb.map(|v| v as u8)))
            }
        }
    }

    /// The colour as linear RGB of the model's gamut, checked.
    pub fn linear(self) -> Result<[f64; 3], RgbError> {
        Ok(match self {
            RgbInput::Linear(v) => check_rgb(v)?,
            RgbInput::Srgb(v) => Encoding::Srgb.rgb_to_linear(check_rgb(v)?),
            RgbInput::Srgb8(q) => Encoding::Srgb.rgb_to_linear(q.map(|v| v as f64 / 255.0)),
        })
    }

    /// A float triple written with `encoding`.
    pub fn encoded(rgb: [f64; 3], encoding: Encoding) -> RgbInput {
        match encoding {
            Encoding::Srgb => RgbInput::Srgb(rgb),
            Encoding::Linear => RgbInput::Linear(rgb),
        }
    }
}

/// Why [`Model::query`] refused a colour.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum QueryError {
    /// A channel is NaN, infinite or outside `[0, 1]`.
    #[error(transparent)]
    Rgb(#[from] RgbError),
    /// The colour lies outside a scene model fitted with [`OutsidePolicy::Error`].
    #[error(transparent)]
    Unmodelled(#[from] Unmodelled),
}

/// The 8 corner spectra of a leaf and their trilinear weights: everything an evaluation reads.
#[derive(Clone, Copy, Debug)]
pub struct Corners<'m> {
    spectra: &'m [Stored],
    index: [u32; 8],
    weight: [f32; 8],
}

impl<'m> Corners<'m> {
    /// Corner indices into the model's vertex cache (see [`Model::corners`]).
    pub fn index(&self) -> [u32; 8] {
        self.index
    }

    /// Trilinear weights of the corners (they sum to 1).
    pub fn weight(&self) -> [f32; 8] {
        self.weight
    }

    /// The value at `lambda_nm` (linear between the 5 nm samples, clamped to 380–780 nm).
    #[inline]
    pub fn eval(&self, lambda_nm: f32) -> f32 {
        eval_at(&self.spectra(), &self.weight, lambda_nm)
    }

    /// [`Corners::eval`] at each of `lambda_nm` into `out` (up to the shorter of the two).
    /// Each four in turn that are hero wavelengths (100 nm apart, wrapping) read one block of
    /// each corner's row ([`super::row`]); the values are the same either way.
    #[inline]
    pub fn eval_many(&self, lambda_nm: &[f32], out: &mut [f32]) {
        let c = self.spectra();
        let n = lambda_nm.len().min(out.len());
        let (lambda_nm, out) = (&lambda_nm[..n], &mut out[..n]);
        let mut fours = out.chunks_exact_mut(4);
        for (o, l) in (&mut fours).zip(lambda_nm.chunks_exact(4)) {
            let l: [f32; 4] = std::array::from_fn(|k| l[k]);
            match eval_hero(&c, &self.weight, l) {
                Some(v) => o.copy_from_slice(&v),
                None => {
                    for (o, &l) in o.iter_mut().zip(&l) {
                        *o = eval_at(&c, &self.weight, l);
                    }
                }
            }
        }
        let done = n - n % 4;
        for (o, &l) in fours.into_remainder().iter_mut().zip(&lambda_nm[done..]) {
            *o = eval_at(&c, &self.weight, l);
        }
    }

    /// Asks the CPU to start loading the corner rows (a hint: no effect on results), for a
    /// caller that has other memory to wait for before it reads them.
    #[inline]
    pub(super) fn prefetch(&self) {
        #[cfg(target_arch = "x86_64")]
        for row in self.spectra() {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            let start = row.as_ptr().cast::<i8>();
            for offset in [0, 64, 128, std::mem::size_of::<Stored>() - 1] {
                // SAFETY: prefetching never faults, and every address lies inside the row.
                unsafe { _mm_prefetch::<_MM_HINT_T0>(start.add(offset)) };
            }
        }
    }

    /// The 8 corner spectra.
    #[inline(always)]
    fn spectra(&self) -> [&'m Stored; 8] {
        // In bounds: `Model::corners` and `Model::fetch` only build valid indices.
        std::array::from_fn(|k| &self.spectra[self.index[k] as usize])
    }

    /// The 81 samples on the standard grid (the same arithmetic as [`Model::uplift`]).
    #[inline]
    pub fn eval_grid(&self, out: &mut [f32; N_SAMPLES]) {
        blend8(self.spectra, &self.index, &self.weight, out);
    }
}

/// Linear interpolation of a standard-grid spectrum at `lambda_nm` (clamped to 380–780 nm).
#[inline]
pub fn eval_samples(spectrum: &[f32; N_SAMPLES], lambda_nm: f32) -> f32 {
    let (i, f) = sample_position(lambda_nm);
    (1.0 - f) * spectrum[i] + f * spectrum[i + 1]
}

/// `srgb_decode(v / 255)` for every 8-bit value, computed once (the same numbers, without a
/// `powf` per channel per texel).
fn srgb8_table() -> &'static [f64; 256] {
    static TABLE: std::sync::OnceLock<[f64; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| std::array::from_fn(|v| srgb_decode(v as f64 / 255.0)))
}

/// One bit per grid cell of `tree`: set where the cell is a single leaf, modelled and owned by no
/// constraint (its lookup needs only the cell: [`Model::fetch`]'s fast path).
pub(super) fn plain_cells(tree: &Octree, owners: &LeafOwners) -> Vec<u64> {
    let n = 1usize << (3 * tree.grid_depth());
    let mut bits = vec![0u64; n.div_ceil(64)];
    for cell in 0..n {
        if tree
            .grid_leaf(cell)
            .is_some_and(|l| owners.of(l, tree.grid_cell_origin(cell)) == NONE)
        {
            bits[cell / 64] |= 1 << (cell % 64);
        }
    }
    bits
}

/// Where a [`Lookup`] reads its values from.
#[derive(Clone, Debug)]
// The spectrum is held in place on purpose: a lookup lives on its caller's stack, and a fetch
// (once per shading point in a renderer) should not allocate.
#[allow(clippy::large_enum_variant)]
pub enum Source<'m> {
    /// A modelled colour: its leaf's corner spectra in the model's cache.
    Corners(Corners<'m>),
    /// A spectrum computed for this colour: a direct field's value, a texel snapped into a
    /// constraint's family, or the [`OutsidePolicy`] answer of a scene model (a fitted sigmoid,
    /// or zeros). Held in place (324 bytes), so a fetch allocates nothing.
    Spectrum([f32; N_SAMPLES]),
}

/// A fetched colour: where its spectrum comes from and which constraint it hit.
#[derive(Clone, Debug)]
pub struct Lookup<'m> {
    /// The spectrum's source.
    pub source: Source<'m>,
    /// Which constraint's leaf, and whether the colour is modelled.
    pub hit: Hit,
}

impl Lookup<'_> {
    /// The reflectance at `lambda_nm`: interpolated between the two neighbouring 5 nm samples
    /// (clamped to 380–780 nm, NaN gives NaN).
    #[inline]
    pub fn eval(&self, lambda_nm: f32) -> f32 {
        match &self.source {
            Source::Corners(c) => c.eval(lambda_nm),
            Source::Spectrum(s) => eval_samples(s, lambda_nm),
        }
    }

    /// [`Lookup::eval`] at each of `lambda_nm` into `out` (pairs up to the shorter of the two).
    #[inline]
    pub fn eval_many(&self, lambda_nm: &[f32], out: &mut [f32]) {
        match &self.source {
            Source::Corners(c) => c.eval_many(lambda_nm, out),
            Source::Spectrum(s) => {
                for (o, &l) in out.iter_mut().zip(lambda_nm) {
                    *o = eval_samples(s, l);
                }
            }
        }
    }

    /// The 81 samples on the standard grid, 380–780 nm at 5 nm.
    #[inline]
    pub fn eval_grid(&self, out: &mut [f32; N_SAMPLES]) {
        match &self.source {
            Source::Corners(c) => c.eval_grid(out),
            Source::Spectrum(s) => *out = *s,
        }
    }
}

impl Model {
    /// Linear RGB → its [`Lookup`] (channels clamped into the cube; NaN counts as 0). Outside a
    /// scene model's region the answer follows its [`OutsidePolicy`] (zeros under `Error`, with
    /// `hit.modelled` false); [`Model::query`] turns that into an error.
    #[inline]
    pub fn fetch(&self, rgb: [f64; 3]) -> Lookup<'_> {
        if let Some(field) = &self.direct {
            return self.fetch_direct(field, rgb);
        }
        let cell = cell_of(rgb);
        let g = self.tree.grid_cell(cell);
        if (self.plain_cells[g / 64] >> (g % 64)) & 1 != 0 {
            // A grid-level leaf, modelled and no constraint's: no tree or leaf table to read.
            return Lookup {
                source: Source::Corners(self.grid_corners(rgb, cell)),
                hit: Hit {
                    constraint: None,
                    modelled: true,
                },
            };
        }
        let loc = self.tree.locate_in(rgb, cell);
        let k = self.owners.of(loc.leaf, cell);
        if k == UNMODELLED {
            return self.outside(rgb);
        }
        Lookup {
            source: Source::Corners(Corners {
                spectra: &self.spectra,
                index: loc.corners,
                weight: trilinear_weights(loc.t),
            }),
            hit: Hit {
                constraint: (k != NONE).then_some(k),
                modelled: true,
            },
        }
    }

    /// The corners of the grid cell holding lattice point `cell` of `rgb`.
    #[inline]
    fn grid_corners(&self, rgb: [f64; 3], cell: Lattice) -> Corners<'_> {
        Corners {
            spectra: &self.spectra,
            index: self.tree.grid_corners(cell),
            weight: trilinear_weights(position(rgb, cell, self.tree.grid_depth())),
        }
    }

    /// [`Model::fetch`] of a direct field: the base's corners where no constraint reaches,
    /// else the field's value at `rgb` (an owned spectrum).
    fn fetch_direct(&self, field: &DirectField, rgb: [f64; 3]) -> Lookup<'_> {
        let cell = cell_of(rgb);
        let base = self.grid_corners(rgb, cell);
        let modelled = Hit {
            constraint: None,
            modelled: true,
        };
        if field.is_base_at(rgb) {
            return Lookup {
                source: Source::Corners(base),
                hit: modelled,
            };
        }
        let mut value = [0f32; N_SAMPLES];
        let constraint = field.eval(rgb, |b| base.eval_grid(b), &mut value);
        Lookup {
            source: Source::Spectrum(value),
            hit: Hit {
                constraint,
                ..modelled
            },
        }
    }

    /// [`Model::uplift`] of a direct field: the value straight into `out`, not through a [`Lookup`].
    #[inline]
    pub(super) fn uplift_direct(
        &self,
        field: &DirectField,
        rgb: [f64; 3],
        out: &mut [f32; N_SAMPLES],
    ) -> Hit {
        let base = self.grid_corners(rgb, cell_of(rgb));
        // Its rows are read last, if at all: start loading them while the index is read.
        base.prefetch();
        Hit {
            constraint: field.eval(rgb, |b| base.eval_grid(b), out),
            modelled: true,
        }
    }

    /// An 8-bit sRGB texel → its [`Lookup`]; a texel that is a constraint's rounded RGB uplifts
    /// into that constraint's metameric family (an owned spectrum).
    pub fn fetch_srgb8(&self, q: [u8; 3]) -> Lookup<'_> {
        let table = srgb8_table();
        let x = q.map(|v| table[v as usize]);
        let lookup = self.fetch(x);
        let Some(&k) = self.snap.get(&q).filter(|_| lookup.hit.modelled) else {
            return lookup;
        };
        let mut grid = [0f32; N_SAMPLES];
        lookup.eval_grid(&mut grid);
        let here: Samples = std::array::from_fn(|i| grid[i] as f64);
        let x = DVec3::from_array(x);
        let member = match &self.direct {
            Some(field) => field.member_at(k, x),
            None => self.families[k as usize].at(x),
        };
        let (mixed, _) = bounded_mix(&here, &member);
        Lookup {
            source: Source::Spectrum(mixed.map(|v| v as f32)),
            hit: Hit {
                constraint: Some(k),
                modelled: true,
            },
        }
    }

    /// The checked entry point: rejects NaN, infinite and out-of-range channels, and colours
    /// outside a scene model fitted with [`OutsidePolicy::Error`].
    pub fn query(&self, input: RgbInput) -> Result<Lookup<'_>, QueryError> {
        let lookup = match input {
            RgbInput::Linear(rgb) => self.fetch(check_rgb(rgb)?),
            RgbInput::Srgb(rgb) => self.fetch(Encoding::Srgb.rgb_to_linear(check_rgb(rgb)?)),
            RgbInput::Srgb8(q) => self.fetch_srgb8(q),
        };
        if !lookup.hit.modelled && self.data.outside == OutsidePolicy::Error {
            let rgb = match input {
                RgbInput::Linear(v) | RgbInput::Srgb(v) => v,
                RgbInput::Srgb8(q) => q.map(f64::from),
            };
            return Err(Unmodelled(rgb).into());
        }
        Ok(lookup)
    }

    /// Corners from their parts (as a C caller keeps them): `None` when an index lies outside
    /// the vertex cache.
    pub fn corners(&self, index: [u32; 8], weight: [f32; 8]) -> Option<Corners<'_>> {
        let n = self.spectra.len();
        index.iter().all(|&i| (i as usize) < n).then_some(Corners {
            spectra: &self.spectra,
            index,
            weight,
        })
    }

    /// The answer outside a scene model's region, by its [`OutsidePolicy`].
    #[cold]
    fn outside(&self, rgb: [f64; 3]) -> Lookup<'_> {
        let mut out = [0f32; N_SAMPLES];
        if self.data.outside == OutsidePolicy::Sigmoid {
            let (sig, _) =
                uplift_sigmoid::fit_sigmoid(&self.space, DVec3::from_array(rgb), [0.0; 3]);
            for (o, v) in out.iter_mut().zip(sig.eval_grid()) {
                *o = v as f32;
            }
        }
        Lookup {
            source: Source::Spectrum(out),
            hit: Hit {
                constraint: None,
                modelled: false,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::FitConfig;
    use crate::samples::random_rgb;

    /// The fast path of [`Model::fetch`] (grid-level leaves) answers exactly as the tree does.
    #[test]
    fn fetch_matches_the_located_leaf() {
        let config = FitConfig {
            base_depth: 3,
            ..FitConfig::default()
        };
        let m = Model::fit(&config, &[], &|_, _, _| {}).unwrap();
        let mut fast = 0;
        for rgb in random_rgb(3000, 5).into_iter().chain([
            [0.0; 3],
            [1.0; 3],
            [0.5, 1.0, 0.0],
            [f64::NAN, 0.2, 2.0],
        ]) {
            let loc = m.tree.locate(rgb);
            let g = m.tree.grid_cell(cell_of(rgb));
            fast += ((m.plain_cells[g / 64] >> (g % 64)) & 1) as usize;
            let Source::Corners(c) = m.fetch(rgb).source else {
                panic!("full model");
            };
            assert_eq!(c.index(), loc.corners);
            assert_eq!(c.index(), m.tree.leaves()[loc.leaf as usize].corners);
            let w = trilinear_weights(loc.t);
            assert_eq!(c.weight().map(f32::to_bits), w.map(f32::to_bits));
        }
        assert!(fast > 2900, "{fast} fast lookups");
    }

    /// `eval_many` gives each wavelength's `eval`, bit for bit, whether it reads hero blocks
    /// (four at a time) or single wavelengths (the rest, and sets that share no block).
    #[test]
    fn eval_many_is_eval_at_each_wavelength() {
        let config = FitConfig {
            base_depth: 3,
            ..FitConfig::default()
        };
        let m = Model::fit(&config, &[], &|_, _, _| {}).unwrap();
        let hero = crate::samples::hero_wavelengths(500, 3);
        for (n, (rgb, h)) in random_rgb(500, 9).into_iter().zip(hero).enumerate() {
            let l = m.fetch(rgb);
            // Hero sets, then a set sharing no block, then a tail of three.
            let lambda: Vec<f32> = h
                .iter()
                .chain(&[400.0, 433.0, 512.5, 780.0, 380.0, 777.7, 555.0])
                .copied()
                .collect();
            let mut out = vec![0f32; lambda.len() + n % 2];
            l.eval_many(&lambda, &mut out);
            for (k, (&x, &o)) in lambda.iter().zip(&out).enumerate() {
                assert_eq!(
                    o.to_bits(),
                    l.eval(x).to_bits(),
                    "rgb {rgb:?}, λ {x} (#{k})"
                );
            }
        }
    }
}
