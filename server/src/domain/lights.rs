//! Emission models ("lights"): which to serve (`--emission-model`, ids are file stems), loading
//! them, and answering their spectrum queries: unbounded linear RGB radiance → emission spectra,
//! refused (zero, negative, NaN, infinite) as `uplift-emission` refuses it.

use crate::domain::models::{ids_by_stem, ModelError, ModelSetupError};
use crate::domain::uplift::input::{body_grid, check_size, json_body, query_grid, query_triple};
use crate::domain::uplift::{UpliftError, UpliftLimits};
use bytes::Bytes;
use std::path::PathBuf;
use std::sync::Arc;
use uplift_api::{LightInfo, LightList, LightQuery, LightRequest, LightResponse};
use uplift_emission::EmissionModel;
use uplift_spectral::spectrum::{sample_at_f64, WavelengthGrid};

/// One served emission model with its precomputed description.
pub struct ServedLight {
    /// Id (file stem).
    pub id: String,
    /// The model.
    pub model: EmissionModel,
    /// `GET /v1/lights/{id}` body.
    pub info_json: Bytes,
}

/// Every served emission model, by id (none unless `--emission-model` is given).
pub struct Lights {
    lights: Vec<Arc<ServedLight>>,
    /// `GET /v1/lights` body.
    pub list_json: Bytes,
}

/// Resolves `--emission-model` files into ids (file stems), checking they exist and ids are
/// unique; fast, so bad paths fail before the server binds.
pub fn plan(files: &[PathBuf]) -> Result<Vec<(String, PathBuf)>, ModelSetupError> {
    ids_by_stem(files, "--emission-model", "emission model files")
}

/// Loads every planned emission model (small: milliseconds each) and describes them.
pub fn load(plan: &[(String, PathBuf)]) -> Result<Lights, ModelSetupError> {
    let mut lights = Vec::with_capacity(plan.len());
    let mut infos = Vec::with_capacity(plan.len());
    for (id, path) in plan {
        let model = EmissionModel::load(path).map_err(|e| {
            ModelSetupError::Load(format!("emission model {id:?} ({}): {e}", path.display()))
        })?;
        let info = LightInfo {
            id: id.clone(),
            file: path
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default(),
            gamut: model.gamut().name().to_string(),
            lamps: model.lamps().map(|v| v.name.clone()).collect(),
            vertices: model.vertices().len(),
            triangles: model.triangles().len(),
        };
        let info_json = serde_json::to_vec(&info)
            .map_err(|e| ModelSetupError::Load(format!("cannot describe {id:?}: {e}")))?;
        tracing::info!(light = %id, gamut = %info.gamut, lamps = info.lamps.len(), "emission model loaded");
        infos.push(info);
        lights.push(Arc::new(ServedLight {
            id: id.clone(),
            model,
            info_json: Bytes::from(info_json),
        }));
    }
    let list_json = serde_json::to_vec(&LightList { lights: infos })
        .map_err(|e| ModelSetupError::Load(format!("cannot describe the lights: {e}")))?;
    Ok(Lights {
        lights,
        list_json: Bytes::from(list_json),
    })
}

impl Lights {
    /// No emission models.
    pub fn none() -> Lights {
        Lights {
            lights: vec![],
            list_json: Bytes::from_static(br#"{"lights":[]}"#),
        }
    }

    /// The emission model with this id.
    pub fn get(&self, id: &str) -> Result<Arc<ServedLight>, ModelError> {
        self.lights
            .iter()
            .find(|l| l.id == id)
            .cloned()
            .ok_or_else(|| ModelError::UnknownLight {
                id: id.chars().take(80).collect(),
                known: self.lights.iter().map(|l| l.id.clone()).collect(),
            })
    }
}

/// A checked spectrum query: radiances (not yet checked as radiance: the model does that) and
/// the output grid.
#[derive(Debug)]
pub struct LightBatch {
    /// Linear RGB radiances.
    pub rgb: Vec<[f64; 3]>,
    /// Output grid.
    pub grid: WavelengthGrid,
}

/// Reads `GET /v1/lights/{id}/spectrum`'s query.
pub fn parse_query(q: &LightQuery, limits: &UpliftLimits) -> Result<LightBatch, UpliftError> {
    let rgb = query_triple(&q.rgb)?;
    let grid = query_grid(q.wavelengths.as_deref())?;
    checked(
        LightBatch {
            rgb: vec![rgb],
            grid,
        },
        limits,
    )
}

/// Reads `POST /v1/lights/{id}/spectrum`'s JSON body.
pub fn parse_body(body: &[u8], limits: &UpliftLimits) -> Result<LightBatch, UpliftError> {
    let req: LightRequest = json_body(body)?;
    let grid = body_grid(req.wavelengths)?;
    checked(LightBatch { rgb: req.rgb, grid }, limits)
}

/// Refuses more radiances or samples than the limits allow.
fn checked(batch: LightBatch, limits: &UpliftLimits) -> Result<LightBatch, UpliftError> {
    check_size(batch.rgb.len(), batch.grid.len(), limits, "radiances")?;
    Ok(batch)
}

/// The emission spectra of a checked batch; `in_body` names elements `rgb[i]` (body) or not
/// (query). A radiance the model refuses fails the whole batch, naming it.
pub fn spectra(
    light: &ServedLight,
    batch: &LightBatch,
    in_body: bool,
) -> Result<LightResponse, UpliftError> {
    let wavelengths = batch.grid.wavelengths();
    let mut spectra = Vec::with_capacity(batch.rgb.len());
    let mut luminance = Vec::with_capacity(batch.rgb.len());
    for (i, rgb) in batch.rgb.iter().enumerate() {
        let at = if in_body {
            format!("rgb[{i}]: ")
        } else {
            String::new()
        };
        let s = light
            .model
            .spectrum(*rgb)
            .map_err(|e| UpliftError::Invalid(format!("{at}{e}")))?;
        let row: Vec<f64> = wavelengths.iter().map(|l| sample_at_f64(&s, *l)).collect();
        let y = light.model.space().luminance(glam::DVec3::from_array(*rgb));
        if !(y.is_finite() && row.iter().all(|v| v.is_finite())) {
            return Err(UpliftError::Invalid(format!(
                "{at}radiance RGB ({}, {}, {}) is too large: its spectrum overflows",
                rgb[0], rgb[1], rgb[2]
            )));
        }
        spectra.push(row);
        luminance.push(y);
    }
    Ok(LightResponse {
        light: light.id.clone(),
        wavelengths,
        spectra,
        luminance,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const LIMITS: UpliftLimits = UpliftLimits { max_colours: 4 };

    fn query(rgb: &str, wavelengths: Option<&str>) -> Result<LightBatch, UpliftError> {
        let q = LightQuery {
            rgb: rgb.into(),
            wavelengths: wavelengths.map(Into::into),
        };
        parse_query(&q, &LIMITS)
    }

    #[test]
    fn queries_are_read_and_bounded() {
        let b = query("2e4, 1.5e4,9e3", Some("400:700:10")).expect("query");
        assert_eq!(b.rgb, vec![[2e4, 1.5e4, 9e3]]);
        assert_eq!(b.grid.len(), 31);
        // Non-finite values parse: the model refuses them, naming why.
        assert!(query("nan,1,inf", None).is_ok());
        for (rgb, grid, needle) in [
            ("1,1", None, "3 comma-separated"),
            ("1,x,1", None, "rgb[1]"),
            ("1,1,1", Some("300:900:5"), "wavelengths"),
        ] {
            let e = query(rgb, grid).expect_err(rgb).to_string();
            assert!(e.contains(needle), "{rgb}: {e}");
        }
        let five = br#"{"rgb": [[1,1,1],[1,1,1],[1,1,1],[1,1,1],[1,1,1]]}"#;
        assert!(matches!(
            parse_body(five, &LIMITS),
            Err(UpliftError::TooManyColours(_))
        ));
        assert!(matches!(
            parse_body(b"{", &LIMITS),
            Err(UpliftError::MalformedJson(_))
        ));
        assert!(matches!(
            parse_body(br#"{"rgb": [[1,1,1]], "gain": 2}"#, &LIMITS),
            Err(UpliftError::Invalid(_))
        ));
    }

    #[test]
    fn an_unknown_light_names_the_flag() {
        let e = Lights::none().get("lamps").err().expect("unknown");
        assert!(e.to_string().contains("--emission-model"), "{e}");
    }
}
