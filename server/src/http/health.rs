//! Operations: liveness, readiness, Prometheus metrics and the OpenAPI document.

use crate::http::json_bytes;
use crate::http::metrics::{render_jobs, JobLines};
use crate::http::problem::{Kind, Problem};
use crate::http::responses;
use crate::http::state::AppState;
use axum::body::Bytes;
use axum::extract::State;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};
use uplift_api::{Health, Ready};
use utoipa_axum::router::OpenApiRouter;
use utoipa_axum::routes;

/// The operations routes (never limited, and `/healthz`, `/readyz` never need a token).
pub fn router() -> OpenApiRouter<AppState> {
    OpenApiRouter::new()
        .routes(routes!(healthz))
        .routes(routes!(readyz))
        .routes(routes!(metrics))
        .routes(routes!(openapi_json))
}

/// Liveness: answers at once, even while models load or batches run.
#[utoipa::path(get, path = "/healthz", tag = "health",
    responses((status = 200, description = "The process is alive", body = Health)))]
pub async fn healthz() -> Response {
    json_bytes(Bytes::from_static(b"{\"status\":\"ok\"}"))
}

/// Readiness: 200 once every model is loaded, 503 before (and while shutting down).
#[utoipa::path(get, path = "/readyz", tag = "health",
    responses(
        (status = 200, description = "Models loaded; uplift requests will be served", body = Ready),
        responses::NotReady,
    ))]
pub async fn readyz(State(st): State<AppState>) -> Result<Response, Problem> {
    if st.is_draining() {
        return Err(Problem::new(
            Kind::ShuttingDown,
            "the server received a shutdown signal and is finishing in-flight requests",
        ));
    }
    let reg = st.models.registry()?;
    let body = Ready {
        status: "ready".into(),
        models: reg.models.iter().map(|m| m.id.clone()).collect(),
    };
    Ok(axum::Json(body).into_response())
}

/// Prometheus metrics (text format 0.0.4).
#[utoipa::path(get, path = "/metrics", tag = "operations", security((), ("bearer" = [])),
    responses(
        (status = 200, description = "Request counts and latency histograms per method, route and status; \
            requests in flight; colours and queries served per model; model info; readiness; with --jobs, the bytes \
            finished jobs hold and queued ones expect, and the jobs retention removed",
            body = String, content_type = "text/plain; version=0.0.4"),
        responses::Unauthorized,
    ))]
pub async fn metrics(State(st): State<AppState>) -> Response {
    let mut text = st.render_metrics();
    if let Some(jobs) = &st.jobs {
        let usage = tokio::time::timeout(std::time::Duration::from_secs(2), jobs.store.usage())
            .await
            .ok()
            .and_then(Result::ok);
        let lines = JobLines {
            usage,
            quota: jobs.limits.retention.max_bytes,
            expired: jobs.tally.expired(),
            deleted: jobs.tally.deleted(),
            refused: jobs.tally.refused(),
        };
        render_jobs(&mut text, &lines);
    }
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
        )],
        text,
    )
        .into_response()
}

/// This document.
#[utoipa::path(get, path = "/openapi.json", tag = "operations", security((), ("bearer" = [])),
    responses(
        (status = 200, description = "The OpenAPI 3.1 document of this service", body = Object),
        responses::Unauthorized,
    ))]
pub async fn openapi_json(State(st): State<AppState>) -> Response {
    json_bytes(st.openapi.get().cloned().unwrap_or_default())
}
