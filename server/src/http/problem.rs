//! RFC 9457 problem details (`application/problem+json`): every error the service returns.
//!
//! Handlers return a [`Problem`]; it travels to the outer [`finish_problems`] middleware as a
//! response extension, which writes the body with the request's path and id. Responses that other
//! layers produce with an error status and no problem body (axum's 405, tower-http's 413, a
//! caught panic) are turned into problems there too, so every 4xx/5xx has the same shape.

use crate::domain::compute::ComputeError;
use crate::domain::models::ModelError;
use crate::domain::uplift::UpliftError;
use crate::http::request_id::RequestId;
use axum::body::Body;
use axum::extract::{Request, State};
use axum::http::{header, HeaderValue, StatusCode};
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};
use std::sync::Arc;
use uplift_api::problem::PROBLEM_JSON;
use uplift_api::ProblemBody;

/// The kinds of problem the service reports; each has a stable `type` URI and title.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// 400: the JSON body does not parse.
    MalformedJson,
    /// 400: the query string does not parse or names an unknown parameter.
    MalformedQuery,
    /// 400: the request head is not HTTP/1.1 (answered for hyper, which parses it).
    MalformedRequest,
    /// 431: the request head is larger than the server reads.
    HeadersTooLarge,
    /// 414: the request URI is longer than the server reads.
    UriTooLong,
    /// 401: the bearer token is missing or wrong.
    Unauthorized,
    /// 404: no such model id.
    UnknownModel,
    /// 404: no such route.
    NotFound,
    /// 404: no such job id.
    UnknownJob,
    /// 404: the job has no artifact of that name.
    UnknownArtifact,
    /// 409: the job is not in a state that allows this (downloading from an unfinished one).
    JobState,
    /// 405: the route exists but not with this method.
    MethodNotAllowed,
    /// 406: the `Accept` header allows neither JSON nor binary output.
    NotAcceptable,
    /// 413: the body is larger than `--max-body-bytes`.
    BodyTooLarge,
    /// 413: more colours (or output samples) than `--max-colours` allows.
    TooManyColours,
    /// 415: the body is not JSON.
    UnsupportedMediaType,
    /// 422: the JSON parses but a value is wrong (length, type, NaN, range, grid, encoding).
    InvalidValue,
    /// 503: the models are still loading.
    NotReady,
    /// 503: more than `--max-concurrent` requests are in flight; retry later.
    Overloaded,
    /// 503: the request took longer than `--timeout-ms`.
    Timeout,
    /// 408: an upload's body came slower than `--min-upload-rate`, or took longer than
    /// `--upload-timeout-ms`.
    SlowUpload,
    /// 503: the server is shutting down.
    ShuttingDown,
    /// 507: a job's estimated output does not fit in `--max-artifact-bytes` or the free space
    /// of the data directory.
    InsufficientStorage,
    /// 500: a bug (a caught panic); never caused by the request's content.
    Internal,
    /// Any other status produced outside the handlers.
    Other,
}

impl Kind {
    /// Every kind, for documentation.
    pub const ALL: [Kind; 24] = [
        Kind::MalformedJson,
        Kind::MalformedQuery,
        Kind::MalformedRequest,
        Kind::HeadersTooLarge,
        Kind::UriTooLong,
        Kind::Unauthorized,
        Kind::UnknownModel,
        Kind::NotFound,
        Kind::UnknownJob,
        Kind::UnknownArtifact,
        Kind::JobState,
        Kind::MethodNotAllowed,
        Kind::NotAcceptable,
        Kind::BodyTooLarge,
        Kind::TooManyColours,
        Kind::UnsupportedMediaType,
        Kind::InvalidValue,
        Kind::NotReady,
        Kind::Overloaded,
        Kind::Timeout,
        Kind::SlowUpload,
        Kind::ShuttingDown,
        Kind::InsufficientStorage,
        Kind::Internal,
    ];

    /// Short stable slug, the last part of the `type` URI.
    pub fn slug(self) -> &'static str {
        match self {
            Kind::MalformedJson => "malformed-json",
            Kind::MalformedQuery => "malformed-query",
            Kind::MalformedRequest => "malformed-request",
            Kind::HeadersTooLarge => "headers-too-large",
            Kind::UriTooLong => "uri-too-long",
            Kind::Unauthorized => "unauthorized",
            Kind::UnknownModel => "unknown-model",
            Kind::NotFound => "not-found",
            Kind::UnknownJob => "unknown-job",
            Kind::UnknownArtifact => "unknown-artifact",
            Kind::JobState => "job-state",
            Kind::MethodNotAllowed => "method-not-allowed",
            Kind::NotAcceptable => "not-acceptable",
            Kind::BodyTooLarge => "body-too-large",
            Kind::TooManyColours => "too-many-colours",
            Kind::UnsupportedMediaType => "unsupported-media-type",
            Kind::InvalidValue => "invalid-value",
            Kind::NotReady => "not-ready",
            Kind::Overloaded => "overloaded",
            Kind::Timeout => "timeout",
            Kind::SlowUpload => "upload-too-slow",
            Kind::ShuttingDown => "shutting-down",
            Kind::InsufficientStorage => "insufficient-storage",
            Kind::Internal => "internal",
            Kind::Other => "http-error",
        }
    }

    /// HTTP status of this kind.
    pub fn status(self) -> StatusCode {
        match self {
            Kind::MalformedJson | Kind::MalformedQuery | Kind::MalformedRequest => {
                StatusCode::BAD_REQUEST
            }
            Kind::HeadersTooLarge => StatusCode::REQUEST_HEADER_FIELDS_TOO_LARGE,
            Kind::UriTooLong => StatusCode::URI_TOO_LONG,
            Kind::Unauthorized => StatusCode::UNAUTHORIZED,
            Kind::UnknownModel | Kind::NotFound | Kind::UnknownJob | Kind::UnknownArtifact => {
                StatusCode::NOT_FOUND
            }
            Kind::JobState => StatusCode::CONFLICT,
            Kind::SlowUpload => StatusCode::REQUEST_TIMEOUT,
            Kind::MethodNotAllowed => StatusCode::METHOD_NOT_ALLOWED,
            Kind::NotAcceptable => StatusCode::NOT_ACCEPTABLE,
            Kind::BodyTooLarge | Kind::TooManyColours => StatusCode::PAYLOAD_TOO_LARGE,
            Kind::UnsupportedMediaType => StatusCode::UNSUPPORTED_MEDIA_TYPE,
            Kind::InvalidValue => StatusCode::UNPROCESSABLE_ENTITY,
            Kind::NotReady | Kind::Overloaded | Kind::Timeout | Kind::ShuttingDown => {
                StatusCode::SERVICE_UNAVAILABLE
            }
            Kind::InsufficientStorage => StatusCode::INSUFFICIENT_STORAGE,
            Kind::Internal | Kind::Other => StatusCode::INTERNAL_SERVER_ERROR,
        }
    }

    /// Human-readable summary, the same for every occurrence.
    pub fn title(self) -> &'static str {
        match self {
            Kind::MalformedJson => "Request body is not valid JSON",
            Kind::MalformedQuery => "Query string is malformed",
            Kind::MalformedRequest => "Request is not valid HTTP/1.1",
            Kind::HeadersTooLarge => "Request headers too large",
            Kind::UriTooLong => "Request URI too long",
            Kind::Unauthorized => "Missing or wrong bearer token",
            Kind::UnknownModel => "No such model",
            Kind::NotFound => "No such route",
            Kind::UnknownJob => "No such job",
            Kind::UnknownArtifact => "No such artifact",
            Kind::JobState => "The job's state does not allow this",
            Kind::MethodNotAllowed => "Method not allowed on this route",
            Kind::NotAcceptable => "No acceptable response type",
            Kind::BodyTooLarge => "Request body too large",
            Kind::TooManyColours => "Too many colours in one request",
            Kind::UnsupportedMediaType => "Request body must be JSON",
            Kind::InvalidValue => "Invalid value in the request",
            Kind::NotReady => "Models are still loading",
            Kind::Overloaded => "Too many requests in flight",
            Kind::Timeout => "Request timed out",
            Kind::SlowUpload => "The upload arrived too slowly",
            Kind::ShuttingDown => "Server is shutting down",
            Kind::InsufficientStorage => "Not enough storage for this job's output",
            Kind::Internal => "Internal server error",
            Kind::Other => "HTTP error",
        }
    }

    /// The `type` URI (a URN: stable, not meant to be dereferenced).
    pub fn type_uri(self) -> String {
        format!(
            "{}{}",
            uplift_api::problem::PROBLEM_TYPE_PREFIX,
            self.slug()
        )
    }
}

impl From<ModelError> for Problem {
    fn from(e: ModelError) -> Problem {
        match e {
            ModelError::NotReady => Problem::not_ready(),
            ModelError::Unknown { .. } | ModelError::UnknownLight { .. } => {
                Problem::new(Kind::UnknownModel, e.to_string())
            }
        }
    }
}

impl From<ComputeError> for Problem {
    fn from(e: ComputeError) -> Problem {
        let kind = match e {
            ComputeError::Closed => Kind::ShuttingDown,
            ComputeError::Crashed => Kind::Internal,
        };
        Problem::new(kind, e.to_string())
    }
}

impl From<UpliftError> for Problem {
    fn from(e: UpliftError) -> Problem {
        let kind = match &e {
            UpliftError::MalformedJson(_) => Kind::MalformedJson,
            UpliftError::Invalid(_) | UpliftError::Outside(_) => Kind::InvalidValue,
            UpliftError::TooManyColours(_) => Kind::TooManyColours,
            UpliftError::Abandoned => Kind::Timeout,
            UpliftError::Compute(c) => return Problem::from(c.clone()),
        };
        Problem::new(kind, e.to_string())
    }
}

/// A problem to report: kind, precise detail, and extra headers (`Retry-After`, `WWW-Authenticate`).
#[derive(Clone, Debug)]
pub struct Problem {
    /// What kind of problem (fixes status, type and title).
    pub kind: Kind,
    /// Status, normally `kind.status()`; differs only for [`Kind::Other`].
    pub status: StatusCode,
    /// Which element, what was wrong.
    pub detail: String,
    /// Headers to add to the response.
    pub headers: Vec<(header::HeaderName, HeaderValue)>,
}

impl Problem {
    /// A problem of `kind` with `detail`.
    pub fn new(kind: Kind, detail: impl Into<String>) -> Problem {
        Problem {
            kind,
            status: kind.status(),
            detail: detail.into(),
            headers: Vec::new(),
        }
    }

    /// Adds a response header.
    pub fn with_header(mut self, name: header::HeaderName, value: &'static str) -> Problem {
        self.headers.push((name, HeaderValue::from_static(value)));
        self
    }

    /// 503 while the models load.
    pub fn not_ready() -> Problem {
        Problem::new(Kind::NotReady, "models are still loading; poll /readyz")
            .with_header(header::RETRY_AFTER, "1")
    }

    /// Shorthand for [`Kind::InvalidValue`].
    pub fn invalid(detail: impl Into<String>) -> Problem {
        Problem::new(Kind::InvalidValue, detail)
    }

    /// The body as written: RFC 9457 members plus `request_id`.
    pub fn body(&self, instance: &str, request_id: &str) -> ProblemBody {
        ProblemBody {
            r#type: self.kind.type_uri(),
            title: if self.kind == Kind::Other {
                self.status
                    .canonical_reason()
                    .unwrap_or("HTTP error")
                    .to_string()
            } else {
                self.kind.title().to_string()
            },
            status: self.status.as_u16(),
            detail: self.detail.clone(),
            instance: instance.to_string(),
            request_id: request_id.to_string(),
        }
    }
}

impl std::fmt::Display for Problem {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{} ({}): {}",
            self.status.as_u16(),
            self.kind.slug(),
            self.detail
        )
    }
}

impl IntoResponse for Problem {
    fn into_response(self) -> Response {
        let mut res = Response::new(Body::empty());
        *res.status_mut() = self.status;
        for (k, v) in &self.headers {
            res.headers_mut().insert(k.clone(), v.clone());
        }
        res.extensions_mut().insert(Arc::new(self));
        res
    }
}

/// What [`finish_problems`] needs to phrase problems raised outside the handlers.
#[derive(Clone, Debug)]
pub struct ProblemContext {
    /// `--max-body-bytes`, for the 413 from the body-limit layer.
    pub max_body_bytes: usize,
}

/// Outer middleware: writes every problem body, converting bare error responses into problems.
pub async fn finish_problems(
    State(ctx): State<Arc<ProblemContext>>,
    req: Request,
    next: Next,
) -> Response {
    let instance = req.uri().path().to_string();
    let request_id = req
        .extensions()
        .get::<RequestId>()
        .map(|r| r.0.clone())
        .unwrap_or_default();
    let method = req.method().clone();
    let mut res = next.run(req).await;
    let status = res.status();
    let problem = match res.extensions_mut().remove::<Arc<Problem>>() {
        Some(p) => p,
        None if status.is_client_error() || status.is_server_error() => {
            let is_problem = res
                .headers()
                .get(header::CONTENT_TYPE)
                .is_some_and(|v| v.as_bytes().starts_with(PROBLEM_JSON.as_bytes()));
            if is_problem {
                return res;
            }
            Arc::new(problem_for_status(status, &method, &instance, &ctx))
        }
        None => return res,
    };
    let body = problem.body(&instance, &request_id);
    let bytes = serde_json::to_vec(&body).unwrap_or_default();
    if problem.kind == Kind::Internal {
        tracing::error!(request_id = %request_id, status = status.as_u16(), detail = %problem.detail, "request failed");
    } else if status.is_server_error() {
        tracing::info!(request_id = %request_id, status = status.as_u16(), detail = %problem.detail, "request refused");
    } else {
        tracing::debug!(request_id = %request_id, status = status.as_u16(), detail = %problem.detail, "request rejected");
    }
    let (mut parts, _) = res.into_parts();
    parts
        .headers
        .insert(header::CONTENT_TYPE, HeaderValue::from_static(PROBLEM_JSON));
    parts.headers.remove(header::CONTENT_LENGTH);
    Response::from_parts(parts, Body::from(bytes))
}

/// A problem for an error response some layer made without one.
fn problem_for_status(
    status: StatusCode,
    method: &axum::http::Method,
    path: &str,
    ctx: &ProblemContext,
) -> Problem {
    match status {
        StatusCode::PAYLOAD_TOO_LARGE => Problem::new(
            Kind::BodyTooLarge,
            format!(
                "request body exceeds {} bytes (--max-body-bytes)",
                ctx.max_body_bytes
            ),
        ),
        StatusCode::METHOD_NOT_ALLOWED => Problem::new(
            Kind::MethodNotAllowed,
            format!("{method} is not allowed on {path}; the Allow header lists the methods"),
        ),
        StatusCode::NOT_FOUND => Problem::new(
            Kind::NotFound,
            format!("no route {method} {path}; see /openapi.json"),
        ),
        StatusCode::INTERNAL_SERVER_ERROR => {
            Problem::new(Kind::Internal, "the server hit a bug handling this request")
        }
        s => Problem {
            kind: Kind::Other,
            status: s,
            detail: format!("{method} {path} failed with status {}", s.as_u16()),
            headers: vec![],
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
                    | Kind::InsufficientStorage
                    | Kind::Internal
            )));
    }
}
