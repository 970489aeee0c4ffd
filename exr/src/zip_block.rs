//! OpenEXR's `ZIP` and `ZIPS` block compression, done here with a fast literal-only deflate
//! ([`crate::deflate`]) instead of the `exr` crate's (`miniz_oxide` at level 4, many times
//! slower on spectral blocks for a file a few percent smaller).
//!
//! The format is OpenEXR's (`ImfZip.cpp`): the block's little-endian bytes are split into two
//! halves, the bytes at even offsets then those at odd offsets; each byte after the first is
//! replaced by its difference from the previous one plus 128 (mod 256); the result is one zlib
//! stream. A block that does not get smaller is stored as it is, as OpenEXR and the `exr` crate
//! do (the reader tells them apart by the size).

use crate::deflate::{ZlibLiterals, BLOCK};

/// The bytes of one ZIP/ZIPS chunk for a block whose uncompressed little-endian bytes are `raw`.
///
/// The predictor's output is made and compressed a deflate block at a time, so it stays in
/// cache and is never whole in memory.
pub(crate) fn compress(raw: &[u8]) -> Vec<u8> {
    let mut packed = Vec::with_capacity(raw.len() + raw.len() / 64 + 64);
    let mut z = ZlibLiterals::new(&mut packed);
    let mut piece = vec![0u8; BLOCK.min(raw.len())];
    let mut start = 0;
    loop {
        let n = BLOCK.min(raw.len() - start);
        predict_range(raw, start, &mut piece[..n]);
        start += n;
        z.block(&piece[..n], start == raw.len());
        if start == raw.len() {
            break;
        }
    }
    z.finish();
    if packed.len() < raw.len() {
        packed
    } else {
        raw.to_vec()
    }
}

/// OpenEXR's ZIP predictor: `raw`'s even bytes then its odd bytes, as differences (+128) from
/// the byte before in that order; of that sequence, the `out.len()` bytes from `start`.
///
/// The difference of an even (odd) byte is from the even (odd) byte two before, except for the
/// first odd byte, whose predecessor is the last even byte.
fn predict_range(raw: &[u8], start: usize, out: &mut [u8]) {
    let half = raw.len().div_ceil(2);
    let d = |a: u8, b: u8| a.wrapping_sub(b).wrapping_add(128);
    let (mut j, end) = (start, start + out.len());
    let mut out = &mut out[..];
    if j == 0 && j < end {
        out[0] = raw[0];
        (j, out) = (1, &mut out[1..]);
    }
    if j < half.min(end) {
        // Even bytes 2j.. from their predecessors 2j - 2...
        let n = half.min(end) - j;
        let (even, rest) = out.split_at_mut(n);
        deltas(&raw[2 * j - 2..2 * (j + n) - 1], even);
        (j, out) = (j + n, rest);
    }
    if j == half && j < end {
        out[0] = d(raw[1], raw[2 * (half - 1)]);
        (j, out) = (j + 1, &mut out[1..]);
    }
    if j < end {
        // Odd bytes 2(j - half) + 1.. from their predecessors.
        let o = j - half;
        deltas(&raw[2 * o - 1..2 * (o + out.len())], out);
    }
}

/// `out[i] = src[2i + 2] - src[2i] + 128` (`src` holds `2 × out.len() + 1` bytes).
fn deltas(src: &[u8], out: &mut [u8]) {
    let (pairs, last) = src.split_at(src.len() - 1);
    let mut cur = pairs[2.min(pairs.len())..].chunks_exact(2);
    let mut prev = pairs.chunks_exact(2);
    let n = out.len();
    for (o, (c, p)) in out[..n.saturating_sub(1)]
        .iter_mut()
        .zip((&mut cur).zip(&mut prev))
    {
        *o = c[0].wrapping_sub(p[0]).wrapping_add(128);
    }
    if n > 0 {
        out[n - 1] = last[0].wrapping_sub(src[src.len() - 3]).wrapping_add(128);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The inverse, as OpenEXR decodes it.
    fn unpredict(data: &mut [u8]) -> Vec<u8> {
        for i in 1..data.len() {
            data[i] = data[i - 1].wrapping_add(data[i]).wrapping_sub(128);
        }
        let half = data.len().div_ceil(2);
        let mut out = Vec::with_capacity(data.len());
        for i in 0..half {
            out.push(data[i]);
            if half + i < data.len() {
                out.push(data[half + i]);
            }
        }
        out
    }

    #[test]
    fn the_predictor_matches_openexr() {
        // OpenEXR's own steps on a small block, written out by hand: split 0 1 2 3 4 into
        // 0 2 4 | 1 3, then differences.
        let raw = [10u8, 20, 13, 25, 7];
        let mut out = [0u8; 5];
        predict_range(&raw, 0, &mut out);
        assert_eq!(out, [10, 128 + 3, 128 - 6, 128 + 13, 128 + 5]);
        for len in [0usize, 1, 2, 3, 4, 5, 64, 1001] {
            let raw: Vec<u8> = (0..len).map(|i| (i * 37 % 251) as u8).collect();
            let mut p = vec![0u8; len];
            predict_range(&raw, 0, &mut p);
            // In pieces of every length, as `compress` makes them.
            for piece in 1..=len.min(9) {
                let mut q = vec![0u8; len];
                for (k, chunk) in q.chunks_mut(piece).enumerate() {
                    predict_range(&raw, k * piece, chunk);
                }
                assert_eq!(q, p, "length {len}, pieces of {piece}");
            }
            assert_eq!(unpredict(&mut p), raw, "length {len}");
        }
    }

    #[test]
    fn incompressible_blocks_are_stored_raw() {
        let raw = crate::test_data::noise_bytes(0x2545_f491_4f6c_dd1d, 4096);
        assert_eq!(compress(&raw), raw);
        let smooth: Vec<u8> = (0..4096).map(|i| (i / 64) as u8).collect();
        assert!(compress(&smooth).len() < smooth.len() / 4);
    }

    /// A block like the spectral EXR's for a noisy texture: per line, per band, 4096 half
    /// floats of smooth spectra whose parameters vary from pixel to pixel.
    pub(crate) fn spectral_block(lines: usize, bands: usize) -> Vec<u8> {
        let w = 4096;
        let noise = crate::test_data::noise_bytes(11, lines * w * 3);
        let mut out = Vec::with_capacity(lines * bands * w * 2);
        for y in 0..lines {
            let n = &noise[y * w * 3..(y + 1) * w * 3];
            for k in 0..bands {
                let l = k as f32 / bands as f32 - 0.5;
                for x in 0..w {
                    let g = x as f32 / w as f32;
                    let c: [f32; 3] =
                        std::array::from_fn(|i| (n[3 * x + i] as f32 - 127.5) / 400.0);
                    let z =
                        (g - 0.5 + c[0]) * 3.0 + (2.0 * g + c[1] * 8.0) * l + (c[2] * 30.0) * l * l;
                    let v = 0.5 + z / (2.0 * (1.0 + z * z).sqrt());
                    out.extend_from_slice(&half::f16::from_f32(v).to_bits().to_le_bytes());
                }
            }
        }
        out
    }

    #[test]
    fn compressed_blocks_inflate_to_the_prediction() {
        // Over a megabyte: many deflate blocks, one across the middle of the prediction.
        let raw = spectral_block(2, 81);
        let z = compress(&raw);
        assert!(z.len() < raw.len() * 9 / 10, "{} of {}", z.len(), raw.len());
        let mut p = miniz_oxide::inflate::decompress_to_vec_zlib(&z).expect("a zlib stream");
        assert_eq!(unpredict(&mut p), raw);
    }

    /// Throughput of [`compress`] on a realistic block (`cargo test --release -p uplift-exr
    /// zip_throughput -- --ignored --nocapture`; `ZIP_BLOCK=file` to use a dumped block).
    #[test]
    #[ignore]
    fn zip_throughput() {
        let raw = match std::env::var("ZIP_BLOCK") {
            Ok(path) => std::fs::read(path).expect("the block file"),
            Err(_) => spectral_block(16, 84),
        };
        let mut best = f64::MAX;
        let mut len = 0;
        for _ in 0..8 {
            let t = std::time::Instant::now();
            len = std::hint::black_box(compress(&raw)).len();
            best = best.min(t.elapsed().as_secs_f64());
        }
        println!(
            "{} bytes -> {len} ({:.4}): {:.0} MB/s",
            raw.len(),
            len as f64 / raw.len() as f64,
            raw.len() as f64 / best / 1e6
        );
    }
}
