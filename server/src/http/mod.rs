//! The HTTP layer: one router per feature, each exposing `router()` with its handlers and their
//! OpenAPI annotations; extractors whose rejection is a problem; the middleware.
//!
//! - [`health`]: `/healthz`, `/readyz`, `/metrics`, `/openapi.json`.
//! - [`models`]: `/v1/models`, `/v1/models/{id}`.
//! - [`uplift`]: `/v1/models/{id}/uplift` (`GET`, `POST`).
//! - [`mismatch`]: the mismatch region, `/v1/models/{id}/mismatch`.
//! - [`compare`]: one colour by model, sigmoid and constraint, `/v1/models/{id}/compare`.
//! - [`lights`]: emission models, `/v1/lights`, `/v1/lights/{id}`, `/v1/lights/{id}/spectrum`.
//! - [`page`]: the browser page, `/` and `/assets/…` (embedded; not in the OpenAPI document).
//! - [`jobs`]: `/v1/jobs…` (answers 503 unless the server runs with `--jobs`); [`submit_query`]:
//!   a submission's query checked.
//! - [`file_body`]: a response body streaming a large file around the page cache;
//!   [`upload_body`]: an upload's body streamed to disk at its least pace.
//! - [`extract`]: path ids, query strings, bodies → checked values or a [`problem::Problem`].
//! - [`problem`]: RFC 9457 problems, and the domain errors' statuses.
//! - [`openapi`]: the document's frame (title, tags, bearer scheme, problem kinds);
//!   [`document`]: the document as served (token, limits).
//! - [`responses`]: the problem responses the annotations name, each stated once.
//! - [`state`]: [`state::AppState`], what the handlers share.
//! - [`auth`]: the bearer token; [`metrics`]: Prometheus; [`request_id`]: `X-Request-Id`;
//!   [`refuse_content_encoding`]: 415 for compressed bodies.

pub mod auth;
pub mod compare;
pub mod document;
pub mod extract;
pub mod file_body;
pub mod health;
pub mod jobs;
pub mod lights;
pub mod metrics;
pub mod mismatch;
pub mod models;
pub mod openapi;
pub mod page;
pub mod problem;
pub mod request_id;
pub mod responses;
pub mod state;
pub mod submit_query;
pub mod uplift;
pub mod upload_body;

use crate::http::problem::{Kind, Problem};
use axum::body::Bytes;
use axum::http::{header, HeaderValue};
use axum::response::{IntoResponse, Response};

/// A JSON body already serialised.
pub fn json_bytes(bytes: Bytes) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        )],
        bytes,
    )
        .into_response()
}

/// Middleware: a body sent with a `Content-Encoding` other than `identity` is refused with 415
/// (the server does not inflate bodies; ignoring the header would parse compressed bytes).
pub async fn refuse_content_encoding(
    req: axum::extract::Request,
    next: axum::middleware::Next,
) -> Response {
    let encoding = req.headers().get(header::CONTENT_ENCODING).map(|v| {
        String::from_utf8_lossy(v.as_bytes())
            .trim()
            .to_ascii_lowercase()
    });
    match encoding {
        Some(e) if !e.is_empty() && e != "identity" => {
            let shown: String = e.chars().take(40).collect();
            Problem::new(
                Kind::UnsupportedMediaType,
                format!("Content-Encoding {shown:?} is not supported; send the body uncompressed"),
            )
            .into_response()
        }
        _ => next.run(req).await,
    }
}

/// Unknown route (the job routes, too, on a server without `--jobs`: they are not mounted,
/// and not in its OpenAPI document).
pub async fn not_found(req: axum::extract::Request) -> Problem {
    let path = req.uri().path();
    if path == "/v1/jobs" || path.starts_with("/v1/jobs/") {
        return Problem::new(
            Kind::NotFound,
            "the job API is off on this server (it runs with --jobs / UPLIFT_JOBS=true on the job service only)",
        );
    }
    Problem::new(
        Kind::NotFound,
        format!("no route {} {path}; see /openapi.json", req.method()),
    )
}
