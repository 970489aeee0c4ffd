//! Mip levels of the tiled spectral EXR ([`ExrSpec::tiled`]): levels 1, 2, … built strip by strip as the
//! full-resolution rows arrive, each level a 2 × 2 box average of the one above (OpenEXR's
//! round-down sizes: level `l` is `max(1, ⌊w / 2^l⌋) × max(1, ⌊h / 2^l⌋)`, an odd last row or
//! column is dropped; once a side is 1 it is averaged along the other only).
//!
//! Averages are of the full-resolution values as `f32` (the spectra, linear RGB and alpha), so a
//! level's spectrum is the mean of the texels it covers; they are rounded to the output sample
//! type once, when written. Only a strip's rows and less than one tile row per level are held.

use crate::bands::Bands;
use crate::spec::{ExrSpec, Source, Strip, TILE};
use exr::prelude::f16;
use rayon::prelude::*;

/// The channel values (in header order, `f32`) of every pixel of a full-resolution strip,
/// pixel-major; the bands from `bands`.
pub(crate) fn strip_values(
    spec: &ExrSpec,
    layout: &[Source],
    strip: Strip,
    bands: Bands,
) -> Vec<f32> {
    let (w, nch, rows) = (spec.width, layout.len(), strip.rows);
    let n_bands = spec.wavelengths.len();
    let mut out = vec![0f32; rows * w * nch];
    out.par_chunks_mut(w * nch)
        .enumerate()
        .for_each(|(y, row)| {
            for (x, px) in row.chunks_exact_mut(nch).enumerate() {
                let p = y * w + x;
                let ci = strip.index[p] as usize;
                for (v, src) in px.iter_mut().zip(layout) {
                    *v = match *src {
                        Source::Rgb(k) => spec.rgb[ci][k],
                        Source::Alpha => strip.alpha.map(|a| a[p]).unwrap_or(1.0),
                        Source::Band(k) => bands.value(p, k, n_bands),
                    };
                }
            }
        });
    out
}

/// One level below the full resolution, as it is being built.
struct Level {
    width: usize,
    height: usize,
    /// Rows of this level completed so far.
    done: usize,
    /// Completed rows not yet written as tiles (less than a tile row).
    buf: Vec<f32>,
    /// An input row waiting for its pair.
    carry: Option<Vec<f32>>,
}

/// Levels 1, 2, … of an image, fed full-resolution strips top to bottom.
pub(crate) struct Chain {
    width: usize,
    height: usize,
    nch: usize,
    levels: Vec<Level>,
}

/// A tile row of one level, ready to be cut into tiles: `rows × width × channels` values.
pub(crate) struct TileRow<'a> {
    pub level: usize,
    pub y0: usize,
    pub rows: usize,
    pub width: usize,
    pub values: &'a [f32],
}

impl Chain {
    /// The levels below a `width × height` image of `nch` channels.
    pub(crate) fn new(width: usize, height: usize, nch: usize) -> Chain {
        let count = usize::BITS as usize - width.max(height).max(1).leading_zeros() as usize;
        let levels = (1..count)
            .map(|l| Level {
                width: (width >> l).max(1),
                height: (height >> l).max(1),
                done: 0,
                buf: vec![],
                carry: None,
            })
            .collect();
        Chain {
            width,
            height,
            nch,
            levels,
        }
    }

    /// Number of levels including the full resolution.
    #[cfg(test)]
    pub(crate) fn level_count(&self) -> usize {
        self.levels.len() + 1
    }

    /// Feeds the next full-resolution rows (`values` as [`strip_values`] gives them); `emit` gets
    /// every tile row that is complete.
    pub(crate) fn push<E>(
        &mut self,
        values: Vec<f32>,
        emit: &mut dyn FnMut(TileRow) -> Result<(), E>,
    ) -> Result<(), E> {
        let nch = self.nch;
        let (mut input, mut in_w, mut in_h) = (values, self.width, self.height);
        for (i, level) in self.levels.iter_mut().enumerate() {
            let (fx, fy) = (1 + (in_w >= 2) as usize, 1 + (in_h >= 2) as usize);
            let (w, h) = (level.width, level.height);
            let mut out: Vec<f32> = vec![];
            for row in input.chunks_exact(in_w * nch) {
                if fy == 1 {
                    out.extend(average(row, in_w, w, nch, fx, 1));
                    continue;
                }
                match level.carry.take() {
                    None => level.carry = Some(row.to_vec()),
                    Some(mut both) => {
                        both.extend_from_slice(row);
                        out.extend(average(&both, in_w, w, nch, fx, 2));
                    }
                }
            }
            // An odd last row never finds its pair: round-down sizes drop it.
            let new_rows = (out.len() / (w * nch)).min(h - level.done);
            out.truncate(new_rows * w * nch);
            level.buf.extend_from_slice(&out);
            level.done += new_rows;
            // Whole tile rows, and the last (shorter) one when the level is complete.
            let row_len = w * nch;
            let mut first = level.done - level.buf.len() / row_len;
            let mut from = 0;
            loop {
                let left = (level.buf.len() - from) / row_len;
                let rows = if left >= TILE {
                    TILE
                } else if level.done == h && left > 0 {
                    left
                } else {
                    break;
                };
                emit(TileRow {
                    level: i + 1,
                    y0: first,
                    rows,
                    width: w,
                    values: &level.buf[from..from + rows * row_len],
                })?;
                from += rows * row_len;
                first += rows;
            }
            level.buf.drain(..from);
            input = out;
            in_w = w;
            in_h = h;
        }
        Ok(())
    }
}

/// Averages `fy` input rows (`rows`, each `in_w` pixels) into one output row of `out_w` pixels,
/// `fx` input pixels across each.
fn average(rows: &[f32], in_w: usize, out_w: usize, nch: usize, fx: usize, fy: usize) -> Vec<f32> {
    let mut out = vec![0f32; out_w * nch];
    let k = 1.0 / (fx * fy) as f32;
    for (x, o) in out.chunks_exact_mut(nch).enumerate() {
        for dy in 0..fy {
            for dx in 0..fx {
                let at = (dy * in_w + fx * x + dx) * nch;
                for (v, &s) in o.iter_mut().zip(&rows[at..at + nch]) {
                    *v += s;
                }
            }
        }
        for v in o.iter_mut() {
            *v *= k;
        }
    }
    out
}

/// The uncompressed bytes of the tile at `x0` of a tile row (`tile_w × row.rows` pixels): per
/// line, per channel, the line's samples, native-endian.
pub(crate) fn tile_bytes(
    row: &TileRow,
    x0: usize,
    tile_w: usize,
    nch: usize,
    bps: usize,
) -> Vec<u8> {
    let mut data = vec![0u8; row.rows * tile_w * nch * bps];
    let mut at = 0;
    for ly in 0..row.rows {
        for c in 0..nch {
            for x in 0..tile_w {
                let v = row.values[(ly * row.width + x0 + x) * nch + c];
                if bps == 2 {
                    data[at..at + 2].copy_from_slice(&f16::from_f32(v).to_bits().to_ne_bytes());
                } else {
                    data[at..at + 4].copy_from_slice(&v.to_ne_bytes());
                }
                at += bps;
            }
        }
    }
    data
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn levels_are_box_averages_with_round_down_sizes() {
        // 5 × 3 image, one channel: value = x + 10·y.
        let (w, h) = (5usize, 3usize);
        let mut chain = Chain::new(w, h, 1);
        assert_eq!(chain.level_count(), 3); // 5×3, 2×1, 1×1
        let mut got: Vec<(usize, usize, Vec<f32>)> = vec![];
        for y in 0..h {
            let row: Vec<f32> = (0..w).map(|x| (x + 10 * y) as f32).collect();
            chain
                .push::<()>(row, &mut |t| {
                    got.push((t.level, t.y0, t.values.to_vec()));
                    Ok(())
                })
                .unwrap();
        }
        // Level 1 (2×1): rows 0–1, columns 0–1 and 2–3 (column 4 and row 2 dropped).
        assert_eq!(got[0], (1, 0, vec![5.5, 7.5]));
        // Level 2 (1×1): the two level-1 pixels.
        assert_eq!(got[1], (2, 0, vec![6.5]));
        assert_eq!(got.len(), 2);
    }
}
