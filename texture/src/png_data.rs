//! Whether a PNG holds enough data for the image its header declares, checked before a decoder
//! allocates that image.
//!
//! An interlaced PNG (or any format decoded whole) gets a buffer of `width × height × bytes per
//! pixel` up front. A 69-byte file whose header declares 8192² RGBA at 16 bits would so take
//! 512 MiB before the decoder notices that the data is missing. The pixels are DEFLATE streams
//! in the `IDAT` chunks, and DEFLATE cannot expand data more than 1032-fold (a 258-byte match in
//! 2 bits at best: zlib's technical notes), so an image of `n` raw bytes needs at least
//! `n / 1032` bytes of `IDAT`. That bound never refuses a real file: even a PNG of one colour
//! stays above it.

/// The most a DEFLATE stream expands: 1032 output bytes per input byte.
pub const DEFLATE_MAX_RATIO: u64 = 1032;

/// Bytes of `IDAT` data in `png` (the chunks' declared lengths, as far as the file holds them),
/// and the header's width, height and bits per pixel; `None` if it is not a PNG with an `IHDR`.
fn idat_bytes_and_header(png: &[u8]) -> Option<(u64, u32, u32, u32)> {
    const SIGNATURE: &[u8] = b"\x89PNG\r\n\x1a\n";
    let mut rest = png.strip_prefix(SIGNATURE)?;
    let mut header = None;
    let mut idat = 0u64;
    while rest.len() >= 8 {
        let len = u32::from_be_bytes([rest[0], rest[1], rest[2], rest[3]]) as usize;
        let kind = &rest[4..8];
        let body = &rest[8..];
        let held = len.min(body.len());
        match kind {
            b"IHDR" if held >= 13 => {
                let b = &body[..13];
                let (w, h) = (
                    u32::from_be_bytes([b[0], b[1], b[2], b[3]]),
                    u32::from_be_bytes([b[4], b[5], b[6], b[7]]),
                );
                let channels = match b[9] {
                    0 | 3 => 1, // grey, palette
                    4 => 2,     // grey and alpha
                    2 => 3,     // RGB
                    6 => 4,     // RGBA
                    _ => return None,
                };
                header = Some((w, h, u32::from(b[8]) * channels));
            }
            b"IDAT" => idat += held as u64,
            b"IEND" => break,
            _ => {}
        }
        // The chunk's data and its 4-byte CRC.
        rest = body.get(len.saturating_add(4)..).unwrap_or(&[]);
    }
    header.map(|(w, h, bits)| (idat, w, h, bits))
}

/// Refuses a PNG whose `IDAT` data is too short for the pixels its header declares: the message
/// says how much it declares, holds and would need. Anything that is not a PNG passes (its
/// decoder judges it).
pub fn check(png: &[u8]) -> Result<(), String> {
    let Some((idat, w, h, bits)) = idat_bytes_and_header(png) else {
        return Ok(());
    };
    // The pixels without the filter bytes (or an interlaced file's extra ones): a lower bound.
    let raw = u64::from(h) * (u64::from(w) * u64::from(bits)).div_ceil(8);
    let needed = raw.div_ceil(DEFLATE_MAX_RATIO);
    if idat >= needed {
        return Ok(());
    }
    Err(format!(
        "the PNG declares {w} × {h} pixels of {bits} bits ({raw} bytes) but holds {idat} bytes of \
         image data, and DEFLATE cannot expand data more than {DEFLATE_MAX_RATIO}-fold (at least \
         {needed} bytes are needed): the file is truncated or crafted"
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A PNG of `chunks` (type, data), with correct CRCs.
    pub(crate) fn png(chunks: &[(&[u8; 4], Vec<u8>)]) -> Vec<u8> {
        let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
        for (kind, data) in chunks {
            out.extend_from_slice(&(data.len() as u32).to_be_bytes());
            let mut crc = crc32fast::Hasher::new();
            crc.update(&kind[..]);
            crc.update(data);
            out.extend_from_slice(&kind[..]);
            out.extend_from_slice(data);
            out.extend_from_slice(&crc.finalize().to_be_bytes());
        }
        out
    }

    /// An `IHDR`: `w × h`, `depth` bits, colour type `colour`, interlaced or not.
    pub(crate) fn ihdr(w: u32, h: u32, depth: u8, colour: u8, interlaced: bool) -> Vec<u8> {
        let mut d = w.to_be_bytes().to_vec();
        d.extend_from_slice(&h.to_be_bytes());
        d.extend_from_slice(&[depth, colour, 0, 0, u8::from(interlaced)]);
        d
    }

    #[test]
    fn a_header_declaring_more_than_its_data_can_hold_is_refused() {
        // The bomb: 8192² RGBA at 16 bits, interlaced, and a few bytes of data.
        let bomb = png(&[
            (b"IHDR", ihdr(8192, 8192, 16, 6, true)),
            (b"IDAT", vec![0x78, 0x9c, 0x03, 0x00]),
            (b"IEND", vec![]),
        ]);
        assert!(bomb.len() < 80, "{}", bomb.len());
        let e = check(&bomb).expect_err("refused");
        assert!(
            e.contains("8192 × 8192") && e.contains("holds 4 bytes"),
            "{e}"
        );
        // Data cut off inside its chunk counts as what the file holds.
        let mut cut = png(&[
            (b"IHDR", ihdr(4096, 4096, 8, 2, false)),
            (b"IDAT", vec![0; 100_000]),
        ]);
        cut.truncate(cut.len() - 90_000);
        assert!(check(&cut).is_err());
    }

    #[test]
    fn real_pngs_even_of_one_colour_pass() {
        // A 4096² black image, encoded at the best compression: far above the bound.
        let mut bytes = Vec::new();
        let mut e = png::Encoder::new(&mut bytes, 4096, 4096);
        e.set_color(png::ColorType::Rgb);
        e.set_depth(png::BitDepth::Eight);
        e.set_compression(png::Compression::High);
        let mut w = e.write_header().expect("header");
        w.write_image_data(&vec![0u8; 4096 * 4096 * 3])
            .expect("data");
        w.finish().expect("finish");
        check(&bytes).expect("a real PNG");
        // Not a PNG at all: for its own decoder to judge.
        assert!(check(b"GIF89a").is_ok());
    }
}
