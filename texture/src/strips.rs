//! Where the pixels come from, a strip of rows at a time ([`Pixels`]): a decoded image in memory,
//! or a PNG decoded row by row (twice: once for the distinct colours, once to encode), so that a
//! PNG texture is never held in memory whole.
//!
//! Only non-interlaced PNGs stream: an Adam7 PNG delivers its rows in seven passes, so it (like
//! JPEG, TIFF and OpenEXR, whose decoders here return whole images) is decoded whole first.
//! Both sources deliver the same samples as [`crate::decode()`]: the PNG is read with the `png`
//! crate's `EXPAND` transformation, as the `image` crate reads it, grey is expanded to RGB and
//! alpha split off the same way.

use crate::decode::{self, DecodedImage, InputFormat, Interleaved};
use crate::error::TextureError;
use std::fs::File;
use std::io::{BufRead, BufReader, Cursor, Seek};
use std::path::Path;
use std::time::Instant;
use uplift_spectral::colour::Encoding;

/// Samples of one or more channels, interleaved, borrowed at their stored depth.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Samples<'a> {
    U8(&'a [u8]),
    U16(&'a [u16]),
    F32(&'a [f32]),
}

impl Samples<'_> {
    /// Sample `i` rounded to 8 bits (as [`Interleaved::to_u8`]).
    #[inline]
    pub(crate) fn to_u8(self, i: usize) -> u8 {
        match self {
            Samples::U8(v) => v[i],
            Samples::U16(v) => ((v[i] as u32 + 128) / 257) as u8,
            Samples::F32(v) => {
                let x = v[i];
                if x.is_nan() {
                    0
                } else {
                    (x.clamp(0.0, 1.0) * 255.0).round() as u8
                }
            }
        }
    }
}

impl Interleaved {
    /// Samples `from..to` borrowed.
    pub(crate) fn slice(&self, from: usize, to: usize) -> Samples<'_> {
        match self {
            Interleaved::U8(v) => Samples::U8(&v[from..to]),
            Interleaved::U16(v) => Samples::U16(&v[from..to]),
            Interleaved::F32(v) => Samples::F32(&v[from..to]),
        }
    }
}

/// Rows `y0 .. y0 + rows` of an image: interleaved RGB and, when the image has it, alpha.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Strip<'a> {
    /// First row.
    pub y0: usize,
    /// Number of rows.
    pub rows: usize,
    /// `3 · width · rows` samples.
    pub rgb: Samples<'a>,
    /// `width · rows` samples.
    pub alpha: Option<Samples<'a>>,
}

/// What a source says about its image before any pixel is read.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Info {
    pub width: u32,
    pub height: u32,
    pub format: InputFormat,
    /// Bits per stored sample (8, 16 or 32).
    pub bits: u32,
    pub alpha: bool,
    /// The encoding the format implies.
    pub encoding: Encoding,
}

/// Where a streamed PNG's bytes are.
#[derive(Clone, Copy)]
pub(crate) enum PngInput<'a> {
    /// In memory (an upload).
    Bytes(&'a [u8]),
    /// In a file, opened again for every pass (so that it is never read into memory whole).
    File(&'a Path),
}

/// A source of pixel strips.
pub(crate) enum Pixels<'a> {
    /// A decoded image in memory.
    Whole(&'a DecodedImage),
    /// A non-interlaced PNG, decoded row by row on every pass.
    Png {
        input: PngInput<'a>,
        name: &'a str,
        info: Info,
    },
}

impl<'a> Pixels<'a> {
    /// A streaming source when `input` is a non-interlaced PNG the `image` crate would decode to
    /// 8 or 16 bits per sample; `None` otherwise (decode it whole). Reads the header only.
    pub(crate) fn png(input: PngInput<'a>, name: &'a str) -> Option<Pixels<'a>> {
        let info = match input {
            PngInput::Bytes(b) => png_info(Cursor::new(b))?,
            PngInput::File(p) => png_info(BufReader::new(File::open(p).ok()?))?,
        };
        Some(Pixels::Png { input, name, info })
    }

    /// The image's size, format and depth.
    pub(crate) fn info(&self) -> Info {
        match self {
            Pixels::Whole(im) => Info {
                width: im.width,
                height: im.height,
                format: im.format,
                bits: im.rgb.bits(),
                alpha: im.alpha.is_some(),
                encoding: im.encoding,
            },
            Pixels::Png { info, .. } => *info,
        }
    }

    /// Calls `f` on every strip of `rows` rows (the last one may be shorter), top to bottom; the
    /// seconds spent decoding (0 for an image in memory).
    pub(crate) fn for_each_strip(
        &self,
        rows: usize,
        mut f: impl FnMut(Strip) -> Result<(), TextureError>,
    ) -> Result<f64, TextureError> {
        let rows = rows.max(1);
        match self {
            Pixels::Whole(im) => {
                let w = im.width as usize;
                let h = im.height as usize;
                let mut y0 = 0;
                while y0 < h {
                    let n = rows.min(h - y0);
                    f(Strip {
                        y0,
                        rows: n,
                        rgb: im.rgb.slice(3 * w * y0, 3 * w * (y0 + n)),
                        alpha: im.alpha.as_ref().map(|a| a.slice(w * y0, w * (y0 + n))),
                    })?;
                    y0 += n;
                }
                Ok(0.0)
            }
            Pixels::Png { input, name, info } => match input {
                PngInput::Bytes(b) => png_strips(Cursor::new(*b), name, info, rows, f),
                PngInput::File(p) => {
                    let file = File::open(p).map_err(|e| TextureError::Io {
                        path: p.to_path_buf(),
                        source: e,
                    })?;
                    png_strips(BufReader::with_capacity(1 << 20, file), name, info, rows, f)
                }
            },
        }
    }
}

/// The size and depth of a PNG that can stream (non-interlaced, 8 or 16 bits after `EXPAND`).
fn png_info<R: BufRead + Seek>(r: R) -> Option<Info> {
    let mut head = [0u8; 8];
    let mut r = r;
    r.read_exact(&mut head).ok()?;
    if &head != b"\x89PNG\r\n\x1a\n" {
        return None;
    }
    r.rewind().ok()?;
    let mut d = png::Decoder::new(r);
    d.set_transformations(png::Transformations::EXPAND);
    let reader = d.read_info().ok()?;
    if reader.info().interlaced {
        return None;
    }
    let (colour, depth) = reader.output_color_type();
    let bits = match depth {
        png::BitDepth::Eight => 8,
        png::BitDepth::Sixteen => 16,
        _ => return None,
    };
    let alpha = match colour {
        png::ColorType::Rgb | png::ColorType::Grayscale => false,
        png::ColorType::Rgba | png::ColorType::GrayscaleAlpha => true,
        png::ColorType::Indexed => return None,
    };
    Some(Info {
        width: reader.info().width,
        height: reader.info().height,
        format: InputFormat::Png,
        bits,
        alpha,
        encoding: Encoding::Srgb,
    })
}

/// Decodes the PNG row by row and hands out strips of `rows` rows.
fn png_strips<R: BufRead + Seek>(
    source: R,
    name: &str,
    info: &Info,
    rows: usize,
    mut f: impl FnMut(Strip) -> Result<(), TextureError>,
) -> Result<f64, TextureError> {
    let t = Instant::now();
    let mut outside = 0.0;
    let err = |e: png::DecodingError| TextureError::Decode {
        name: name.to_string(),
        message: e.to_string(),
    };
    let mut d = png::Decoder::new(source);
    d.set_transformations(png::Transformations::EXPAND);
    let mut reader = decode::guarded(name, || d.read_info().map_err(err))?;
    let (colour, _) = reader.output_color_type();
    let grey = matches!(
        colour,
        png::ColorType::Grayscale | png::ColorType::GrayscaleAlpha
    );
    let w = info.width as usize;
    let h = info.height as usize;
    let mut line = vec![0u8; reader.output_line_size(info.width).unwrap_or(0)];
    let cap = rows.min(h);
    let mut rgb = Channels::new(info.bits, 3 * w * cap);
    let mut alpha = info.alpha.then(|| Channels::new(info.bits, w * cap));
    let mut y0 = 0;
    while y0 < h {
        let n = rows.min(h - y0);
        rgb.clear();
        if let Some(a) = alpha.as_mut() {
            a.clear()
        }
        for _ in 0..n {
            let got = decode::guarded(name, || reader.read_row(&mut line).map_err(err))?;
            if got.is_none() {
                return Err(TextureError::Decode {
                    name: name.to_string(),
                    message: "the image data ends early".into(),
                });
            }
            rgb.push_row(&line, grey, alpha.as_mut());
        }
        if y0 + n == h {
            // The rest of the file must be whole too, as the whole-image decoder requires.
            decode::guarded(name, || reader.finish().map_err(err))?;
        }
        let t = Instant::now();
        f(Strip {
            y0,
            rows: n,
            rgb: rgb.samples(),
            alpha: alpha.as_ref().map(Channels::samples),
        })?;
        outside += t.elapsed().as_secs_f64();
        y0 += n;
    }
    Ok(t.elapsed().as_secs_f64() - outside)
}

/// A strip's samples while it is being filled from decoded PNG rows.
enum Channels {
    U8(Vec<u8>),
    U16(Vec<u16>),
}

impl Channels {
    fn new(bits: u32, capacity: usize) -> Channels {
        if bits == 16 {
            Channels::U16(Vec::with_capacity(capacity))
        } else {
            Channels::U8(Vec::with_capacity(capacity))
        }
    }

    fn clear(&mut self) {
        match self {
            Channels::U8(v) => v.clear(),
            Channels::U16(v) => v.clear(),
        }
    }

    fn samples(&self) -> Samples<'_> {
        match self {
            Channels::U8(v) => Samples::U8(v),
            Channels::U16(v) => Samples::U16(v),
        }
    }

    /// Appends one decoded row (grey or RGB, with alpha when `alpha` is given) as RGB here and
    /// alpha there: the same split as [`crate::decode()`] makes.
    fn push_row(&mut self, line: &[u8], grey: bool, mut alpha: Option<&mut Channels>) {
        let colour = if grey { 1 } else { 3 };
        let per = colour + alpha.is_some() as usize;
        match self {
            Channels::U8(v) => {
                for p in line.chunks_exact(per) {
                    if grey {
                        v.extend_from_slice(&[p[0], p[0], p[0]]);
                    } else {
                        v.extend_from_slice(&p[..3]);
                    }
                    if let Some(Channels::U8(a)) = alpha.as_deref_mut() {
                        a.push(p[colour]);
                    }
                }
            }
            Channels::U16(v) => {
                let s = |p: &[u8], k: usize| u16::from_be_bytes([p[2 * k], p[2 * k + 1]]);
                for p in line.chunks_exact(2 * per) {
                    if grey {
                        let g = s(p, 0);
                        v.extend_from_slice(&[g, g, g]);
                    } else {
                        v.extend_from_slice(&[s(p, 0), s(p, 1), s(p, 2)]);
                    }
                    if let Some(Channels::U16(a)) = alpha.as_deref_mut() {
                        a.push(s(p, colour));
                    }
                }
            }
        }
    }
}

/// The pixel source for `bytes`: with `stream`, streaming for a PNG that allows it, else the
/// image decoded whole (into `whole`, which must outlive the source). Checks the size against
/// `max_pixels` first.
pub(crate) fn open<'a>(
    bytes: &'a [u8],
    name: &'a str,
    max_pixels: u64,
    stream: bool,
    whole: &'a mut Option<DecodedImage>,
) -> Result<Pixels<'a>, TextureError> {
    let (_, w, h) = decode::probe(bytes, name)?;
    decode::check_size(name, w, h, max_pixels)?;
    if let Some(p) = stream
        .then(|| Pixels::png(PngInput::Bytes(bytes), name))
        .flatten()
    {
        let i = p.info();
        if i.width == w && i.height == h {
            return Ok(p);
        }
    }
    let image = whole.insert(decode::decode_limited(bytes, name, max_pixels)?);
    Ok(Pixels::Whole(image))
}

/// A streaming source for the PNG file `path` (checked against `max_pixels`), or `None` when the
/// file is not a PNG that can stream.
pub(crate) fn open_png_file<'a>(
    path: &'a Path,
    name: &'a str,
    max_pixels: u64,
) -> Result<Option<Pixels<'a>>, TextureError> {
    match Pixels::png(PngInput::File(path), name) {
        Some(p) => {
            let i = p.info();
            decode::check_size(name, i.width, i.height, max_pixels)?;
            Ok(Some(p))
        }
        None => Ok(None),
    }
}
