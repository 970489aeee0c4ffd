//! Batch texture jobs (the domain side; the routes are in `http::jobs`): uploads become durable jobs that run the local texture pipeline
//! ([`texture::process_bytes`]) on blocking threads, at most `--max-concurrent-jobs` at
//! once, and leave their artifacts in the data directory.
//!
//! - [`store`]: the SQLite job records; [`runner`]: the dispatcher and one job's run.
//!
//! Layout of `--data-dir`:
//! - `jobs.sqlite`: the job records ([`store`]);
//! - `uploads/<id>`: the uploaded bytes (written to a hidden `.<id>.*.tmp`, synced, renamed);
//! - `work/<id>/`: outputs of a running job (each file written atomically by the pipeline);
//! - `artifacts/<id>/`: outputs of a finished job (the work directory, renamed when complete);
//! - `lock`: held while a server uses the directory.
//!
//! On startup running jobs go back to the queue and run again from the start; queued jobs run in
//! submission order; finished artifacts are left alone.

pub mod runner;
pub mod store;

pub use runner::start;

use api::JobState;
use octree::spectrum::WavelengthGrid;
use octree::Encoding;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use store::{now_ms, Store};
use texture::TextureOptions;
use tokio::sync::mpsc;

/// Job limits, from the configuration.
#[derive(Clone, Debug)]
pub struct JobLimits {
    /// Largest upload, bytes.
    pub max_upload_bytes: usize,
    /// Largest texture, pixels (checked on the header before decoding).
    pub max_job_pixels: u64,
    /// Jobs processed at once; the rest wait in the queue.
    pub max_concurrent_jobs: usize,
    /// Uploads received at once; more are refused (503, retry later).
    pub max_concurrent_uploads: usize,
    /// Longest time an upload's body may take to arrive.
    pub upload_timeout: std::time::Duration,
}

/// An upload being written to disk as it arrives ([`TextureJobs::upload_sink`]).
pub struct UploadSink {
    tx: Option<tokio::sync::mpsc::Sender<bytes::Bytes>>,
    commit: Arc<AtomicBool>,
    done: tokio::task::JoinHandle<std::io::Result<()>>,
}

impl UploadSink {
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

/// The options of a job as stored with it.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct JobParams {
    /// `srgb` or `linear`; `None`: by the input's sample type.
    pub encoding: Option<String>,
    /// Bands of the spectral EXR: start, end, step (nm).
    pub wavelengths: [f64; 3],
    /// f16 (true) or f32 channels.
    pub half: bool,
    /// Write the spectral EXR.
    pub exr: bool,
    /// Preview illuminants (empty: none).
    pub previews: Vec<String>,
    /// Heat-map illuminant, when asked for.
    pub heatmap: Option<String>,
}

impl JobParams {
    /// The pipeline options.
    pub fn options(&self, max_pixels: u64) -> Result<TextureOptions, String> {
        let encoding = match &self.encoding {
            None => None,
            Some(e) => Some(
                Encoding::parse(e)
                    .ok_or_else(|| format!("encoding {e:?} is neither srgb nor linear"))?,
            ),
        };
        let [s, e, st] = self.wavelengths;
        let wavelengths = WavelengthGrid::new(s, e, st)
            .map_err(|err| format!("wavelengths {s}:{e}:{st}: {err}"))?;
        let opts = TextureOptions {
            encoding,
            wavelengths,
            half: self.half,
            previews: self.previews.clone(),
            heatmap: self.heatmap.clone(),
            spectral_exr: self.exr,
            max_pixels,
            durable: true,
            ..TextureOptions::default()
        };
        opts.validate().map_err(|e| e.to_string())?;
        Ok(opts)
    }
}

/// Progress and the cancel flag of a running job (in memory only).
pub(crate) struct Live {
    pub(crate) cancel: Arc<AtomicBool>,
    /// f64 bits of the fraction done.
    pub(crate) progress: Arc<AtomicU64>,
    pub(crate) stage: Arc<Mutex<String>>,
}

/// The texture job system: store, data directory, limits, queue, running jobs.
pub struct TextureJobs {
    /// The job records.
    pub store: Store,
    /// The data directory.
    pub dir: PathBuf,
    /// Limits.
    pub limits: JobLimits,
    pub(crate) live: Mutex<HashMap<String, Live>>,
    /// One permit per upload being received (`max_concurrent_uploads`).
    pub upload_slots: Arc<tokio::sync::Semaphore>,
    queue: mpsc::UnboundedSender<String>,
    stopping: AtomicBool,
    _lock: std::fs::File,
}

/// The queue's receiving end, handed to [`start`].
pub struct Queue(pub(crate) mpsc::UnboundedReceiver<String>);

impl TextureJobs {
    /// Opens (creating) the data directory and its database, takes its lock, puts interrupted
    /// jobs back in the queue and queues every queued job.
    pub fn open(dir: &Path, limits: JobLimits) -> Result<(Arc<TextureJobs>, Queue), String> {
        for d in [
            dir.to_path_buf(),
            dir.join("uploads"),
            dir.join("work"),
            dir.join("artifacts"),
        ] {
            private_dir(&d).map_err(|e| format!("cannot create {}: {e}", d.display()))?;
        }
        let lock_path = dir.join("lock");
        let lock = std::fs::OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&lock_path)
            .map_err(|e| format!("cannot open {}: {e}", lock_path.display()))?;
        lock.try_lock().map_err(|e| {
            format!(
                "the data directory {} is in use by another server ({e})",
                dir.display()
            )
        })?;
        // Nothing runs yet: whatever a killed server left half-written goes.
        if let Ok(entries) = std::fs::read_dir(dir.join("work")) {
            for e in entries.flatten() {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
        // Uploads cut short by a crash (never acknowledged to the client).
        if let Ok(entries) = std::fs::read_dir(dir.join("uploads")) {
            for e in entries.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                // `write_atomic`'s temporaries, and the `.part` files of earlier versions.
                if (name.starts_with('.') && name.ends_with(".tmp")) || name.ends_with(".part") {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
        let db = dir.join("jobs.sqlite");
        let store = Store::open(&db).map_err(|e| format!("cannot open {}: {e}", db.display()))?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&db, std::fs::Permissions::from_mode(0o600))
                .map_err(|e| format!("cannot make {} private: {e}", db.display()))?;
        }
        let requeued = store
            .requeue_running()
            .map_err(|e| format!("{}: {e}", db.display()))?;
        let queued = store
            .queued()
            .map_err(|e| format!("{}: {e}", db.display()))?;
        if requeued > 0 || !queued.is_empty() {
            tracing::info!(
                requeued,
                queued = queued.len(),
                "resuming jobs from the data directory"
            );
        }
        let (tx, rx) = mpsc::unbounded_channel();
        for id in queued {
            let _ = tx.send(id);
        }
        let upload_slots = Arc::new(tokio::sync::Semaphore::new(limits.max_concurrent_uploads));
        let jobs = TextureJobs {
            upload_slots,
            store,
            dir: dir.to_path_buf(),
            limits,
            live: Mutex::new(HashMap::new()),
            queue: tx,
            stopping: AtomicBool::new(false),
            _lock: lock,
        };
        Ok((Arc::new(jobs), Queue(rx)))
    }

    pub(crate) fn upload_path(&self, id: &str) -> PathBuf {
        self.dir.join("uploads").join(id)
    }

    pub(crate) fn work_dir(&self, id: &str) -> PathBuf {
        self.dir.join("work").join(id)
    }

    /// Where a finished job's artifacts are.
    pub fn artifact_dir(&self, id: &str) -> PathBuf {
        self.dir.join("artifacts").join(id)
    }

    /// Writes an upload atomically and durably ([`octree::atomic::write_atomic`]).
    pub fn write_upload(&self, id: &str, bytes: &[u8]) -> std::io::Result<()> {
        octree::atomic::write_atomic(&self.upload_path(id), bytes)
    }

    /// Starts streaming upload `id` to disk: chunks go to a blocking thread that writes a
    /// hidden temporary file, synced and renamed by [`UploadSink::finish`]; dropping the sink
    /// first removes it.
    pub fn upload_sink(&self, id: &str) -> UploadSink {
        let (tx, mut rx) = tokio::sync::mpsc::channel::<bytes::Bytes>(8);
        let commit = Arc::new(AtomicBool::new(false));
        let path = self.upload_path(id);
        let c = commit.clone();
        let done = tokio::task::spawn_blocking(move || {
            octree::atomic::write_atomic_with(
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

    /// Queues a job (already stored) for a worker.
    pub fn enqueue(&self, id: String) {
        let _ = self.queue.send(id);
    }

    /// Progress and stage of a running job.
    pub fn live_progress(&self, id: &str) -> Option<(f64, String)> {
        let live = self.live.lock().unwrap_or_else(|p| p.into_inner());
        live.get(id).map(|l| {
            (
                f64::from_bits(l.progress.load(Ordering::Relaxed)),
                l.stage.lock().map(|s| s.clone()).unwrap_or_default(),
            )
        })
    }

    /// Server shutdown: starts no more jobs and interrupts the running ones, which stay
    /// `running` in the database and so run again on the next start.
    pub fn shutdown(&self) {
        self.stopping.store(true, Ordering::Relaxed);
        let live = self.live.lock().unwrap_or_else(|p| p.into_inner());
        for l in live.values() {
            l.cancel.store(true, Ordering::Relaxed);
        }
    }

    /// True after [`TextureJobs::shutdown`].
    pub fn is_stopping(&self) -> bool {
        self.stopping.load(Ordering::Relaxed)
    }

    /// Cancels a job the store has just marked cancelled: raises the cancel flag of a running
    /// job; removes a queued job's upload.
    pub fn cancel(&self, id: &str, was: JobState) {
        match was {
            JobState::Running => {
                let live = self.live.lock().unwrap_or_else(|p| p.into_inner());
                if let Some(l) = live.get(id) {
                    l.cancel.store(true, Ordering::Relaxed);
                }
            }
            _ => {
                let _ = std::fs::remove_file(self.upload_path(id));
            }
        }
    }
}

pub(crate) use octree::atomic::sync_dir;

/// Creates `dir` (and its parents) and makes it private to the server's user (0700 on Unix):
/// uploads and artifacts are the studio's textures.
pub(crate) fn private_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))?;
    }
    Ok(())
}

/// Media type of an artifact by its extension.
pub fn content_type(name: &str) -> &'static str {
    if name.ends_with(".png") {
        "image/png"
    } else if name.ends_with(".exr") {
        "image/x-exr"
    } else {
        "application/octet-stream"
    }
}

/// A fresh job id: 16 random hex digits after `j`.
pub fn new_id() -> String {
    use std::hash::{BuildHasher, Hasher};
    static N: AtomicU64 = AtomicU64::new(0);
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_i64(now_ms());
    h.write_u64(N.fetch_add(1, Ordering::Relaxed));
    h.write_u32(std::process::id());
    format!("j{:016x}", h.finish())
}
