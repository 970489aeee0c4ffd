//! The typed async client of the uplift service and the pieces of the `uplift` command line.
//!
//! [`Client`] covers every route: models, uplift (JSON and binary), and batch texture jobs
//! (submit, status, list, cancel, wait, download). Requests time out ([`Client::timeout`]) and
//! are retried with exponential backoff on connection errors and `503` (honouring
//! `Retry-After`); errors carry the server's RFC 9457 problem document ([`Error::Problem`]).
//!
//! The transport is hyper over plain HTTP (`http://` URLs); put a TLS-terminating proxy in front
//! of the service for `https`.

#![warn(missing_docs)]

use bytes::Bytes;
use http_body_util::combinators::BoxBody;
use http_body_util::{BodyExt, Full};
use hyper::body::{Body, Frame};
use hyper::{Method, Request, Response, StatusCode};
use hyper_util::client::legacy::connect::HttpConnector;
use hyper_util::rt::TokioExecutor;
use serde::{Deserialize, Serialize};
use std::convert::Infallible;
use std::path::Path;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

/// An RFC 9457 problem document as the service returns it.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct Problem {
    /// `urn:uplift:problem:<slug>`.
    #[serde(rename = "type", default)]
    pub kind: String,
    /// Summary of the kind.
    #[serde(default)]
    pub title: String,
    /// HTTP status.
    #[serde(default)]
    pub status: u16,
    /// What exactly was wrong.
    #[serde(default)]
    pub detail: String,
    /// Request path.
    #[serde(default)]
    pub instance: String,
    /// Request id (`X-Request-Id`).
    #[serde(default)]
    pub request_id: String,
}

impl Problem {
    /// The slug of `type` (`unknown-job`, `invalid-value`, …).
    pub fn slug(&self) -> &str {
        self.kind.rsplit(':').next().unwrap_or(&self.kind)
    }
}

/// Why a call failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The base URL or a path is not usable.
    #[error("invalid URL: {0}")]
    Url(String),
    /// No connection (after the retries).
    #[error("cannot reach the server: {0}")]
    Connect(String),
    /// No answer within the timeout.
    #[error("no answer within {0:?}")]
    Timeout(Duration),
    /// The server answered with a problem document.
    #[error("{} {}: {}", .0.status, .0.slug(), .0.detail)]
    Problem(Box<Problem>),
    /// The server answered with an unexpected status and no problem document.
    #[error("HTTP {status}: {body}")]
    Status {
        /// Status code.
        status: u16,
        /// Start of the body.
        body: String,
    },
    /// The answer does not parse.
    #[error("cannot read the answer: {0}")]
    Decode(String),
    /// A local file could not be read or written.
    #[error("{0}")]
    Io(#[from] std::io::Error),
}

impl Error {
    /// The problem document, when the server sent one.
    pub fn problem(&self) -> Option<&Problem> {
        match self {
            Error::Problem(p) => Some(p.as_ref()),
            _ => None,
        }
    }
}

/// A model as `GET /v1/models` lists it (the fields pipelines use; the rest is in `extra`).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelInfo {
    /// Model id.
    pub id: String,
    /// True for the model `default` names.
    #[serde(default)]
    pub default: bool,
    /// Gamut of the model.
    #[serde(default)]
    pub gamut: String,
    /// Constraints honoured.
    #[serde(default)]
    pub constraints: usize,
    /// Tree nodes.
    #[serde(default)]
    pub nodes: usize,
    /// Every other field.
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// `GET /v1/models`.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ModelList {
    /// The models, default first.
    pub models: Vec<ModelInfo>,
}

/// How the numbers of an uplift query are read.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RgbEncoding {
    /// sRGB-encoded values in [0, 1].
    #[default]
    Srgb,
    /// Linear values in [0, 1].
    Linear,
    /// 8-bit sRGB integers 0..=255.
    Srgb8,
}

/// A wavelength grid, nm.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Wavelengths {
    /// First wavelength.
    pub start: f64,
    /// Last wavelength.
    pub end: f64,
    /// Spacing.
    pub step: f64,
}

/// The JSON answer of an uplift query.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct UpliftResponse {
    /// Model that answered.
    pub model: String,
    /// Wavelengths, nm.
    pub wavelengths: Vec<f64>,
    /// One spectrum per colour.
    pub spectra: Vec<Vec<f32>>,
    /// Constraint each colour fell in, if any.
    pub constraints: Vec<Option<String>>,
    /// Whether the model covers each colour.
    pub modelled: Vec<bool>,
}

/// The binary answer of an uplift query: `rows × samples` little-endian f32.
#[derive(Clone, Debug)]
pub struct BinarySpectra {
    /// Model that answered.
    pub model: String,
    /// Colours.
    pub rows: usize,
    /// Samples per colour.
    pub samples: usize,
    /// `X-Wavelengths`: `start:end:step`.
    pub wavelengths: String,
    /// Row-major spectra.
    pub data: Vec<f32>,
}

/// States of a job.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum JobState {
    /// Waiting for a worker.
    Queued,
    /// Being processed.
    Running,
    /// Finished with artifacts.
    Done,
    /// Stopped with an error.
    Failed,
    /// Cancelled.
    Cancelled,
}

impl JobState {
    /// True once the job will not change.
    pub fn is_finished(self) -> bool {
        matches!(
            self,
            JobState::Done | JobState::Failed | JobState::Cancelled
        )
    }
}

/// `202` answer of a submission.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Submitted {
    /// Job id.
    pub id: String,
    /// Status URL.
    pub url: String,
    /// `queued`.
    pub state: JobState,
}

/// One artifact of a finished job.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Artifact {
    /// File name.
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
    /// Media type.
    pub content_type: String,
    /// Download URL (path).
    pub url: String,
}

/// A job's state, progress, timings, error and artifacts.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JobStatus {
    /// Job id.
    pub id: String,
    /// Status URL.
    pub url: String,
    /// State.
    pub state: JobState,
    /// Fraction done.
    pub progress: f64,
    /// Stage while running.
    #[serde(default)]
    pub stage: Option<String>,
    /// Model id.
    pub model: String,
    /// Upload name.
    pub name: String,
    /// Times started.
    #[serde(default)]
    pub attempts: i64,
    /// Timings (Unix ms, stage seconds).
    #[serde(default)]
    pub timings: serde_json::Value,
    /// Why it failed.
    #[serde(default)]
    pub error: Option<String>,
    /// Artifacts, once done.
    #[serde(default)]
    pub artifacts: Vec<Artifact>,
    /// Texture figures, once done.
    #[serde(default)]
    pub report: Option<serde_json::Value>,
}

/// A page of jobs.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct JobList {
    /// Jobs on this page, newest first.
    pub jobs: Vec<JobStatus>,
    /// Page, from 1.
    pub page: u64,
    /// Jobs per page.
    pub per_page: u64,
    /// Jobs in all.
    pub total: u64,
}

/// Options of a job submission; `None` leaves the server's default.
#[derive(Clone, Debug, Default)]
pub struct JobOptions {
    /// Model id.
    pub model: Option<String>,
    /// `srgb` or `linear`.
    pub encoding: Option<String>,
    /// Outputs, e.g. `["exr", "previews", "heatmap"]`.
    pub outputs: Vec<String>,
    /// Bands, `start:end:step`.
    pub wavelengths: Option<String>,
    /// f16 (true) or f32.
    pub half: Option<bool>,
    /// Preview illuminants.
    pub previews: Vec<String>,
    /// Heat-map illuminant.
    pub heatmap: Option<String>,
    /// Original file name (format hint).
    pub name: Option<String>,
}

impl JobOptions {
    fn query(&self) -> String {
        let mut q: Vec<(&str, String)> = vec![];
        if let Some(v) = &self.model {
            q.push(("model", v.clone()));
        }
        if let Some(v) = &self.encoding {
            q.push(("encoding", v.clone()));
        }
        if !self.outputs.is_empty() {
            q.push(("outputs", self.outputs.join(",")));
        }
        if let Some(v) = &self.wavelengths {
            q.push(("wavelengths", v.clone()));
        }
        if let Some(v) = self.half {
            q.push(("half", v.to_string()));
        }
        if !self.previews.is_empty() {
            q.push(("previews", self.previews.join(",")));
        }
        if let Some(v) = &self.heatmap {
            q.push(("heatmap", v.clone()));
        }
        if let Some(v) = &self.name {
            q.push(("name", v.clone()));
        }
        q.iter()
            .map(|(k, v)| format!("{k}={}", encode(v)))
            .collect::<Vec<_>>()
            .join("&")
    }
}

/// Percent-encodes a query or path component.
fn encode(s: &str) -> String {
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

/// Upload progress: `(bytes sent, total)`.
pub type UploadProgress = Arc<dyn Fn(u64, u64) + Send + Sync>;

type ReqBody = BoxBody<Bytes, Infallible>;

/// A body that sends a buffer in chunks and reports progress.
struct ProgressBody {
    data: Bytes,
    sent: usize,
    progress: Option<UploadProgress>,
}

const CHUNK: usize = 256 * 1024;

impl Body for ProgressBody {
    type Data = Bytes;
    type Error = Infallible;

    fn poll_frame(
        mut self: Pin<&mut Self>,
        _cx: &mut Context<'_>,
    ) -> Poll<Option<Result<Frame<Bytes>, Infallible>>> {
        let total = self.data.len();
        if self.sent >= total {
            return Poll::Ready(None);
        }
        let end = (self.sent + CHUNK).min(total);
        let chunk = self.data.slice(self.sent..end);
        self.sent = end;
        if let Some(p) = &self.progress {
            p(end as u64, total as u64);
        }
        Poll::Ready(Some(Ok(Frame::data(chunk))))
    }

    fn is_end_stream(&self) -> bool {
        self.sent >= self.data.len()
    }

    fn size_hint(&self) -> hyper::body::SizeHint {
        hyper::body::SizeHint::with_exact((self.data.len() - self.sent) as u64)
    }
}

/// The client. Cheap to clone.
#[derive(Clone)]
pub struct Client {
    base: String,
    token: Option<String>,
    http: hyper_util::client::legacy::Client<HttpConnector, ReqBody>,
    /// Time allowed for each attempt to get an answer's headers (and for each body chunk).
    pub timeout: Duration,
    /// Retries after the first attempt on connection errors and 503.
    pub retries: u32,
    /// First backoff delay; doubled on every retry (at most 10 s).
    pub backoff: Duration,
}

impl std::fmt::Debug for Client {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Client")
            .field("base", &self.base)
            .field("token", &self.token.as_ref().map(|_| "…"))
            .field("timeout", &self.timeout)
            .field("retries", &self.retries)
            .finish()
    }
}

impl Client {
    /// A client of the service at `base_url` (`http://host:port`), sending `token` as a bearer
    /// token when given. Defaults: 30 s timeout, 4 retries, 200 ms first backoff.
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
            retries: 4,
            backoff: Duration::from_millis(200),
        })
    }

    /// The base URL.
    pub fn base_url(&self) -> &str {
        &self.base
    }

    fn request(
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

    /// Sends a request built by `make` (once per attempt), retrying on connection errors and 503.
    async fn send(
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
                    if attempt >= self.retries {
                        return Err(Error::Connect(error_chain(&e)));
                    }
                    None
                }
                Ok(Err(e)) => return Err(Error::Connect(error_chain(&e))),
                Ok(Ok(res))
                    if res.status() == StatusCode::SERVICE_UNAVAILABLE
                        && attempt < self.retries =>
                {
                    res.headers()
                        .get(hyper::header::RETRY_AFTER)
                        .and_then(|v| v.to_str().ok())
                        .and_then(|v| v.trim().parse::<u64>().ok())
                        .map(|s| Duration::from_secs(s.min(30)))
                }
                Ok(Ok(res)) => return Ok(res),
            };
            let backoff = self
                .backoff
                .saturating_mul(1u32 << attempt.min(16))
                .min(Duration::from_secs(10));
            tokio::time::sleep(wait.unwrap_or(backoff)).await;
            attempt += 1;
        }
    }

    /// Reads a whole body (each chunk within the timeout).
    async fn body(
        &self,
        res: Response<hyper::body::Incoming>,
    ) -> Result<(hyper::http::response::Parts, Bytes), Error> {
        let (parts, mut body) = res.into_parts();
        let mut buf = Vec::new();
        loop {
            match tokio::time::timeout(self.timeout, body.frame()).await {
                Err(_) => return Err(Error::Timeout(self.timeout)),
                Ok(None) => break,
                Ok(Some(Err(e))) => return Err(Error::Connect(error_chain(&e))),
                Ok(Some(Ok(f))) => {
                    if let Ok(d) = f.into_data() {
                        buf.extend_from_slice(&d);
                    }
                }
            }
        }
        Ok((parts, Bytes::from(buf)))
    }

    /// Turns an error status into [`Error::Problem`] (or [`Error::Status`]).
    async fn check(
        &self,
        res: Response<hyper::body::Incoming>,
    ) -> Result<Response<hyper::body::Incoming>, Error> {
        if res.status().is_success() {
            return Ok(res);
        }
        let status = res.status().as_u16();
        let (_, body) = self.body(res).await?;
        match serde_json::from_slice::<Problem>(&body) {
            Ok(p) if !p.kind.is_empty() => Err(Error::Problem(Box::new(p))),
            _ => Err(Error::Status {
                status,
                body: String::from_utf8_lossy(&body).chars().take(300).collect(),
            }),
        }
    }

    async fn json<T: serde::de::DeserializeOwned>(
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

    /// `GET /v1/models`.
    pub async fn models(&self) -> Result<ModelList, Error> {
        self.json(Method::GET, "/v1/models", None).await
    }

    /// `GET /v1/models/{id}`: the model's detail document.
    pub async fn model(&self, id: &str) -> Result<serde_json::Value, Error> {
        self.json(Method::GET, &format!("/v1/models/{}", encode(id)), None)
            .await
    }

    fn uplift_body(
        rgb: &[[f64; 3]],
        encoding: RgbEncoding,
        wavelengths: Option<Wavelengths>,
    ) -> Result<Bytes, Error> {
        let v = serde_json::json!({ "rgb": rgb, "encoding": encoding, "wavelengths": wavelengths });
        serde_json::to_vec(&v)
            .map(Bytes::from)
            .map_err(|e| Error::Decode(e.to_string()))
    }

    /// `POST /v1/models/{model}/uplift`, JSON answer.
    pub async fn uplift(
        &self,
        model: &str,
        rgb: &[[f64; 3]],
        encoding: RgbEncoding,
        wavelengths: Option<Wavelengths>,
    ) -> Result<UpliftResponse, Error> {
        let body = Self::uplift_body(rgb, encoding, wavelengths)?;
        self.json(
            Method::POST,
            &format!("/v1/models/{}/uplift", encode(model)),
            Some(body),
        )
        .await
    }

    /// `POST /v1/models/{model}/uplift` with `Accept: application/octet-stream`.
    pub async fn uplift_binary(
        &self,
        model: &str,
        rgb: &[[f64; 3]],
        encoding: RgbEncoding,
        wavelengths: Option<Wavelengths>,
    ) -> Result<BinarySpectra, Error> {
        let body = Self::uplift_body(rgb, encoding, wavelengths)?;
        let path = format!("/v1/models/{}/uplift", encode(model));
        let make = || {
            self.request(
                &Method::POST,
                &path,
                "application/octet-stream",
                Full::new(body.clone()).boxed(),
                Some("application/json"),
            )
        };
        let res = self.send(&make).await?;
        let res = self.check(res).await?;
        let (parts, bytes) = self.body(res).await?;
        let header = |n: &str| {
            parts
                .headers
                .get(n)
                .and_then(|v| v.to_str().ok())
                .map(String::from)
                .unwrap_or_default()
        };
        let rows: usize = header("x-spectrum-rows")
            .parse()
            .map_err(|_| Error::Decode("X-Spectrum-Rows".into()))?;
        let samples: usize = header("x-spectrum-samples")
            .parse()
            .map_err(|_| Error::Decode("X-Spectrum-Samples".into()))?;
        if bytes.len() != rows * samples * 4 {
            return Err(Error::Decode(format!(
                "{} bytes for {rows} × {samples} f32 values",
                bytes.len()
            )));
        }
        let data = bytes
            .chunks_exact(4)
            .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
            .collect();
        Ok(BinarySpectra {
            model: header("x-model"),
            rows,
            samples,
            wavelengths: header("x-wavelengths"),
            data,
        })
    }

    /// `POST /v1/jobs`: uploads a texture; `progress(sent, total)` follows the upload.
    pub async fn submit_job(
        &self,
        texture: Bytes,
        options: &JobOptions,
        progress: Option<UploadProgress>,
    ) -> Result<Submitted, Error> {
        let path = format!("/v1/jobs?{}", options.query());
        let make = || {
            let body = ProgressBody {
                data: texture.clone(),
                sent: 0,
                progress: progress.clone(),
            };
            self.request(
                &Method::POST,
                &path,
                "application/json",
                body.boxed(),
                Some("application/octet-stream"),
            )
        };
        // Uploads may take longer than one answer would.
        let res = self.send(&make).await?;
        let res = self.check(res).await?;
        let (_, bytes) = self.body(res).await?;
        serde_json::from_slice(&bytes).map_err(|e| Error::Decode(format!("submit: {e}")))
    }

    /// `GET /v1/jobs/{id}`.
    pub async fn job(&self, id: &str) -> Result<JobStatus, Error> {
        self.json(Method::GET, &format!("/v1/jobs/{}", encode(id)), None)
            .await
    }

    /// `GET /v1/jobs?page=&per_page=`.
    pub async fn jobs(&self, page: u64, per_page: u64) -> Result<JobList, Error> {
        self.json(
            Method::GET,
            &format!("/v1/jobs?page={page}&per_page={per_page}"),
            None,
        )
        .await
    }

    /// `DELETE /v1/jobs/{id}`: cancels a queued or running job.
    pub async fn cancel_job(&self, id: &str) -> Result<JobStatus, Error> {
        self.json(Method::DELETE, &format!("/v1/jobs/{}", encode(id)), None)
            .await
    }

    /// Polls a job every `interval` until it finishes, calling `on_progress` with each status.
    pub async fn wait_job(
        &self,
        id: &str,
        interval: Duration,
        on_progress: &mut (dyn FnMut(&JobStatus) + Send),
    ) -> Result<JobStatus, Error> {
        loop {
            let s = self.job(id).await?;
            on_progress(&s);
            if s.state.is_finished() {
                return Ok(s);
            }
            tokio::time::sleep(interval).await;
        }
    }

    /// Downloads an artifact to `dest` (a temporary file next to it, then a rename); returns
    /// the bytes written.
    pub async fn download_artifact(&self, id: &str, name: &str, dest: &Path) -> Result<u64, Error> {
        use tokio::io::AsyncWriteExt;
        let path = format!("/v1/jobs/{}/artifacts/{}", encode(id), encode(name));
        let make = || {
            self.request(
                &Method::GET,
                &path,
                "*/*",
                Full::new(Bytes::new()).boxed(),
                None,
            )
        };
        let res = self.send(&make).await?;
        let res = self.check(res).await?;
        let file_name = dest
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "artifact".into());
        let tmp = dest.with_file_name(format!(".{file_name}.part"));
        let mut file = tokio::fs::File::create(&tmp).await?;
        let mut body = res.into_body();
        let mut written = 0u64;
        let r: Result<(), Error> = async {
            loop {
                match tokio::time::timeout(self.timeout, body.frame()).await {
                    Err(_) => return Err(Error::Timeout(self.timeout)),
                    Ok(None) => break,
                    Ok(Some(Err(e))) => return Err(Error::Connect(error_chain(&e))),
                    Ok(Some(Ok(f))) => {
                        if let Ok(d) = f.into_data() {
                            file.write_all(&d).await?;
                            written += d.len() as u64;
                        }
                    }
                }
            }
            file.flush().await?;
            file.sync_all().await?;
            Ok(())
        }
        .await;
        drop(file);
        if let Err(e) = r {
            let _ = tokio::fs::remove_file(&tmp).await;
            return Err(e);
        }
        tokio::fs::rename(&tmp, dest).await?;
        Ok(written)
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn urls_and_queries() {
        assert!(Client::new("https://x", None).is_err());
        assert!(Client::new("http://", None).is_err());
        let o = JobOptions {
            model: Some("tiny".into()),
            outputs: vec!["exr".into(), "previews".into()],
            name: Some("my wood.png".into()),
            half: Some(false),
            ..Default::default()
        };
        assert_eq!(
            o.query(),
            "model=tiny&outputs=exr%2Cpreviews&half=false&name=my%20wood.png"
        );
        let p: Problem = serde_json::from_str(r#"{"type":"urn:uplift:problem:unknown-job","title":"t","status":404,"detail":"no job","instance":"/v1/jobs/x","request_id":"r"}"#).expect("parse");
        assert_eq!(p.slug(), "unknown-job");
    }
}
