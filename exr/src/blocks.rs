//! The spectral EXR's blocks: each scan-line block (or full-resolution tile) of a strip
//! generated from the per-colour tables and the strip's colour index, then compressed into a
//! chunk (ZIP and ZIPS by [`zip_block`], the other compressions by the `exr` crate).
//!
//! A block is, per scan line, per channel in header order, the line's samples. The bands are
//! filled a tile of [`TILE`] pixels at a time: the tile's spectra are gathered (rows of the
//! image's table or of the strip's, [`Bands`]), converted to half floats in one slice
//! conversion, and each band's run of the tile is written contiguously.

use crate::bands::{Bands, Rows};
use crate::compression::ExrCompression;
use crate::spec::{ExrSpec, Source, Strip};
use crate::zip_block;
use exr::block::chunk::{
    Chunk, CompressedBlock, CompressedScanLineBlock, CompressedTileBlock, TileCoordinates,
};
use exr::block::{BlockIndex, UncompressedBlock};
use exr::error::Error;
use exr::meta::header::Header;
use exr::meta::BlockDescription;
use half::f16;
use half::slice::{HalfBitsSliceExt, HalfFloatSliceExt};

/// Pixels per tile when transposing spectra into band-planar lines.
const TILE: usize = 32;

thread_local! {
    /// Each thread's buffer of a block's uncompressed bytes for the fast ZIP, reused block after
    /// block: a fresh buffer per block would fault in fresh pages for the whole file's size.
    static RAW: std::cell::RefCell<Vec<u8>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// Generates and compresses one block of a strip whose bands come from `bands`.
pub(crate) fn compress_block(
    spec: &ExrSpec,
    layout: &[Source],
    strip: (Strip, Bands),
    index: BlockIndex,
    headers: &[Header],
) -> exr::error::Result<Chunk> {
    if !spec.compression.own_zip() {
        let mut data = Vec::new();
        block_bytes(spec, layout, strip, index, &mut data);
        return to_chunk(spec.compression, index, data, headers);
    }
    RAW.with_borrow_mut(|data| {
        block_bytes(spec, layout, strip, index, data);
        zip_chunk(index, data, headers)
    })
}

/// Compresses a block's uncompressed (native-endian) bytes into the chunk to write.
pub(crate) fn to_chunk(
    compression: ExrCompression,
    index: BlockIndex,
    data: Vec<u8>,
    headers: &[Header],
) -> exr::error::Result<Chunk> {
    if compression.own_zip() {
        zip_chunk(index, &data, headers)
    } else {
        UncompressedBlock { index, data }.compress_to_chunk(headers)
    }
}

/// A block's chunk by the fast ZIP ([`zip_block`]), which needs the file's little-endian bytes:
/// native on little-endian machines.
fn zip_chunk(index: BlockIndex, data: &[u8], headers: &[Header]) -> exr::error::Result<Chunk> {
    let header = headers
        .get(index.layer)
        .ok_or_else(|| Error::Invalid("block layer index".into()))?;
    let expected = header.channels.bytes_per_pixel * index.pixel_size.area();
    if data.len() != expected {
        let message = format!("block of {} bytes, expected {expected}", data.len());
        return Err(Error::Invalid(message.into()));
    }
    let compressed_pixels_le = zip_block::compress(data);
    let compressed_block = match header.blocks {
        BlockDescription::ScanLines => {
            let y = i32::try_from(index.pixel_position.y())
                .map_err(|_| Error::Invalid("block position".into()))?;
            CompressedBlock::ScanLine(CompressedScanLineBlock {
                y_coordinate: y + header.own_attributes.layer_position.y(),
                compressed_pixels_le,
            })
        }
        BlockDescription::Tiles(tiles) => CompressedBlock::Tile(CompressedTileBlock {
            coordinates: TileCoordinates {
                tile_index: index.pixel_position / tiles.tile_size,
                level_index: index.level,
            },
            compressed_pixels_le,
        }),
    };
    Ok(Chunk {
        layer_index: index.layer,
        compressed_block,
    })
}

/// Scratch space of one block's generation.
struct Scratch {
    /// One channel's line of values.
    line32: Vec<f32>,
    line16: Vec<u16>,
    /// A tile's spectra, pixel-major.
    tile32: Vec<f32>,
    tile16: Vec<u16>,
}

/// The uncompressed bytes of one scan-line block into `data`: per line, per channel (in header
/// order), the line's samples, native-endian; the bands from `bands_of`.
fn block_bytes(
    input: &ExrSpec,
    layout: &[Source],
    (strip, bands_of): (Strip, Bands),
    index: BlockIndex,
    data: &mut Vec<u8>,
) {
    let bps = input.bytes_per_sample();
    let w = index.pixel_size.x();
    let lines = index.pixel_size.y();
    let y0 = index.pixel_position.y();
    let x0 = index.pixel_position.x();
    let nch = layout.len();
    let line_bytes = w * nch * bps;
    // Every byte is written below (a reused buffer needs no clearing).
    data.resize(line_bytes * lines, 0);
    let bands = input.wavelengths.len();
    let first_band = layout
        .iter()
        .position(|s| matches!(s, Source::Band(0)))
        .unwrap_or(0);
    let mut s = Scratch {
        line32: vec![0f32; w],
        line16: vec![0u16; w],
        tile32: vec![0f32; TILE * bands],
        tile16: vec![0u16; TILE * bands],
    };
    for ly in 0..lines {
        let line = &mut data[ly * line_bytes..(ly + 1) * line_bytes];
        let row = (y0 + ly - strip.y0) * input.width + x0;
        let index = &strip.index[row..row + w];
        let rows = &bands_of.index[row..row + w];
        // Non-band channels.
        for (c, src) in layout.iter().enumerate() {
            let dst = &mut line[c * w * bps..(c + 1) * w * bps];
            match *src {
                Source::Band(_) => continue,
                Source::Rgb(k) => {
                    for (v, &ci) in s.line32.iter_mut().zip(index) {
                        *v = input.rgb[ci as usize][k];
                    }
                }
                Source::Alpha => match strip.alpha {
                    Some(a) => {
                        for (x, v) in s.line32.iter_mut().enumerate() {
                            *v = a[row + x];
                        }
                    }
                    None => s.line32.fill(0.0),
                },
            }
            put_line(dst, &s.line32, &mut s.line16, bps);
        }
        // Bands: contiguous channels from `first_band`, in wavelength order.
        let band_lines = &mut line[first_band * w * bps..(first_band + bands) * w * bps];
        let mut tx = 0;
        while tx < w {
            let nt = TILE.min(w - tx);
            gather_tile(bands_of.rows, &rows[tx..tx + nt], bands, bps, &mut s);
            for k in 0..bands {
                let at = (k * w + tx) * bps;
                let dst = &mut band_lines[at..at + nt * bps];
                if bps == 2 {
                    let src = s.tile16[k..].iter().step_by(bands);
                    for (d, v) in dst.chunks_exact_mut(2).zip(src) {
                        d.copy_from_slice(&v.to_ne_bytes());
                    }
                } else {
                    let src = s.tile32[k..].iter().step_by(bands);
                    for (d, v) in dst.chunks_exact_mut(4).zip(src) {
                        d.copy_from_slice(&v.to_ne_bytes());
                    }
                }
            }
            tx += nt;
        }
    }
}

/// The spectra of the tile of pixels whose rows of `table` are `rows` into `s.tile16` (half) or
/// `s.tile32` (float), pixel-major.
fn gather_tile(table: Rows, rows: &[u32], bands: usize, bps: usize, s: &mut Scratch) {
    let n = rows.len() * bands;
    match table {
        Rows::F16(t) => {
            for (dst, &r) in s.tile16.chunks_exact_mut(bands).zip(rows) {
                let r = r as usize;
                dst.copy_from_slice(&t[r * bands..(r + 1) * bands]);
            }
            if bps != 2 {
                s.tile16[..n]
                    .reinterpret_cast::<f16>()
                    .convert_to_f32_slice(&mut s.tile32[..n]);
            }
        }
        Rows::F32(t) => {
            for (dst, &r) in s.tile32.chunks_exact_mut(bands).zip(rows) {
                let r = r as usize;
                dst.copy_from_slice(&t[r * bands..(r + 1) * bands]);
            }
            if bps == 2 {
                s.tile16[..n]
                    .reinterpret_cast_mut::<f16>()
                    .convert_from_f32_slice(&s.tile32[..n]);
            }
        }
    }
}

/// Writes a line of values as native-endian half floats (`bps` 2, through `bits`) or floats.
fn put_line(dst: &mut [u8], values: &[f32], bits: &mut [u16], bps: usize) {
    if bps == 2 {
        bits.reinterpret_cast_mut::<f16>()
            .convert_from_f32_slice(values);
        for (d, v) in dst.chunks_exact_mut(2).zip(bits.iter()) {
            d.copy_from_slice(&v.to_ne_bytes());
        }
    } else {
        for (d, v) in dst.chunks_exact_mut(4).zip(values) {
            d.copy_from_slice(&v.to_ne_bytes());
        }
    }
}
