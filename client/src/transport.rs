//! The connection: one hyper client per [`Client`], bearer token, per-attempt timeouts, retries
//! on connection errors, `429` and `503` as [`RetryPolicy`] states them, and problem documents
//! turned into [`Error::Problem`].

use crate::error::Error;
use bytes::Bytes;
use http_body_util::combinators::BoxBody;
use http_body_util::{BodyExt, Full};
use hyper::{Method, Request, Response};
use hyper_util::client::legacy::connect::HttpConnector;
use hyper_util::rt::TokioExecutor;
use std::convert::Infallible;
use std::time::Duration;
use uplift_api::{ProblemBody, RetryPolicy};

/// A request body as the transport sends it.
pub(crate) type ReqBody = BoxBody<Bytes, Infallible>;

/// The client. Cheap to clone.
#[derive(Clone)]
pub struct Client {
    base: String,
    token: Option<String>,
    http: hyper_util::client::legacy::Client<HttpConnector, ReqBody>,
    /// Time allowed for each attempt to get an answer's headers (and for each body chunk).
    pub timeout: Duration,
    /// When and how often a call is tried again (default [`RetryPolicy::DEFAULT`]).
    pub retry: RetryPolicy,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client")
            .field("base", &self.base)
            .field("token", &self.token.as_ref().map(|_| "…"))
            .field("timeout", &self.timeout)
            .field("retry", &self.retry)
            .finish()
    }
}

impl Client {
    /// A client of the service at `base_url` (`http://host:port`), sending `token` as a bearer
    /// token when given. Defaults: 30 s timeout, [`RetryPolicy::DEFAULT`].
    pub fn new(base_url: &str, token: Option<String>) -> Result<Client, Error> {
        let base = base_url.trim_end_matches('/').to_string();
        let rest = base.strip_prefix("http://").ok_or_else(|| {
            Error::Url(format!(
                "{base_url:?}: only http:// URLs are supported (use a TLS proxy for https)"
            ))
        })?;
        if rest.is_empty() {
            return Err(Error::Url(format!("{base_url:?} has no host")));
        }
        let mut connector = HttpConnector::new();
        connector.set_connect_timeout(Some(Duration::from_secs(10)));
        connector.set_nodelay(true);
        let http = hyper_util::client::legacy::Client::builder(TokioExecutor::new())
            .pool_idle_timeout(Duration::from_secs(30))
            .build(connector);
        Ok(Client {
            base,
            token: token.filter(|t| !t.is_empty()),
            http,
            timeout: Duration::from_secs(30),
            retry: RetryPolicy::DEFAULT,
        })
    }

    /// The base URL.
    pub fn base_url(&self) -> &str {
        &self.base
    }

    pub(crate) fn request(
        &self,
        method: &Method,
        path: &str,
        accept: &str,
        body: ReqBody,
        content_type: Option<&str>,
    ) -> Result<Request<ReqBody>, Error> {
        let mut b = Request::builder()
            .method(method.clone())
            .uri(format!("{}{path}", self.base))
            .header(hyper::header::ACCEPT, accept);
        if let Some(t) = &self.token {
            b = b.header(hyper::header::AUTHORIZATION, format!("Bearer {t}"));
        }
        if let Some(ct) = content_type {
            b = b.header(hyper::header::CONTENT_TYPE, ct);
        }
        b.body(body).map_err(|e| Error::Url(format!("{path}: {e}")))
    }

    /// Sends a request built by `make` (once per attempt), retrying on connection errors, 429 and 503 ([`RetryPolicy`]).
    pub(crate) async fn send(
        &self,
        make: &(dyn Fn() -> Result<Request<ReqBody>, Error> + Sync),
    ) -> Result<Response<hyper::body::Incoming>, Error> {
        let mut attempt = 0u32;
        loop {
            let req = make()?;
            let r = tokio::time::timeout(self.timeout, self.http.request(req)).await;
            let wait = match r {
                Err(_) => return Err(Error::Timeout(self.timeout)),
                Ok(Err(e)) if e.is_connect() => {
                    if attempt >= self.retry.retries {
                        return Err(Error::Connect(error_chain(&e)));
                    }
                    None
                }
                Ok(Err(e)) => return Err(Error::Connect(error_chain(&e))),
                Ok(Ok(res))
                    if RetryPolicy::retries_status(res.status().as_u16())
                        && attempt < self.retry.retries =>
                {
                    res.headers()
                        .get(hyper::header::RETRY_AFTER)
                        .and_then(|v| v.to_str().ok())
                        .map(str::to_string)
                }
                Ok(Ok(res)) => return Ok(res),
            };
            tokio::time::sleep(self.retry.delay(attempt, wait.as_deref())).await;
            attempt += 1;
        }
    }

    /// The next data chunk of `body` (within the timeout), or `None` at its end.
    pub(crate) async fn next_chunk(
        &self,
        body: &mut hyper::body::Incoming,
    ) -> Result<Option<Bytes>, Error> {
        loop {
            match tokio::time::timeout(self.timeout, body.frame()).await {
                Err(_) => return Err(Error::Timeout(self.timeout)),
                Ok(None) => return Ok(None),
                Ok(Some(Err(e))) => return Err(Error::Connect(error_chain(&e))),
                Ok(Some(Ok(f))) => {
                    if let Ok(d) = f.into_data() {
                        return Ok(Some(d));
                    }
                }
            }
        }
    }

    /// Reads a whole body (each chunk within the timeout).
    pub(crate) async fn body(
        &self,
        res: Response<hyper::body::Incoming>,
    ) -> Result<(hyper::http::response::Parts, Bytes), Error> {
        let (parts, mut body) = res.into_parts();
        let mut buf = Vec::new();
        while let Some(d) = self.next_chunk(&mut body).await? {
            buf.extend_from_slice(&d);
        }
        Ok((parts, Bytes::from(buf)))
    }

    /// Turns an error status into [`Error::Problem`] (or [`Error::Status`]).
    pub(crate) async fn check(
        &self,
        res: Response<hyper::body::Incoming>,
    ) -> Result<Response<hyper::body::Incoming>, Error> {
        if res.status().is_success() {
            return Ok(res);
        }
        let status = res.status().as_u16();
        let (_, body) = self.body(res).await?;
        match serde_json::from_slice::<ProblemBody>(&body) {
            Ok(p) if !p.r#type.is_empty() => Err(Error::Problem(Box::new(p))),
            _ => Err(Error::Status {
                status,
                body: String::from_utf8_lossy(&body).chars().take(300).collect(),
            }),
        }
    }

    pub(crate) async fn json<T: serde::de::DeserializeOwned>(
        &self,
        method: Method,
        path: &str,
        body: Option<Bytes>,
    ) -> Result<T, Error> {
        let make = || {
            let (b, ct) = match &body {
                Some(b) => (Full::new(b.clone()).boxed(), Some("application/json")),
                None => (Full::new(Bytes::new()).boxed(), None),
            };
            self.request(&method, path, "application/json", b, ct)
        };
        let res = self.send(&make).await?;
        let res = self.check(res).await?;
        let (_, bytes) = self.body(res).await?;
        serde_json::from_slice(&bytes).map_err(|e| Error::Decode(format!("{path}: {e}")))
    }
}

/// Percent-encodes a query or path component.
pub(crate) fn encode(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for b in s.bytes() {
        if b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.' | b'~') {
            out.push(b as char);
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}

fn error_chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut s = e.to_string();
    let mut src = e.source();
    while let Some(c) = src {
        s.push_str(": ");
        s.push_str(&c.to_string());
        src = c.source();
    }
    s
}
