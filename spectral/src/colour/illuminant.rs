//! The CIE illuminants this build ships, by the names users type.

use crate::spectrum::Samples;
use colorimetry::illuminant::CieIlluminant;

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
pub(super) fn name_key(name: &str) -> String {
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
