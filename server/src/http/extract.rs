//! Extractors whose rejection is a [`Problem`]: path ids, query strings and bodies, each naming
//! what was wrong, so handlers receive checked values only.

use crate::http::problem::{Kind, Problem};
use crate::http::state::AppState;
use axum::body::Bytes;
use axum::extract::rejection::BytesRejection;
use axum::extract::{FromRequest, FromRequestParts, Path, Query, Request};
use axum::http::request::Parts;
use axum::http::{header, HeaderMap, StatusCode};
use serde::de::DeserializeOwned;

/// The `{id}` of a `/v1/models/{id}…` route.
pub struct ModelId(pub String);

impl<S: Send + Sync> FromRequestParts<S> for ModelId {
    type Rejection = Problem;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Problem> {
        Path::<String>::from_request_parts(parts, state)
            .await
            .map(|Path(id)| ModelId(id))
            .map_err(|e| {
                Problem::new(
                    Kind::UnknownModel,
                    format!("model id in the path: {}", e.body_text()),
                )
            })
    }
}

/// The `{id}` of a `/v1/jobs/{id}` route.
pub struct JobId(pub String);

impl<S: Send + Sync> FromRequestParts<S> for JobId {
    type Rejection = Problem;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Problem> {
        Path::<String>::from_request_parts(parts, state)
            .await
            .map(|Path(id)| JobId(id))
            .map_err(|e| Problem::new(Kind::UnknownJob, format!("job id: {}", e.body_text())))
    }
}

/// The `{id}` and `{name}` of `/v1/jobs/{id}/artifacts/{name}`.
pub struct ArtifactPath(pub String, pub String);

impl<S: Send + Sync> FromRequestParts<S> for ArtifactPath {
    type Rejection = Problem;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Problem> {
        Path::<(String, String)>::from_request_parts(parts, state)
            .await
            .map(|Path((id, name))| ArtifactPath(id, name))
            .map_err(|e| {
                Problem::new(
                    Kind::UnknownArtifact,
                    format!("artifact path: {}", e.body_text()),
                )
            })
    }
}

/// A query string deserialized into `T`: an unknown enum value is `invalid-value`, anything
/// else wrong (unknown, repeated or missing parameter) `malformed-query`.
pub struct ApiQuery<T>(pub T);

impl<T: DeserializeOwned, S: Send + Sync> FromRequestParts<S> for ApiQuery<T> {
    type Rejection = Problem;

    async fn from_request_parts(parts: &mut Parts, state: &S) -> Result<Self, Problem> {
        let Query(q) = Query::<T>::from_request_parts(parts, state)
            .await
            .map_err(|e| {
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
        Ok(ApiQuery(q))
    }
}

/// Which body a route reads, and so which limit and messages apply.
#[derive(Clone, Copy)]
enum BodyKind {
    /// The JSON body of an uplift query (`--max-body-bytes`).
    Query,
}

impl BodyKind {
    fn too_large(self, state: &AppState) -> String {
        match self {
            BodyKind::Query => format!(
                "request body exceeds {} bytes (--max-body-bytes)",
                state.limits.max_body_bytes
            ),
        }
    }

    fn unreadable(self, why: String) -> Problem {
        match self {
            BodyKind::Query => Problem::new(
                Kind::MalformedJson,
                format!("cannot read the request body: {why}"),
            ),
        }
    }
}

/// Reads the body: a body-limit rejection is `body-too-large`, anything else as `kind` says.
async fn body_bytes(req: Request, state: &AppState, kind: BodyKind) -> Result<Bytes, Problem> {
    Bytes::from_request(req, state)
        .await
        .map_err(|e: BytesRejection| {
            if e.status() == StatusCode::PAYLOAD_TOO_LARGE {
                Problem::new(Kind::BodyTooLarge, kind.too_large(state))
            } else {
                kind.unreadable(e.body_text())
            }
        })
}

/// A body extractor reading `$kind`.
macro_rules! body_extractor {
    ($(#[$doc:meta])* $name:ident, $kind:expr) => {
        $(#[$doc])*
        pub struct $name(pub Bytes);

        impl FromRequest<AppState> for $name {
            type Rejection = Problem;

            async fn from_request(req: Request, state: &AppState) -> Result<Self, Problem> {
                body_bytes(req, state, $kind).await.map($name)
            }
        }
    };
}

body_extractor!(
    /// The JSON body of an uplift query (its size bounded by `--max-body-bytes`).
    QueryBody,
    BodyKind::Query
);

/// Refuses a body whose `Content-Type` is not JSON (`application/json` or `application/*+json`);
/// a body with none is taken as JSON.
pub fn require_json(headers: &HeaderMap) -> Result<(), Problem> {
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
