//! The writer: the spectral EXR streamed strip by strip, block by block, in file order.
//!
//! Each strip's blocks are generated and compressed on every core (rayon) while the previous
//! strip's compressed blocks are written, so the image is never whole in memory (4096² texels
//! × 81 half-float bands alone are 2.7 GB). Tiled files interleave each full-resolution tile
//! row with the lower-level tiles it completes; that order does not depend on the strip height,
//! so neither do the bytes.

use crate::bands::{Bands, StripTables};
use crate::blocks;
use crate::error::{from_exr, ExrError};
use crate::mip;
use crate::spec::{ExrSpec, Source, Strip, TILE};
use exr::block::chunk::Chunk;
use exr::block::writer::ChunksWriter;
use exr::block::BlockIndex;
use exr::meta::header::Header;
use rayon::prelude::*;
use std::collections::HashMap;
use std::io::{Seek, Write};
use std::path::Path;

/// Something that holds one strip for the writer to borrow (the caller's own storage, which
/// it may share with other writers).
pub trait StripSource {
    /// The strip's rows.
    fn strip(&self) -> Strip<'_>;
}

impl StripSource for Strip<'_> {
    fn strip(&self) -> Strip<'_> {
        *self
    }
}

/// Writes the spectral EXR of `spec` to `out` from `strips`, top to bottom, whose row counts are
/// multiples of [`ExrSpec::block_lines`] (but the last); a strip that does not follow on, or
/// whose index (or alpha) is not one per pixel, is an [`ExrError::Encode`]. Colour indices must
/// be below the tables' colour count.
///
/// `path` names the file in errors; `progress` gets the fraction of rows written after each
/// strip; `stop` is polled before each strip and, when it says so, the write ends with
/// [`ExrError::Cancelled`], as it does when the strips end before the image.
pub fn write_spectral_exr<W, S>(
    out: W,
    path: &Path,
    spec: &ExrSpec,
    strips: impl IntoIterator<Item = S>,
    progress: &(dyn Fn(f64) + Sync),
    stop: &(dyn Fn() -> bool + Sync),
) -> Result<(), ExrError>
where
    W: Write + Seek + Send,
    S: StripSource,
{
    let (header, layout) = spec.header(path)?;
    let mut headers = exr::prelude::SmallVec::new();
    headers.push(header);
    let mut ended_early = false;
    exr::block::write(out, headers, true, |meta, writer| {
        let all: Vec<(usize, BlockIndex)> =
            exr::block::enumerate_ordered_header_block_indices(&meta.headers).collect();
        // Full-resolution blocks in order; the tiles of lower levels by (level, row).
        let blocks: Vec<(usize, BlockIndex)> =
            all.iter().filter(|b| b.1.level.x() == 0).copied().collect();
        let mut tile_rows: HashMap<(usize, usize), Vec<(usize, BlockIndex)>> = HashMap::new();
        for &(i, b) in all.iter().filter(|b| b.1.level.x() > 0) {
            tile_rows
                .entry((b.level.x(), b.pixel_position.y()))
                .or_default()
                .push((i, b));
        }
        let mut chain = spec
            .tiled
            .then(|| mip::Chain::new(spec.width, spec.height, layout.len()));
        let mut next = 0usize;
        let mut done_y = 0usize;
        let mut pending: Vec<(usize, Chunk)> = vec![];
        let mut tables = StripTables::default();
        for source in strips {
            if stop() {
                return Err(exr::error::Error::Aborted);
            }
            let strip = source.strip();
            let end_y = strip.y0 + strip.rows;
            check_strip(spec, strip, done_y)?;
            done_y = end_y;
            let count = blocks[next..]
                .iter()
                .take_while(|(_, b)| b.pixel_position.y() < end_y)
                .count();
            let group = &blocks[next..next + count];
            // Write the previous strip's blocks while this one's spectra are found and its
            // blocks compressed.
            let (written, (strip_bands, compressed)) = rayon::join(
                || write_chunks(writer, std::mem::take(&mut pending)),
                || {
                    let strip_bands = tables.strip(spec, strip.index);
                    let bands = strip_bands.bands();
                    let compressed = group
                        .par_iter()
                        .map(|&(i, index)| {
                            let (data, h) = ((strip, bands), &meta.headers);
                            blocks::compress_block(spec, &layout, data, index, h).map(|c| (i, c))
                        })
                        .collect::<exr::error::Result<Vec<_>>>();
                    (strip_bands, compressed)
                },
            );
            written?;
            let full_res = compressed?;
            next += count;
            pending = match chain.as_mut() {
                None => full_res,
                Some(chain) => {
                    let mip = MipTiles {
                        spec,
                        layout: &layout,
                        tile_rows: &tile_rows,
                        headers: &meta.headers,
                    };
                    mip.interleave(chain, (strip, strip_bands.bands()), group, full_res)?
                }
            };
            tables.recycle(strip_bands);
            progress(end_y as f64 / spec.height.max(1) as f64);
        }
        write_chunks(writer, pending)?;
        if next < blocks.len() {
            ended_early = true;
            return Err(exr::error::Error::Aborted);
        }
        Ok(())
    })
    .map_err(|e| {
        if ended_early || stop() {
            ExrError::Cancelled
        } else {
            from_exr(path, e)
        }
    })
}

/// What the mip levels of a tiled EXR are made from.
struct MipTiles<'a> {
    spec: &'a ExrSpec<'a>,
    layout: &'a [Source],
    /// The tiles of each lower level's tile row, by (level, first row).
    tile_rows: &'a HashMap<(usize, usize), Vec<(usize, BlockIndex)>>,
    headers: &'a [Header],
}

impl MipTiles<'_> {
    /// Feeds a strip to the chain of levels a tile row at a time (bounded memory) and returns
    /// the chunks to write: each full-resolution tile row followed by the lower-level tiles it
    /// completed. That order does not depend on the strip height, so neither does the file.
    fn interleave(
        &self,
        chain: &mut mip::Chain,
        (strip, bands): (Strip, Bands),
        group: &[(usize, BlockIndex)],
        full_res: Vec<(usize, Chunk)>,
    ) -> exr::error::Result<Vec<(usize, Chunk)>> {
        let w = self.spec.width;
        let (nch, bps) = (self.layout.len(), self.spec.bytes_per_sample());
        let mut out = Vec::with_capacity(full_res.len());
        let mut full = group.iter().zip(full_res).peekable();
        for r0 in (0..strip.rows).step_by(TILE) {
            let r1 = (r0 + TILE).min(strip.rows);
            while let Some(((_, b), _)) = full.peek() {
                if b.pixel_position.y() >= strip.y0 + r1 {
                    break;
                }
                if let Some((_, c)) = full.next() {
                    out.push(c);
                }
            }
            let part = Strip {
                y0: strip.y0 + r0,
                rows: r1 - r0,
                index: &strip.index[r0 * w..r1 * w],
                alpha: strip.alpha.map(|a| &a[r0 * w..r1 * w]),
            };
            let part_bands = bands.part(r0 * w, r1 * w);
            let values = mip::strip_values(self.spec, self.layout, part, part_bands);
            chain.push::<exr::error::Error>(values, &mut |row: mip::TileRow| {
                let tiles = self
                    .tile_rows
                    .get(&(row.level, row.y0))
                    .map(Vec::as_slice)
                    .unwrap_or_default();
                let chunks = tiles
                    .par_iter()
                    .map(|&(i, index)| {
                        let x0 = index.pixel_position.x();
                        let data = mip::tile_bytes(&row, x0, index.pixel_size.x(), nch, bps);
                        blocks::to_chunk(self.spec.compression, index, data, self.headers)
                            .map(|c| (i, c))
                    })
                    .collect::<exr::error::Result<Vec<_>>>()?;
                out.extend(chunks);
                Ok(())
            })?;
        }
        out.extend(full.map(|(_, c)| c));
        Ok(out)
    }
}

/// Checks that `strip` follows on from row `y0`, is whole blocks (but the image's last) and holds
/// a colour index, and alpha if any, per pixel.
fn check_strip(spec: &ExrSpec, strip: Strip, y0: usize) -> exr::error::UnitResult {
    let end_y = strip.y0 + strip.rows;
    let lines = spec.block_lines();
    let pixels = strip.rows * spec.width;
    let fits = strip.y0 == y0
        && end_y <= spec.height
        && (strip.rows.is_multiple_of(lines) || end_y == spec.height)
        && strip.index.len() == pixels
        && strip.alpha.is_none_or(|a| a.len() == pixels);
    if fits {
        Ok(())
    } else {
        let message = format!(
            "strip of rows {}..{end_y} (expected from row {y0}, whole blocks of {lines} rows, \
             {pixels} pixels)",
            strip.y0
        );
        Err(exr::error::Error::Invalid(message.into()))
    }
}

/// Writes chunks in the order given.
fn write_chunks(
    writer: &mut impl ChunksWriter,
    chunks: Vec<(usize, Chunk)>,
) -> exr::error::UnitResult {
    for (i, c) in chunks {
        writer.write_chunk(i, c)?;
    }
    Ok(())
}
