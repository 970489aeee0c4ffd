//! What the handlers share: the domain handles (models, compute pool, jobs), request limits,
//! the bearer token, metrics, readiness and the OpenAPI document. Cloned for every request (by
//! each layer holding it and by the `State` extractor), so a clone is one reference count.

use crate::domain::compute::Compute;
use crate::domain::jobs::TextureJobs;
use crate::domain::lights::Lights;
use crate::domain::models::ModelSource;
use crate::domain::uplift::UpliftLimits;
use crate::http::metrics::{Metrics, ModelLine};
use bytes::Bytes;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Duration;

/// Request limits, from the configuration.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Largest body, bytes.
    pub max_body_bytes: usize,
    /// Per-query limits (colours, samples).
    pub uplift: UpliftLimits,
    /// Longest time for a /v1 request.
    pub timeout: Duration,
    /// Most /v1 requests in flight.
    pub max_concurrent: usize,
    /// Largest job upload, bytes.
    pub max_upload_bytes: usize,
}

/// Everything the handlers share: one shared [`Shared`], so a clone is one atomic increment
/// (a clone per field made the state's reference counts a tenth of a single query's CPU).
#[derive(Clone)]
pub struct AppState(Arc<Shared>);

/// What an [`AppState`] points to.
pub struct Shared {
    /// Request limits.
    pub limits: Arc<Limits>,
    /// Bearer token, when required.
    pub token: Option<Arc<str>>,
    /// Metrics.
    pub metrics: Arc<Metrics>,
    /// The models (empty while they load).
    pub models: Arc<ModelSource>,
    /// The emission models (loaded before the server binds).
    pub lights: Arc<Lights>,
    /// Pool for large batches.
    pub compute: Arc<Compute>,
    /// The job system, when `--jobs` is on.
    pub jobs: Option<Arc<TextureJobs>>,
    /// The OpenAPI document, set once the routers are assembled.
    pub openapi: OnceLock<Bytes>,
    draining: AtomicBool,
}

impl std::ops::Deref for AppState {
    type Target = Shared;
    fn deref(&self) -> &Shared {
        &self.0
    }
}

impl AppState {
    /// State with these parts; not draining.
    pub fn new(
        limits: Limits,
        token: Option<String>,
        models: Arc<ModelSource>,
        lights: Arc<Lights>,
        compute: Arc<Compute>,
        jobs: Option<Arc<TextureJobs>>,
    ) -> AppState {
        AppState(Arc::new(Shared {
            limits: Arc::new(limits),
            token: token.map(Arc::from),
            metrics: Arc::new(Metrics::default()),
            models,
            lights,
            compute,
            jobs,
            openapi: OnceLock::new(),
            draining: AtomicBool::new(false),
        }))
    }

    /// True when the models are loaded and the server is not shutting down.
    pub fn is_ready(&self) -> bool {
        self.models.is_loaded() && !self.is_draining()
    }

    /// Marks the server as shutting down (readiness turns false).
    pub fn start_draining(&self) {
        self.draining.store(true, Ordering::Relaxed);
    }

    /// True after SIGTERM/SIGINT.
    pub fn is_draining(&self) -> bool {
        self.draining.load(Ordering::Relaxed)
    }

    /// The Prometheus exposition.
    pub fn render_metrics(&self) -> String {
        let usage = self.models.usage();
        let lines: Vec<ModelLine> = usage
            .iter()
            .map(|(m, colours, requests)| ModelLine {
                id: &m.id,
                gamut: m.info.gamut.as_str(),
                constraints: m.info.constraints,
                nodes: m.info.nodes,
                cached_bytes: m.info.bytes.cached_spectra,
                colours: *colours,
                requests: *requests,
            })
            .collect();
        self.metrics.render(self.is_ready(), &lines)
    }
}
