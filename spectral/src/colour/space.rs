//! RGB spaces: the primaries a model's cube is built in ([`Gamut`], with OCIO names through
//! [`colour_space`]) and the linear RGB of a reflectance under the space's white light
//! ([`RgbSpace`]).

use super::colorimeter::Colorimeter;
use super::encoding::Encoding;
use super::illuminant::{name_key, Illuminant};
use super::lab::Lab;
use crate::spectrum::N_SAMPLES;
use glam::{DMat3, DVec3};
use serde::{Deserialize, Serialize};
use std::sync::{Arc, LazyLock};

/// The RGB primaries a model's cube is built in, with their white light: D65 for sRGB, P3 and
/// Rec. 2020, the ACES white ([`Illuminant::d60`]) for ACEScg and ACES2065-1.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub enum Gamut {
    /// IEC 61966-2-1 sRGB / Rec. 709 primaries.
    #[default]
    Srgb,
    /// Display P3 primaries.
    P3,
    /// ITU-R BT.2020 primaries.
    Rec2020,
    /// ACEScg: the ACES AP1 primaries (SMPTE ST 2065-1 white), the VFX working space.
    #[serde(rename = "acescg")]
    AcesCg,
    /// ACES2065-1: the ACES AP0 primaries (the interchange space; its blue and green lie outside
    /// the spectral locus).
    #[serde(rename = "aces2065-1")]
    Aces2065_1,
}

impl Gamut {
    /// The names [`Gamut::parse`] takes, for messages.
    pub const NAMES: &'static str = "srgb, p3, rec2020, acescg or aces2065-1 (or an OCIO colour \
        space name: lin_rec709, srgb_texture, lin_p3d65, lin_rec2020, ACEScg, ACES2065-1)";

    /// Every gamut, in the order of their model-file codes.
    pub const ALL: [Gamut; 5] = [
        Gamut::Srgb,
        Gamut::P3,
        Gamut::Rec2020,
        Gamut::AcesCg,
        Gamut::Aces2065_1,
    ];

    /// CIE xy chromaticities of the red, green and blue primaries.
    pub fn primaries(self) -> [[f64; 2]; 3] {
        match self {
            Gamut::Srgb => [[0.64, 0.33], [0.30, 0.60], [0.15, 0.06]],
            Gamut::P3 => [[0.680, 0.320], [0.265, 0.690], [0.150, 0.060]],
            Gamut::Rec2020 => [[0.708, 0.292], [0.170, 0.797], [0.131, 0.046]],
            // SMPTE ST 2065-1 (AP0) and Academy S-2014-004 (AP1).
            Gamut::AcesCg => [[0.713, 0.293], [0.165, 0.830], [0.128, 0.044]],
            Gamut::Aces2065_1 => [[0.7347, 0.2653], [0.0, 1.0], [0.0001, -0.0770]],
        }
    }

    /// The light the space's white (RGB 1, 1, 1) is the perfect reflector under.
    pub fn white_light(self) -> Illuminant {
        match self {
            Gamut::Srgb | Gamut::P3 | Gamut::Rec2020 => Illuminant::d65(),
            Gamut::AcesCg | Gamut::Aces2065_1 => Illuminant::d60(),
        }
    }

    /// Name as written on the command line and in model files.
    pub fn name(self) -> &'static str {
        match self {
            Gamut::Srgb => "srgb",
            Gamut::P3 => "p3",
            Gamut::Rec2020 => "rec2020",
            Gamut::AcesCg => "acescg",
            Gamut::Aces2065_1 => "aces2065-1",
        }
    }

    /// Parses a gamut name (`srgb`, `p3`, `rec2020`, `acescg`, `aces2065-1`, and aliases such as
    /// `display-p3`, `bt2020`, `ap1`) or an OCIO colour space name ([`colour_space`]).
    pub fn parse(text: &str) -> Option<Gamut> {
        match name_key(text).as_str() {
            "SRGB" | "REC709" | "BT709" => Some(Gamut::Srgb),
            "P3" | "DISPLAYP3" | "P3D65" => Some(Gamut::P3),
            "REC2020" | "BT2020" => Some(Gamut::Rec2020),
            "ACESCG" | "AP1" => Some(Gamut::AcesCg),
            "ACES20651" | "ACES" | "AP0" => Some(Gamut::Aces2065_1),
            _ => colour_space(text).map(|(g, _)| g),
        }
    }
}

/// An OCIO colour space name as studios' configs spell them (the ACES config's roles and
/// utility spaces): its primaries and how its numbers are encoded. `ACEScg` and `ACES2065-1`
/// are linear; `lin_rec709` (`lin_srgb`), `lin_p3d65` and `lin_rec2020` are linear in those
/// primaries; `srgb_texture` (`srgb_rec709`) is sRGB-encoded Rec. 709. Case and punctuation are
/// ignored (`Linear Rec.709 (sRGB)`-style display names are not recognised).
pub fn colour_space(text: &str) -> Option<(Gamut, Encoding)> {
    match name_key(text).as_str() {
        "ACESCG" => Some((Gamut::AcesCg, Encoding::Linear)),
        "ACES20651" => Some((Gamut::Aces2065_1, Encoding::Linear)),
        "LINREC709" | "LINSRGB" => Some((Gamut::Srgb, Encoding::Linear)),
        "SRGBTEXTURE" | "SRGBREC709" => Some((Gamut::Srgb, Encoding::Srgb)),
        "LINP3D65" => Some((Gamut::P3, Encoding::Linear)),
        "LINREC2020" => Some((Gamut::Rec2020, Encoding::Linear)),
        _ => None,
    }
}

/// A linear RGB space: primaries plus the spectral white light, with reflectance → RGB weights.
#[derive(Clone, Debug)]
pub struct RgbSpace {
    /// The primaries.
    pub gamut: Gamut,
    /// Colorimeter of the space's white light ([`Gamut::white_light`]): RGB of a reflectance is
    /// its XYZ under this light.
    pub light: Colorimeter,
    /// Linear RGB → XYZ.
    pub rgb_to_xyz: DMat3,
    /// XYZ → linear RGB.
    pub xyz_to_rgb: DMat3,
    /// `rgb_weights[c][i]`: contribution of reflectance sample `i` to channel `c`.
    pub rgb_weights: [[f64; N_SAMPLES]; 3],
}

impl RgbSpace {
    /// Builds the space; its white is the XYZ of ρ = 1 under its spectral white light on the
    /// 5 nm grid.
    pub fn new(gamut: Gamut) -> RgbSpace {
        let light = Colorimeter::new(&gamut.white_light());
        let white = light.white();
        let col = |[x, y]: [f64; 2]| DVec3::new(x / y, 1.0, (1.0 - x - y) / y);
        let p = gamut.primaries();
        let prim = DMat3::from_cols(col(p[0]), col(p[1]), col(p[2]));
        let scale = prim.inverse() * white;
        let rgb_to_xyz = prim * DMat3::from_diagonal(scale);
        let xyz_to_rgb = rgb_to_xyz.inverse();
        let w = light.weights();
        let rgb_weights = std::array::from_fn(|c| {
            std::array::from_fn(|i| {
                let v = xyz_to_rgb * DVec3::new(w[0][i], w[1][i], w[2][i]);
                v[c]
            })
        });
        RgbSpace {
            gamut,
            light,
            rgb_to_xyz,
            xyz_to_rgb,
            rgb_weights,
        }
    }

    /// Shared instance per gamut (building one sums a few hundred products; sharing is free).
    pub fn shared(gamut: Gamut) -> Arc<RgbSpace> {
        static SPACES: LazyLock<[Arc<RgbSpace>; 5]> =
            LazyLock::new(|| Gamut::ALL.map(|g| Arc::new(RgbSpace::new(g))));
        SPACES[gamut as usize].clone()
    }

    /// Linear RGB of a reflectance under the space's white light.
    #[inline]
    pub fn rgb(&self, reflectance: &[f64]) -> DVec3 {
        let w = &self.rgb_weights;
        let (mut r, mut g, mut b) = (0.0, 0.0, 0.0);
        for (i, &v) in reflectance.iter().enumerate().take(N_SAMPLES) {
            r += v * w[0][i];
            g += v * w[1][i];
            b += v * w[2][i];
        }
        DVec3::new(r, g, b)
    }

    /// Linear RGB of an `f32` reflectance under the space's white light.
    pub fn rgb_f32(&self, reflectance: &[f32]) -> DVec3 {
        let w = &self.rgb_weights;
        let mut v = DVec3::ZERO;
        for (i, &s) in reflectance.iter().enumerate().take(N_SAMPLES) {
            v += s as f64 * DVec3::new(w[0][i], w[1][i], w[2][i]);
        }
        v
    }

    /// CIELAB under the space's white light of a linear RGB colour of this space.
    pub fn lab_of_rgb(&self, rgb: DVec3) -> Lab {
        Lab::from_xyz(self.rgb_to_xyz * rgb, self.light.white())
    }
}

/// Encodings by name, OCIO colour space names among them (which need the primaries).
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
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aces_white_is_d60_daylight_near_the_aces_white_point() {
        // ACES white point (SMPTE ST 2065-1): x 0.32168, y 0.33767.
        let space = RgbSpace::new(Gamut::AcesCg);
        let w = space.light.white();
        let (x, y) = (w.x / (w.x + w.y + w.z), w.y / (w.x + w.y + w.z));
        assert!(
            (x - 0.32168).abs() < 2e-4 && (y - 0.33767).abs() < 2e-4,
            "{x} {y}"
        );
        assert_eq!(space.light.illuminant, "D60");
        for g in [Gamut::AcesCg, Gamut::Aces2065_1] {
            let rgb = RgbSpace::new(g).rgb(&[1.0; N_SAMPLES]);
            assert!(
                (rgb - DVec3::ONE).abs().max_element() < 1e-12,
                "{g:?}: {rgb}"
            );
        }
    }

    #[test]
    fn acescg_matrix_is_the_academys() {
        // AP1 → XYZ from Academy S-2014-004, first row and the luminance row.
        let m = RgbSpace::new(Gamut::AcesCg).rgb_to_xyz;
        let row = |r: usize| DVec3::new(m.x_axis[r], m.y_axis[r], m.z_axis[r]);
        let want0 = DVec3::new(0.6624541811, 0.1340042065, 0.1561876870);
        let want1 = DVec3::new(0.2722287168, 0.6740817658, 0.0536895174);
        // The white is the spectral D60's, 1e-4 off the Academy's, so the matrix is too.
        assert!((row(0) - want0).abs().max_element() < 2e-3, "{}", row(0));
        assert!((row(1) - want1).abs().max_element() < 2e-3, "{}", row(1));
    }

    #[test]
    fn gamut_names_and_ocio_colour_spaces() {
        for g in Gamut::ALL {
            assert_eq!(Gamut::parse(g.name()), Some(g));
        }
        assert_eq!(Gamut::parse("ACEScg"), Some(Gamut::AcesCg));
        assert_eq!(Gamut::parse("ACES2065-1"), Some(Gamut::Aces2065_1));
        assert_eq!(Gamut::parse("lin_rec709"), Some(Gamut::Srgb));
        assert_eq!(Gamut::parse("lin_p3d65"), Some(Gamut::P3));
        assert_eq!(Gamut::parse("lin_rec2020"), Some(Gamut::Rec2020));
        assert_eq!(Gamut::parse("xyz"), None);
        assert_eq!(
            colour_space("srgb_texture"),
            Some((Gamut::Srgb, Encoding::Srgb))
        );
        assert_eq!(
            colour_space("ACEScg"),
            Some((Gamut::AcesCg, Encoding::Linear))
        );
        assert_eq!(colour_space("srgb"), None);
        assert_eq!(
            Encoding::parse_for("lin_rec709", Gamut::Srgb),
            Ok(Encoding::Linear)
        );
        assert_eq!(
            Encoding::parse_for("srgb_texture", Gamut::Srgb),
            Ok(Encoding::Srgb)
        );
        assert_eq!(
            Encoding::parse_for("linear", Gamut::AcesCg),
            Ok(Encoding::Linear)
        );
        let e = Encoding::parse_for("lin_p3d65", Gamut::Srgb).unwrap_err();
        assert!(
            e.contains("p3 primaries") && e.contains("fitted in srgb"),
            "{e}"
        );
        let e = Encoding::parse_for("gamma22", Gamut::Srgb).unwrap_err();
        assert!(e.contains("unknown encoding"), "{e}");
    }
}
