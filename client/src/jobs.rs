//! The job routes (`/v1/jobs`): submit with upload progress, status, pages, cancel, wait,
//! artifact downloads (atomically, through a temporary file).

use crate::transport::encode;
use crate::{Client, Error};
use api::{JobList, JobStatus, Submitted};
use bytes::Bytes;
use http_body_util::{BodyExt, Full};
use hyper::body::{Body, Frame};
use hyper::Method;
use std::convert::Infallible;
use std::path::Path;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;

/// Upload progress: `(bytes sent, total)`.
pub type UploadProgress = Arc<dyn Fn(u64, u64) + Send + Sync>;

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
    /// Spectral EXR compression: `piz`, `zip`, `zips`, `rle` or `none`.
    pub compression: Option<String>,
    /// A tiled spectral EXR with mip levels.
    pub tiled: bool,
    /// Original file name (format hint).
    pub name: Option<String>,
}

impl JobOptions {
    /// The submission's query string (`model=…&outputs=…`), percent-encoded.
    pub fn query(&self) -> String {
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
        if let Some(v) = &self.compression {
            q.push(("compression", v.clone()));
        }
        if self.tiled {
            q.push(("tiled", "true".into()));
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

impl Client {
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
        // Written in 1 MiB blocks: each write of a tokio file is a trip to a blocking thread.
        let mut file =
            tokio::io::BufWriter::with_capacity(1 << 20, tokio::fs::File::create(&tmp).await?);
        let mut body = res.into_body();
        let mut written = 0u64;
        let r: Result<(), Error> = async {
            while let Some(d) = self.next_chunk(&mut body).await? {
                file.write_all(&d).await?;
                written += d.len() as u64;
            }
            file.flush().await?;
            file.get_ref().sync_all().await?;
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
        let t = JobOptions {
            compression: Some("zips".into()),
            tiled: true,
            ..Default::default()
        };
        assert_eq!(t.query(), "compression=zips&tiled=true");
        let p: api::ProblemBody = serde_json::from_str(r#"{"type":"urn:uplift:problem:unknown-job","title":"t","status":404,"detail":"no job","instance":"/v1/jobs/x","request_id":"r"}"#).expect("parse");
        assert_eq!(p.slug(), "unknown-job");
    }
}
