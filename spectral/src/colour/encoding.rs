//! RGB encodings: the sRGB transfer curve, linear values, the 8-bit form, and the unit-cube
//! check. [`Encoding`] is the one encoding type of the project (the api, server, CLI, Python and
//! C read it); [`RgbForm`] adds the one other way callers write numbers, 8-bit integers.

use serde::de::{self, Deserializer, Visitor};
use serde::{Deserialize, Serialize, Serializer};
use std::fmt;
use std::str::FromStr;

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
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// Values in [0, 1] through the sRGB transfer curve (PNG, TIFF, JPEG).
    #[default]
    Srgb,
    /// Linear values in [0, 1] (OpenEXR, renderers).
    Linear,
}

impl Encoding {
    /// Name as written in requests and on the command line: `srgb` or `linear`.
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Srgb => "srgb",
            Encoding::Linear => "linear",
        }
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

impl fmt::Display for Encoding {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A name that is not an encoding (of [`Encoding`] or [`RgbForm`]); says which names are.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown encoding {given:?}: use {}", .choices.join(", "))]
pub struct UnknownEncoding {
    /// The name given.
    pub given: String,
    /// The names accepted.
    pub choices: &'static [&'static str],
}

/// [`Encoding::parse`]: `srgb`, `linear` or an OCIO colour space name, any case.
impl FromStr for Encoding {
    type Err = UnknownEncoding;
    fn from_str(text: &str) -> Result<Encoding, UnknownEncoding> {
        Encoding::parse(text).ok_or_else(|| UnknownEncoding {
            given: text.to_string(),
            choices: &["srgb", "linear"],
        })
    }
}

/// How a caller writes the numbers of an RGB triple: fractions in `[0, 1]` with an
/// [`Encoding`], or integer 8-bit sRGB values 0..=255 (`srgb8`), whose texels at a constraint's
/// rounded RGB snap to its metameric family. As text: `srgb`, `linear`, `srgb8`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RgbForm {
    /// Fractions in `[0, 1]` written with this encoding.
    Fractions(Encoding),
    /// Integer 8-bit sRGB values 0..=255.
    Srgb8,
}

impl Default for RgbForm {
    fn default() -> RgbForm {
        RgbForm::Fractions(Encoding::default())
    }
}

impl RgbForm {
    /// `srgb` fractions.
    pub const SRGB: RgbForm = RgbForm::Fractions(Encoding::Srgb);
    /// `linear` fractions.
    pub const LINEAR: RgbForm = RgbForm::Fractions(Encoding::Linear);
    /// The names, as requests write them.
    pub const NAMES: &'static [&'static str] = &["srgb", "linear", "srgb8"];

    /// Name as written in requests: `srgb`, `linear` or `srgb8`.
    pub fn name(self) -> &'static str {
        match self {
            RgbForm::Fractions(e) => e.name(),
            RgbForm::Srgb8 => "srgb8",
        }
    }

    /// True when `v` is a channel value of this form: in `[0, 1]`, or an integer 0..=255.
    pub fn admits(self, v: f64) -> bool {
        match self {
            RgbForm::Fractions(_) => (0.0..=1.0).contains(&v),
            RgbForm::Srgb8 => (0.0..=255.0).contains(&v) && v.fract() == 0.0,
        }
    }
}

impl fmt::Display for RgbForm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Exactly `srgb`, `linear` or `srgb8` (the wire names; callers trim or fold case first).
impl FromStr for RgbForm {
    type Err = UnknownEncoding;
    fn from_str(text: &str) -> Result<RgbForm, UnknownEncoding> {
        match text {
            "srgb" => Ok(RgbForm::SRGB),
            "linear" => Ok(RgbForm::LINEAR),
            "srgb8" => Ok(RgbForm::Srgb8),
            _ => Err(UnknownEncoding {
                given: text.to_string(),
                choices: RgbForm::NAMES,
            }),
        }
    }
}

impl Serialize for RgbForm {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> Deserialize<'de> for RgbForm {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<RgbForm, D::Error> {
        struct Name;
        impl Visitor<'_> for Name {
            type Value = RgbForm;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("encoding \"srgb\", \"linear\" or \"srgb8\"")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<RgbForm, E> {
                v.parse().map_err(|_| E::unknown_variant(v, RgbForm::NAMES))
            }
        }
        d.deserialize_str(Name)
    }
}

/// The schema of the uplift requests' `encoding`, named `RgbEncoding` as the wire always has.
#[cfg(feature = "openapi")]
impl utoipa::PartialSchema for RgbForm {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        use utoipa::openapi::schema::{ObjectBuilder, SchemaType, Type};
        ObjectBuilder::new()
            .schema_type(SchemaType::new(Type::String))
            .enum_values(Some(RgbForm::NAMES.iter().copied()))
            .description(Some("How the numbers of `rgb` are to be read."))
            .into()
    }
}

#[cfg(feature = "openapi")]
impl utoipa::ToSchema for RgbForm {
    fn name() -> std::borrow::Cow<'static, str> {
        "RgbEncoding".into()
    }
}

/// An RGB triple that is not a colour of the unit cube.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RgbError {
    #[error("channel {channel} is not a number ({value})")]
    NotFinite { channel: &'static str, value: f64 },
    #[error("channel {channel} = {value} lies outside [0, 1]")]
    OutOfRange { channel: &'static str, value: f64 },
    #[error("channel {channel} = {value} is not an 8-bit value (an integer 0..=255)")]
    NotByte { channel: &'static str, value: f64 },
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_as_text_and_json() {
        for form in [RgbForm::SRGB, RgbForm::LINEAR, RgbForm::Srgb8] {
            assert_eq!(form.name().parse::<RgbForm>(), Ok(form));
            let json = serde_json::to_string(&form).expect("serialise");
            assert_eq!(json, format!("\"{form}\""));
            assert_eq!(serde_json::from_str::<RgbForm>(&json).expect("parse"), form);
        }
        for e in [Encoding::Srgb, Encoding::Linear] {
            assert_eq!(e.name().parse::<Encoding>(), Ok(e));
            assert_eq!(
                serde_json::to_string(&e).expect("serialise"),
                format!("\"{e}\"")
            );
        }
        assert!("SRGB8".parse::<RgbForm>().is_err());
        assert_eq!("lin_rec709".parse::<Encoding>(), Ok(Encoding::Linear));
        let e = serde_json::from_str::<RgbForm>("\"gamma\"").unwrap_err();
        assert!(e.to_string().contains("srgb8"), "{e}");
    }

    #[test]
    fn srgb8_admits_integers_to_255_and_fractions_the_unit_interval() {
        assert!(RgbForm::Srgb8.admits(255.0) && !RgbForm::Srgb8.admits(0.5));
        assert!(RgbForm::SRGB.admits(0.5) && !RgbForm::SRGB.admits(2.0));
        assert!(!RgbForm::LINEAR.admits(f64::NAN) && !RgbForm::Srgb8.admits(f64::NAN));
    }
}
