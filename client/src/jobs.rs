//! The job routes (`/v1/jobs`): submit with upload progress, status, pages, cancel, delete, wait,
//! artifact downloads (atomically, through a temporary file).

use crate::error::Error;
use crate::transport::encode;
use crate::transport::Client;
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
use uplift_api::{JobList, JobStatus, Submitted};

/// What `DELETE /v1/jobs/{id}` did.
#[derive(Clone, Debug)]
pub enum Deleted {
    /// The job was queued or running and is cancelled; its state now.
    Cancelled(Box<JobStatus>),
    /// The job had finished: its record and artifacts are removed.
    Removed,
}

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

    /// `DELETE /v1/jobs/{id}`: cancels a queued or running job ([`Deleted::Cancelled`], with
    /// its state), or removes a finished one with its artifacts ([`Deleted::Removed`]).
    pub async fn delete_job(&self, id: &str) -> Result<Deleted, Error> {
        let path = format!("/v1/jobs/{}", encode(id));
        let make = || {
            let body = Full::new(Bytes::new()).boxed();
            self.request(&Method::DELETE, &path, "application/json", body, None)
        };
        let res = self.send(&make).await?;
        let res = self.check(res).await?;
        if res.status().as_u16() == 204 {
            return Ok(Deleted::Removed);
        }
        let (_, bytes) = self.body(res).await?;
        serde_json::from_slice(&bytes)
            .map(|s| Deleted::Cancelled(Box::new(s)))
            .map_err(|e| Error::Decode(format!("{path}: {e}")))
    }

    /// Cancels a queued or running job; a finished one is left as it is (an error says so;
    /// [`Client::delete_job`] removes it). The check and the cancel are two requests: a job that
    /// finishes between them is removed.
    pub async fn cancel_job(&self, id: &str) -> Result<JobStatus, Error> {
        let s = self.job(id).await?;
        if s.state.is_finished() {
            return Err(Error::Status {
                status: 409,
                body: format!(
                    "job {id} is already {}; nothing to cancel (deleting it removes it)",
                    s.state.as_str()
                ),
            });
        }
        match self.delete_job(id).await? {
            Deleted::Cancelled(s) => Ok(*s),
            Deleted::Removed => Err(Error::Status {
                status: 204,
                body: format!("job {id} finished before the cancel and was removed"),
            }),
        }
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

    /// Downloads an artifact to `dest` atomically and durably ([`uplift_durable::write_atomic_with`]);
    /// returns the bytes written. The body is read here and written on a blocking thread, the two
    /// overlapping, in pieces that bypass the page cache ([`uplift_durable::DirectWriter`]: a 2 GB
    /// spectral EXR through the page cache costs seconds of system time). On any error, or when
    /// this future is dropped, `dest` is untouched and no temporary file is left.
    pub async fn download_artifact(&self, id: &str, name: &str, dest: &Path) -> Result<u64, Error> {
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
        // `Some(chunk)` is data and `None` the end of the body: a writer whose sender goes away
        // without the end (an error here, or this future dropped) discards the file.
        let (tx, rx) = tokio::sync::mpsc::channel::<Option<Bytes>>(32);
        let writer = tokio::task::spawn_blocking({
            let dest = dest.to_path_buf();
            move || write_chunks(&dest, rx)
        });
        let mut body = res.into_body();
        let read: Result<(), Error> = async {
            while let Some(d) = self.next_chunk(&mut body).await? {
                if tx.send(Some(d)).await.is_err() {
                    // The writer failed: its error is the one to report.
                    return Ok(());
                }
            }
            let _ = tx.send(None).await;
            Ok(())
        }
        .await;
        drop(tx);
        let written = writer
            .await
            .map_err(|e| Error::Io(std::io::Error::other(format!("download writer: {e}"))));
        read?;
        Ok(written??)
    }
}

/// Writes the chunks `rx` delivers to `dest` atomically, until the end marker (`None`); returns
/// the bytes written.
fn write_chunks(
    dest: &Path,
    mut rx: tokio::sync::mpsc::Receiver<Option<Bytes>>,
) -> std::io::Result<u64> {
    use std::io::Write;
    let mut written = 0u64;
    uplift_durable::write_atomic_with(
        dest,
        true,
        |file| {
            let mut w = uplift_durable::DirectWriter::new(&file);
            loop {
                match rx.blocking_recv() {
                    Some(Some(d)) => {
                        w.write_all(&d)?;
                        written += d.len() as u64;
                    }
                    Some(None) => break,
                    None => return Err(std::io::Error::other("the download was interrupted")),
                }
            }
            w.finish()?;
            Ok(file)
        },
        |p, e| std::io::Error::new(e.kind(), format!("{}: {e}", p.display())),
    )?;
    Ok(written)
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
        let p: uplift_api::ProblemBody = serde_json::from_str(r#"{"type":"urn:uplift:problem:unknown-job","title":"t","status":404,"detail":"no job","instance":"/v1/jobs/x","request_id":"r"}"#).expect("parse");
        assert_eq!(p.slug(), "unknown-job");
    }

    /// A download completes only with the end marker: a sender gone without it (a network
    /// error, the future dropped) leaves the old file and no temporary one.
    #[test]
    fn downloads_are_all_or_nothing() {
        let dir = std::env::temp_dir().join(format!("client-download-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let dest = dir.join("a.exr");
        std::fs::write(&dest, b"old").expect("old file");
        let run = |chunks: Vec<Option<Bytes>>| {
            let (tx, rx) = tokio::sync::mpsc::channel(chunks.len().max(1));
            for c in chunks {
                tx.try_send(c).expect("room");
            }
            drop(tx);
            write_chunks(&dest, rx)
        };
        let big = Bytes::from(vec![7u8; 9 << 20]);
        let cut = run(vec![Some(big.clone()), Some(Bytes::from_static(b"tail"))]);
        assert!(cut.is_err(), "{cut:?}");
        assert_eq!(std::fs::read(&dest).expect("read"), b"old");
        let whole = run(vec![
            Some(big.clone()),
            Some(Bytes::from_static(b"tail")),
            None,
        ]);
        assert_eq!(whole.expect("written"), big.len() as u64 + 4);
        let got = std::fs::read(&dest).expect("read");
        assert!(
            got.len() == big.len() + 4
                && got[..big.len()] == big[..]
                && &got[big.len()..] == b"tail"
        );
        let names: Vec<_> = std::fs::read_dir(&dir)
            .expect("list")
            .filter_map(|e| e.ok())
            .map(|e| e.file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("a.exr")]);
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
