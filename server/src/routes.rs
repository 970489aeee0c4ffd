//! HTTP handlers: thin wrappers that pick the model, negotiate the format and hand the work to
//! [`crate::uplift`], inline for small queries and on the compute pool for large batches.

use crate::models::{ModelDetail, ModelList};
use crate::problem::{Kind, Problem, ProblemBody};
use crate::state::AppState;
use crate::uplift::{self, Format, Job, Output, UpliftQuery, UpliftRequest, UpliftResponse};
use axum::body::{Body, Bytes};
use axum::extract::rejection::{BytesRejection, PathRejection, QueryRejection};
use axum::extract::{Path, Query, State};
use axum::http::{header, HeaderMap, HeaderName, HeaderValue, StatusCode};
use axum::response::{IntoResponse, Response};
use serde::{Deserialize, Serialize};
use std::sync::Arc;
use utoipa::ToSchema;

/// `X-Spectrum-Rows`: colours in a binary answer.
pub static X_SPECTRUM_ROWS: HeaderName = HeaderName::from_static("x-spectrum-rows");
/// `X-Spectrum-Samples`: f32 values per row in a binary answer.
pub static X_SPECTRUM_SAMPLES: HeaderName = HeaderName::from_static("x-spectrum-samples");
/// `X-Wavelengths`: the grid of a binary answer, `start:end:step`.
pub static X_WAVELENGTHS: HeaderName = HeaderName::from_static("x-wavelengths");
/// `X-Model`: the model id that answered.
pub static X_MODEL: HeaderName = HeaderName::from_static("x-model");
/// `X-Constraint-Hits`: rows of a binary answer that fell in a constraint's voxel.
pub static X_CONSTRAINT_HITS: HeaderName = HeaderName::from_static("x-constraint-hits");
/// Binary answers: rows outside a scene model's region (answered by its sigmoid fallback).
pub static X_UNMODELLED_ROWS: HeaderName = HeaderName::from_static("x-unmodelled-rows");

/// Shared state as handlers take it.
pub type St = State<Arc<AppState>>;

/// `GET /healthz` body.
#[derive(Debug, Serialize, Deserialize, ToSchema)]
pub struct Health {
    /// Always `ok` while the process serves requests.
    pub status: String,
}

/// `GET /readyz` body when ready.
#[derive(Debug, Serialize, Deserialize, ToSchema)]
pub struct Ready {
    /// `ready`.
    pub status: String,
    /// Ids of the models served.
    pub models: Vec<String>,
}

fn json_bytes(bytes: Bytes) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("application/json"),
        )],
        bytes,
    )
        .into_response()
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
        (status = 503, description = "Models still loading (`not-ready`) or shutting down (`shutting-down`)",
            body = ProblemBody, content_type = "application/problem+json"),
    ))]
pub async fn readyz(State(st): St) -> Result<Response, Problem> {
    if st.is_draining() {
        return Err(Problem::new(
            Kind::ShuttingDown,
            "the server received a shutdown signal and is finishing in-flight requests",
        ));
    }
    let reg = st.registry()?;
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
            requests in flight; colours and queries served per model; model info; readiness",
            body = String, content_type = "text/plain; version=0.0.4"),
        (status = 401, description = "Token required (`unauthorized`)", body = ProblemBody, content_type = "application/problem+json"),
    ))]
pub async fn metrics(State(st): St) -> Response {
    (
        [(
            header::CONTENT_TYPE,
            HeaderValue::from_static("text/plain; version=0.0.4; charset=utf-8"),
        )],
        st.render_metrics(),
    )
        .into_response()
}

/// This document.
#[utoipa::path(get, path = "/openapi.json", tag = "operations", security((), ("bearer" = [])),
    responses(
        (status = 200, description = "The OpenAPI 3.1 document of this service", body = Object),
        (status = 401, description = "Token required (`unauthorized`)", body = ProblemBody, content_type = "application/problem+json"),
    ))]
pub async fn openapi_json() -> Response {
    json_bytes(crate::openapi::document_json())
}

/// Every model served.
#[utoipa::path(get, path = "/v1/models", tag = "models", security((), ("bearer" = [])),
    responses(
        (status = 200, description = "The models, default first", body = ModelList),
        (status = 401, description = "Token required (`unauthorized`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 503, description = "Models still loading (`not-ready`), too many requests in flight (`overloaded`) or timed out (`timeout`)",
            body = ProblemBody, content_type = "application/problem+json"),
    ))]
pub async fn list_models(State(st): St) -> Result<Response, Problem> {
    Ok(json_bytes(st.registry()?.list_json.clone()))
}

fn path_id(p: Result<Path<String>, PathRejection>) -> Result<String, Problem> {
    p.map(|Path(id)| id).map_err(|e| {
        Problem::new(
            Kind::UnknownModel,
            format!("model id in the path: {}", e.body_text()),
        )
    })
}

/// One model: parameters, sizes, fit report, constraint names.
#[utoipa::path(get, path = "/v1/models/{id}", tag = "models", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Model id (file stem; `default` names the default model)")),
    responses(
        (status = 200, description = "The model", body = ModelDetail),
        (status = 401, description = "Token required (`unauthorized`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 404, description = "No such model (`unknown-model`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 503, description = "Models still loading (`not-ready`), too many requests in flight (`overloaded`) or timed out (`timeout`)",
            body = ProblemBody, content_type = "application/problem+json"),
    ))]
pub async fn get_model(
    State(st): St,
    id: Result<Path<String>, PathRejection>,
) -> Result<Response, Problem> {
    let m = st.model(&path_id(id)?)?;
    Ok(json_bytes(m.detail_json.clone()))
}

/// Picks JSON or binary output from `Accept` (JSON unless binary is preferred).
pub fn negotiate(headers: &HeaderMap) -> Result<Format, Problem> {
    let mut best: Option<(f32, u8, Format)> = None;
    let mut any = false;
    for v in headers.get_all(header::ACCEPT) {
        let Ok(text) = v.to_str() else { continue };
        for range in text.split(',') {
            let mut parts = range.split(';');
            let media = parts.next().unwrap_or("").trim().to_ascii_lowercase();
            if media.is_empty() {
                continue;
            }
            any = true;
            let q = parts
                .filter_map(|p| {
                    p.trim()
                        .strip_prefix("q=")
                        .and_then(|q| q.trim().parse::<f32>().ok())
                })
                .next()
                .unwrap_or(1.0);
            // (quality, specificity, format): explicit types beat wildcards at equal quality.
            let cand = match media.as_str() {
                "application/json" => (q, 2, Format::Json),
                "application/octet-stream" => (q, 2, Format::Binary),
                "application/*" | "*/*" => (q, 1, Format::Json),
                _ => continue,
            };
            let better = match best {
                None => true,
                Some(b) => (cand.0, cand.1) > (b.0, b.1),
            };
            if cand.0 > 0.0 && better {
                best = Some(cand);
            }
        }
    }
    match best {
        Some((_, _, f)) => Ok(f),
        None if !any => Ok(Format::Json),
        None => Err(Problem::new(
            Kind::NotAcceptable,
            "Accept allows neither application/json nor application/octet-stream, the two forms of an uplift answer",
        )),
    }
}

fn respond(served: &crate::state::Served, job: &Job, out: Output, format: Format) -> Response {
    served.count(out.rows);
    let mut res = Response::new(Body::new(uplift::ChunkBody::new(out.chunks)));
    let h = res.headers_mut();
    let model = HeaderValue::from_str(&served.id).unwrap_or(HeaderValue::from_static("?"));
    match format {
        Format::Json => {
            h.insert(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/json"),
            );
        }
        Format::Binary => {
            h.insert(
                header::CONTENT_TYPE,
                HeaderValue::from_static("application/octet-stream"),
            );
            h.insert(X_SPECTRUM_ROWS.clone(), HeaderValue::from(out.rows));
            h.insert(X_SPECTRUM_SAMPLES.clone(), HeaderValue::from(out.samples));
            if let Ok(v) = HeaderValue::from_str(&uplift::grid_header(&job.grid)) {
                h.insert(X_WAVELENGTHS.clone(), v);
            }
            h.insert(X_CONSTRAINT_HITS.clone(), HeaderValue::from(out.hits));
            h.insert(X_UNMODELLED_ROWS.clone(), HeaderValue::from(out.unmodelled));
        }
    }
    h.insert(X_MODEL.clone(), model);
    res
}

/// Computes inline when small, else on the compute pool.
async fn run_job(
    st: &AppState,
    served: Arc<crate::state::Served>,
    job: Job,
    format: Format,
) -> Result<Response, Problem> {
    if uplift::job_samples(&job) <= uplift::INLINE_SAMPLES {
        let out = uplift::compute(&served, &job, format, false, None)?;
        return Ok(respond(&served, &job, out, format));
    }
    let s = served.clone();
    let (job, out) = st
        .compute
        .run(move |cancel| {
            let out = uplift::compute(&s, &job, format, true, Some(cancel))?;
            Ok((job, out))
        })
        .await?;
    Ok(respond(&served, &job, out, format))
}

fn check_content_type(headers: &HeaderMap) -> Result<(), Problem> {
    let Some(ct) = headers.get(header::CONTENT_TYPE) else {
        return Ok(());
    };
    let media = ct
        .to_str()
        .unwrap_or("")
        .split(';')
        .next()
        .unwrap_or("")
        .trim()
        .to_ascii_lowercase();
    if media == "application/json"
        || (media.starts_with("application/") && media.ends_with("+json"))
    {
        Ok(())
    } else {
        Err(Problem::new(
            Kind::UnsupportedMediaType,
            format!("Content-Type {media:?} is not JSON; send the body as application/json (curl: -H 'Content-Type: application/json')"),
        ))
    }
}

/// Uplifts a batch of colours.
#[utoipa::path(post, path = "/v1/models/{id}/uplift", tag = "uplift", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Model id (file stem; `default` names the default model)")),
    request_body(content = UpliftRequest, content_type = "application/json"),
    responses(
        (status = 200, description = "One spectrum per colour. With `Accept: application/octet-stream` the body is \
            the spectra as little-endian f32, row-major (`X-Spectrum-Rows` rows of `X-Spectrum-Samples` values at \
            `X-Wavelengths`; `X-Constraint-Hits` rows fell in a constraint's voxel).",
            headers(
                ("X-Model" = String, description = "Model id that answered"),
                ("X-Spectrum-Rows" = u64, description = "Binary only: rows (colours)"),
                ("X-Spectrum-Samples" = u64, description = "Binary only: f32 values per row"),
                ("X-Wavelengths" = String, description = "Binary only: grid as start:end:step, nm"),
                ("X-Constraint-Hits" = u64, description = "Binary only: rows that fell in a constraint's voxel"),
                ("X-Request-Id" = String, description = "The request id"),
            ),
            content((UpliftResponse = "application/json"), (Vec<u8> = "application/octet-stream"))),
        (status = 400, description = "The body is not JSON (`malformed-json`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 401, description = "Token required (`unauthorized`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 404, description = "No such model (`unknown-model`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 406, description = "Accept allows neither JSON nor binary (`not-acceptable`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 413, description = "Body over --max-body-bytes (`body-too-large`) or more colours than --max-colours (`too-many-colours`)",
            body = ProblemBody, content_type = "application/problem+json"),
        (status = 415, description = "Content-Type is not JSON (`unsupported-media-type`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 422, description = "A value is wrong (`invalid-value`): a colour without 3 numbers, a non-number, a value outside \
            [0, 1] (or 0..=255 for srgb8), an unknown field or encoding, a bad wavelength grid. `detail` names the element, \
            e.g. `rgb[3][1] = 1.2 lies outside [0, 1]`", body = ProblemBody, content_type = "application/problem+json"),
        (status = 503, description = "Models still loading (`not-ready`), too many requests in flight (`overloaded`, with Retry-After) \
            or slower than --timeout-ms (`timeout`)", body = ProblemBody, content_type = "application/problem+json"),
    ))]
pub async fn uplift_post(
    State(st): St,
    id: Result<Path<String>, PathRejection>,
    headers: HeaderMap,
    body: Result<Bytes, BytesRejection>,
) -> Result<Response, Problem> {
    let served = st.model(&path_id(id)?)?;
    let format = negotiate(&headers)?;
    check_content_type(&headers)?;
    let body = body.map_err(|e| {
        if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
            Problem::new(
                Kind::BodyTooLarge,
                format!(
                    "request body exceeds {} bytes (--max-body-bytes)",
                    st.limits.max_body_bytes
                ),
            )
        } else {
            Problem::new(
                Kind::MalformedJson,
                format!("cannot read the request body: {}", e.body_text()),
            )
        }
    })?;
    if body.len() <= uplift::INLINE_BODY_BYTES {
        let job = uplift::parse_body(&body, &st.limits)?;
        return run_job(&st, served, job, format).await;
    }
    // Large body: parse and compute on the pool.
    let s = served.clone();
    let limits = st.limits.clone();
    let (job, out) = st
        .compute
        .run(move |cancel| {
            let job = uplift::parse_body(&body, &limits)?;
            let out = uplift::compute(&s, &job, format, true, Some(cancel))?;
            Ok((job, out))
        })
        .await?;
    Ok(respond(&served, &job, out, format))
}

/// Uplifts one colour given in the query string, for browsers and curl.
#[utoipa::path(get, path = "/v1/models/{id}/uplift", tag = "uplift", security((), ("bearer" = [])),
    params(("id" = String, Path, description = "Model id (file stem; `default` names the default model)"), UpliftQuery),
    responses(
        (status = 200, description = "The spectrum (same shapes as the POST form, with one row)",
            content((UpliftResponse = "application/json"), (Vec<u8> = "application/octet-stream"))),
        (status = 400, description = "Unknown, repeated or missing query parameter (`malformed-query`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 401, description = "Token required (`unauthorized`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 404, description = "No such model (`unknown-model`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 406, description = "Accept allows neither JSON nor binary (`not-acceptable`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 413, description = "The grid asks for more samples than --max-colours × 81 (`too-many-colours`)", body = ProblemBody, content_type = "application/problem+json"),
        (status = 422, description = "A value is wrong (`invalid-value`), e.g. `rgb[1] = 1.2 lies outside [0, 1]`", body = ProblemBody, content_type = "application/problem+json"),
        (status = 503, description = "Models still loading (`not-ready`), too many requests in flight (`overloaded`) or timed out (`timeout`)",
            body = ProblemBody, content_type = "application/problem+json"),
    ))]
pub async fn uplift_get(
    State(st): St,
    id: Result<Path<String>, PathRejection>,
    headers: HeaderMap,
    query: Result<Query<UpliftQuery>, QueryRejection>,
) -> Result<Response, Problem> {
    let served = st.model(&path_id(id)?)?;
    let format = negotiate(&headers)?;
    let Query(q) = query.map_err(|e| {
        let text = e.body_text();
        let text = text
            .strip_prefix("Failed to deserialize query string: ")
            .unwrap_or(&text);
        let kind = if text.contains("unknown variant") {
            Kind::InvalidValue
        } else {
            Kind::MalformedQuery
        };
        Problem::new(kind, format!("query: {text}"))
    })?;
    let job = uplift::parse_query(q, &st.limits)?;
    run_job(&st, served, job, format).await
}

/// Unknown route.
pub async fn not_found(req: axum::extract::Request) -> Problem {
    Problem::new(
        Kind::NotFound,
        format!(
            "no route {} {}; see /openapi.json",
            req.method(),
            req.uri().path()
        ),
    )
}

/// Kinds of problem, as listed in the OpenAPI description.
pub fn problem_kinds_markdown() -> String {
    Kind::ALL
        .iter()
        .map(|k| {
            format!(
                "- `{}` ({}): {}",
                k.type_uri(),
                k.status().as_u16(),
                k.title()
            )
        })
        .collect::<Vec<_>>()
        .join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn accept(v: &str) -> Result<Format, Kind> {
        let mut h = HeaderMap::new();
        h.insert(header::ACCEPT, HeaderValue::from_str(v).expect("header"));
        negotiate(&h).map_err(|p| p.kind)
    }

    #[test]
    fn accept_negotiation() {
        assert_eq!(negotiate(&HeaderMap::new()).ok(), Some(Format::Json));
        assert_eq!(accept("application/octet-stream"), Ok(Format::Binary));
        assert_eq!(accept("application/json"), Ok(Format::Json));
        assert_eq!(accept("*/*"), Ok(Format::Json));
        assert_eq!(
            accept("text/html, application/xhtml+xml, */*;q=0.8"),
            Ok(Format::Json)
        );
        assert_eq!(
            accept("application/octet-stream, */*;q=0.1"),
            Ok(Format::Binary)
        );
        assert_eq!(accept("*/*, application/octet-stream"), Ok(Format::Binary));
        assert_eq!(
            accept("application/json;q=0.4, application/octet-stream;q=0.9"),
            Ok(Format::Binary)
        );
        assert_eq!(
            accept("application/octet-stream;q=0"),
            Err(Kind::NotAcceptable)
        );
        assert_eq!(accept("image/png"), Err(Kind::NotAcceptable));
    }

    #[test]
    fn problem_kinds_are_distinct() {
        let mut slugs: Vec<&str> = Kind::ALL.iter().map(|k| k.slug()).collect();
        slugs.sort();
        slugs.dedup();
        assert_eq!(slugs.len(), Kind::ALL.len());
        assert!(Kind::ALL
            .iter()
            .filter(|k| k.status().is_server_error())
            .all(|k| matches!(
                k,
                Kind::NotReady
                    | Kind::Overloaded
                    | Kind::Timeout
                    | Kind::ShuttingDown
                    | Kind::Internal
            )));
    }
}
