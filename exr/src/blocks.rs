//! The spectral EXR's blocks: each scan-line block (or full-resolution tile) of a strip
//! generated from the per-colour tables and the strip's colour index, then compressed into a
//! chunk (ZIP and ZIPS by [`zip_block`], the other compressions by the `exr` crate).
//!
//! A block is, per scan line, per channel in header order, the line's samples. The bands are
//! filled a tile of [`TILE`] pixels at a time: the tile's spectra are gathered (table rows, or
//! computed when the table was over budget), converted to half floats in one slice conversion,
//! and each band's run of the tile is written contiguously.

use crate::compression::ExrCompression;
use crate::spec::{ExrSpec, Source, SpectraData, Strip};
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
use uplift_spectral::spectrum::N_SAMPLES;

/// Pixels per tile when transposing spectra into band-planar lines.
const TILE: usize = 32;

/// Generates and compresses one block of a strip.
pub(crate) fn compress_block(
    spec: &ExrSpec,
    layout: &[Source],
    strip: Strip,
    index: BlockIndex,
    headers: &[Header],
) -> exr::error::Result<Chunk> {
    let data = block_bytes(spec, layout, strip, index);
    to_chunk(spec.compression, index, data, headers)
}

/// Compresses a block's uncompressed (native-endian) bytes into the chunk to write.
pub(crate) fn to_chunk(
    compression: ExrCompression,
    index: BlockIndex,
    data: Vec<u8>,
    headers: &[Header],
) -> exr::error::Result<Chunk> {
    // The fast ZIP needs the file's little-endian bytes: native on little-endian machines.
    if !compression.own_zip() {
        return UncompressedBlock { index, data }.compress_to_chunk(headers);
    }
    let header = headers
        .get(index.layer)
        .ok_or_else(|| Error::Invalid("block layer index".into()))?;
    let expected = header.channels.bytes_per_pixel * index.pixel_size.area();
    if data.len() != expected {
        let message = format!("block of {} bytes, expected {expected}", data.len());
        return Err(Error::Invalid(message.into()));
    }
    let compressed_pixels_le = zip_block::compress(&data);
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
    spectrum: [f32; N_SAMPLES],
}

/// The uncompressed bytes of one scan-line block: per line, per channel (in header order), the
/// line's samples, native-endian.
pub(crate) fn block_bytes(
    input: &ExrSpec,
    layout: &[Source],
    strip: Strip,
    index: BlockIndex,
) -> Vec<u8> {
    let bps = input.bytes_per_sample();
    let w = index.pixel_size.x();
    let lines = index.pixel_size.y();
    let y0 = index.pixel_position.y();
    let x0 = index.pixel_position.x();
    let nch = layout.len();
    let line_bytes = w * nch * bps;
    let mut data = vec![0u8; line_bytes * lines];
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
        spectrum: [0f32; N_SAMPLES],
    };
    for ly in 0..lines {
        let line = &mut data[ly * line_bytes..(ly + 1) * line_bytes];
        let row = (y0 + ly - strip.y0) * input.width + x0;
        let index = &strip.index[row..row + w];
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
                    None => continue,
                },
            }
            put_line(dst, &s.line32, &mut s.line16, bps);
        }
        // Bands: contiguous channels from `first_band`, in wavelength order.
        let band_lines = &mut line[first_band * w * bps..(first_band + bands) * w * bps];
        let mut tx = 0;
        while tx < w {
            let nt = TILE.min(w - tx);
            gather_tile(input, &index[tx..tx + nt], bands, bps, &mut s);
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
    data
}

/// The spectra of the tile of pixels with colours `index` into `s.tile16` (half) or `s.tile32`
/// (float), pixel-major.
fn gather_tile(input: &ExrSpec, index: &[u32], bands: usize, bps: usize, s: &mut Scratch) {
    let n = index.len() * bands;
    let resampler = &input.spectra.resampler;
    let standard = resampler.is_standard() && bands == N_SAMPLES;
    match &input.spectra.data {
        SpectraData::F16(t) => {
            for (dst, &ci) in s.tile16.chunks_exact_mut(bands).zip(index) {
                let ci = ci as usize;
                dst.copy_from_slice(&t[ci * bands..(ci + 1) * bands]);
            }
            if bps != 2 {
                s.tile16[..n]
                    .reinterpret_cast::<f16>()
                    .convert_to_f32_slice(&mut s.tile32[..n]);
            }
            return;
        }
        SpectraData::F32(t) => {
            for (dst, &ci) in s.tile32.chunks_exact_mut(bands).zip(index) {
                let ci = ci as usize;
                dst.copy_from_slice(&t[ci * bands..(ci + 1) * bands]);
            }
        }
        SpectraData::OnTheFly => {
            for (dst, &ci) in s.tile32.chunks_exact_mut(bands).zip(index) {
                if standard {
                    if let Ok(out) = <&mut [f32; N_SAMPLES]>::try_from(&mut *dst) {
                        (input.uplift)(ci, out);
                        continue;
                    }
                }
                (input.uplift)(ci, &mut s.spectrum);
                resampler.resample(&s.spectrum, dst);
            }
        }
    }
    if bps == 2 {
        s.tile16[..n]
            .reinterpret_cast_mut::<f16>()
            .convert_from_f32_slice(&s.tile32[..n]);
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
