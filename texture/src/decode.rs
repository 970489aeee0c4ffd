//! Decoding texture files into RGB(A) samples at their stored depth.
//!
//! PNG, TIFF and JPEG go through the `image` crate, OpenEXR through `exr`. The dimensions are
//! read from the header first ([`probe`]) so that a pixel limit is enforced before the pixel data
//! is decoded or any buffer of that size is allocated. Grey images are expanded to RGB; a palette
//! PNG is expanded by the decoder. Nothing here panics on malformed input: decoders are also run
//! under `catch_unwind`, so a decoder bug on hostile bytes becomes a [`TextureError::Decode`].

use crate::error::TextureError;
use serde::Serialize;
use std::io::Cursor;
use std::panic::{catch_unwind, AssertUnwindSafe};
use uplift_spectral::colour::Encoding;

/// Container format of an input texture.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum InputFormat {
    /// Portable Network Graphics (8 or 16 bits per channel).
    Png,
    /// JPEG (8 bits per channel).
    Jpeg,
    /// TIFF (8 or 16 bits per channel, or 32-bit float).
    Tiff,
    /// OpenEXR (half, float or uint channels `R`, `G`, `B` and optionally `A`).
    Exr,
}

impl InputFormat {
    /// Lower-case name (`png`, `jpeg`, `tiff`, `exr`).
    pub fn name(self) -> &'static str {
        match self {
            InputFormat::Png => "png",
            InputFormat::Jpeg => "jpeg",
            InputFormat::Tiff => "tiff",
            InputFormat::Exr => "exr",
        }
    }
}

/// The samples of one or more channels of an image, interleaved, at their stored depth.
#[derive(Clone, Debug, PartialEq)]
pub enum Interleaved {
    /// 8-bit integers (0–255).
    U8(Vec<u8>),
    /// 16-bit integers (0–65535).
    U16(Vec<u16>),
    /// 32-bit floats (OpenEXR half and float, float TIFF).
    F32(Vec<f32>),
}

impl Interleaved {
    /// Number of samples.
    pub fn len(&self) -> usize {
        match self {
            Interleaved::U8(v) => v.len(),
            Interleaved::U16(v) => v.len(),
            Interleaved::F32(v) => v.len(),
        }
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Bits per sample as stored (8, 16 or 32).
    pub fn bits(&self) -> u32 {
        match self {
            Interleaved::U8(_) => 8,
            Interleaved::U16(_) => 16,
            Interleaved::F32(_) => 32,
        }
    }

    /// Sample `i` as a fraction of the full scale (integers divided by their maximum, floats as is).
    #[inline]
    pub fn unit(&self, i: usize) -> f32 {
        match self {
            Interleaved::U8(v) => v[i] as f32 / 255.0,
            Interleaved::U16(v) => v[i] as f32 / 65535.0,
            Interleaved::F32(v) => v[i],
        }
    }

    /// Sample `i` rounded to 8 bits (floats clamped to `[0, 1]` first, NaN → 0).
    #[inline]
    pub fn to_u8(&self, i: usize) -> u8 {
        match self {
            Interleaved::U8(v) => v[i],
            Interleaved::U16(v) => ((v[i] as u32 + 128) / 257) as u8,
            Interleaved::F32(v) => {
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

/// A decoded texture: RGB and optional alpha, with the encoding its format implies.
#[derive(Clone, Debug)]
pub struct DecodedImage {
    /// Width in pixels (> 0).
    pub width: u32,
    /// Height in pixels (> 0).
    pub height: u32,
    /// Container format it came from.
    pub format: InputFormat,
    /// Interleaved RGB, `3 · width · height` samples, row by row from the top.
    pub rgb: Interleaved,
    /// Alpha, `width · height` samples of the same depth, when the file has it.
    pub alpha: Option<Interleaved>,
    /// The encoding of the stored values: sRGB for integer samples (PNG, TIFF, JPEG), linear for
    /// float samples (OpenEXR, float TIFF). Callers may override it.
    pub encoding: Encoding,
}

impl DecodedImage {
    /// Number of pixels.
    pub fn pixels(&self) -> u64 {
        self.width as u64 * self.height as u64
    }
}

/// Default cap on the pixel count of a texture: 8192 × 8192.
pub const DEFAULT_MAX_PIXELS: u64 = 8192 * 8192;

fn sniff(bytes: &[u8], name_hint: &str) -> Result<InputFormat, TextureError> {
    if bytes.is_empty() {
        return Err(TextureError::Decode {
            name: name_hint.to_string(),
            message: "the file is empty".into(),
        });
    }
    if bytes.starts_with(&[0x76, 0x2f, 0x31, 0x01]) {
        return Ok(InputFormat::Exr);
    }
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        return Ok(InputFormat::Png);
    }
    if bytes.starts_with(&[0xff, 0xd8, 0xff]) {
        return Ok(InputFormat::Jpeg);
    }
    if bytes.starts_with(b"II*\0")
        || bytes.starts_with(b"MM\0*")
        || bytes.starts_with(b"II+\0")
        || bytes.starts_with(b"MM\0+")
    {
        return Ok(InputFormat::Tiff);
    }
    let ext = std::path::Path::new(name_hint)
        .extension()
        .and_then(|e| e.to_str())
        .map(|e| e.to_ascii_lowercase())
        .unwrap_or_default();
    let known = ["png", "jpg", "jpeg", "tif", "tiff", "exr"];
    let what = if known.contains(&ext.as_str()) {
        format!("its name says .{ext} but its content is not a {ext} file (wrong signature)")
    } else {
        "not a PNG, JPEG, TIFF or OpenEXR file (no known signature)".to_string()
    };
    Err(TextureError::Unsupported {
        name: name_hint.to_string(),
        message: what,
    })
}

fn decode_error(name: &str, message: impl std::fmt::Display) -> TextureError {
    TextureError::Decode {
        name: name.to_string(),
        message: message.to_string(),
    }
}

fn panic_message(p: Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "decoder failure".to_string()
    }
}

/// Runs a decoder step, turning a panic inside a third-party decoder into a decode error.
pub(crate) fn guarded<T>(
    name: &str,
    f: impl FnOnce() -> Result<T, TextureError>,
) -> Result<T, TextureError> {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(r) => r,
        Err(p) => Err(decode_error(
            name,
            format!("decoder failed on malformed data: {}", panic_message(p)),
        )),
    }
}

fn image_format(f: InputFormat) -> image::ImageFormat {
    match f {
        InputFormat::Png => image::ImageFormat::Png,
        InputFormat::Jpeg => image::ImageFormat::Jpeg,
        _ => image::ImageFormat::Tiff,
    }
}

fn image_error(name: &str, e: image::ImageError) -> TextureError {
    match e {
        image::ImageError::Unsupported(u) => TextureError::Unsupported {
            name: name.to_string(),
            message: u.to_string(),
        },
        image::ImageError::Limits(l) => TextureError::TooLarge {
            name: name.to_string(),
            message: l.to_string(),
        },
        other => decode_error(name, other),
    }
}

fn exr_error(name: &str, e: exr::error::Error) -> TextureError {
    match e {
        exr::error::Error::NotSupported(m) => TextureError::Unsupported {
            name: name.to_string(),
            message: m.to_string(),
        },
        other => decode_error(name, other),
    }
}

/// Reads the format and dimensions from the header only (no pixel data is decoded).
pub fn probe(bytes: &[u8], name_hint: &str) -> Result<(InputFormat, u32, u32), TextureError> {
    let format = sniff(bytes, name_hint)?;
    guarded(name_hint, || {
        let (w, h) = match format {
            InputFormat::Exr => {
                let meta = exr::meta::MetaData::read_from_buffered(Cursor::new(bytes), false)
                    .map_err(|e| exr_error(name_hint, e))?;
                let header = meta
                    .headers
                    .first()
                    .ok_or_else(|| decode_error(name_hint, "OpenEXR file without a header"))?;
                let s = header.layer_size;
                let w = u32::try_from(s.width())
                    .map_err(|_| decode_error(name_hint, "width out of range"))?;
                let h = u32::try_from(s.height())
                    .map_err(|_| decode_error(name_hint, "height out of range"))?;
                (w, h)
            }
            _ => image::ImageReader::with_format(Cursor::new(bytes), image_format(format))
                .into_dimensions()
                .map_err(|e| image_error(name_hint, e))?,
        };
        Ok((format, w, h))
    })
}

/// Checks `width × height` against `max_pixels` (and against zero).
pub(crate) fn check_size(name: &str, w: u32, h: u32, max_pixels: u64) -> Result<(), TextureError> {
    if w == 0 || h == 0 {
        return Err(decode_error(
            name,
            format!("the image is empty ({w} × {h} pixels)"),
        ));
    }
    let n = w as u64 * h as u64;
    if n > max_pixels {
        return Err(TextureError::TooLarge {
            name: name.to_string(),
            message: format!("{w} × {h} = {n} pixels exceeds the limit of {max_pixels} pixels"),
        });
    }
    Ok(())
}

/// Decodes a texture held in memory, with the default pixel limit ([`DEFAULT_MAX_PIXELS`]).
///
/// `name_hint` (a file name) is only used in messages and, when the content has no known
/// signature, to say what the file claimed to be. RGB(A) is kept at its stored depth.
pub fn decode(bytes: &[u8], name_hint: &str) -> Result<DecodedImage, TextureError> {
    decode_limited(bytes, name_hint, DEFAULT_MAX_PIXELS)
}

/// [`decode`] with an explicit pixel limit, checked on the header before any pixel is decoded.
pub fn decode_limited(
    bytes: &[u8],
    name_hint: &str,
    max_pixels: u64,
) -> Result<DecodedImage, TextureError> {
    let (format, w, h) = probe(bytes, name_hint)?;
    check_size(name_hint, w, h, max_pixels)?;
    if format == InputFormat::Png {
        // Before the decoder allocates the whole image: is there data enough to fill it?
        crate::png_data::check(bytes).map_err(|m| decode_error(name_hint, m))?;
    }
    guarded(name_hint, || match format {
        InputFormat::Exr => decode_exr(bytes, name_hint, w, h),
        _ => decode_image(bytes, name_hint, format, w, h),
    })
}

fn decode_image(
    bytes: &[u8],
    name: &str,
    format: InputFormat,
    w: u32,
    h: u32,
) -> Result<DecodedImage, TextureError> {
    let mut reader = image::ImageReader::with_format(Cursor::new(bytes), image_format(format));
    let mut limits = image::Limits::default();
    limits.max_image_width = Some(w);
    limits.max_image_height = Some(h);
    // The decoded buffer (at most 4 channels of 4 bytes) plus the decoders' working memory.
    limits.max_alloc = Some(w as u64 * h as u64 * 16 + (64 << 20));
    reader.limits(limits);
    let img = reader.decode().map_err(|e| image_error(name, e))?;
    if img.width() != w || img.height() != h {
        return Err(decode_error(name, "decoded size differs from the header's"));
    }
    use image::DynamicImage as D;
    let (rgb, alpha) = match img {
        D::ImageRgb8(b) => (Interleaved::U8(b.into_raw()), None),
        D::ImageRgba8(b) => {
            let (c, a) = split_alpha(b.into_raw());
            (Interleaved::U8(c), Some(Interleaved::U8(a)))
        }
        D::ImageLuma8(b) => (Interleaved::U8(grey(b.into_raw())), None),
        D::ImageLumaA8(b) => {
            let (c, a) = split_grey_alpha(b.into_raw());
            (Interleaved::U8(c), Some(Interleaved::U8(a)))
        }
        D::ImageRgb16(b) => (Interleaved::U16(b.into_raw()), None),
        D::ImageRgba16(b) => {
            let (c, a) = split_alpha(b.into_raw());
            (Interleaved::U16(c), Some(Interleaved::U16(a)))
        }
        D::ImageLuma16(b) => (Interleaved::U16(grey(b.into_raw())), None),
        D::ImageLumaA16(b) => {
            let (c, a) = split_grey_alpha(b.into_raw());
            (Interleaved::U16(c), Some(Interleaved::U16(a)))
        }
        D::ImageRgb32F(b) => (Interleaved::F32(b.into_raw()), None),
        D::ImageRgba32F(b) => {
            let (c, a) = split_alpha(b.into_raw());
            (Interleaved::F32(c), Some(Interleaved::F32(a)))
        }
        other => {
            if other.color().has_alpha() {
                let (c, a) = split_alpha(other.into_rgba32f().into_raw());
                (Interleaved::F32(c), Some(Interleaved::F32(a)))
            } else {
                (Interleaved::F32(other.into_rgb32f().into_raw()), None)
            }
        }
    };
    let encoding = if matches!(rgb, Interleaved::F32(_)) {
        Encoding::Linear
    } else {
        Encoding::Srgb
    };
    Ok(DecodedImage {
        width: w,
        height: h,
        format,
        rgb,
        alpha,
        encoding,
    })
}

fn split_alpha<T: Copy>(rgba: Vec<T>) -> (Vec<T>, Vec<T>) {
    let n = rgba.len() / 4;
    let mut rgb = Vec::with_capacity(3 * n);
    let mut a = Vec::with_capacity(n);
    for p in rgba.chunks_exact(4) {
        rgb.extend_from_slice(&p[..3]);
        a.push(p[3]);
    }
    (rgb, a)
}

fn grey<T: Copy>(l: Vec<T>) -> Vec<T> {
    let mut rgb = Vec::with_capacity(3 * l.len());
    for v in l {
        rgb.extend_from_slice(&[v, v, v]);
    }
    rgb
}

fn split_grey_alpha<T: Copy>(la: Vec<T>) -> (Vec<T>, Vec<T>) {
    let n = la.len() / 2;
    let mut rgb = Vec::with_capacity(3 * n);
    let mut a = Vec::with_capacity(n);
    for p in la.chunks_exact(2) {
        rgb.extend_from_slice(&[p[0], p[0], p[0]]);
        a.push(p[1]);
    }
    (rgb, a)
}

/// Pixel storage while reading an OpenEXR: interleaved RGB plus alpha.
struct ExrPixels {
    width: usize,
    rgb: Vec<f32>,
    alpha: Option<Vec<f32>>,
}

fn decode_exr(bytes: &[u8], name: &str, w: u32, h: u32) -> Result<DecodedImage, TextureError> {
    use exr::prelude::{read, MetaData, ReadChannels, ReadLayers, ReadSpecificChannel, Vec2};
    let meta =
        MetaData::read_from_buffered(Cursor::new(bytes), false).map_err(|e| exr_error(name, e))?;
    let header = meta
        .headers
        .first()
        .ok_or_else(|| decode_error(name, "OpenEXR file without a header"))?;
    if header.deep {
        return Err(TextureError::Unsupported {
            name: name.to_string(),
            message: "deep OpenEXR data".into(),
        });
    }
    let names = channel_names(header);
    for c in ["R", "G", "B"] {
        if !names.iter().any(|n| n == c) {
            return Err(TextureError::Unsupported {
                name: name.to_string(),
                message: format!(
                    "OpenEXR without an {c} channel (channels: {}); need R, G, B and optionally A",
                    if names.is_empty() {
                        "none".to_string()
                    } else {
                        names.join(", ")
                    }
                ),
            });
        }
    }
    if header
        .channels
        .list
        .iter()
        .any(|c| c.sampling != Vec2(1, 1))
    {
        return Err(TextureError::Unsupported {
            name: name.to_string(),
            message: "subsampled OpenEXR channels".into(),
        });
    }
    let has_alpha = names.iter().any(|n| n == "A");
    let image = read()
        .no_deep_data()
        .largest_resolution_level()
        .specific_channels()
        .required("R")
        .required("G")
        .required("B")
        .optional("A", 1.0f32)
        .collect_pixels(
            move |size: Vec2<usize>, _| ExrPixels {
                width: size.width(),
                rgb: vec![0.0; size.area() * 3],
                alpha: has_alpha.then(|| vec![1.0; size.area()]),
            },
            |px: &mut ExrPixels, pos: Vec2<usize>, (r, g, b, a): (f32, f32, f32, f32)| {
                let i = pos.y() * px.width + pos.x();
                if let Some(c) = px.rgb.get_mut(3 * i..3 * i + 3) {
                    c.copy_from_slice(&[r, g, b]);
                }
                if let Some(v) = px.alpha.as_mut().and_then(|al| al.get_mut(i)) {
                    *v = a;
                }
            },
        )
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .map_err(|e| exr_error(name, e))?;
    let size = image.layer_data.size;
    if size.width() != w as usize || size.height() != h as usize {
        return Err(decode_error(name, "layer size differs from the header's"));
    }
    let px = image.layer_data.channel_data.pixels;
    Ok(DecodedImage {
        width: w,
        height: h,
        format: InputFormat::Exr,
        rgb: Interleaved::F32(px.rgb),
        alpha: px.alpha.map(Interleaved::F32),
        encoding: uplift_spectral::colour::Encoding::Linear,
    })
}

/// The channel names of an OpenEXR header, in their stored order.
pub fn channel_names(header: &exr::meta::header::Header) -> Vec<String> {
    header
        .channels
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect()
}
