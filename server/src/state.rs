//! Shared state: limits, the model registry (filled by the background loader), readiness, the
//! bounded compute pool for large batches, metrics.

use crate::config::Config;
use crate::metrics::{Metrics, ModelLine};
use crate::models::ModelInfo;
use crate::problem::{Kind, Problem};
use bytes::Bytes;
use octree::Model;
use std::collections::HashMap;
use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::time::Duration;
use tokio::sync::{oneshot, Semaphore};

/// Request limits, from the configuration.
#[derive(Clone, Debug)]
pub struct Limits {
    /// Largest body, bytes.
    pub max_body_bytes: usize,
    /// Most colours per request; output is capped at this × 81 samples.
    pub max_colours: usize,
    /// Longest time for a /v1 request.
    pub timeout: Duration,
    /// Most /v1 requests in flight.
    pub max_concurrent: usize,
}

/// Output samples no request may exceed whatever the flags say (2^28: 1 GiB of binary rows).
pub const HARD_MAX_SAMPLES: usize = 1 << 28;

impl Limits {
    /// Most output samples (colours × wavelengths) per request: `max_colours × 81`, at most
    /// [`HARD_MAX_SAMPLES`].
    pub fn max_samples(&self) -> usize {
        self.max_colours
            .saturating_mul(octree::spectrum::N_SAMPLES)
            .min(HARD_MAX_SAMPLES)
    }
}

/// One served model with what its endpoints return, precomputed.
pub struct Served {
    /// Model id (file stem, or `default`).
    pub id: String,
    /// The model.
    pub model: Model,
    /// Summary for the listing.
    pub info: ModelInfo,
    /// `GET /v1/models/{id}` body.
    pub detail_json: Bytes,
    /// The id as a JSON string (quoted, escaped).
    pub id_json: String,
    /// Each constraint's name as a JSON string (quoted, escaped).
    pub constraint_json: Vec<String>,
    /// Colours uplifted.
    pub colours: AtomicU64,
    /// Uplift requests answered.
    pub requests: AtomicU64,
}

impl Served {
    /// Counts one answered request of `n` colours.
    pub fn count(&self, n: usize) {
        self.colours.fetch_add(n as u64, Ordering::Relaxed);
        self.requests.fetch_add(1, Ordering::Relaxed);
    }
}

/// Every served model, by id; `default` names the default model unless a file is called so.
pub struct Registry {
    /// Models in the order given.
    pub models: Vec<Arc<Served>>,
    by_id: HashMap<String, Arc<Served>>,
    default: Arc<Served>,
    /// `GET /v1/models` body.
    pub list_json: Bytes,
}

impl Registry {
    /// Builds the registry; the first model is the default. Ids must be unique and non-empty.
    pub fn new(models: Vec<Arc<Served>>, list_json: Bytes) -> Option<Registry> {
        let default = models.first()?.clone();
        let by_id = models.iter().map(|m| (m.id.clone(), m.clone())).collect();
        Some(Registry {
            models,
            by_id,
            default,
            list_json,
        })
    }

    /// The model with this id (`default` is the default model unless one is named so).
    pub fn get(&self, id: &str) -> Option<&Arc<Served>> {
        self.by_id.get(id).or(if id == "default" {
            Some(&self.default)
        } else {
            None
        })
    }

    /// The default model.
    pub fn default_model(&self) -> &Arc<Served> {
        &self.default
    }

    /// Problem for an unknown id, listing the known ones.
    pub fn unknown(&self, id: &str) -> Problem {
        let mut known: Vec<&str> = self.models.iter().map(|m| m.id.as_str()).collect();
        if !self.by_id.contains_key("default") {
            known.push("default");
        }
        let shown: String = id.chars().take(80).collect();
        Problem::new(
            Kind::UnknownModel,
            format!("no model {shown:?}; known: {}", known.join(", ")),
        )
    }
}

/// A flag a running batch polls; set when its request is dropped (timeout, client gone).
#[derive(Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// True once the request no longer wants the result.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Asks the batch to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

struct CancelOnDrop(Cancel);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.cancel();
    }
}

/// The pool large batches run on: rayon threads apart from the async runtime's, at most
/// `threads` batches at once (more wait for a permit, within the request timeout).
pub struct Compute {
    pool: rayon::ThreadPool,
    permits: Semaphore,
    threads: usize,
}

impl Compute {
    /// A pool of `threads` threads.
    pub fn new(threads: usize) -> Result<Compute, rayon::ThreadPoolBuildError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("uplift-compute-{i}"))
            .build()?;
        Ok(Compute {
            pool,
            permits: Semaphore::new(threads),
            threads,
        })
    }

    /// Threads in the pool.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Runs `f` on the pool (waiting for a permit) and returns its result; a panic becomes a 500.
    /// `f` may use rayon's parallel iterators: they run on this pool.
    pub async fn run<T, F>(&self, f: F) -> Result<T, Problem>
    where
        T: Send + 'static,
        F: FnOnce(&Cancel) -> Result<T, Problem> + Send + 'static,
    {
        let _permit = self
            .permits
            .acquire()
            .await
            .map_err(|_| Problem::new(Kind::ShuttingDown, "the compute pool is closed"))?;
        let cancel = Cancel::default();
        let _guard = CancelOnDrop(cancel.clone());
        let (tx, rx) = oneshot::channel();
        self.pool.spawn(move || {
            let r = std::panic::catch_unwind(AssertUnwindSafe(|| f(&cancel)));
            let _ = tx.send(r);
        });
        match rx.await {
            Ok(Ok(r)) => r,
            Ok(Err(_)) | Err(_) => Err(Problem::new(
                Kind::Internal,
                "the computation failed (a bug); see the server log",
            )),
        }
    }
}

/// Everything the handlers share.
pub struct AppState {
    /// Request limits.
    pub limits: Limits,
    /// Bearer token, when required.
    pub token: Option<String>,
    /// Metrics.
    pub metrics: Arc<Metrics>,
    /// Pool for large batches.
    pub compute: Compute,
    job_upload_limit: usize,
    /// The job system, once its data directory is open (unset: jobs disabled).
    pub jobs: OnceLock<Arc<crate::jobs::Jobs>>,
    registry: OnceLock<Arc<Registry>>,
    draining: AtomicBool,
}

impl AppState {
    /// State for `config`, with no models yet.
    pub fn new(config: &Config) -> Result<AppState, rayon::ThreadPoolBuildError> {
        Ok(AppState {
            limits: Limits {
                max_body_bytes: config.max_body_bytes,
                max_colours: config.max_colours,
                timeout: config.timeout(),
                max_concurrent: config.max_concurrent,
            },
            token: config.token.clone(),
            metrics: Arc::new(Metrics::default()),
            compute: Compute::new(config.threads())?,
            job_upload_limit: config.max_upload_bytes,
            jobs: OnceLock::new(),
            registry: OnceLock::new(),
            draining: AtomicBool::new(false),
        })
    }

    /// Largest job upload, bytes.
    pub fn job_upload_limit(&self) -> usize {
        self.job_upload_limit
    }

    /// Installs the loaded models; the service is ready from now on.
    pub fn set_registry(&self, registry: Registry) {
        let _ = self.registry.set(Arc::new(registry));
    }

    /// The models, or 503 while they load.
    pub fn registry(&self) -> Result<&Arc<Registry>, Problem> {
        self.registry.get().ok_or_else(Problem::not_ready)
    }

    /// Looks a model up by id.
    pub fn model(&self, id: &str) -> Result<Arc<Served>, Problem> {
        let reg = self.registry()?;
        reg.get(id).cloned().ok_or_else(|| reg.unknown(id))
    }

    /// True when the models are loaded and the server is not shutting down.
    pub fn is_ready(&self) -> bool {
        self.registry.get().is_some() && !self.is_draining()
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
        let lines: Vec<ModelLine> = self
            .registry
            .get()
            .map(|r| {
                r.models
                    .iter()
                    .map(|m| ModelLine {
                        id: &m.id,
                        gamut: m.info.gamut.as_str(),
                        constraints: m.info.constraints,
                        nodes: m.info.nodes,
                        cached_bytes: m.info.bytes.cached_spectra,
                        colours: m.colours.load(Ordering::Relaxed),
                        requests: m.requests.load(Ordering::Relaxed),
                    })
                    .collect()
            })
            .unwrap_or_default();
        self.metrics.render(self.is_ready(), &lines)
    }
}
