//! Colorimetry, the conventions the whole project uses: CIE 1931 2° observer, the CIE illuminants the
//! `colorimetry` crate ships, reflectance → XYZ → linear RGB, the sRGB curve, CIELAB, ΔE76, CIEDE2000.
//!
//! All sums are taken on the 5 nm grid of [`crate::spectrum`]. Tristimulus values are normalised so
//! the perfect white (ρ = 1) has Y = 1 under every illuminant:
//!
//! `X = Σ ρ(λ) x̄(λ) S(λ) / Σ ȳ(λ) S(λ)` (and alike for Y, Z).
//!
//! RGB matrices are built from the space's primaries and the white point *computed from the
//! space's white light on this grid* (the spectral D65; CIE daylight at 6000 K, the ACES "D60",
//! for the ACES spaces), so ρ = 1 maps to RGB (1, 1, 1) to rounding.

mod colorimeter;
mod encoding;
mod illuminant;
mod lab;
mod observer;
mod space;
#[cfg(test)]
mod tests;

pub use colorimeter::Colorimeter;
pub use encoding::{
    check_rgb, srgb_decode, srgb_encode, Encoding, RgbError, RgbForm, UnknownEncoding,
};
pub use illuminant::{Illuminant, UnknownIlluminant};
pub use lab::{delta_e2000, delta_e76, Lab};
pub use observer::CIE1931;
pub use space::{colour_space, Gamut, RgbSpace};
