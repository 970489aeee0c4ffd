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

use crate::spectrum::{Samples, N_SAMPLES};
use colorimetry::illuminant::CieIlluminant;
use colorimetry::observer::Observer;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::sync::LazyLock;

mod space;
pub use space::{colour_space, Gamut, RgbSpace};

/// Colour matching functions of the CIE 1931 2° observer on the 5 nm grid: `[x̄, ȳ, z̄]` per sample.
pub static CIE1931: LazyLock<[[f64; 3]; N_SAMPLES]> = LazyLock::new(|| {
    std::array::from_fn(|i| {
        let nm = 380 + 5 * i;
        Observer::Cie1931
            .xyz_at_wavelength(nm)
            .map(|xyz| xyz.to_array())
            .unwrap_or([0.0; 3])
    })
});

/// A spectral light source on the 5 nm grid, with the name users type (`D65`, `F11`, `LED-B1`, …).
#[derive(Clone, Debug)]
pub struct Illuminant {
    /// Canonical name, e.g. `F11` (the thesis's `FL11` is accepted on input).
    pub name: &'static str,
    /// Relative spectral power on the 5 nm grid.
    pub spd: Samples,
}

/// Canonical names of every illuminant this build ships, in a stable order.
const ILLUMINANTS: &[(&str, CieIlluminant)] = &[
    ("D65", CieIlluminant::D65),
    ("D50", CieIlluminant::D50),
    ("E", CieIlluminant::E),
    ("A", CieIlluminant::A),
    ("F1", CieIlluminant::F1),
    ("F2", CieIlluminant::F2),
    ("F3", CieIlluminant::F3),
    ("F4", CieIlluminant::F4),
    ("F5", CieIlluminant::F5),
    ("F6", CieIlluminant::F6),
    ("F7", CieIlluminant::F7),
    ("F8", CieIlluminant::F8),
    ("F9", CieIlluminant::F9),
    ("F10", CieIlluminant::F10),
    ("F11", CieIlluminant::F11),
    ("F12", CieIlluminant::F12),
    ("F3.1", CieIlluminant::F3_1),
    ("F3.2", CieIlluminant::F3_2),
    ("F3.3", CieIlluminant::F3_3),
    ("F3.4", CieIlluminant::F3_4),
    ("F3.5", CieIlluminant::F3_5),
    ("F3.6", CieIlluminant::F3_6),
    ("F3.7", CieIlluminant::F3_7),
    ("F3.8", CieIlluminant::F3_8),
    ("F3.9", CieIlluminant::F3_9),
    ("F3.10", CieIlluminant::F3_10),
    ("F3.11", CieIlluminant::F3_11),
    ("F3.12", CieIlluminant::F3_12),
    ("F3.13", CieIlluminant::F3_13),
    ("F3.14", CieIlluminant::F3_14),
    ("F3.15", CieIlluminant::F3_15),
    ("LED-B1", CieIlluminant::LED_B1),
    ("LED-B2", CieIlluminant::LED_B2),
    ("LED-B3", CieIlluminant::LED_B3),
    ("LED-B4", CieIlluminant::LED_B4),
    ("LED-B5", CieIlluminant::LED_B5),
    ("LED-BH1", CieIlluminant::LED_BH1),
    ("LED-RGB1", CieIlluminant::LED_RGB1),
    ("LED-V1", CieIlluminant::LED_V1),
    ("LED-V2", CieIlluminant::LED_V2),
];

/// `FL11`, `fl-11`, `F11` → `F11`; `led_b1` → `LEDB1`: the key names are compared by.
fn name_key(name: &str) -> String {
    let mut k: String = name
        .chars()
        .filter(|c| c.is_ascii_alphanumeric())
        .map(|c| c.to_ascii_uppercase())
        .collect();
    if k.starts_with("FL") {
        k.remove(1);
    }
    k
}

/// An illuminant name that is not shipped.
#[derive(Debug, thiserror::Error)]
#[error("unknown illuminant {0:?}; known: {known}", known = Illuminant::names().join(", "))]
pub struct UnknownIlluminant(pub String);

impl Illuminant {
    /// Looks up a shipped illuminant by name; accepts `FL1`–`FL12` for `F1`–`F12`.
    pub fn by_name(name: &str) -> Result<Illuminant, UnknownIlluminant> {
        let key = name_key(name);
        ILLUMINANTS
            .iter()
            .find(|(n, _)| name_key(n) == key)
            .map(|(n, cie)| Self::from_cie(n, *cie))
            .ok_or_else(|| UnknownIlluminant(name.to_string()))
    }

    /// Every shipped illuminant.
    pub fn all() -> Vec<Illuminant> {
        ILLUMINANTS
            .iter()
            .map(|(n, c)| Self::from_cie(n, *c))
            .collect()
    }

    /// Canonical names of the shipped illuminants.
    pub fn names() -> Vec<&'static str> {
        ILLUMINANTS.iter().map(|(n, _)| *n).collect()
    }

    /// CIE D65, the white of the sRGB, P3 and Rec. 2020 spaces.
    pub fn d65() -> Illuminant {
        Self::from_cie("D65", CieIlluminant::D65)
    }

    /// CIE daylight at a correlated colour temperature of 6000 K (the D-series formula of CIE
    /// 15, sampled every 5 nm): the white of the ACES spaces, whose chromaticity (0.32169,
    /// 0.33780) is within 1.3e-4 of the ACES white point (0.32168, 0.33767), as the Academy
    /// derived it (TB-2018-001).
    pub fn d60() -> Illuminant {
        let one_nm = colorimetry::illuminant::Illuminant::d_illuminant(6000.0)
            .map(|d| d.as_ref().as_array().to_vec())
            .unwrap_or_default();
        let spd = std::array::from_fn(|i| one_nm.get(5 * i).copied().unwrap_or(0.0));
        Illuminant { name: "D60", spd }
    }

    /// Takes the crate's 1 nm data onto the 5 nm grid.
    ///
    /// Smooth sources (D, A, E, LED) are sampled every 5 nm. The fluorescent lamps carry their
    /// mercury lines as 1 nm spikes, so point samples would miss or overweight them; for those the
    /// 5 nm value is the 1 nm data under a triangular 5 nm bandpass (weights 1–5–1 over ±4 nm),
    /// which reproduces CIE's published 5 nm F tables (F2 at 405 nm: 15.69). Where the window
    /// would leave the range (380 and 780 nm) the point sample is used.
    fn from_cie(name: &'static str, cie: CieIlluminant) -> Illuminant {
        let one_nm: &colorimetry::spectrum::Spectrum = cie.illuminant().as_ref();
        let data = one_nm.as_array();
        let lines = name.starts_with('F');
        let spd = std::array::from_fn(|i| {
            let c = 5 * i;
            if !lines || c < 4 || c + 4 >= data.len() {
                return data[c];
            }
            (0..9)
                .map(|k| data[c + k - 4] * (5.0 - (k as f64 - 4.0).abs()))
                .sum::<f64>()
                / 25.0
        });
        Illuminant { name, spd }
    }
}

/// Reflectance → XYZ under one illuminant, with the weights `x̄S/Σȳ S` precomputed.
#[derive(Clone, Debug)]
pub struct Colorimeter {
    /// Name of the illuminant.
    pub illuminant: &'static str,
    weights: [[f64; N_SAMPLES]; 3],
    white: DVec3,
}

impl Colorimeter {
    /// Builds the weights for `illuminant` and the CIE 1931 2° observer.
    pub fn new(illuminant: &Illuminant) -> Colorimeter {
        let cmf = &*CIE1931;
        let norm: f64 = (0..N_SAMPLES).map(|i| cmf[i][1] * illuminant.spd[i]).sum();
        let weights =
            std::array::from_fn(|c| std::array::from_fn(|i| cmf[i][c] * illuminant.spd[i] / norm));
        let mut m = Colorimeter {
            illuminant: illuminant.name,
            weights,
            white: DVec3::ZERO,
        };
        m.white = m.xyz(&[1.0; N_SAMPLES]);
        m
    }

    /// Tristimulus values of a reflectance, with the perfect white at Y = 1.
    pub fn xyz(&self, reflectance: &[f64]) -> DVec3 {
        let w = &self.weights;
        let mut xyz = DVec3::ZERO;
        for (i, &r) in reflectance.iter().enumerate().take(N_SAMPLES) {
            xyz += r * DVec3::new(w[0][i], w[1][i], w[2][i]);
        }
        xyz
    }

    /// The same for a reflectance stored in `f32`.
    pub fn xyz_f32(&self, reflectance: &[f32]) -> DVec3 {
        let r: Vec<f64> = reflectance.iter().map(|&v| v as f64).collect();
        self.xyz(&r)
    }

    /// XYZ of the perfect white under this illuminant (Y = 1).
    pub fn white(&self) -> DVec3 {
        self.white
    }

    /// CIELAB of a reflectance relative to this illuminant's perfect white.
    pub fn lab(&self, reflectance: &[f64]) -> Lab {
        Lab::from_xyz(self.xyz(reflectance), self.white)
    }

    /// CIELAB of an `f32` reflectance relative to this illuminant's perfect white.
    pub fn lab_f32(&self, reflectance: &[f32]) -> Lab {
        Lab::from_xyz(self.xyz_f32(reflectance), self.white)
    }

    /// The weight functions `[x̄S, ȳS, z̄S] / Σȳ S`, one row per tristimulus value.
    pub fn weights(&self) -> &[[f64; N_SAMPLES]; 3] {
        &self.weights
    }
}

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
    /// Parses `srgb` or `linear`, or an OCIO colour space name ([`colour_space`]) for its
    /// encoding; [`Encoding::parse_for`] also checks the name's primaries.
    pub fn parse(text: &str) -> Option<Encoding> {
        match name_key(text).as_str() {
            "SRGB" | "ENCODED" => Some(Encoding::Srgb),
            "LINEAR" => Some(Encoding::Linear),
            _ => colour_space(text).map(|(_, e)| e),
        }
    }

    /// [`Encoding::parse`] for values of a model fitted in `gamut`: an OCIO colour space name
    /// in other primaries is an error (`lin_p3d65` numbers are not sRGB numbers), not a
    /// silent reinterpretation.
    pub fn parse_for(text: &str, gamut: Gamut) -> Result<Encoding, String> {
        if let Some((g, e)) = colour_space(text) {
            return if g == gamut {
                Ok(e)
            } else {
                Err(format!(
                    "colour space {text:?} has {} primaries, but the model is fitted in {}; \
                     convert the values or use a model fitted with --gamut {}",
                    g.name(),
                    gamut.name(),
                    g.name()
                ))
            };
        }
        Encoding::parse(text).ok_or_else(|| {
            format!(
                "unknown encoding {text:?}: use srgb or linear (or an OCIO colour space name: \
                 srgb_texture, lin_rec709, lin_p3d65, lin_rec2020, ACEScg, ACES2065-1)"
            )
        })
    }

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

/// A CIELAB colour.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lab {
    /// Lightness L*.
    pub l: f64,
    /// Red–green a*.
    pub a: f64,
    /// Yellow–blue b*.
    pub b: f64,
}

impl Lab {
    /// CIELAB of `xyz` relative to the white `white` (both with the same scale).
    pub fn from_xyz(xyz: DVec3, white: DVec3) -> Lab {
        const D: f64 = 6.0 / 29.0;
        let f = |t: f64| {
            if t > D * D * D {
                t.cbrt()
            } else {
                t / (3.0 * D * D) + 4.0 / 29.0
            }
        };
        let (fx, fy, fz) = (f(xyz.x / white.x), f(xyz.y / white.y), f(xyz.z / white.z));
        Lab {
            l: 116.0 * fy - 16.0,
            a: 500.0 * (fx - fy),
            b: 200.0 * (fy - fz),
        }
    }
}

/// CIE 1976 colour difference ΔE*ab: the Euclidean distance in CIELAB.
pub fn delta_e76(p: Lab, q: Lab) -> f64 {
    ((p.l - q.l).powi(2) + (p.a - q.a).powi(2) + (p.b - q.b).powi(2)).sqrt()
}

/// CIEDE2000 colour difference (kL = kC = kH = 1), after Sharma, Wu and Dalal (2005).
pub fn delta_e2000(p: Lab, q: Lab) -> f64 {
    use std::f64::consts::PI;
    let deg = PI / 180.0;
    let c1 = p.a.hypot(p.b);
    let c2 = q.a.hypot(q.b);
    let cbar = 0.5 * (c1 + c2);
    let c7 = cbar.powi(7);
    let g = 0.5 * (1.0 - (c7 / (c7 + 25f64.powi(7))).sqrt());
    let a1 = (1.0 + g) * p.a;
    let a2 = (1.0 + g) * q.a;
    let c1p = a1.hypot(p.b);
    let c2p = a2.hypot(q.b);
    let hue = |b: f64, a: f64| {
        if a == 0.0 && b == 0.0 {
            0.0
        } else {
            let h = b.atan2(a);
            if h < 0.0 {
                h + 2.0 * PI
            } else {
                h
            }
        }
    };
    let h1 = hue(p.b, a1);
    let h2 = hue(q.b, a2);
    let dl = q.l - p.l;
    let dc = c2p - c1p;
    let dh = if c1p * c2p == 0.0 {
        0.0
    } else {
        let d = h2 - h1;
        if d > PI {
            d - 2.0 * PI
        } else if d < -PI {
            d + 2.0 * PI
        } else {
            d
        }
    };
    let dhh = 2.0 * (c1p * c2p).sqrt() * (dh / 2.0).sin();
    let lbar = 0.5 * (p.l + q.l);
    let cbarp = 0.5 * (c1p + c2p);
    let hbar = if c1p * c2p == 0.0 {
        h1 + h2
    } else if (h1 - h2).abs() <= PI {
        0.5 * (h1 + h2)
    } else if h1 + h2 < 2.0 * PI {
        0.5 * (h1 + h2 + 2.0 * PI)
    } else {
        0.5 * (h1 + h2 - 2.0 * PI)
    };
    let t = 1.0 - 0.17 * (hbar - 30.0 * deg).cos()
        + 0.24 * (2.0 * hbar).cos()
        + 0.32 * (3.0 * hbar + 6.0 * deg).cos()
        - 0.20 * (4.0 * hbar - 63.0 * deg).cos();
    let dtheta = 30.0 * deg * (-((hbar / deg - 275.0) / 25.0).powi(2)).exp();
    let cbarp7 = cbarp.powi(7);
    let rc = 2.0 * (cbarp7 / (cbarp7 + 25f64.powi(7))).sqrt();
    let l50 = (lbar - 50.0).powi(2);
    let sl = 1.0 + 0.015 * l50 / (20.0 + l50).sqrt();
    let sc = 1.0 + 0.045 * cbarp;
    let sh = 1.0 + 0.015 * cbarp * t;
    let rt = -(2.0 * dtheta).sin() * rc;
    let (tl, tc, th) = (dl / sl, dc / sc, dhh / sh);
    (tl * tl + tc * tc + th * th + rt * tc * th).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn white_maps_to_rgb_one_in_every_gamut() {
        for g in Gamut::ALL {
            let s = RgbSpace::new(g);
            let rgb = s.rgb(&[1.0; N_SAMPLES]);
            assert!(
                (rgb - DVec3::ONE).abs().max_element() < 1e-12,
                "{g:?}: {rgb}"
            );
        }
    }

    #[test]
    fn perfect_white_has_y_one_under_every_illuminant() {
        for ill in Illuminant::all() {
            let c = Colorimeter::new(&ill);
            assert!((c.white().y - 1.0).abs() < 1e-12, "{}", ill.name);
            let lab = c.lab(&[1.0; N_SAMPLES]);
            assert!((lab.l - 100.0).abs() < 1e-9 && lab.a.abs() < 1e-9 && lab.b.abs() < 1e-9);
        }
    }

    #[test]
    fn illuminant_names_accept_fl_spelling() {
        assert_eq!(Illuminant::by_name("FL11").unwrap().name, "F11");
        assert_eq!(Illuminant::by_name("fl2").unwrap().name, "F2");
        assert_eq!(Illuminant::by_name("led_b1").unwrap().name, "LED-B1");
        assert_eq!(Illuminant::by_name("F3.12").unwrap().name, "F3.12");
        assert!(Illuminant::by_name("F13").is_err());
        assert!(Illuminant::all().len() >= 40);
    }

    #[test]
    fn srgb_curve_round_trips() {
        for i in 0..=1000 {
            let c = i as f64 / 1000.0;
            assert!((srgb_decode(srgb_encode(c)) - c).abs() < 1e-12);
        }
        assert!((srgb_encode(1.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn srgb_matrix_close_to_the_standard_one() {
        // IEC 61966-2-1 XYZ→RGB first row; ours differs by the spectral-white adaptation only.
        let s = RgbSpace::new(Gamut::Srgb);
        let m = s.xyz_to_rgb;
        assert!((m.x_axis.x - 3.2406).abs() < 5e-3, "{m}");
        assert!((m.y_axis.x - -1.5372).abs() < 5e-3);
    }
}
