//! The uplift HTTP service: RGB → reflectance spectra over HTTP for pipeline tools.
//!
//! - [`config`]: flags and `UPLIFT_*` environment variables.
//! - [`models`]: which models to serve, loading them (or fitting the default) in the background.
//! - [`uplift`]: the query itself: parsing, validation, spectra straight into response bytes.
//! - [`routes`]: thin handlers; [`openapi`]: the generated OpenAPI 3.1 document.
//! - [`problem`]: RFC 9457 errors; [`metrics`]: Prometheus; [`request_id`]: `X-Request-Id`.
//! - [`state`]: shared state, readiness, the bounded compute pool.
//! - [`jobs`]: durable batch texture jobs (`/v1/jobs`), SQLite records and a data directory.
//!
//! [`app`] assembles the router with its layers; [`run`] binds, loads and serves until a signal.

#![warn(missing_docs)]

pub mod config;
pub mod jobs;
pub mod metrics;
pub mod models;
pub mod openapi;
pub mod problem;
pub mod request_id;
pub mod routes;
pub mod state;
pub mod uplift;

use crate::config::Config;
use crate::models::ModelPlan;
use crate::problem::{Kind, Problem, ProblemContext};
use crate::state::AppState;
use axum::error_handling::HandleErrorLayer;
use axum::extract::{DefaultBodyLimit, Request, State};
use axum::http::header;
use axum::middleware::{self, Next};
use axum::response::{IntoResponse, Response};
use axum::routing::{get, post};
use axum::Router;
use std::future::IntoFuture;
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

/// Routes that never need the bearer token.
const HEALTH_PATHS: [&str; 2] = ["/healthz", "/readyz"];

/// Why the server stopped with an error.
#[derive(Debug, thiserror::Error)]
pub enum ServeError {
    /// Bad flags or environment.
    #[error("configuration: {0}")]
    Config(String),
    /// The models could not be planned or loaded.
    #[error(transparent)]
    Models(#[from] models::ModelSetupError),
    /// Binding or serving failed.
    #[error("{0}")]
    Io(#[from] std::io::Error),
    /// In-flight requests outlived the shutdown grace period.
    #[error("in-flight requests still running {0} ms after the shutdown signal; exiting anyway")]
    GraceExpired(u64),
}

/// Constant-time comparison of a presented token with the expected one.
fn token_matches(given: &[u8], expected: &[u8]) -> bool {
    given.len() == expected.len()
        && given
            .iter()
            .zip(expected)
            .fold(0u8, |acc, (a, b)| acc | (a ^ b))
            == 0
}

/// Middleware: requires `Authorization: Bearer <token>` on every non-health route when a token is set.
async fn require_token(State(st): State<Arc<AppState>>, req: Request, next: Next) -> Response {
    let Some(token) = st.token.as_deref() else {
        return next.run(req).await;
    };
    if HEALTH_PATHS.contains(&req.uri().path()) {
        return next.run(req).await;
    }
    let given = req
        .headers()
        .get(header::AUTHORIZATION)
        .map(|v| v.as_bytes());
    let detail = match given {
        None => {
            "this route needs Authorization: Bearer <token> (the server runs with UPLIFT_TOKEN set)"
        }
        Some(v) => match v
            .strip_prefix(b"Bearer ")
            .or_else(|| v.strip_prefix(b"bearer "))
        {
            Some(t) if token_matches(t, token.as_bytes()) => return next.run(req).await,
            Some(_) => "the bearer token is wrong",
            None => "the Authorization header must use the Bearer scheme",
        },
    };
    Problem::new(Kind::Unauthorized, detail)
        .with_header(header::WWW_AUTHENTICATE, "Bearer realm=\"uplift\"")
        .into_response()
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

/// The router with every layer: request id → problem bodies → metrics → panic catcher → token,
/// and on /v1 the limits (timeout, concurrency with load shedding, body size).
pub fn app(state: Arc<AppState>) -> Router {
    let limits = ServiceBuilder::new()
        .layer(HandleErrorLayer::new(limit_error))
        .layer(TimeoutLayer::new(state.limits.timeout))
        .layer(LoadShedLayer::new())
        .layer(GlobalConcurrencyLimitLayer::new(
            state.limits.max_concurrent,
        ))
        .layer(RequestBodyLimitLayer::new(state.limits.max_body_bytes));
    let v1 = Router::new()
        .route("/v1/models", get(routes::list_models))
        .route("/v1/models/{id}", get(routes::get_model))
        .route(
            "/v1/models/{id}/uplift",
            get(routes::uplift_get).post(routes::uplift_post),
        )
        .route_layer(limits)
        .layer(DefaultBodyLimit::disable());
    // Jobs: their own body limit (--max-upload-bytes), no request timeout (uploads, downloads).
    let job_routes = Router::new()
        .route(
            "/v1/jobs",
            post(jobs::routes::submit).get(jobs::routes::list),
        )
        .route(
            "/v1/jobs/{id}",
            get(jobs::routes::status).delete(jobs::routes::cancel),
        )
        .route(
            "/v1/jobs/{id}/artifacts/{name}",
            get(jobs::routes::artifact),
        )
        .layer(DefaultBodyLimit::max(state.job_upload_limit()));
    let ctx = Arc::new(ProblemContext {
        max_body_bytes: state.limits.max_body_bytes,
    });
    Router::new()
        .route("/healthz", get(routes::healthz))
        .route("/readyz", get(routes::readyz))
        .route("/metrics", get(routes::metrics))
        .route("/openapi.json", get(routes::openapi_json))
        .merge(v1)
        .merge(job_routes)
        .fallback(routes::not_found)
        .layer(middleware::from_fn_with_state(state.clone(), require_token))
        .layer(CatchPanicLayer::new())
        .layer(middleware::from_fn_with_state(
            state.metrics.clone(),
            metrics::track,
        ))
        .layer(middleware::from_fn_with_state(
            ctx,
            problem::finish_problems,
        ))
        .layer(middleware::from_fn(request_id::request_id))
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

/// Opens the job system's data directory and starts its dispatcher. An explicit `--data-dir`
/// that cannot be used is a configuration error; the default one only disables jobs.
fn open_jobs(config: &Config, state: &Arc<AppState>) -> Result<(), ServeError> {
    let dir = config.data_dir.clone().unwrap_or_else(|| {
        config
            .cache_dir
            .clone()
            .unwrap_or_else(formats::defaults::cache_dir)
            .join("jobs")
    });
    let limits = jobs::JobLimits {
        max_upload_bytes: config.max_upload_bytes,
        max_job_pixels: config.max_job_pixels,
        max_concurrent_jobs: config.max_concurrent_jobs,
    };
    match jobs::Jobs::open(&dir, limits) {
        Ok((j, queue)) => {
            tracing::info!(data_dir = %dir.display(), max_concurrent_jobs = config.max_concurrent_jobs, "jobs enabled");
            let _ = state.jobs.set(j.clone());
            jobs::start(j, queue, state.clone());
            Ok(())
        }
        Err(e) if config.data_dir.is_some() => Err(ServeError::Config(format!("--data-dir: {e}"))),
        Err(e) => {
            tracing::warn!(error = %e, "jobs disabled");
            Ok(())
        }
    }
}

/// Binds, prints `listening on ADDR` on stdout, loads the models in the background and serves
/// until SIGTERM/SIGINT, then finishes in-flight requests (within the grace period).
pub async fn run(config: Config) -> Result<(), ServeError> {
    config.validate().map_err(ServeError::Config)?;
    let plan: ModelPlan = models::plan(&config)?;
    let state = Arc::new(
        AppState::new(&config).map_err(|e| ServeError::Config(format!("compute pool: {e}")))?,
    );
    open_jobs(&config, &state)?;
    let listener = tokio::net::TcpListener::bind(&config.listen)
        .await
        .map_err(|e| {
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
                    state.set_registry(registry);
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
    let app = app(state.clone());
    let mut server = tokio::spawn(
        axum::serve(listener, app)
            .with_graceful_shutdown(shutdown)
            .into_future(),
    );

    let mut rx = stop_rx.clone();
    let stop = tokio::select! {
        r = &mut server => {
            // The server only ends by itself on an I/O error, or when a stop raced this select.
            let stop = stop_rx.borrow().clone();
            return match (r, stop) {
                (_, Some(Stop::Fatal(msg))) => Err(ServeError::Models(models::ModelSetupError::Load(msg))),
                (Ok(Ok(())), _) => Ok(()),
                (Ok(Err(e)), _) => Err(ServeError::Io(e)),
                (Err(e), _) => Err(ServeError::Io(std::io::Error::other(e.to_string()))),
            };
        }
        s = rx.wait_for(|s| s.is_some()) => s.ok().and_then(|s| s.clone()),
    };
    state.start_draining();
    if let Some(j) = state.jobs.get() {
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
        Some(Stop::Fatal(msg)) => Err(ServeError::Models(models::ModelSetupError::Load(msg))),
        _ => {
            tracing::info!("stopped");
            Ok(())
        }
    }
}
