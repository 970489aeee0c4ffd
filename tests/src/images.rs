//! Small valid textures in every input format the job path reads (PNG 8/16-bit with and
//! without alpha, JPEG, TIFF 8/16-bit, OpenEXR half and float), and byte mutations of them for
//! the fuzz targets, PNG chunk checksums recomputed so that damage reaches the decoders.

use std::io::Cursor;
use std::sync::OnceLock;

/// A sample texture: a file name (the format hint a job is given) and its bytes.
pub struct Sample {
    /// File name, e.g. `rgb8.png`.
    pub name: &'static str,
    /// The encoded file.
    pub bytes: Vec<u8>,
}

fn encode(img: image::DynamicImage, format: image::ImageFormat) -> Vec<u8> {
    let mut out = Cursor::new(Vec::new());
    img.write_to(&mut out, format).expect("encode sample");
    out.into_inner()
}

fn exr(w: usize, h: usize, half: bool) -> Vec<u8> {
    use exr::prelude::*;
    let mut out = Cursor::new(Vec::new());
    if half {
        let pixels = SpecificChannels::rgba(|Vec2(x, y)| {
            let v = (x + w * y) as f32 / (w * h) as f32;
            (
                f16::from_f32(v),
                f16::from_f32(0.5),
                f16::from_f32(1.0 - v),
                f16::from_f32(1.0),
            )
        });
        Image::from_channels((w, h), pixels)
            .write()
            .to_buffered(&mut out)
            .expect("encode exr");
    } else {
        let pixels = SpecificChannels::rgb(|Vec2(x, y)| {
            let v = (x + w * y) as f32 / (w * h) as f32;
            (v, 0.25f32, 1.5f32 - v)
        });
        Image::from_channels((w, h), pixels)
            .write()
            .to_buffered(&mut out)
            .expect("encode exr");
    }
    out.into_inner()
}

/// The samples, made once: a few pixels each, so that every decode is fast.
pub fn samples() -> &'static [Sample] {
    static S: OnceLock<Vec<Sample>> = OnceLock::new();
    S.get_or_init(|| {
        use image::{DynamicImage as D, ImageBuffer, ImageFormat as F};
        let rgb8 = image::RgbImage::from_fn(7, 5, |x, y| {
            image::Rgb([(x * 36) as u8, (y * 60) as u8, (x * y * 9) as u8])
        });
        let rgba8 = image::RgbaImage::from_fn(4, 6, |x, y| {
            image::Rgba([(x * 60) as u8, 200, (y * 40) as u8, (x * 50 + 5) as u8])
        });
        let rgb16: ImageBuffer<image::Rgb<u16>, Vec<u16>> = ImageBuffer::from_fn(5, 4, |x, y| {
            image::Rgb([x as u16 * 9000, y as u16 * 13000, 777])
        });
        let luma8 = image::GrayImage::from_fn(6, 3, |x, y| image::Luma([(x * 40 + y) as u8]));
        vec![
            Sample {
                name: "rgb8.png",
                bytes: encode(D::ImageRgb8(rgb8.clone()), F::Png),
            },
            Sample {
                name: "rgba8.png",
                bytes: encode(D::ImageRgba8(rgba8), F::Png),
            },
            Sample {
                name: "rgb16.png",
                bytes: encode(D::ImageRgb16(rgb16.clone()), F::Png),
            },
            Sample {
                name: "grey.png",
                bytes: encode(D::ImageLuma8(luma8), F::Png),
            },
            Sample {
                name: "rgb8.jpg",
                bytes: encode(D::ImageRgb8(rgb8.clone()), F::Jpeg),
            },
            Sample {
                name: "rgb8.tif",
                bytes: encode(D::ImageRgb8(rgb8), F::Tiff),
            },
            Sample {
                name: "rgb16.tif",
                bytes: encode(D::ImageRgb16(rgb16), F::Tiff),
            },
            Sample {
                name: "half.exr",
                bytes: exr(3, 4, true),
            },
            Sample {
                name: "float.exr",
                bytes: exr(5, 2, false),
            },
        ]
    })
}

/// One change to a file's bytes, at a position given as a fraction of its length.
#[derive(Clone, Debug)]
pub enum Mutation {
    /// XOR the byte with a mask.
    Flip(usize, u8),
    /// Overwrite 4 bytes with a big- or little-endian value (header fields: widths, lengths,
    /// offsets).
    Word(usize, u32, bool),
    /// Insert bytes.
    Insert(usize, Vec<u8>),
    /// Remove up to this many bytes.
    Remove(usize, usize),
    /// Cut the file here.
    Truncate(usize),
}

/// Interesting 32-bit values for [`Mutation::Word`].
pub const WORDS: [u32; 10] = [
    0,
    1,
    2,
    0xff,
    0xffff,
    0x1_0000,
    0x7fff_ffff,
    0x8000_0000,
    0xffff_fffe,
    0xffff_ffff,
];

/// `bytes` with `mutations` applied in order (positions taken modulo the current length).
pub fn mutate(bytes: &[u8], mutations: &[Mutation]) -> Vec<u8> {
    let mut b = bytes.to_vec();
    for m in mutations {
        let at = |i: usize, len: usize| if len == 0 { 0 } else { i % len };
        match m {
            Mutation::Flip(i, mask) => {
                if !b.is_empty() {
                    let i = at(*i, b.len());
                    b[i] ^= mask;
                }
            }
            Mutation::Word(i, v, big) => {
                if b.len() >= 4 {
                    let i = at(*i, b.len() - 3);
                    let w = if *big {
                        v.to_be_bytes()
                    } else {
                        v.to_le_bytes()
                    };
                    b[i..i + 4].copy_from_slice(&w);
                }
            }
            Mutation::Insert(i, extra) => {
                let i = at(*i, b.len() + 1);
                b.splice(i..i, extra.iter().copied());
            }
            Mutation::Remove(i, n) => {
                if !b.is_empty() {
                    let i = at(*i, b.len());
                    let end = (i + n).min(b.len());
                    b.drain(i..end);
                }
            }
            Mutation::Truncate(i) => {
                let i = at(*i, b.len() + 1);
                b.truncate(i);
            }
        }
    }
    b
}

/// Recomputes the CRC of every whole chunk of a PNG (a no-op on anything else), so that damage
/// inside a chunk reaches the chunk's decoder instead of the checksum check.
pub fn fix_png_crcs(b: &mut [u8]) {
    const SIG: [u8; 8] = [0x89, b'P', b'N', b'G', b'\r', b'\n', 0x1a, b'\n'];
    if b.len() < 8 || b[..8] != SIG {
        return;
    }
    let mut at = 8;
    while at + 12 <= b.len() {
        let len = u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]]) as usize;
        let Some(end) = (at + 8).checked_add(len) else {
            return;
        };
        if end + 4 > b.len() {
            return;
        }
        let crc = crc32fast::hash(&b[at + 4..end]);
        b[end..end + 4].copy_from_slice(&crc.to_be_bytes());
        at = end + 4;
    }
}

/// Up to `max` mutations: mostly single-byte flips, with header-word overwrites, insertions,
/// removals and truncations.
pub fn mutations(max: usize) -> impl proptest::strategy::Strategy<Value = Vec<Mutation>> {
    use proptest::prelude::*;
    let one = prop_oneof![
        6 => (any::<usize>(), 1u8..=255).prop_map(|(i, m)| Mutation::Flip(i, m)),
        2 => (any::<usize>(), prop::sample::select(WORDS.to_vec()), any::<bool>())
            .prop_map(|(i, v, big)| Mutation::Word(i, v, big)),
        1 => (any::<usize>(), prop::collection::vec(any::<u8>(), 1..16))
            .prop_map(|(i, b)| Mutation::Insert(i, b)),
        1 => (any::<usize>(), 1usize..64).prop_map(|(i, n)| Mutation::Remove(i, n)),
        1 => any::<usize>().prop_map(Mutation::Truncate),
    ];
    prop::collection::vec(one, 0..=max)
}
