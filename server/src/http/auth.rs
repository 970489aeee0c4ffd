//! Bearer-token authentication: with `UPLIFT_TOKEN` set, every route but the health checks and the
//! page (which asks for the token and sends it on its API calls) needs exactly one
//! `Authorization: Bearer <token>` header, read as RFC 6750 §2.1 writes it.

use crate::config::is_b64token;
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

/// How an `Authorization` value reads against RFC 6750 §2.1, `credentials = "Bearer" 1*SP
/// b64token`: the scheme in any letter case (RFC 9110 §11.1), one or more spaces, the token,
/// then only the optional whitespace that RFC 9110 §5.5 excludes from a field value.
#[derive(Debug, PartialEq)]
enum Credentials<'a> {
    /// A bearer token.
    Bearer(&'a [u8]),
    /// Another scheme.
    OtherScheme,
    /// The Bearer scheme with something that is not one b64token after it.
    Malformed,
}

fn credentials(value: &[u8]) -> Credentials<'_> {
    let Some(space) = value.iter().position(|&b| b == b' ') else {
        return Credentials::OtherScheme;
    };
    let (scheme, rest) = value.split_at(space);
    if !scheme.eq_ignore_ascii_case(b"bearer") {
        return Credentials::OtherScheme;
    }
    let start = rest.iter().position(|&b| b != b' ').unwrap_or(rest.len());
    let end = rest
        .iter()
        .rposition(|&b| b != b' ' && b != b'\t')
        .map_or(start, |i| i + 1);
    let token = &rest[start..end.max(start)];
    if is_b64token(token) {
        Credentials::Bearer(token)
    } else {
        Credentials::Malformed
    }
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
    let mut values = req.headers().get_all(header::AUTHORIZATION).iter();
    let detail = match (values.next(), values.next()) {
        (None, _) => {
            "this route needs Authorization: Bearer <token> (the server runs with UPLIFT_TOKEN set)"
        }
        // Which one would count is not for the server to guess (RFC 6750 §3.1, invalid_request).
        (Some(_), Some(_)) => "send one Authorization header, not several",
        (Some(v), None) => match credentials(v.as_bytes()) {
            Credentials::Bearer(t) if token_matches(t, token.as_bytes()) => {
                return next.run(req).await
            }
            Credentials::Bearer(_) => "the bearer token is wrong",
            Credentials::OtherScheme => "the Authorization header must use the Bearer scheme",
            Credentials::Malformed => {
                "the Authorization header must be `Bearer <token>`, one token of letters, digits \
                 and -._~+/ (RFC 6750 §2.1)"
            }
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
        for v in [
            "Bearer tok",
            "bearer tok",
            "BEARER tok",
            "BeArEr   tok",
            "Bearer tok \t",
        ] {
            assert_eq!(
                credentials(v.as_bytes()),
                Credentials::Bearer(b"tok"),
                "{v}"
            );
        }
        assert_eq!(credentials(b"Basic dG9r"), Credentials::OtherScheme);
        assert_eq!(credentials(b"Bearertok"), Credentials::OtherScheme);
        for v in [
            "Bearer ",
            "Bearer a b",
            "Bearer t\u{f6}k",
            "Bearer ==",
            "Bearer a=b",
            "Bearer \ttok",
        ] {
            assert_eq!(credentials(v.as_bytes()), Credentials::Malformed, "{v:?}");
        }
        assert_eq!(
            credentials(b"Bearer a/b+c~d_e.f-g=="),
            Credentials::Bearer(b"a/b+c~d_e.f-g==")
        );
        assert!(token_matches(b"s3cret", b"s3cret"));
        assert!(!token_matches(b"s3cre", b"s3cret"));
        assert!(!token_matches(b"s3cret-and-more", b"s3cret"));
        assert!(!token_matches(b"", b"s3cret"));
    }
}
