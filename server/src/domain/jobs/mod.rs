//! Batch texture jobs (the domain side; the routes are in `http::jobs`): uploads become durable
//! jobs that run the local texture pipeline ([`uplift_texture::process_file`], streaming a PNG upload
//! from disk) on blocking threads,
//! at most `--max-concurrent-jobs` at once per replica, and leave their artifacts in the data
//! directory.
//!
//! - [`store`]: the job records, in SQLite (one process) or PostgreSQL (many replicas);
//! - [`runner`]: the workers (claim, heartbeat, run, commit).
//!
//! Layout of `--data-dir` (with PostgreSQL, one shared volume every replica mounts):
//! - `jobs.sqlite`: the job records, with SQLite ([`store::sqlite`]);
//! - `store-id`: with PostgreSQL, the token the database also keeps, so a replica with some
//!   other directory refuses to start ([`store::postgres`]);
//! - `uploads/<id>`: the uploaded bytes (written to a hidden `.<id>.*.tmp`, synced, renamed);
//! - `work/<id>.<attempt>/`: outputs of a running attempt (each file written atomically);
//!   with SQLite, `work/<id>/`;
//! - `artifacts/<id>.<attempt>/`: outputs of the attempt that finished the job (the work
//!   directory, renamed when complete, then committed in the store); with SQLite, whose one
//!   process never runs two attempts at once, `artifacts/<id>/`;
//! - `lock`: with SQLite, held while a server uses the directory.
//!
//! A job is claimed by one worker at a time, under a lease renewed by heartbeats; if its
//! replica dies the lease expires and another claims it again as a new attempt. Only the
//! attempt that still holds the job can commit it, so each job is done exactly once, and an
//! abandoned attempt's directories are never served and are removed later. With SQLite (one
//! process) running jobs go back to the queue on startup instead; queued jobs run in
//! submission order; finished artifacts are left alone.

pub mod runner;
pub mod store;

pub use runner::start;

use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use store::postgres::PgStore;
use store::sqlite::SqliteStore;
use store::{now_ms, JobRecord, Store};
use tokio::sync::Notify;
use uplift_api::JobState;
use uplift_spectral::colour::Encoding;
use uplift_spectral::spectrum::WavelengthGrid;
use uplift_texture::TextureOptions;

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
    /// Spectral EXR compression (`None`: the pipeline's default).
    #[serde(default)]
    pub compression: Option<String>,
    /// A tiled spectral EXR with mip levels.
    #[serde(default)]
    pub tiled: bool,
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
        let defaults = TextureOptions::default();
        let compression = match &self.compression {
            None => defaults.compression,
            Some(c) => uplift_texture::ExrCompression::parse(c)
                .ok_or_else(|| format!("compression {c:?} is not piz, zip, zips, rle or none"))?,
        };
        let opts = TextureOptions {
            encoding,
            wavelengths,
            compression,
            tiled: self.tiled,
            half: self.half,
            previews: self.previews.clone(),
            heatmap: self.heatmap.clone(),
            spectral_exr: self.exr,
            max_pixels,
            durable: true,
            ..defaults
        };
        opts.validate().map_err(|e| e.to_string())?;
        Ok(opts)
    }
}

/// Progress and the cancel flag of a running job (in memory only).
pub(crate) struct Live {
    /// The attempt this replica runs.
    pub(crate) attempt: i64,
    pub(crate) cancel: Arc<AtomicBool>,
    /// The pipeline's last progress report (`None` before its first).
    pub(crate) progress: Arc<Mutex<Option<uplift_texture::Update>>>,
}

/// Where the job records live.
#[derive(Clone, Debug)]
pub enum Backend {
    /// `jobs.sqlite` in the data directory (one process).
    Sqlite,
    /// A PostgreSQL database shared by every replica (`postgres://…`).
    Postgres(String),
}

/// How this replica takes part in the queue.
#[derive(Clone, Debug)]
pub struct Claiming {
    /// This replica's name, recorded on its claims.
    pub replica: String,
    /// How long a claim holds without a heartbeat (heartbeats every third of it).
    pub lease: Duration,
    /// Longest wait between claim attempts of an idle worker (notifications wake it sooner).
    pub poll: Duration,
}

/// The texture job system: store, data directory, limits, running jobs.
pub struct TextureJobs {
    /// The job records.
    pub store: Store,
    /// The data directory.
    pub dir: PathBuf,
    /// Limits.
    pub limits: JobLimits,
    /// Replica name, lease and poll interval.
    pub claiming: Claiming,
    pub(crate) live: Mutex<HashMap<String, Live>>,
    /// One permit per upload being received (`max_concurrent_uploads`).
    pub upload_slots: Arc<tokio::sync::Semaphore>,
    /// Wakes idle workers (a job was queued here, or another replica said so).
    pub(crate) wake: Notify,
    stopping: AtomicBool,
    _lock: Option<std::fs::File>,
}

impl TextureJobs {
    /// Opens (creating) the data directory and the store. With SQLite it takes the
    /// directory's lock and puts interrupted jobs back in the queue; with PostgreSQL it applies
    /// the migrations and checks that the directory is the one the other replicas share.
    pub async fn open(
        dir: &Path,
        limits: JobLimits,
        backend: &Backend,
        claiming: Claiming,
    ) -> Result<Arc<TextureJobs>, String> {
        for d in [
            dir.to_path_buf(),
            dir.join("uploads"),
            dir.join("work"),
            dir.join("artifacts"),
        ] {
            private_dir(&d).map_err(|e| format!("cannot create {}: {e}", d.display()))?;
        }
        let (store, lock) = match backend {
            Backend::Sqlite => {
                let (store, lock) = open_sqlite(dir)?;
                (Store::Sqlite(store), Some(lock))
            }
            Backend::Postgres(url) => {
                // Other replicas share the directory: only temporaries older than any upload
                // could be are abandoned.
                remove_stale_uploads(
                    dir,
                    Some(limits.upload_timeout * 2 + Duration::from_secs(60)),
                );
                let store = PgStore::open(url, &claiming.replica, dir)
                    .await
                    .map_err(|e| format!("job database {}: {e}", store::postgres::redact(url)))?;
                (Store::Postgres(Box::new(store)), None)
            }
        };
        let upload_slots = Arc::new(tokio::sync::Semaphore::new(limits.max_concurrent_uploads));
        Ok(Arc::new(TextureJobs {
            upload_slots,
            store,
            dir: dir.to_path_buf(),
            limits,
            claiming,
            live: Mutex::new(HashMap::new()),
            wake: Notify::new(),
            stopping: AtomicBool::new(false),
            _lock: lock,
        }))
    }

    pub(crate) fn upload_path(&self, id: &str) -> PathBuf {
        self.dir.join("uploads").join(id)
    }

    /// The name of attempt `attempt`'s work and artifact directories: `<id>.<attempt>` with
    /// PostgreSQL (attempts on different replicas may overlap), `<id>` with SQLite (one
    /// process, whose attempts never do).
    pub(crate) fn attempt_dir(&self, id: &str, attempt: i64) -> String {
        match self.store {
            Store::Sqlite(_) => id.to_string(),
            Store::Postgres(_) => format!("{id}.{attempt}"),
        }
    }

    /// The work directory of attempt `attempt` on job `id`.
    pub(crate) fn work_dir(&self, id: &str, attempt: i64) -> PathBuf {
        self.dir.join("work").join(self.attempt_dir(id, attempt))
    }

    /// Where a finished job's artifacts are.
    pub fn artifact_dir(&self, rec: &JobRecord) -> PathBuf {
        self.dir.join("artifacts").join(rec.artifact_dir_name())
    }

    /// Writes an upload atomically and durably ([`uplift_durable::write_atomic`]).
    pub fn write_upload(&self, id: &str, bytes: &[u8]) -> std::io::Result<()> {
        uplift_durable::write_atomic(&self.upload_path(id), bytes)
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

    /// Wakes the idle workers of this replica (a job was just stored).
    pub fn enqueue(&self) {
        self.wake.notify_waiters();
    }

    /// Where a job running on this replica is, fresher than its last heartbeat (`None` on
    /// other replicas, or before the pipeline's first report).
    pub fn live_progress(&self, id: &str) -> Option<store::Beat> {
        let live = self.live.lock().unwrap_or_else(|p| p.into_inner());
        let entry = live.get(id)?;
        let update = *entry.progress.lock().unwrap_or_else(|p| p.into_inner());
        update.as_ref().map(store::Beat::of)
    }

    /// Server shutdown: starts no more jobs and interrupts the running ones, which go back
    /// to the queue (for another replica now, or this one on its next start).
    pub fn shutdown(&self) {
        self.stopping.store(true, Ordering::Relaxed);
        self.wake.notify_waiters();
        let live = self.live.lock().unwrap_or_else(|p| p.into_inner());
        for l in live.values() {
            l.cancel.store(true, Ordering::Relaxed);
        }
    }

    /// True after [`TextureJobs::shutdown`].
    pub fn is_stopping(&self) -> bool {
        self.stopping.load(Ordering::Relaxed)
    }

    /// Raises the cancel flag of job `id` if it runs on this replica.
    pub(crate) fn stop_live(&self, id: &str) {
        let live = self.live.lock().unwrap_or_else(|p| p.into_inner());
        if let Some(l) = live.get(id) {
            l.cancel.store(true, Ordering::Relaxed);
        }
    }

    /// Cancels a job the store has just marked cancelled: raises the cancel flag of a job
    /// running here (one running elsewhere is told by the store); removes a queued job's
    /// upload.
    pub fn cancel(&self, id: &str, was: JobState) {
        match was {
            JobState::Running => self.stop_live(id),
            _ => {
                let _ = std::fs::remove_file(self.upload_path(id));
            }
        }
    }
}

/// Opens the SQLite store of `dir` under the directory's lock, clearing what a killed server
/// left half-done and putting its running jobs back in the queue.
fn open_sqlite(dir: &Path) -> Result<(SqliteStore, std::fs::File), String> {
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
    remove_stale_uploads(dir, None);
    let db = dir.join("jobs.sqlite");
    let store = SqliteStore::open(&db).map_err(|e| format!("cannot open {}: {e}", db.display()))?;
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
        .queued_count()
        .map_err(|e| format!("{}: {e}", db.display()))?;
    if requeued > 0 || queued > 0 {
        tracing::info!(requeued, queued, "resuming jobs from the data directory");
    }
    Ok((store, lock))
}

/// Removes uploads cut short by a crash (never acknowledged to the client): `write_atomic`'s
/// temporaries and the `.part` files of earlier versions; with `older_than`, only those last
/// written longer ago than that (other replicas may be receiving theirs).
fn remove_stale_uploads(dir: &Path, older_than: Option<Duration>) {
    let Ok(entries) = std::fs::read_dir(dir.join("uploads")) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !((name.starts_with('.') && name.ends_with(".tmp")) || name.ends_with(".part")) {
            continue;
        }
        let old_enough = match older_than {
            None => true,
            Some(age) => e
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|a| a > age),
        };
        if old_enough {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The default replica name: the host name and the process id (`HOSTNAME` in a pod is the pod
/// name).
pub fn default_replica_id() -> String {
    let host = std::env::var("HOSTNAME")
        .ok()
        .filter(|h| !h.is_empty())
        .or_else(|| {
            std::fs::read_to_string("/proc/sys/kernel/hostname")
                .ok()
                .map(|h| h.trim().to_string())
                .filter(|h| !h.is_empty())
        })
        .unwrap_or_else(|| "host".into());
    format!("{host}-{}", std::process::id())
}

pub(crate) use uplift_durable::sync_dir;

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
