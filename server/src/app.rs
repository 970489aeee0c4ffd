//! The application: assembles the state (models, compute pool, jobs) and the routers with
//! their layers, then binds, loads the models in the background and serves until a signal.

use crate::config::Config;
use crate::domain::compute::Compute;
use crate::domain::jobs::{self, Backend, Claiming, JobLimits, Retention, TextureJobs, UploadPace};
use crate::domain::lights::{self, Lights};
use crate::domain::models::{self, ModelOptions, ModelPlan, ModelSetupError, ModelSource};
use crate::domain::uplift::UpliftLimits;
use crate::http;
use crate::http::auth::require_token;
use crate::http::openapi::ApiDoc;
use crate::http::problem::{Kind, Problem, ProblemContext};
use crate::http::state::{AppState, Limits};
use axum::body::Bytes;
use axum::error_handling::HandleErrorLayer;
use axum::extract::DefaultBodyLimit;
use axum::http::header;
use axum::middleware;
use axum::Router;
use std::io::Write;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use tower::limit::GlobalConcurrencyLimitLayer;
use tower::load_shed::LoadShedLayer;
use tower::timeout::TimeoutLayer;
use tower::{BoxError, ServiceBuilder};
use tower_http::catch_panic::CatchPanicLayer;
use tower_http::limit::RequestBodyLimitLayer;
use utoipa::OpenApi;
use utoipa_axum::router::OpenApiRouter;

/// Why the server stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Bad flags or environment.
    #[error("configuration: {0}")]
    Config(String),
    /// The models could not be planned or loaded.
    #[error(transparent)]
    Models(#[from] ModelSetupError),
    /// Binding or serving failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// In-flight requests outlived the shutdown grace period.
    #[error("in-flight requests still running {0} ms after the shutdown signal; exiting anyway")]
    GraceExpired(u64),
}

/// Turns the limit layers' errors into problems (503 with Retry-After for both).
async fn limit_error(err: BoxError) -> Problem {
    if err.is::<tower::timeout::error::Elapsed>() {
        Problem::new(
            Kind::Timeout,
            "the request took longer than the server's --timeout-ms",
        )
        .with_header(header::RETRY_AFTER, "1")
    } else if err.is::<tower::load_shed::error::Overloaded>() {
        Problem::new(
            Kind::Overloaded,
            "too many requests in flight (--max-concurrent); retry shortly",
        )
        .with_header(header::RETRY_AFTER, "1")
    } else {
        Problem::new(Kind::Internal, format!("request failed: {err}"))
    }
}

/// The feature routers merged, with the OpenAPI document they describe: `/v1` models and
/// uplift behind the limits (timeout, concurrency with load shedding, body size), the jobs with
/// their own body limit and no timeout, the operations routes unlimited.
pub(crate) fn routers(state: &AppState) -> (Router<AppState>, utoipa::openapi::OpenApi) {
    let limits = ServiceBuilder::new()
        .layer(HandleErrorLayer::new(limit_error))
        .layer(TimeoutLayer::new(state.limits.timeout))
        .layer(LoadShedLayer::new())
        .layer(GlobalConcurrencyLimitLayer::new(
            state.limits.max_concurrent,
        ))
        .layer(RequestBodyLimitLayer::new(state.limits.max_body_bytes));
    let v1 = OpenApiRouter::new()
        .merge(http::models::router())
        .merge(http::uplift::router())
        .merge(http::mismatch::router())
        .merge(http::compare::router())
        .merge(http::lights::router())
        .route_layer(limits)
        .layer(DefaultBodyLimit::disable());
    let all = OpenApiRouter::with_openapi(ApiDoc::openapi())
        .merge(http::health::router())
        .merge(v1);
    // The job routes exist (and are documented) only where the job API runs.
    let all = match &state.jobs {
        Some(_) => all.merge(http::jobs::router(state.limits.max_upload_bytes)),
        None => all,
    };
    all.split_for_parts()
}

/// The service: the routers with every layer (request id → problem bodies → metrics → panic
/// catcher → token), its OpenAPI document installed in `state`.
pub(crate) fn router(state: AppState) -> Router {
    let (routes, doc) = routers(&state);
    let served = http::document::Served {
        token: state.token.is_some(),
        max_colours: state.limits.uplift.max_colours,
    };
    let doc = serde_json::to_value(&doc)
        .map(|d| http::document::finish(d, served))
        .and_then(|d| serde_json::to_vec_pretty(&d))
        .unwrap_or_else(|_| b"{}".to_vec());
    let _ = state.openapi.set(Bytes::from(doc));
    let ctx = Arc::new(ProblemContext {
        max_body_bytes: state.limits.max_body_bytes,
    });
    routes
        .merge(http::page::router())
        .fallback(http::not_found)
        .layer(middleware::from_fn(http::refuse_content_encoding))
        .layer(middleware::from_fn_with_state(state.clone(), require_token))
        .layer(CatchPanicLayer::new())
        .layer(middleware::from_fn_with_state(
            state.metrics.clone(),
            http::metrics::track,
        ))
        .layer(middleware::from_fn_with_state(
            ctx,
            http::problem::finish_problems,
        ))
        .layer(middleware::from_fn(http::request_id::request_id))
        .with_state(state)
}

/// Sets up `tracing` (stderr; text or JSON lines; `RUST_LOG` filters, default `info`).
pub fn init_logging(json: bool) {
    use tracing_subscriber::EnvFilter;
    let filter = EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr);
    let _ = if json {
        builder.json().try_init()
    } else {
        builder.try_init()
    };
}

/// Why serving stops.
#[derive(Clone, Debug)]
enum Stop {
    Signal(&'static str),
    Fatal(String),
}

async fn wait_for_signal() -> &'static str {
    #[cfg(unix)]
    {
        use tokio::signal::unix::{signal, SignalKind};
        let mut term = match signal(SignalKind::terminate()) {
            Ok(s) => s,
            Err(e) => {
                tracing::warn!(error = %e, "cannot listen for SIGTERM; only SIGINT stops the server");
                let _ = tokio::signal::ctrl_c().await;
                return "SIGINT";
            }
        };
        tokio::select! {
            _ = term.recv() => "SIGTERM",
            _ = tokio::signal::ctrl_c() => "SIGINT",
        }
    }
    #[cfg(not(unix))]
    {
        let _ = tokio::signal::ctrl_c().await;
        "SIGINT"
    }
}

/// Opens the job system when `--jobs` is on: the data directory and the store chosen by
/// `--jobs-db` (PostgreSQL) or SQLite in the directory; a store that cannot be used is a
/// configuration error. The workers start in [`run`].
async fn open_jobs(config: &Config) -> Result<Option<Arc<TextureJobs>>, ServeError> {
    if !config.jobs {
        tracing::info!("job API off (turn it on with --jobs)");
        return Ok(None);
    }
    let dir = config.data_dir.clone().unwrap_or_else(|| {
        config
            .cache_dir
            .clone()
            .unwrap_or_else(uplift_durable::cache::cache_dir)
            .join("jobs")
    });
    let limits = JobLimits {
        max_upload_bytes: config.max_upload_bytes,
        max_job_pixels: config.max_job_pixels,
        max_concurrent_jobs: config.max_concurrent_jobs,
        max_concurrent_uploads: config.max_concurrent_uploads,
        max_uploads_per_client: config
            .max_uploads_per_client
            .unwrap_or(config.max_concurrent_uploads),
        upload_timeout: Duration::from_millis(config.upload_timeout_ms),
        upload_pace: UploadPace {
            min_rate: config.min_upload_rate,
            window: Duration::from_millis(config.upload_rate_window_ms),
        },
        retention: Retention {
            max_age: config.job_retention,
            max_bytes: config.max_artifact_bytes,
            min_free_bytes: config.min_free_bytes,
            sweep_every: config.retention_sweep(),
        },
    };
    let backend = match &config.jobs_db {
        Some(url) => Backend::Postgres(url.clone()),
        None => Backend::Sqlite,
    };
    let lease = Duration::from_millis(config.job_lease_ms);
    let claiming = Claiming {
        replica: config
            .replica_id
            .clone()
            .unwrap_or_else(jobs::default_replica_id),
        lease,
        poll: (lease / 4).min(Duration::from_secs(1)),
    };
    let replica = claiming.replica.clone();
    let opened = TextureJobs::open(&dir, limits, &backend, claiming)
        .await
        .map_err(|e| ServeError::Config(format!("--data-dir {}: {e}", dir.display())))?;
    tracing::info!(data_dir = %dir.display(), store = opened.store.engine().name(), %replica,
        lease_ms = config.job_lease_ms, max_concurrent_jobs = config.max_concurrent_jobs,
        "jobs enabled");
    Ok(Some(opened))
}

/// The model options the flags give (`--model`, `--models-dir`, `--cache-dir`).
fn model_options(config: &Config) -> ModelOptions {
    ModelOptions {
        files: config.models.clone(),
        dir: config.models_dir.clone(),
        cache_dir: config.cache_dir.clone(),
    }
}

/// The emission models of `--emission-model`, loaded before binding (they are small, and a bad
/// file should stop the server at once).
fn load_lights(config: &Config) -> Result<Lights, ServeError> {
    if config.emission_models.is_empty() {
        return Ok(Lights::none());
    }
    Ok(lights::load(&lights::plan(&config.emission_models)?)?)
}

/// The shared state for `config`, with no models loaded yet.
fn state_for(
    config: &Config,
    jobs: Option<Arc<TextureJobs>>,
    lights: Lights,
) -> Result<AppState, ServeError> {
    let compute = Compute::new(config.threads())
        .map_err(|e| ServeError::Config(format!("compute pool: {e}")))?;
    let limits = Limits {
        max_body_bytes: config.max_body_bytes,
        uplift: UpliftLimits {
            max_colours: config.max_colours,
        },
        timeout: config.timeout(),
        max_concurrent: config.max_concurrent,
        max_upload_bytes: config.max_upload_bytes,
    };
    Ok(AppState::new(
        limits,
        config.token.clone(),
        Arc::new(ModelSource::default()),
        Arc::new(lights),
        Arc::new(compute),
        jobs,
    ))
}

/// The service for `config` in process, for tests that send it requests without a socket
/// (`tower::ServiceExt::oneshot`): the models loaded, the job store open when `--jobs` is on,
/// but no job workers started, so submitted jobs stay queued.
pub async fn in_process(config: &Config) -> Result<Router, ServeError> {
    config.validate().map_err(ServeError::Config)?;
    let plan = models::plan(&model_options(config))?;
    let lights = load_lights(config)?;
    let jobs = open_jobs(config).await?;
    let state = state_for(config, jobs, lights)?;
    let registry = tokio::task::spawn_blocking(move || models::load(&plan))
        .await
        .map_err(|e| ModelSetupError::Load(format!("model loader crashed: {e}")))??;
    state.models.install(registry);
    Ok(router(state))
}

/// Connections the kernel queues before the server accepts them (capped by the system's
/// `net.core.somaxconn`). Tokio's default, 1,024, reset part of a burst of 2,000 connections.
const LISTEN_BACKLOG: u32 = 4096;

/// Listens on the first address `listen` (`host:port`) resolves to that can be bound, with a
/// backlog of [`LISTEN_BACKLOG`].
async fn bind(listen: &str) -> std::io::Result<tokio::net::TcpListener> {
    let mut last = None;
    for addr in tokio::net::lookup_host(listen).await? {
        let socket = if addr.is_ipv4() {
            tokio::net::TcpSocket::new_v4()?
        } else {
            tokio::net::TcpSocket::new_v6()?
        };
        socket.set_reuseaddr(true)?;
        match socket
            .bind(addr)
            .and_then(|()| socket.listen(LISTEN_BACKLOG))
        {
            Ok(listener) => return Ok(listener),
            Err(e) => last = Some(e),
        }
    }
    Err(last.unwrap_or_else(|| {
        std::io::Error::new(
            std::io::ErrorKind::NotFound,
            "the address resolves to nothing",
        )
    }))
}

/// Binds, prints `listening on ADDR` on stdout, loads the models in the background and serves
/// until SIGTERM/SIGINT, then finishes in-flight requests (within the grace period).
pub async fn run(config: Config) -> Result<(), ServeError> {
    config.validate().map_err(ServeError::Config)?;
    let plan: ModelPlan = models::plan(&model_options(&config))?;
    let lights = load_lights(&config)?;
    let jobs = open_jobs(&config).await?;
    let state = state_for(&config, jobs.clone(), lights)?;
    if let Some(j) = jobs {
        jobs::start_retention(j.clone());
        jobs::start(j, state.models.clone());
    }
    let listener = bind(&config.listen).await.map_err(|e| {
        std::io::Error::new(e.kind(), format!("cannot listen on {}: {e}", config.listen))
    })?;
    let addr = listener.local_addr()?;
    {
        let mut out = std::io::stdout().lock();
        let _ = writeln!(out, "listening on {addr}");
        let _ = out.flush();
    }
    tracing::info!(
        %addr,
        max_body_bytes = config.max_body_bytes,
        max_colours = config.max_colours,
        timeout_ms = config.timeout_ms,
        max_concurrent = config.max_concurrent,
        max_connections = config.max_connections,
        header_read_timeout_ms = config.header_read_timeout_ms,
        keep_alive_timeout_ms = config.keep_alive_timeout_ms,
        compute_threads = state.compute.threads(),
        token = config.token.is_some(),
        "listening"
    );

    let (stop_tx, stop_rx) = watch::channel::<Option<Stop>>(None);

    // Models load after binding, so /healthz answers at once and /readyz says 503 until done.
    {
        let state = state.clone();
        let stop_tx = stop_tx.clone();
        tokio::spawn(async move {
            let loaded = tokio::task::spawn_blocking(move || models::load(&plan)).await;
            match loaded {
                Ok(Ok(registry)) => {
                    let ids: Vec<&str> = registry.models.iter().map(|m| m.id.as_str()).collect();
                    tracing::info!(models = ?ids, "ready");
                    state.models.install(registry);
                }
                Ok(Err(e)) => {
                    tracing::error!(error = %e, "cannot load the models");
                    let _ = stop_tx.send(Some(Stop::Fatal(e.to_string())));
                }
                Err(e) => {
                    tracing::error!(error = %e, "model loader crashed");
                    let _ = stop_tx.send(Some(Stop::Fatal(format!("model loader crashed: {e}"))));
                }
            }
        });
    }
    {
        let stop_tx = stop_tx.clone();
        tokio::spawn(async move {
            let name = wait_for_signal().await;
            let _ = stop_tx.send(Some(Stop::Signal(name)));
        });
    }

    let mut shutdown_rx = stop_rx.clone();
    let shutdown = async move {
        let _ = shutdown_rx.wait_for(|s| s.is_some()).await;
    };
    let app = router(state.clone());
    let mut server = tokio::spawn(crate::serve::serve(
        listener,
        app,
        config.conn_limits(),
        shutdown,
    ));

    let mut rx = stop_rx.clone();
    let stop = tokio::select! {
        r = &mut server => {
            // The server only ends by itself on an I/O error, or when a stop raced this select.
            let stop = stop_rx.borrow().clone();
            return match (r, stop) {
                (_, Some(Stop::Fatal(msg))) => Err(ServeError::Models(ModelSetupError::Load(msg))),
                (Ok(Ok(())), Some(Stop::Signal(name))) => {
                    tracing::info!(signal = name, "shutting down: nothing was in flight");
                    tracing::info!("stopped");
                    Ok(())
                }
                (Ok(Ok(())), _) => Ok(()),
                (Ok(Err(e)), _) => Err(ServeError::Io(e)),
                (Err(e), _) => Err(ServeError::Io(std::io::Error::other(e.to_string()))),
            };
        }
        s = rx.wait_for(|s| s.is_some()) => s.ok().and_then(|s| s.clone()),
    };
    state.start_draining();
    if let Some(j) = &state.jobs {
        j.shutdown();
    }
    let in_flight = state.metrics.in_flight();
    match &stop {
        Some(Stop::Signal(name)) => tracing::info!(
            signal = name,
            in_flight,
            "shutting down: no new connections, finishing in-flight requests"
        ),
        Some(Stop::Fatal(msg)) => tracing::error!(error = %msg, "shutting down"),
        None => {}
    }
    let grace = Duration::from_millis(config.shutdown_grace_ms);
    match tokio::time::timeout(grace, &mut server).await {
        Ok(Ok(Ok(()))) => {}
        Ok(Ok(Err(e))) => return Err(ServeError::Io(e)),
        Ok(Err(e)) => return Err(ServeError::Io(std::io::Error::other(e.to_string()))),
        Err(_) => return Err(ServeError::GraceExpired(config.shutdown_grace_ms)),
    }
    match stop {
        Some(Stop::Fatal(msg)) => Err(ServeError::Models(ModelSetupError::Load(msg))),
        _ => {
            tracing::info!("stopped");
            Ok(())
        }
    }
}
