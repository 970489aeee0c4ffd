//! RGB encodings: the sRGB transfer curve, linear values, and the unit-cube check.

use serde::{Deserialize, Serialize};

/// sRGB transfer function (IEC 61966-2-1), linear → encoded.
#[inline]
pub fn srgb_encode(c: f64) -> f64 {
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// sRGB transfer function (IEC 61966-2-1), encoded → linear.
#[inline]
pub fn srgb_decode(c: f64) -> f64 {
    if c <= 0.040_45 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// How the numbers of an RGB triple relate to light: as stored in 8-bit textures or linear.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// Values in [0, 1] through the sRGB transfer curve (PNG, TIFF, JPEG).
    #[default]
    Srgb,
    /// Linear values in [0, 1] (OpenEXR, renderers).
    Linear,
}

impl Encoding {
    /// Converts one channel value to linear.
    #[inline]
    pub fn to_linear(self, v: f64) -> f64 {
        match self {
            Encoding::Srgb => srgb_decode(v),
            Encoding::Linear => v,
        }
    }

    /// Linear RGB of a triple in `[0, 1]` written with this encoding, clamped into the unit
    /// cube: the one "RGB with this encoding → linear RGB" conversion of queries and textures.
    #[inline]
    pub fn rgb_to_linear(self, rgb: [f64; 3]) -> [f64; 3] {
        rgb.map(|v| self.to_linear(v).clamp(0.0, 1.0))
    }
}

/// An RGB triple that is not a colour of the unit cube.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RgbError {
    #[error("channel {channel} is not a number ({value})")]
    NotFinite { channel: &'static str, value: f64 },
    #[error("channel {channel} = {value} lies outside [0, 1]")]
    OutOfRange { channel: &'static str, value: f64 },
}

/// Checks that every channel is finite and inside `[0, 1]`.
pub fn check_rgb(rgb: [f64; 3]) -> Result<[f64; 3], RgbError> {
    for (v, channel) in rgb.iter().zip(["r", "g", "b"]) {
        if !v.is_finite() {
            return Err(RgbError::NotFinite { channel, value: *v });
        }
        if !(0.0..=1.0).contains(v) {
            return Err(RgbError::OutOfRange { channel, value: *v });
        }
    }
    Ok(rgb)
}
