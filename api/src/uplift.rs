//! The uplift query: `POST /v1/models/{id}/uplift` bodies, `GET` query strings, JSON answers and
//! the headers of binary answers.

use serde::de::{self, DeserializeSeed, Deserializer, IgnoredAny, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::fmt;
use uplift_spectral::colour::RgbForm;
use utoipa::{IntoParams, ToSchema};

/// `X-Spectrum-Rows`: colours in a binary answer.
pub const X_SPECTRUM_ROWS: &str = "x-spectrum-rows";
/// `X-Spectrum-Samples`: f32 values per row in a binary answer.
pub const X_SPECTRUM_SAMPLES: &str = "x-spectrum-samples";
/// `X-Wavelengths`: the grid of a binary answer, `start:end:step`.
pub const X_WAVELENGTHS: &str = "x-wavelengths";
/// `X-Model`: the model id that answered.
pub const X_MODEL: &str = "x-model";
/// `X-Constraint-Hits`: rows of a binary answer that fell in a constraint's voxel.
pub const X_CONSTRAINT_HITS: &str = "x-constraint-hits";
/// Binary answers: rows outside a scene model's region (answered by its sigmoid fallback).
pub const X_UNMODELLED_ROWS: &str = "x-unmodelled-rows";

/// A wavelength grid `start:end:step` in nm, within 380–780 (default 380:780:5, 81 samples).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct Wavelengths {
    /// First wavelength, nm (380–780, at most `end`).
    #[schema(minimum = 380, maximum = 780)]
    pub start: f64,
    /// Last wavelength, nm (380–780, at least `start`; included when the step lands on it).
    #[schema(minimum = 380, maximum = 780)]
    pub end: f64,
    /// Spacing, nm (at least 0.1).
    #[schema(minimum = 0.1)]
    pub step: f64,
}

/// `POST /v1/models/{id}/uplift` body.
///
/// Its schema (hand-written: [`UpliftRequest::schema_json`]) is one of two shapes, as the server
/// checks them: fractions in [0, 1] with `encoding` `srgb` (the default) or `linear`, or integers
/// 0..=255 with `encoding` `srgb8`; each shape carries an example the server accepts.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct UpliftRequest {
    /// Colours, each `[r, g, b]`: in [0, 1] for `srgb` and `linear`, integers 0..=255 for `srgb8`.
    #[serde(deserialize_with = "deserialize_rgb")]
    pub rgb: Vec<[f64; 3]>,
    /// How to read `rgb` (default `srgb`).
    #[serde(default, deserialize_with = "deserialize_encoding")]
    pub encoding: RgbForm,
    /// Wavelengths of the returned spectra (default 380:780:5).
    #[serde(default)]
    pub wavelengths: Option<Wavelengths>,
}

impl UpliftRequest {
    /// The body's JSON schema: a `oneOf` of the fractional and the 8-bit shape.
    pub fn schema_json() -> serde_json::Value {
        let triple = |item: serde_json::Value| {
            serde_json::json!({
                "type": "array",
                "description": "Colours, each [r, g, b]",
                "items": {"type": "array", "items": item, "minItems": 3, "maxItems": 3}
            })
        };
        let wavelengths = serde_json::json!({
            "description": "Wavelengths of the returned spectra (default 380:780:5)",
            "oneOf": [{"type": "null"}, {"$ref": "#/components/schemas/Wavelengths"}]
        });
        let fractions = serde_json::json!({"rgb": [[0.2, 0.4, 0.6], [1.0, 0.5, 0.0]], "encoding": "srgb", "wavelengths": {"start": 380, "end": 780, "step": 5}});
        let bytes =
            serde_json::json!({"rgb": [[51, 102, 153], [255, 128, 0]], "encoding": "srgb8"});
        serde_json::json!({
            "description": "`POST /v1/models/{id}/uplift` body: fractions in [0, 1] read as sRGB (the default) or linear, or 8-bit sRGB integers with encoding srgb8.",
            "oneOf": [
                {
                    "type": "object",
                    "title": "Fractions",
                    "required": ["rgb"],
                    "additionalProperties": false,
                    "properties": {
                        "rgb": triple(serde_json::json!({"type": "number", "minimum": 0, "maximum": 1})),
                        "encoding": {"type": "string", "enum": ["srgb", "linear"], "description": "How to read rgb (default srgb)"},
                        "wavelengths": wavelengths
                    },
                    "example": fractions
                },
                {
                    "type": "object",
                    "title": "8-bit",
                    "required": ["rgb", "encoding"],
                    "additionalProperties": false,
                    "properties": {
                        "rgb": triple(serde_json::json!({"type": "integer", "minimum": 0, "maximum": 255})),
                        "encoding": {"type": "string", "enum": ["srgb8"], "description": "Integer 8-bit sRGB values; texels equal to a constraint's rounded value snap to its family"},
                        "wavelengths": wavelengths
                    },
                    "example": bytes
                }
            ],
            "example": fractions
        })
    }
}

impl utoipa::PartialSchema for UpliftRequest {
    fn schema() -> utoipa::openapi::RefOr<utoipa::openapi::schema::Schema> {
        serde_json::from_value(UpliftRequest::schema_json()).unwrap_or_else(|_| {
            utoipa::openapi::RefOr::T(utoipa::openapi::schema::Schema::Object(
                utoipa::openapi::schema::Object::new(),
            ))
        })
    }
}

impl ToSchema for UpliftRequest {
    fn schemas(
        schemas: &mut Vec<(
            String,
            utoipa::openapi::RefOr<utoipa::openapi::schema::Schema>,
        )>,
    ) {
        schemas.push((
            <Wavelengths as ToSchema>::name().into_owned(),
            <Wavelengths as utoipa::PartialSchema>::schema(),
        ));
        // The encodings as one enum too (the `GET` query and clients name it).
        schemas.push((
            <RgbForm as ToSchema>::name().into_owned(),
            <RgbForm as utoipa::PartialSchema>::schema(),
        ));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_request_schema_is_kept_whole() {
        let schema = <UpliftRequest as utoipa::PartialSchema>::schema();
        let back = serde_json::to_value(&schema).expect("serialise");
        for i in 0..2 {
            let branch = &back["oneOf"][i];
            assert!(branch["example"].is_object(), "{back}");
            assert_eq!(branch["additionalProperties"], false, "{back}");
            assert!(
                branch["properties"]["rgb"]["items"]["items"]["maximum"].is_number(),
                "{back}"
            );
            // Each example parses as a request.
            let _: UpliftRequest =
                serde_json::from_value(branch["example"].clone()).expect("example");
        }
        assert_eq!(
            back["oneOf"][1]["properties"]["encoding"]["enum"][0],
            "srgb8"
        );
    }
}

/// Query of `GET /v1/models/{id}/uplift`.
#[derive(Clone, Debug, Default, Serialize, Deserialize, IntoParams)]
#[serde(deny_unknown_fields)]
#[into_params(parameter_in = Query)]
pub struct UpliftQuery {
    /// One colour as `r,g,b`, e.g. `0.2,0.4,0.6` (or `51,102,153` with `encoding=srgb8`).
    #[param(example = "0.2,0.4,0.6")]
    pub rgb: String,
    /// How to read `rgb`: `srgb` (default), `linear` or `srgb8`.
    #[param(inline)]
    pub encoding: Option<RgbForm>,
    /// Wavelengths as `start:end:step` in nm (default `380:780:5`).
    #[param(example = "380:780:5")]
    pub wavelengths: Option<String>,
}

crate::patterns::documented!(
    /// [`UpliftQuery`] as documented: `rgb` and `wavelengths` with their patterns.
    UpliftQueryParams for UpliftQuery {
        "rgb" => crate::patterns::colour,
        "wavelengths" => crate::patterns::grid,
    }
);

/// JSON response of the uplift endpoints (the server writes it directly; this type documents it
/// and is what clients read it back into).
#[derive(Clone, Debug, Serialize, Deserialize, ToSchema)]
#[serde(deny_unknown_fields)]
pub struct UpliftResponse {
    /// Model id that answered.
    pub model: String,
    /// Wavelength of each spectrum sample, nm.
    pub wavelengths: Vec<f64>,
    /// One reflectance spectrum per colour, sampled at `wavelengths`.
    pub spectra: Vec<Vec<f32>>,
    /// Per colour: the name of the constraint whose voxel it fell in (its measured spectrum or
    /// metameric family shaped the result), or null.
    pub constraints: Vec<Option<String>>,
    /// Per colour: whether the model covers it. Always true for full models; a scene model
    /// answers colours outside its region with a sigmoid fit (false here) or refuses them.
    pub modelled: Vec<bool>,
}

/// Deserializes `encoding` from its name only; anything else (null, a number) is a value error
/// naming the choices, not a syntax error.
fn deserialize_encoding<'de, D: Deserializer<'de>>(d: D) -> Result<RgbForm, D::Error> {
    struct Names;
    impl Visitor<'_> for Names {
        type Value = RgbForm;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("encoding \"srgb\", \"linear\" or \"srgb8\"")
        }
        fn visit_str<E: de::Error>(self, v: &str) -> Result<RgbForm, E> {
            v.parse().map_err(|_| E::unknown_variant(v, RgbForm::NAMES))
        }
        fn visit_unit<E: de::Error>(self) -> Result<RgbForm, E> {
            Err(E::custom(
                "encoding is null; give \"srgb\", \"linear\" or \"srgb8\", or leave it out for srgb",
            ))
        }
    }
    d.deserialize_any(Names)
}

/// Deserializes `rgb` into one flat allocation, naming the colour in length and type errors.
fn deserialize_rgb<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f64; 3]>, D::Error> {
    struct Outer;
    impl<'de> Visitor<'de> for Outer {
        type Value = Vec<[f64; 3]>;
        fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
            f.write_str("an array of [r, g, b] arrays")
        }
        fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
            let mut out = Vec::with_capacity(seq.size_hint().unwrap_or(0).min(1 << 16));
            while let Some(t) = seq.next_element_seed(Triple(out.len()))? {
                out.push(t);
            }
            Ok(out)
        }
    }
    d.deserialize_seq(Outer)
}

struct Triple(usize);

impl<'de> DeserializeSeed<'de> for Triple {
    type Value = [f64; 3];
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<[f64; 3], D::Error> {
        d.deserialize_seq(self)
    }
}

impl<'de> Visitor<'de> for Triple {
    type Value = [f64; 3];
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "an array of 3 numbers [r, g, b] at rgb[{}]", self.0)
    }
    fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<[f64; 3], A::Error> {
        let i = self.0;
        let mut out = [0.0; 3];
        for (j, o) in out.iter_mut().enumerate() {
            match seq.next_element_seed(Channel(i, j))? {
                Some(v) => *o = v,
                None => {
                    return Err(de::Error::custom(format!(
                        "rgb[{i}] has {j} values; expected 3 (r, g, b)"
                    )))
                }
            }
        }
        let mut extra = 0;
        while seq.next_element::<IgnoredAny>()?.is_some() {
            extra += 1;
        }
        if extra > 0 {
            return Err(de::Error::custom(format!(
                "rgb[{i}] has {} values; expected 3 (r, g, b)",
                3 + extra
            )));
        }
        Ok(out)
    }
}

struct Channel(usize, usize);

impl<'de> DeserializeSeed<'de> for Channel {
    type Value = f64;
    fn deserialize<D: Deserializer<'de>>(self, d: D) -> Result<f64, D::Error> {
        d.deserialize_f64(self)
    }
}

impl Visitor<'_> for Channel {
    type Value = f64;
    fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
        write!(f, "a number at rgb[{}][{}]", self.0, self.1)
    }
    fn visit_f64<E: de::Error>(self, v: f64) -> Result<f64, E> {
        Ok(v)
    }
    fn visit_u64<E: de::Error>(self, v: u64) -> Result<f64, E> {
        Ok(v as f64)
    }
    fn visit_i64<E: de::Error>(self, v: i64) -> Result<f64, E> {
        Ok(v as f64)
    }
}
