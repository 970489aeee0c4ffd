//! [`TextureJobs`]: the job system of one replica: its store, data directory, limits and the
//! jobs running here.

use super::files::{claim_data_dir, private_dir};
use super::options::{Backend, Claiming, JobLimits};
use super::slots::ClientSlots;
use super::tally::Tally;
use super::upload::UploadSink;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use tokio::sync::Notify;
use uplift_api::JobState;
use uplift_jobs::postgres::{redact, PgStore};
use uplift_jobs::sqlite::SqliteStore;
use uplift_jobs::{Beat, JobRecord, JobStore};

/// Progress and the cancel flag of a running job (in memory only).
pub(crate) struct Live {
    /// The attempt this replica runs.
    pub(crate) attempt: i64,
    pub(crate) cancel: Arc<AtomicBool>,
    /// The pipeline's last progress report (`None` before its first).
    pub(crate) progress: Arc<Mutex<Option<uplift_texture::Update>>>,
}

/// The texture job system: store, data directory, limits, running jobs.
pub struct TextureJobs {
    /// The job records.
    pub store: Box<dyn JobStore>,
    /// The data directory.
    pub dir: PathBuf,
    /// Limits.
    pub limits: JobLimits,
    /// Replica name, lease and poll interval.
    pub claiming: Claiming,
    pub(crate) live: Mutex<HashMap<String, Live>>,
    /// One permit per upload being received (`max_concurrent_uploads`).
    pub upload_slots: Arc<tokio::sync::Semaphore>,
    /// Uploads in flight per client (`--max-uploads-per-client`).
    pub client_slots: Arc<ClientSlots>,
    /// Wakes idle workers (a job was queued here, or another replica said so).
    pub(crate) wake: Notify,
    /// What retention and the storage check did here.
    pub tally: Tally,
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
        // Everything created from here on (the store, its journal, uploads, artifacts) is
        // private from its creation, not chmodded after.
        uplift_durable::private::make_private();
        claim_data_dir(dir)?;
        for d in [dir.join("uploads"), dir.join("work"), dir.join("artifacts")] {
            private_dir(&d).map_err(|e| format!("cannot create {}: {e}", d.display()))?;
        }
        let (store, lock): (Box<dyn JobStore>, _) = match backend {
            Backend::Sqlite => {
                let (store, lock) = open_sqlite(dir)?;
                (Box::new(store), Some(lock))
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
                    .map_err(|e| format!("job database {}: {e}", redact(url)))?;
                (Box::new(store), None)
            }
        };
        let upload_slots = Arc::new(tokio::sync::Semaphore::new(limits.max_concurrent_uploads));
        Ok(Arc::new(TextureJobs {
            upload_slots,
            client_slots: ClientSlots::new(limits.max_uploads_per_client),
            store,
            dir: dir.to_path_buf(),
            limits,
            claiming,
            live: Mutex::new(HashMap::new()),
            wake: Notify::new(),
            tally: Tally::default(),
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
        if self.store.engine().is_shared() {
            format!("{id}.{attempt}")
        } else {
            id.to_string()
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

    /// Starts streaming upload `id` to disk: chunks go to a blocking thread that writes a
    /// hidden temporary file, synced and renamed by [`UploadSink::finish`]; dropping the sink
    /// first removes it.
    pub fn upload_sink(&self, id: &str) -> UploadSink {
        UploadSink::start(self.upload_path(id))
    }

    /// Wakes the idle workers of this replica (a job was just stored).
    pub fn enqueue(&self) {
        self.wake.notify_waiters();
    }

    /// Where a job running on this replica is, fresher than its last heartbeat (`None` on
    /// other replicas, or before the pipeline's first report).
    pub fn live_progress(&self, id: &str) -> Option<Beat> {
        let live = self.live.lock().unwrap_or_else(|p| p.into_inner());
        let entry = live.get(id)?;
        let update = *entry.progress.lock().unwrap_or_else(|p| p.into_inner());
        update.as_ref().map(beat_of)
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
    // Created 0600 under the process's mask; a store an earlier version created is made so
    // (its journal files then follow its mode).
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&db).map(|m| m.permissions().mode() & 0o777);
        if mode.is_ok_and(|m| m != 0o600) {
            std::fs::set_permissions(&db, std::fs::Permissions::from_mode(0o600))
                .map_err(|e| format!("cannot make {} private: {e}", db.display()))?;
        }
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

/// The pipeline's progress report as a heartbeat stores it.
pub(crate) fn beat_of(u: &uplift_texture::Update) -> Beat {
    Beat {
        fraction: u.fraction.clamp(0.0, 1.0),
        stage: Some(u.stage.name().to_string()),
        stage_fraction: Some(u.stage_fraction.clamp(0.0, 1.0)),
        eta_s: u.eta_s.filter(|e| e.is_finite()).map(|e| e.max(0.0)),
    }
}
