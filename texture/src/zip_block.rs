//! OpenEXR's `ZIP` and `ZIPS` block compression, done here with a fast literal-only deflate
//! ([`crate::deflate`]) instead of the `exr` crate's (`miniz_oxide` at level 4, many times
//! slower on spectral blocks for a file a few percent smaller).
//!
//! The format is OpenEXR's (`ImfZip.cpp`): the block's little-endian bytes are split into two
//! halves, the bytes at even offsets then those at odd offsets; each byte after the first is
//! replaced by its difference from the previous one plus 128 (mod 256); the result is one zlib
//! stream. A block that does not get smaller is stored as it is, as OpenEXR and the `exr` crate
//! do (the reader tells them apart by the size).

use crate::deflate::zlib_literals;

/// The bytes of one ZIP/ZIPS chunk for a block whose uncompressed little-endian bytes are `raw`.
pub(crate) fn compress(raw: &[u8]) -> Vec<u8> {
    let mut predicted = vec![0u8; raw.len()];
    predict(raw, &mut predicted);
    let mut packed = Vec::new();
    zlib_literals(&predicted, &mut packed);
    if packed.len() < raw.len() {
        packed
    } else {
        raw.to_vec()
    }
}

/// OpenEXR's ZIP predictor: `raw`'s even bytes then its odd bytes, as differences (+128).
///
/// In one pass over pairs of bytes: the difference of an even (odd) byte is from the even (odd)
/// byte of the pair before, except for the first odd byte, whose predecessor is the last even
/// byte.
fn predict(raw: &[u8], out: &mut [u8]) {
    if raw.len() < 2 {
        out.copy_from_slice(raw);
        return;
    }
    let half = raw.len().div_ceil(2);
    let (even, odd) = out.split_at_mut(half);
    let d = |a: u8, b: u8| a.wrapping_sub(b).wrapping_add(128);
    even[0] = raw[0];
    let (cur, prev) = (&raw[2..], raw);
    for ((c, p), (e, o)) in cur
        .chunks_exact(2)
        .zip(prev.chunks_exact(2))
        .zip(even[1..].iter_mut().zip(odd[1..].iter_mut()))
    {
        *e = d(c[0], p[0]);
        *o = d(c[1], p[1]);
    }
    if raw.len() % 2 == 1 {
        // The last even byte has no odd partner.
        even[half - 1] = d(raw[raw.len() - 1], raw[raw.len() - 3]);
    }
    odd[0] = d(raw[1], raw[2 * (half - 1)]);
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
        predict(&raw, &mut out);
        assert_eq!(out, [10, 128 + 3, 128 - 6, 128 + 13, 128 + 5]);
        for len in [0usize, 1, 2, 3, 4, 5, 64, 1001] {
            let raw: Vec<u8> = (0..len).map(|i| (i * 37 % 251) as u8).collect();
            let mut p = vec![0u8; len];
            predict(&raw, &mut p);
            assert_eq!(unpredict(&mut p), raw, "length {len}");
        }
    }

    #[test]
    fn incompressible_blocks_are_stored_raw() {
        let raw = crate::tests::noise_bytes(0x2545_f491_4f6c_dd1d, 4096);
        assert_eq!(compress(&raw), raw);
        let smooth: Vec<u8> = (0..4096).map(|i| (i / 64) as u8).collect();
        assert!(compress(&smooth).len() < smooth.len() / 4);
    }
}
