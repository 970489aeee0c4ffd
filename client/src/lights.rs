//! The light routes: `GET /v1/lights`, `POST /v1/lights/{id}/spectrum` (emission models).

use crate::error::Error;
use crate::transport::encode;
use crate::transport::Client;
use bytes::Bytes;
use hyper::Method;
use uplift_api::{LightList, LightRequest, LightResponse, Wavelengths};

impl Client {
    /// `GET /v1/lights`: the emission models served.
    pub async fn lights(&self) -> Result<LightList, Error> {
        self.json(Method::GET, "/v1/lights", None).await
    }

    /// `POST /v1/lights/{light}/spectrum`: the emission spectra of linear RGB radiances.
    pub async fn light_spectra(
        &self,
        light: &str,
        rgb: &[[f64; 3]],
        wavelengths: Option<Wavelengths>,
    ) -> Result<LightResponse, Error> {
        let req = LightRequest {
            rgb: rgb.to_vec(),
            wavelengths,
        };
        let body = serde_json::to_vec(&req)
            .map(Bytes::from)
            .map_err(|e| Error::Decode(e.to_string()))?;
        self.json(
            Method::POST,
            &format!("/v1/lights/{}/spectrum", encode(light)),
            Some(body),
        )
        .await
    }
}
