//! The browser page: `/` and its assets under `/assets/{version}/…`, embedded in the binary (it
//! loads nothing from elsewhere) and using only the public HTTP API. Not behind the bearer token
//! (the page asks for the token itself and sends it on its API calls) and not in the OpenAPI
//! document (it is not an API).
//!
//! Caching: the HTML is `no-cache`; every asset URL carries the assets' version (the first 12 hex
//! digits of the SHA-256 of all of them), so assets are `immutable` for a year and a new build is
//! fetched afresh. Every answer carries a strict Content-Security-Policy (no inline script or
//! style, nothing from another origin) and `X-Content-Type-Options: nosniff`.

use crate::http::problem::{Kind, Problem};
use crate::http::state::AppState;
use axum::extract::Path;
use axum::http::{header, HeaderName, HeaderValue};
use axum::response::{IntoResponse, Response};
use axum::routing::get;
use axum::Router;
use std::sync::LazyLock;

/// The page's Content-Security-Policy.
pub const CONTENT_SECURITY_POLICY: &str =
    "default-src 'self'; script-src 'self'; style-src 'self'; \
    img-src 'self' blob: data:; connect-src 'self'; object-src 'none'; base-uri 'none'; \
    frame-ancestors 'none'; form-action 'none'";

/// Cache-Control of the versioned assets.
pub const ASSET_CACHE: &str = "public, max-age=31536000, immutable";

/// Where the HTML names the assets' version.
const VERSION_MARK: &str = "{{VERSION}}";

/// An embedded file: its path under `/assets/{version}/`, media type and bytes.
struct Asset {
    path: &'static str,
    content_type: &'static str,
    bytes: &'static [u8],
}

/// Declares the embedded assets, read from `server/assets/` at build time.
macro_rules! assets {
    ($($path:literal => $type:literal),* $(,)?) => {
        &[$(Asset {
            path: $path,
            content_type: $type,
            bytes: include_bytes!(concat!("../../assets/", $path)),
        }),*]
    };
}

/// Every asset the page loads (the vendored plot library with its licence among them).
static ASSETS: &[Asset] = assets! {
    "app.js" => "text/javascript; charset=utf-8",
    "api.js" => "text/javascript; charset=utf-8",
    "format.js" => "text/javascript; charset=utf-8",
    "models.js" => "text/javascript; charset=utf-8",
    "explorer.js" => "text/javascript; charset=utf-8",
    "jobs.js" => "text/javascript; charset=utf-8",
    "style.css" => "text/css; charset=utf-8",
    "icon.svg" => "image/svg+xml",
    "vendor/uPlot.esm.js" => "text/javascript; charset=utf-8",
    "vendor/uPlot.min.css" => "text/css; charset=utf-8",
    "vendor/LICENSE" => "text/plain; charset=utf-8",
};

/// The page's HTML before the version is filled in.
const INDEX_TEMPLATE: &str = include_str!("../../assets/index.html");

/// The assets' version: the first 12 hex digits of SHA-256 over every asset's path and bytes.
pub static VERSION: LazyLock<String> = LazyLock::new(|| {
    use sha2::{Digest, Sha256};
    let mut h = Sha256::new();
    for a in ASSETS {
        h.update(a.path.as_bytes());
        h.update((a.bytes.len() as u64).to_le_bytes());
        h.update(a.bytes);
    }
    h.update(INDEX_TEMPLATE.as_bytes());
    h.finalize()[..6]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
});

/// The HTML with its asset URLs versioned.
static INDEX: LazyLock<String> = LazyLock::new(|| INDEX_TEMPLATE.replace(VERSION_MARK, &VERSION));

/// `/` and `/assets/{version}/{*path}`.
pub fn router() -> Router<AppState> {
    Router::new()
        .route("/", get(index))
        .route("/assets/{version}/{*path}", get(asset))
}

/// True for the paths this router serves (they need no token).
pub fn is_page_path(path: &str) -> bool {
    path == "/" || path.starts_with("/assets/")
}

/// The headers every page answer carries.
fn secured(content_type: &'static str, cache: &'static str, body: impl IntoResponse) -> Response {
    (
        [
            (header::CONTENT_TYPE, HeaderValue::from_static(content_type)),
            (header::CACHE_CONTROL, HeaderValue::from_static(cache)),
            (
                header::CONTENT_SECURITY_POLICY,
                HeaderValue::from_static(CONTENT_SECURITY_POLICY),
            ),
            (
                header::X_CONTENT_TYPE_OPTIONS,
                HeaderValue::from_static("nosniff"),
            ),
            (
                header::REFERRER_POLICY,
                HeaderValue::from_static("no-referrer"),
            ),
            (
                HeaderName::from_static("cross-origin-opener-policy"),
                HeaderValue::from_static("same-origin"),
            ),
        ],
        body,
    )
        .into_response()
}

/// The page.
async fn index() -> Response {
    secured("text/html; charset=utf-8", "no-cache", INDEX.as_str())
}

/// One asset of the current version; another version's (an older build's) or an unknown name
/// is 404.
async fn asset(Path((version, path)): Path<(String, String)>) -> Result<Response, Problem> {
    let found = ASSETS.iter().find(|a| a.path == path);
    match found {
        Some(a) if version == *VERSION => Ok(secured(a.content_type, ASSET_CACHE, a.bytes)),
        Some(_) => Err(Problem::new(
            Kind::NotFound,
            format!(
                "assets version {version:?} is not this build's ({}); reload the page",
                *VERSION
            ),
        )),
        None => Err(Problem::new(
            Kind::NotFound,
            format!("no page asset {path:?}"),
        )),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_html_names_only_embedded_assets_of_this_version() {
        assert!(!INDEX.contains(VERSION_MARK));
        let prefix = format!("/assets/{}/", *VERSION);
        let mut named = 0;
        for part in INDEX.split(&prefix).skip(1) {
            let path: String = part.chars().take_while(|c| *c != '"').collect();
            assert!(ASSETS.iter().any(|a| a.path == path), "{path}");
            named += 1;
        }
        assert!(named >= 3, "{}", *INDEX);
        // No inline script or style for the policy to refuse.
        assert!(
            !INDEX.contains("<script>") && !INDEX.contains("style="),
            "{}",
            *INDEX
        );
    }

    #[test]
    fn page_paths_are_the_root_and_the_assets() {
        assert!(is_page_path("/"));
        assert!(is_page_path("/assets/abc/app.js"));
        assert!(!is_page_path("/v1/models"));
        assert!(!is_page_path("/openapi.json"));
    }
}
