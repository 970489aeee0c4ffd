//! The uplift routes: `POST /v1/models/{id}/uplift` with JSON or binary answers.

use crate::error::Error;
use crate::transport::encode;
use crate::transport::Client;
use bytes::Bytes;
use http_body_util::{BodyExt, Full};
use hyper::Method;
use uplift_api::uplift::{X_MODEL, X_SPECTRUM_ROWS, X_SPECTRUM_SAMPLES, X_WAVELENGTHS};
use uplift_api::{RgbForm, UpliftRequest, UpliftResponse, Wavelengths};

/// The binary answer of an uplift query: `rows × samples` little-endian f32.
#[derive(Clone, Debug)]
pub struct BinarySpectra {
    /// Model that answered.
    pub model: String,
    /// Colours.
    pub rows: usize,
    /// Samples per colour.
    pub samples: usize,
    /// `X-Wavelengths`: `start:end:step`.
    pub wavelengths: String,
    /// Row-major spectra.
    pub data: Vec<f32>,
}

impl Client {
    fn uplift_body(
        rgb: &[[f64; 3]],
        encoding: RgbForm,
        wavelengths: Option<Wavelengths>,
    ) -> Result<Bytes, Error> {
        let req = UpliftRequest {
            rgb: rgb.to_vec(),
            encoding,
            wavelengths,
        };
        serde_json::to_vec(&req)
            .map(Bytes::from)
            .map_err(|e| Error::Decode(e.to_string()))
    }

    /// `POST /v1/models/{model}/uplift`, JSON answer.
    pub async fn uplift(
        &self,
        model: &str,
        rgb: &[[f64; 3]],
        encoding: RgbForm,
        wavelengths: Option<Wavelengths>,
    ) -> Result<UpliftResponse, Error> {
        let body = Self::uplift_body(rgb, encoding, wavelengths)?;
        self.json(
            Method::POST,
            &format!("/v1/models/{}/uplift", encode(model)),
            Some(body),
        )
        .await
    }

    /// `POST /v1/models/{model}/uplift` with `Accept: application/octet-stream`.
    pub async fn uplift_binary(
        &self,
        model: &str,
        rgb: &[[f64; 3]],
        encoding: RgbForm,
        wavelengths: Option<Wavelengths>,
    ) -> Result<BinarySpectra, Error> {
        let body = Self::uplift_body(rgb, encoding, wavelengths)?;
        let path = format!("/v1/models/{}/uplift", encode(model));
        let make = || {
            self.request(
                &Method::POST,
                &path,
                "application/octet-stream",
                Full::new(body.clone()).boxed(),
                Some("application/json"),
            )
        };
        let res = self.send(&make).await?;
        let res = self.check(res).await?;
        let (parts, bytes) = self.body(res).await?;
        let header = |n: &str| {
            parts
                .headers
                .get(n)
                .and_then(|v| v.to_str().ok())
                .map(String::from)
                .unwrap_or_default()
        };
        let rows: usize = header(X_SPECTRUM_ROWS)
            .parse()
            .map_err(|_| Error::Decode("X-Spectrum-Rows".into()))?;
        let samples: usize = header(X_SPECTRUM_SAMPLES)
            .parse()
            .map_err(|_| Error::Decode("X-Spectrum-Samples".into()))?;
        if bytes.len() != rows * samples * 4 {
            return Err(Error::Decode(format!(
                "{} bytes for {rows} × {samples} f32 values",
                bytes.len()
            )));
        }
        let data = bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        Ok(BinarySpectra {
            model: header(X_MODEL),
            rows,
            samples,
            wavelengths: header(X_WAVELENGTHS),
            data,
        })
    }
}
