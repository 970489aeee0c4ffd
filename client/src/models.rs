//! The model routes: `GET /v1/models`, `GET /v1/models/{id}`.

use crate::error::Error;
use crate::transport::encode;
use crate::transport::Client;
use hyper::Method;
use uplift_api::ModelList;

impl Client {
    /// `GET /v1/models`.
    pub async fn models(&self) -> Result<ModelList, Error> {
        self.json(Method::GET, "/v1/models", None).await
    }

    /// `GET /v1/models/{id}`: the model's detail document.
    pub async fn model(&self, id: &str) -> Result<serde_json::Value, Error> {
        self.json(Method::GET, &format!("/v1/models/{}", encode(id)), None)
            .await
    }
}
