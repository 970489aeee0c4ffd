//! Request ids: accept a caller's `X-Request-Id` (printable ASCII, at most 128 bytes), else make
//! one; put it in the request's extensions, echo it on the response and log it.

use axum::extract::Request;
use axum::http::{HeaderName, HeaderValue};
use axum::middleware::Next;
use axum::response::Response;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::LazyLock;
use std::time::{SystemTime, UNIX_EPOCH};
use tracing::Instrument;

/// The header carrying the id, both ways.
pub static X_REQUEST_ID: HeaderName = HeaderName::from_static("x-request-id");

/// The id of the request being served (a request extension).
#[derive(Clone, Debug)]
pub struct RequestId(pub String);

/// Per-process prefix of generated ids (start time, so ids differ across restarts).
static PREFIX: LazyLock<u32> = LazyLock::new(|| {
    let t = SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos())
        .unwrap_or(0);
    (t as u32) ^ ((t >> 32) as u32) ^ std::process::id().rotate_left(16)
});
static COUNTER: AtomicU64 = AtomicU64::new(1);

/// A new id: `<process prefix>-<counter>`, both hex.
pub fn generate() -> String {
    format!(
        "{:08x}-{:06x}",
        *PREFIX,
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

/// True when a caller's id can be echoed and logged as is.
fn acceptable(v: &HeaderValue) -> bool {
    let b = v.as_bytes();
    !b.is_empty() && b.len() <= 128 && b.iter().all(|c| c.is_ascii_graphic())
}

/// Outermost middleware: assigns the id, runs the request in a span carrying it, echoes it.
pub async fn request_id(mut req: Request, next: Next) -> Response {
    let (id, value) = match req.headers().get(&X_REQUEST_ID) {
        Some(v) if acceptable(v) => (
            String::from_utf8_lossy(v.as_bytes()).into_owned(),
            v.clone(),
        ),
        _ => {
            let id = generate();
            let value = HeaderValue::from_str(&id).unwrap_or(HeaderValue::from_static("invalid"));
            (id, value)
        }
    };
    let span =
        tracing::debug_span!("request", id = %id, method = %req.method(), path = %req.uri().path());
    req.extensions_mut().insert(RequestId(id));
    let mut res = next.run(req).instrument(span.clone()).await;
    span.in_scope(|| tracing::debug!(status = res.status().as_u16(), "done"));
    res.headers_mut().insert(X_REQUEST_ID.clone(), value);
    res
}
