//! Where a strip's spectral bands come from ([`Bands`]): the image's table of spectra when the
//! caller kept one, or else a table of the strip's own ([`StripSpectra`]), each distinct colour
//! of the strip computed once, in colour order, rather than once per texel.
//!
//! A strip's table holds exactly the values the texels would have had if their spectra were
//! computed one by one: `uplift`'s standard-grid spectrum resampled to the output grid, as f32,
//! or as f16 (rounded once, as a texel's would be) when the file is half and has no mip levels.
//! Mip levels average the unrounded f32 values, so a tiled file's strip table stays f32.
//! Colour order is ascending colour index, which for the callers' sorted palettes is the order
//! of the RGB values: neighbouring colours read neighbouring parts of the model.

use crate::spec::{ExrSpec, SpectraData};
use half::f16;
use half::slice::{HalfBitsSliceExt, HalfFloatSliceExt};
use rayon::prelude::*;
use uplift_spectral::spectrum::N_SAMPLES;

/// Colours of a strip's table computed per parallel work item.
const CHUNK: usize = 2048;

/// Rows of `bands` samples per colour.
#[derive(Clone, Copy)]
pub(crate) enum Rows<'a> {
    /// Half floats, as bits.
    F16(&'a [u16]),
    F32(&'a [f32]),
}

/// The bands of a strip's pixels: per pixel its row of `rows`.
#[derive(Clone, Copy)]
pub(crate) struct Bands<'a> {
    /// Per pixel of the strip, its row.
    pub index: &'a [u32],
    pub rows: Rows<'a>,
}

impl<'a> Bands<'a> {
    /// The bands of pixels `from..to` of the strip.
    pub(crate) fn part(&self, from: usize, to: usize) -> Bands<'a> {
        Bands {
            index: &self.index[from..to],
            rows: self.rows,
        }
    }

    /// Band `k` of pixel `p` as f32.
    #[inline]
    pub(crate) fn value(&self, p: usize, k: usize, bands: usize) -> f32 {
        let at = self.index[p] as usize * bands + k;
        match self.rows {
            Rows::F16(t) => f16::from_bits(t[at]).to_f32(),
            Rows::F32(t) => t[at],
        }
    }
}

/// A strip's bands: rows of the image's table, or of a table of the strip's own.
pub(crate) enum StripBands<'a> {
    Image(Bands<'a>),
    Own(StripSpectra),
}

impl StripBands<'_> {
    /// The bands of the strip's pixels.
    pub(crate) fn bands(&self) -> Bands<'_> {
        match self {
            StripBands::Image(b) => *b,
            StripBands::Own(t) => t.bands(),
        }
    }
}

/// One strip's own table of spectra: per pixel its row, and a row per distinct colour.
pub(crate) struct StripSpectra {
    index: Vec<u32>,
    rows: Owned,
}

/// The rows of a strip's table.
enum Owned {
    F16(Vec<u16>),
    F32(Vec<f32>),
}

impl StripSpectra {
    /// The bands of the strip from this table.
    pub(crate) fn bands(&self) -> Bands<'_> {
        let rows = match &self.rows {
            Owned::F16(t) => Rows::F16(t),
            Owned::F32(t) => Rows::F32(t),
        };
        Bands {
            index: &self.index,
            rows,
        }
    }
}

/// What building strip tables reuses from strip to strip: a mark per colour of the image, each
/// marked colour's row, and the last strip's table (its memory, so that every strip does not
/// fault in fresh pages).
#[derive(Default)]
pub(crate) struct StripTables {
    /// One bit per colour: present in the strip.
    seen: Vec<u64>,
    /// Per colour present in the strip, its row in the strip's table.
    slot: Vec<u32>,
    /// The strip's distinct colours, ascending.
    colours: Vec<u32>,
    /// A table done with, to be filled again.
    spare: Option<StripSpectra>,
}

impl StripTables {
    /// The bands of the strip whose pixels have colours `index`: from the image's table when
    /// `spec` holds one, else from a table built for the strip ([`StripTables::build`]).
    pub(crate) fn strip<'a>(&mut self, spec: &'a ExrSpec, index: &'a [u32]) -> StripBands<'a> {
        let rows = match &spec.spectra.data {
            SpectraData::F16(t) => Rows::F16(t),
            SpectraData::F32(t) => Rows::F32(t),
            SpectraData::OnTheFly => return StripBands::Own(self.build(spec, index)),
        };
        StripBands::Image(Bands { index, rows })
    }

    /// Takes back a strip's bands once its blocks are made, to reuse their memory.
    pub(crate) fn recycle(&mut self, bands: StripBands) {
        if let StripBands::Own(t) = bands {
            self.spare = Some(t);
        }
    }

    /// The table of the strip whose pixels have colours `index` (each below the image's colour
    /// count, `spec.rgb.len()`): its distinct colours in ascending order, computed in parallel.
    fn build(&mut self, spec: &ExrSpec, index: &[u32]) -> StripSpectra {
        let n = spec.rgb.len();
        if self.slot.len() != n {
            self.slot = vec![0; n];
            self.seen = vec![0; n.div_ceil(64)];
        }
        for &c in index {
            self.seen[c as usize / 64] |= 1 << (c % 64);
        }
        // The marked colours in ascending order, each given the next row; the marks cleared.
        let colours = &mut self.colours;
        colours.clear();
        for (w, word) in self.seen.iter_mut().enumerate() {
            let mut bits = std::mem::take(word);
            while bits != 0 {
                let c = w * 64 + bits.trailing_zeros() as usize;
                self.slot[c] = colours.len() as u32;
                colours.push(c as u32);
                bits &= bits - 1;
            }
        }
        let (mut local, spare_rows) = match self.spare.take() {
            Some(t) => (t.index, Some(t.rows)),
            None => (Vec::new(), None),
        };
        local.clear();
        local.extend(index.iter().map(|&c| self.slot[c as usize]));
        let bands = spec.wavelengths.len();
        let len = colours.len() * bands;
        // Colour `c`'s bands into `row` (f32) as a texel's would be computed.
        let compute = |c: u32, row: &mut [f32]| {
            let mut spectrum = [0f32; N_SAMPLES];
            (spec.uplift)(c, &mut spectrum);
            spec.spectra.resampler.resample(&spectrum, row);
        };
        let rows = if spec.half && !spec.tiled {
            let mut t = match spare_rows {
                Some(Owned::F16(t)) => t,
                _ => Vec::new(),
            };
            t.resize(len, 0);
            t.par_chunks_mut(CHUNK * bands)
                .zip(colours.par_chunks(CHUNK))
                .for_each(|(rows, cs)| {
                    let mut row32 = vec![0f32; bands];
                    for (row, &c) in rows.chunks_exact_mut(bands).zip(cs) {
                        compute(c, &mut row32);
                        row.reinterpret_cast_mut::<f16>()
                            .convert_from_f32_slice(&row32);
                    }
                });
            Owned::F16(t)
        } else {
            let mut t = match spare_rows {
                Some(Owned::F32(t)) => t,
                _ => Vec::new(),
            };
            t.resize(len, 0.0);
            t.par_chunks_mut(CHUNK * bands)
                .zip(colours.par_chunks(CHUNK))
                .for_each(|(rows, cs)| {
                    for (row, &c) in rows.chunks_exact_mut(bands).zip(cs) {
                        compute(c, row);
                    }
                });
            Owned::F32(t)
        };
        StripSpectra { index: local, rows }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compression::ExrCompression;
    use crate::spec::SpectraTable;
    use uplift_spectral::spectrum::{Resampler, WavelengthGrid};

    /// Colour `c`'s spectrum: `c + k / 100` at sample `k`.
    fn spectrum(c: u32, out: &mut [f32; N_SAMPLES]) {
        for (k, v) in out.iter_mut().enumerate() {
            *v = c as f32 + k as f32 / 100.0;
        }
    }

    #[test]
    fn a_strip_table_holds_each_colour_once_in_order_and_is_reused() {
        let grid = WavelengthGrid::new(400.0, 700.0, 10.0).expect("a grid");
        let spectra = SpectraTable {
            resampler: Resampler::new(&grid),
            data: SpectraData::OnTheFly,
        };
        let wavelengths = grid.wavelengths();
        let rgb = vec![[0f32; 3]; 9];
        let spec = ExrSpec {
            width: 4,
            height: 2,
            rgb: &rgb,
            alpha: false,
            spectra: &spectra,
            wavelengths: &wavelengths,
            half: false,
            compression: ExrCompression::Zip,
            tiled: false,
            emissive: false,
            chromaticities: [[0.0; 2]; 4],
            uplift: &spectrum,
        };
        let bands = wavelengths.len();
        let mut tables = StripTables::default();
        for index in [[7u32, 2, 7, 0, 2, 8, 8, 7], [1, 1, 1, 1, 5, 5, 3, 3]] {
            let strip = tables.strip(&spec, &index);
            let b = strip.bands();
            let mut distinct = index.to_vec();
            distinct.sort_unstable();
            distinct.dedup();
            // Rows in ascending colour order: the row of colour c is its rank.
            for (p, &c) in index.iter().enumerate() {
                let rank = distinct.iter().position(|&d| d == c).expect("present");
                assert_eq!(b.index[p] as usize, rank);
                let mut want = vec![0f32; bands];
                let mut s = [0f32; N_SAMPLES];
                spectrum(c, &mut s);
                spec.spectra.resampler.resample(&s, &mut want);
                let got: Vec<f32> = (0..bands).map(|k| b.value(p, k, bands)).collect();
                assert_eq!(got, want, "pixel {p}");
            }
            match &strip {
                StripBands::Own(t) => match &t.rows {
                    Owned::F32(r) => assert_eq!(r.len(), distinct.len() * bands),
                    Owned::F16(_) => panic!("float file, f32 table"),
                },
                StripBands::Image(_) => panic!("no image table"),
            }
            tables.recycle(strip);
        }
    }
}
