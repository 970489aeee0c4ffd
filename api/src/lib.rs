//! The uplift service's wire types, shared by the server (`server`) and the typed client
//! (`client`): what goes over HTTP, with serde and OpenAPI schemas, and nothing else (no HTTP
//! stack, no model code).
//!
//! - [`uplift`]: `POST /v1/models/{id}/uplift` bodies, `GET` query strings, answers, binary
//!   answer headers.
//! - [`models`]: `GET /v1/models` and `GET /v1/models/{id}`.
//! - [`mismatch`]: `GET /v1/models/{id}/mismatch`: the mismatch region of one colour.
//! - [`compare`]: `GET /v1/models/{id}/compare`: one colour by model, sigmoid and constraint,
//!   under several lights.
//! - [`jobs`]: `/v1/jobs`: submission parameters, states, status documents, pages.
//! - [`lights`]: `/v1/lights…`: emission models, RGB radiance → emission spectra.
//! - [`health`]: `/healthz` and `/readyz` answers.
//! - [`problem`]: RFC 9457 problem documents.
//! - [`retry`]: the retry policy both clients (Rust and Python) follow.
//! - [`patterns`]: the patterns the document gives query-string parameters.

#![warn(missing_docs)]

pub mod compare;
pub mod health;
pub mod jobs;
pub mod lights;
pub mod mismatch;
pub mod models;
pub mod patterns;
pub mod problem;
pub mod retry;
pub mod uplift;

pub use health::{Health, Ready};
pub use jobs::{
    ArtifactLink, JobList, JobState, JobStatus, JobTimings, ListQuery, SubmitQuery, Submitted,
};
pub use lights::{LightInfo, LightList, LightQuery, LightRequest, LightResponse};
pub use models::{ModelBytes, ModelDetail, ModelInfo, ModelList};
pub use problem::ProblemBody;
pub use retry::{RetryPolicy, RETRY_STATUSES};
pub use uplift::{UpliftQuery, UpliftRequest, UpliftResponse, Wavelengths};
/// The one encoding type of the project, and its 8-bit form, as the wire types use them.
pub use uplift_spectral::colour::{Encoding, RgbForm, UnknownEncoding};
