//! The uplift HTTP service: RGB → reflectance spectra over HTTP for pipeline tools, in three
//! layers that import downwards only (app → http → domain), all private to the crate:
//!
//! - `config`: flags and `UPLIFT_*` environment variables ([`Config`]).
//! - `domain`: the models (`domain::models`), the uplift query (`domain::uplift`), the
//!   compute pool (`domain::compute`) and the texture jobs (`domain::jobs`, their records in
//!   the `uplift-jobs` crate); no HTTP types. Its options are its own (`ModelOptions`,
//!   `JobLimits`, `Claiming`, `Backend`), built from the [`Config`] by the app.
//! - `http`: one router per feature (`router()`), extractors, problems, middleware, the
//!   OpenAPI document built from the routers.
//! - `app`: assembles the state and the layers, and [`run`]: binds, loads and serves until a
//!   signal; [`in_process`]: the same service without a socket, for tests.
//! - `serve`: the accept loop (connection cap, header-read and keep-alive timeouts,
//!   graceful shutdown).
//!
//! The public surface is what the binary and the workspace's tests need: [`Config`], [`run`],
//! [`in_process`], [`init_logging`], [`ServeError`] (with [`ModelSetupError`]) and
//! [`JobParams`] (the stored options of a job). The wire types are the `api` crate's, shared
//! with the typed client.

#![warn(missing_docs)]

mod app;
mod config;
mod domain;
mod http;
mod serve;

pub use app::{in_process, init_logging, run, ServeError};
pub use config::{Config, TOKEN_ENV};
pub use domain::jobs::JobParams;
pub use domain::models::ModelSetupError;
