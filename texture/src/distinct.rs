//! Distinct colours of a texture and the per-pixel index into them.
//!
//! Textures repeat colours heavily, so everything downstream works on the distinct colours and
//! writes pixels by index. 8-bit RGB uses a 2^24-bit bitmap (2 MiB): one parallel pass marks the
//! colours present, a prefix count over the bitmap words gives each colour its rank (so the
//! palette comes out sorted by `r·2^16 + g·2^8 + b`), and a second parallel pass writes each
//! pixel's rank. 16-bit and float RGB are deduplicated by exact value with a hash map.
//!
//! The pipeline builds the same table strip by strip (`TableBuilder`) and indexes each strip's
//! pixels when it needs them (`Table::index`), so that no per-pixel index of the whole image is
//! held; [`distinct`] does both at once for an image in memory.

use crate::decode::Interleaved;
use crate::error::TextureError;
use crate::strips::Samples;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use uplift_model::hash::KeyMap;
use uplift_spectral::colour::Encoding;

/// The distinct RGB triples of a texture, at their stored depth.
#[derive(Clone, Debug, PartialEq)]
pub enum Colours {
    /// 8-bit triples, sorted by `r·2^16 + g·2^8 + b`.
    U8(Vec<[u8; 3]>),
    /// 16-bit triples, in order of first appearance.
    U16(Vec<[u16; 3]>),
    /// Float triples (distinct bit patterns), in order of first appearance.
    F32(Vec<[f32; 3]>),
}

impl Colours {
    /// Linear RGB in `[0, 1]` of colour `i` read with `encoding`, and whether it had to be
    /// clamped (values outside `[0, 1]`; NaN reads as 0): the one texel → linear RGB conversion.
    pub fn linear(&self, i: usize, encoding: Encoding) -> ([f64; 3], bool) {
        if let (Colours::U8(c), Encoding::Srgb) = (self, encoding) {
            // The same conversion, looked up: 8-bit values are never clamped.
            return (c[i].map(|v| srgb8_linear()[v as usize]), false);
        }
        let unit: [f64; 3] = match self {
            Colours::U8(c) => c[i].map(|v| v as f64 / 255.0),
            Colours::U16(c) => c[i].map(|v| v as f64 / 65535.0),
            Colours::F32(c) => c[i].map(|v| v as f64),
        };
        let mut clamped = false;
        let unit = unit.map(|v| {
            let x = if v.is_nan() { 0.0 } else { v.clamp(0.0, 1.0) };
            clamped |= x != v;
            x
        });
        (encoding.rgb_to_linear(unit), clamped)
    }

    /// Number of distinct colours.
    pub fn len(&self) -> usize {
        match self {
            Colours::U8(v) => v.len(),
            Colours::U16(v) => v.len(),
            Colours::F32(v) => v.len(),
        }
    }

    /// True when there are none (only for an empty image).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// `Encoding::Srgb.rgb_to_linear` of each 8-bit value `v / 255`, computed once.
fn srgb8_linear() -> &'static [f64; 256] {
    static TABLE: std::sync::OnceLock<[f64; 256]> = std::sync::OnceLock::new();
    TABLE.get_or_init(|| {
        std::array::from_fn(|v| Encoding::Srgb.rgb_to_linear([v as f64 / 255.0; 3])[0])
    })
}

/// Distinct colours plus, per pixel, the index of its colour.
#[derive(Clone, Debug)]
pub struct Palette {
    /// The distinct colours.
    pub colours: Colours,
    /// `index[p]` is the colour of pixel `p` (row-major).
    pub index: Vec<u32>,
}

/// The run was cancelled.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cancelled;

impl From<Cancelled> for TextureError {
    fn from(_: Cancelled) -> Self {
        TextureError::Cancelled
    }
}

/// Pixels per parallel work item (and between cancellation checks).
const CHUNK: usize = 1 << 16;

/// Finds the distinct colours of interleaved RGB samples and indexes every pixel.
///
/// `progress` receives the fraction done (0..1); `cancel` is polled between chunks.
pub fn distinct(
    rgb: &Interleaved,
    progress: &(dyn Fn(f64) + Sync),
    cancel: &AtomicBool,
) -> Result<Palette, Cancelled> {
    match rgb {
        Interleaved::U8(v) => distinct_u8(v, progress, cancel),
        Interleaved::U16(v) => {
            let (colours, index) = distinct_hashed(
                v,
                |p| [p[0], p[1], p[2]],
                |c| (c[0] as u128) << 32 | (c[1] as u128) << 16 | c[2] as u128,
                progress,
                cancel,
            )?;
            Ok(Palette {
                colours: Colours::U16(colours),
                index,
            })
        }
        Interleaved::F32(v) => {
            let (colours, index) = distinct_hashed(
                v,
                |p| [p[0], p[1], p[2]],
                |c| {
                    (c[0].to_bits() as u128) << 64
                        | (c[1].to_bits() as u128) << 32
                        | c[2].to_bits() as u128
                },
                progress,
                cancel,
            )?;
            Ok(Palette {
                colours: Colours::F32(colours),
                index,
            })
        }
    }
}

fn distinct_u8(
    rgb: &[u8],
    progress: &(dyn Fn(f64) + Sync),
    cancel: &AtomicBool,
) -> Result<Palette, Cancelled> {
    const WORDS: usize = (1 << 24) / 64;
    let n = rgb.len() / 3;
    let bitmap: Vec<AtomicU64> = (0..WORDS).map(|_| AtomicU64::new(0)).collect();
    let key = |p: &[u8]| (p[0] as usize) << 16 | (p[1] as usize) << 8 | p[2] as usize;
    rgb.par_chunks(3 * CHUNK).for_each(|chunk| {
        if cancel.load(Ordering::Relaxed) {
            return;
        }
        for p in chunk.chunks_exact(3) {
            let k = key(p);
            let (w, bit) = (k >> 6, 1u64 << (k & 63));
            let word = &bitmap[w];
            if word.load(Ordering::Relaxed) & bit == 0 {
                word.fetch_or(bit, Ordering::Relaxed);
            }
        }
    });
    if cancel.load(Ordering::Relaxed) {
        return Err(Cancelled);
    }
    progress(0.4);
    let words: Vec<u64> = bitmap.into_iter().map(AtomicU64::into_inner).collect();
    let (rank, colours) = ranked_colours(&words);
    progress(0.5);
    let mut index = vec![0u32; n];
    index
        .par_chunks_mut(CHUNK)
        .zip(rgb.par_chunks(3 * CHUNK))
        .for_each(|(out, chunk)| {
            if cancel.load(Ordering::Relaxed) {
                return;
            }
            for (o, p) in out.iter_mut().zip(chunk.chunks_exact(3)) {
                let k = key(p);
                let (w, b) = (k >> 6, k & 63);
                *o = rank[w] + (words[w] & ((1u64 << b) - 1)).count_ones();
            }
        });
    if cancel.load(Ordering::Relaxed) {
        return Err(Cancelled);
    }
    progress(1.0);
    Ok(Palette {
        colours: Colours::U8(colours),
        index,
    })
}

fn distinct_hashed<T: Copy, C: Copy>(
    samples: &[T],
    triple: impl Fn(&[T]) -> C,
    pack: impl Fn(&C) -> u128,
    progress: &(dyn Fn(f64) + Sync),
    cancel: &AtomicBool,
) -> Result<(Vec<C>, Vec<u32>), Cancelled> {
    let n = samples.len() / 3;
    let mut map = ColourMap::default();
    let mut colours = Vec::new();
    let mut index = Vec::with_capacity(n);
    for (c, chunk) in samples.chunks(3 * CHUNK).enumerate() {
        if cancel.load(Ordering::Relaxed) {
            return Err(Cancelled);
        }
        for p in chunk.chunks_exact(3) {
            let t = triple(p);
            let next = colours.len() as u32;
            let i = *map.entry(pack(&t)).or_insert_with(|| {
                colours.push(t);
                next
            });
            index.push(i);
        }
        progress(((c + 1) * CHUNK).min(n.max(1)) as f64 / n.max(1) as f64);
    }
    Ok((colours, index))
}

/// The distinct-colour table built strip by strip ([`TableBuilder::add`]), then shared by the
/// indexing of every strip ([`Table::index`]). Its colours and their order are those of
/// [`distinct`] on the whole image.
#[derive(Default)]
pub(crate) enum TableBuilder {
    /// No strip yet.
    #[default]
    Empty,
    /// 8-bit RGB: the 2^24-bit presence bitmap.
    U8(Vec<AtomicU64>),
    /// 16-bit RGB: colours in order of first appearance.
    U16(ColourMap, Vec<[u16; 3]>),
    /// Float RGB: colours (bit patterns) in order of first appearance.
    F32(ColourMap, Vec<[f32; 3]>),
}

/// Packed colour → its index.
pub(crate) type ColourMap = KeyMap<u128, u32>;

const WORDS: usize = (1 << 24) / 64;

#[inline]
fn key8(p: &[u8]) -> usize {
    (p[0] as usize) << 16 | (p[1] as usize) << 8 | p[2] as usize
}

#[inline]
fn key16(p: &[u16]) -> u128 {
    (p[0] as u128) << 32 | (p[1] as u128) << 16 | p[2] as u128
}

#[inline]
fn key32(p: &[f32]) -> u128 {
    (p[0].to_bits() as u128) << 64 | (p[1].to_bits() as u128) << 32 | p[2].to_bits() as u128
}

impl TableBuilder {
    /// Adds the colours of one strip's interleaved RGB (every strip of one image has one depth).
    pub(crate) fn add(&mut self, rgb: Samples, cancel: &AtomicBool) -> Result<(), Cancelled> {
        if matches!(self, TableBuilder::Empty) {
            *self = match rgb {
                Samples::U8(_) => TableBuilder::U8((0..WORDS).map(|_| AtomicU64::new(0)).collect()),
                Samples::U16(_) => TableBuilder::U16(ColourMap::default(), vec![]),
                Samples::F32(_) => TableBuilder::F32(ColourMap::default(), vec![]),
            };
        }
        match (self, rgb) {
            (TableBuilder::U8(bitmap), Samples::U8(v)) => {
                v.par_chunks(3 * CHUNK).for_each(|chunk| {
                    if cancel.load(Ordering::Relaxed) {
                        return;
                    }
                    for p in chunk.chunks_exact(3) {
                        let k = key8(p);
                        let (w, bit) = (k >> 6, 1u64 << (k & 63));
                        let word = &bitmap[w];
                        if word.load(Ordering::Relaxed) & bit == 0 {
                            word.fetch_or(bit, Ordering::Relaxed);
                        }
                    }
                });
            }
            (TableBuilder::U16(map, colours), Samples::U16(v)) => {
                for p in v.chunks_exact(3) {
                    let next = colours.len() as u32;
                    map.entry(key16(p)).or_insert_with(|| {
                        colours.push([p[0], p[1], p[2]]);
                        next
                    });
                }
            }
            (TableBuilder::F32(map, colours), Samples::F32(v)) => {
                for p in v.chunks_exact(3) {
                    let next = colours.len() as u32;
                    map.entry(key32(p)).or_insert_with(|| {
                        colours.push([p[0], p[1], p[2]]);
                        next
                    });
                }
            }
            _ => {}
        }
        if cancel.load(Ordering::Relaxed) {
            Err(Cancelled)
        } else {
            Ok(())
        }
    }

    /// The table: colours and their lookup.
    pub(crate) fn finish(self) -> Table {
        match self {
            TableBuilder::Empty => Table {
                colours: Colours::U8(vec![]),
                lookup: Lookup::Map(ColourMap::default()),
            },
            TableBuilder::U8(bitmap) => {
                let words: Vec<u64> = bitmap.into_iter().map(AtomicU64::into_inner).collect();
                let (rank, colours) = ranked_colours(&words);
                Table {
                    colours: Colours::U8(colours),
                    lookup: Lookup::Rank { words, rank },
                }
            }
            TableBuilder::U16(map, colours) => Table {
                colours: Colours::U16(colours),
                lookup: Lookup::Map(map),
            },
            TableBuilder::F32(map, colours) => Table {
                colours: Colours::F32(colours),
                lookup: Lookup::Map(map),
            },
        }
    }
}

/// The distinct colours of an image and the lookup of a pixel's colour index.
pub(crate) struct Table {
    /// The distinct colours.
    pub colours: Colours,
    lookup: Lookup,
}

enum Lookup {
    /// 8-bit: the presence bitmap and the rank of each of its words.
    Rank { words: Vec<u64>, rank: Vec<u32> },
    /// Deeper samples: the packed colour → index map.
    Map(ColourMap),
}

impl Table {
    /// Writes the colour index of every pixel of a strip's interleaved RGB into `out`, on the
    /// calling thread. Colours missing from the table (a source that changed between passes)
    /// get 0.
    pub(crate) fn index(&self, rgb: Samples, out: &mut [u32]) {
        match (&self.lookup, rgb) {
            (Lookup::Rank { words, rank }, Samples::U8(v)) => {
                for (o, p) in out.iter_mut().zip(v.chunks_exact(3)) {
                    let k = key8(p);
                    let (w, b) = (k >> 6, k & 63);
                    *o = rank[w] + (words[w] & ((1u64 << b) - 1)).count_ones();
                }
            }
            (Lookup::Map(map), Samples::U16(v)) => {
                for (o, p) in out.iter_mut().zip(v.chunks_exact(3)) {
                    *o = map.get(&key16(p)).copied().unwrap_or(0);
                }
            }
            (Lookup::Map(map), Samples::F32(v)) => {
                for (o, p) in out.iter_mut().zip(v.chunks_exact(3)) {
                    *o = map.get(&key32(p)).copied().unwrap_or(0);
                }
            }
            _ => out.fill(0),
        }
    }
}

/// The set bits of a 2²⁴-bit colour bitmap as colours in ascending order, and per 64-bit word
/// the count of colours before it (the rank that turns a colour into its table index).
fn ranked_colours(words: &[u64]) -> (Vec<u32>, Vec<[u8; 3]>) {
    let mut rank = Vec::with_capacity(words.len());
    let mut colours = Vec::new();
    let mut total = 0u32;
    for (w, &bits) in words.iter().enumerate() {
        rank.push(total);
        total += bits.count_ones();
        let mut b = bits;
        while b != 0 {
            let k = (w << 6) | b.trailing_zeros() as usize;
            colours.push([(k >> 16) as u8, (k >> 8) as u8, k as u8]);
            b &= b - 1;
        }
    }
    (rank, colours)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb8_linear_is_the_computed_conversion() {
        let c = Colours::U8((0..=255u8).map(|v| [v, 255 - v, v / 2]).collect());
        for i in 0..256 {
            let Colours::U8(v) = &c else { unreachable!() };
            let unit = v[i].map(|x| x as f64 / 255.0);
            assert_eq!(
                c.linear(i, Encoding::Srgb),
                (Encoding::Srgb.rgb_to_linear(unit), false)
            );
        }
    }
}
