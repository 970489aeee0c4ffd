//! Streaming an upload to disk as it arrives: chunks go to a blocking thread that writes a
//! hidden temporary file, synced and renamed when the upload is committed.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

/// An upload being written to disk as it arrives (`TextureJobs::upload_sink`).
pub struct UploadSink {
    tx: Option<tokio::sync::mpsc::Sender<bytes::Bytes>>,
    commit: Arc<AtomicBool>,
    done: tokio::task::JoinHandle<std::io::Result<()>>,
}

impl UploadSink {
    /// Starts writing the upload that `path` receives once committed; dropping the sink
    /// before [`UploadSink::finish`] removes it.
    pub fn start(path: PathBuf) -> UploadSink {
        let (tx, mut rx) = tokio::sync::mpsc::channel::<bytes::Bytes>(8);
        let commit = Arc::new(AtomicBool::new(false));
        let c = commit.clone();
        let done = tokio::task::spawn_blocking(move || {
            uplift_durable::write_atomic_with(
                &path,
                true,
                |mut f| {
                    use std::io::Write;
                    while let Some(chunk) = rx.blocking_recv() {
                        f.write_all(&chunk)?;
                    }
                    if c.load(Ordering::Acquire) {
                        Ok(f)
                    } else {
                        Err(std::io::Error::other("upload abandoned"))
                    }
                },
                |_, e| e,
            )
        });
        UploadSink {
            tx: Some(tx),
            commit,
            done,
        }
    }

    /// Queues one chunk for writing (waits while the writer is behind).
    pub async fn write(&mut self, chunk: bytes::Bytes) -> std::io::Result<()> {
        let sent = match &self.tx {
            Some(tx) => tx.send(chunk).await.is_ok(),
            None => false,
        };
        if sent {
            Ok(())
        } else {
            // The writer stopped: its error says why.
            self.tx = None;
            match (&mut self.done).await {
                Ok(Err(e)) => Err(e),
                Ok(Ok(())) => Err(std::io::Error::other("the upload writer stopped")),
                Err(e) => Err(std::io::Error::other(format!(
                    "the upload writer crashed: {e}"
                ))),
            }
        }
    }

    /// Commits the upload: the file is synced and renamed into place.
    pub async fn finish(mut self) -> std::io::Result<()> {
        self.commit.store(true, Ordering::Release);
        self.tx = None;
        match (&mut self.done).await {
            Ok(r) => r,
            Err(e) => Err(std::io::Error::other(format!(
                "the upload writer crashed: {e}"
            ))),
        }
    }
}
