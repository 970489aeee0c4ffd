//! Bearer-token authentication: with `UPLIFT_TOKEN` set, every route but the health checks needs
//! `Authorization: Bearer <token>`.

use crate::http::problem::{Kind, Problem};
use crate::http::state::AppState;
use axum::extract::{Request, State};
use axum::http::header;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

/// Routes that never need the bearer token.
pub const HEALTH_PATHS: [&str; 2] = ["/healthz", "/readyz"];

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
pub async fn require_token(State(st): State<AppState>, req: Request, next: Next) -> Response {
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
