//! The typed async client of the uplift service.
//!
//! [`Client`] covers every route: models, uplift (JSON and binary), and batch texture jobs
//! (submit, status, list, cancel, wait, download). Requests time out ([`Client::timeout`]) and
//! are retried on connection errors, `429` and `503` as [`RetryPolicy`] states (the policy the
//! Python client follows too); errors carry the server's RFC 9457 problem document ([`Error::Problem`]).
//! The wire types are the service's own, from the `api` crate (re-exported here).
//!
//! The transport is hyper over plain HTTP (`http://` URLs); put a TLS-terminating proxy in front
//! of the service for `https`.
//!
//! - [`transport`](crate::Client): connection, timeouts, retries, problem documents.
//! - `error`: [`Error`], why a call failed.
//! - `models`: [`Client::models`], [`Client::model`].
//! - `uplift`: [`Client::uplift`], [`Client::uplift_binary`] ([`BinarySpectra`]).
//! - `lights`: [`Client::lights`], [`Client::light_spectra`] (emission models).
//! - `jobs`: [`Client::submit_job`] ([`JobOptions`], [`UploadProgress`]), status, pages,
//!   cancel, wait, download.

#![warn(missing_docs)]

mod error;
mod jobs;
mod lights;
mod models;
mod transport;
mod uplift;

pub use error::Error;
pub use jobs::{Deleted, JobOptions, UploadProgress};
pub use transport::Client;
pub use uplift::BinarySpectra;
pub use uplift_api::{
    ArtifactLink, JobList, JobState, JobStatus, JobTimings, LightInfo, LightList, LightResponse,
    ModelInfo, ModelList, ProblemBody, RetryPolicy, RgbForm, Submitted, UpliftResponse,
    Wavelengths,
};
