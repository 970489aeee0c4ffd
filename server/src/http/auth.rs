//! Bearer-token authentication: with `UPLIFT_TOKEN` set, every route but the health checks and the
//! page (which asks for the token and sends it on its API calls) needs `Authorization: Bearer <token>`.

use crate::http::problem::{Kind, Problem};
use crate::http::state::AppState;
use axum::extract::{Request, State};
use axum::http::header;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

/// Routes that never need the bearer token.
pub const HEALTH_PATHS: [&str; 2] = ["/healthz", "/readyz"];

/// Compares a presented token with the expected one through their SHA-256 digests, in constant
/// time over the fixed-size digests: neither the content nor the length leaks through timing.
fn token_matches(given: &[u8], expected: &[u8]) -> bool {
    use sha2::{Digest, Sha256};
    let (a, b) = (Sha256::digest(given), Sha256::digest(expected));
    a.iter()
        .zip(b.iter())
        .fold(0u8, |acc, (x, y)| acc | (x ^ y))
        == 0
}

/// The credentials of an `Authorization` value whose scheme is `Bearer` in any letter case
/// (RFC 9110 §11.1: auth schemes are case-insensitive), or `None` for another scheme.
fn bearer_credentials(value: &[u8]) -> Option<&[u8]> {
    let space = value.iter().position(|&b| b == b' ')?;
    let (scheme, rest) = value.split_at(space);
    if !scheme.eq_ignore_ascii_case(b"bearer") {
        return None;
    }
    let start = rest.iter().position(|&b| b != b' ').unwrap_or(rest.len());
    Some(&rest[start..])
}

/// Middleware: requires `Authorization: Bearer <token>` on every non-health route when a token is set.
pub async fn require_token(State(st): State<AppState>, req: Request, next: Next) -> Response {
    let Some(token) = st.token.as_deref() else {
        return next.run(req).await;
    };
    let path = req.uri().path();
    if HEALTH_PATHS.contains(&path) || crate::http::page::is_page_path(path) {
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
        Some(v) => match bearer_credentials(v) {
            Some(t) if token_matches(t, token.as_bytes()) => return next.run(req).await,
            Some(_) => "the bearer token is wrong",
            None => "the Authorization header must use the Bearer scheme",
        },
    };
    Problem::new(Kind::Unauthorized, detail)
        .with_header(header::WWW_AUTHENTICATE, "Bearer realm=\"uplift\"")
        .into_response()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_scheme_is_case_insensitive_and_the_token_exact() {
        for v in ["Bearer tok", "bearer tok", "BEARER tok", "BeArEr   tok"] {
            assert_eq!(bearer_credentials(v.as_bytes()), Some(&b"tok"[..]), "{v}");
        }
        assert_eq!(bearer_credentials(b"Basic dG9r"), None);
        assert_eq!(bearer_credentials(b"Bearertok"), None);
        assert!(token_matches(b"s3cret", b"s3cret"));
        assert!(!token_matches(b"s3cre", b"s3cret"));
        assert!(!token_matches(b"s3cret-and-more", b"s3cret"));
        assert!(!token_matches(b"", b"s3cret"));
    }
}
