//! The uplift HTTP service: RGB → reflectance spectra over HTTP for pipeline tools, in three
//! layers that import downwards only (app → http → domain):
//!
//! - [`config`]: flags and `UPLIFT_*` environment variables.
//! - [`domain`]: the models ([`domain::models`]), the uplift query ([`domain::uplift`]), the
//!   compute pool ([`domain::compute`]) and the texture jobs ([`domain::jobs`]); no HTTP types.
//! - [`http`]: one router per feature (`router()`), extractors, problems, middleware, the
//!   OpenAPI document built from the routers.
//! - [`app`]: assembles the state and the layers ([`app::router`]), and [`run`]: binds, loads
//!   and serves until a signal.
//! - [`serve`]: the accept loop (connection cap, header-read and keep-alive timeouts,
//!   graceful shutdown).
//!
//! The wire types are the `api` crate's, shared with the typed client.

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
