//! Batch texture jobs: uploads become durable jobs that run the local texture pipeline
//! ([`texture::process_bytes`]) on blocking threads, at most `--max-concurrent-jobs` at
//! once, and leave their artifacts in the data directory.
//!
//! Layout of `--data-dir`:
//! - `jobs.sqlite`: the job records ([`store`]);
//! - `uploads/<id>`: the uploaded bytes (written to a hidden `.tmp` file, synced, renamed);
//! - `work/<id>/`: outputs of a running job (each file written atomically by the pipeline);
//! - `artifacts/<id>/`: outputs of a finished job (the work directory, renamed when complete);
//! - `lock`: held while a server uses the directory.
//!
//! On startup running jobs go back to the queue and run again from the start; queued jobs run in
//! submission order; finished artifacts are left alone.

pub mod routes;
pub mod store;

use crate::state::AppState;
use octree::spectrum::WavelengthGrid;
use octree::Encoding;
use serde::{Deserialize, Serialize};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use store::{now_ms, Artifact, JobState, Store};
use texture::{TextureError, TextureOptions};
use tokio::sync::{mpsc, Semaphore};

/// Job limits, from the configuration.
#[derive(Clone, Debug)]
pub struct JobLimits {
    /// Largest upload, bytes.
    pub max_upload_bytes: usize,
    /// Largest texture, pixels (checked on the header before decoding).
    pub max_job_pixels: u64,
    /// Jobs processed at once; the rest wait in the queue.
    pub max_concurrent_jobs: usize,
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
struct Live {
    cancel: Arc<AtomicBool>,
    /// f64 bits of the fraction done.
    progress: Arc<AtomicU64>,
    stage: Arc<Mutex<String>>,
}

/// The job system: store, data directory, limits, queue.
pub struct Jobs {
    /// The job records.
    pub store: Store,
    /// The data directory.
    pub dir: PathBuf,
    /// Limits.
    pub limits: JobLimits,
    live: Mutex<HashMap<String, Live>>,
    queue: mpsc::UnboundedSender<String>,
    stopping: AtomicBool,
    _lock: std::fs::File,
}

/// The queue's receiving end, handed to [`start`].
pub struct Queue(mpsc::UnboundedReceiver<String>);

impl Jobs {
    /// Opens (creating) the data directory and its database, takes its lock, puts interrupted
    /// jobs back in the queue and queues every queued job.
    pub fn open(dir: &Path, limits: JobLimits) -> Result<(Arc<Jobs>, Queue), String> {
        for sub in ["uploads", "work", "artifacts"] {
            std::fs::create_dir_all(dir.join(sub))
                .map_err(|e| format!("cannot create {}: {e}", dir.join(sub).display()))?;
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
                if e.path()
                    .extension()
                    .is_some_and(|x| x == "part" || x == "tmp")
                {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
        let db = dir.join("jobs.sqlite");
        let store = Store::open(&db).map_err(|e| format!("cannot open {}: {e}", db.display()))?;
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
        let jobs = Jobs {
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

    fn upload_path(&self, id: &str) -> PathBuf {
        self.dir.join("uploads").join(id)
    }

    fn work_dir(&self, id: &str) -> PathBuf {
        self.dir.join("work").join(id)
    }

    /// Where a finished job's artifacts are.
    pub fn artifact_dir(&self, id: &str) -> PathBuf {
        self.dir.join("artifacts").join(id)
    }

    /// Writes an upload atomically ([`octree::atomic::write_atomic`]: temporary file, fsync,
    /// rename, directory fsync).
    pub fn write_upload(&self, id: &str, bytes: &[u8]) -> std::io::Result<()> {
        octree::atomic::write_atomic(&self.upload_path(id), bytes)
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

    /// True after [`Jobs::shutdown`].
    pub fn is_stopping(&self) -> bool {
        self.stopping.load(Ordering::Relaxed)
    }

    /// Raises the cancel flag of a running job; removes a queued job's upload.
    pub fn cancelled(&self, id: &str, was: JobState) {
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

/// Starts the dispatcher: takes queued ids in order and runs each on a blocking thread once a
/// worker slot is free and the models are loaded.
pub fn start(jobs: Arc<Jobs>, queue: Queue, state: Arc<AppState>) {
    let mut rx = queue.0;
    let slots = Arc::new(Semaphore::new(jobs.limits.max_concurrent_jobs.max(1)));
    tokio::spawn(async move {
        while let Some(id) = rx.recv().await {
            let Ok(permit) = slots.clone().acquire_owned().await else {
                return;
            };
            while state.registry().is_err() && !jobs.is_stopping() {
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
            if jobs.is_stopping() {
                return;
            }
            let jobs = jobs.clone();
            let state = state.clone();
            tokio::spawn(async move {
                run_one(&jobs, &state, &id).await;
                drop(permit);
            });
        }
    });
}

/// Runs one job to its end and records the outcome.
async fn run_one(jobs: &Arc<Jobs>, state: &Arc<AppState>, id: &str) {
    let rec = match jobs.store.get(id) {
        Ok(Some(r)) => r,
        Ok(None) => return,
        Err(e) => {
            tracing::error!(job = id, error = %e, "cannot read the job record");
            return;
        }
    };
    if jobs.is_stopping() {
        return;
    }
    match jobs.store.start(id) {
        Ok(true) => {}
        Ok(false) => return,
        Err(e) => {
            tracing::error!(job = id, error = %e, "cannot start the job");
            return;
        }
    }
    tracing::info!(job = id, model = %rec.model, name = %rec.name, attempt = rec.attempts + 1, "job running");
    let fail = |msg: String| {
        tracing::info!(job = id, error = %msg, "job failed");
        if let Err(e) = jobs.store.finish_failed(id, &msg) {
            tracing::error!(job = id, error = %e, "cannot record the failure");
        }
        let _ = std::fs::remove_file(jobs.upload_path(id));
    };
    let served = match state.model(&rec.model) {
        Ok(s) => s,
        Err(p) => return fail(p.detail),
    };
    let opts = match serde_json::from_str::<JobParams>(&rec.params)
        .map_err(|e| format!("stored parameters unreadable: {e}"))
        .and_then(|p| p.options(jobs.limits.max_job_pixels))
    {
        Ok(o) => o,
        Err(e) => return fail(e),
    };
    let live = Live {
        cancel: Arc::new(AtomicBool::new(false)),
        progress: Arc::new(AtomicU64::new(0f64.to_bits())),
        stage: Arc::new(Mutex::new("queued".into())),
    };
    let cancel = live.cancel.clone();
    let cancel_raised = live.cancel.clone();
    let progress = live.progress.clone();
    let stage = live.stage.clone();
    jobs.live
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .insert(id.to_string(), live);
    // A DELETE may have raced the start.
    if let Ok(Some(r)) = jobs.store.get(id) {
        if r.state == JobState::Cancelled {
            cancel.store(true, Ordering::Relaxed);
        }
    }

    let upload = jobs.upload_path(id);
    let work = jobs.work_dir(id);
    let name = rec.name.clone();
    let j = jobs.clone();
    let jid = id.to_string();
    let result = tokio::task::spawn_blocking(move || {
        let _ = std::fs::remove_dir_all(&work);
        std::fs::create_dir_all(&work).map_err(|e| TextureError::Io {
            path: work.clone(),
            source: e,
        })?;
        let bytes = std::fs::read(&upload).map_err(|e| TextureError::Io {
            path: upload.clone(),
            source: e,
        })?;
        let last_saved = AtomicI64::new(0);
        let on_progress = |s: &str, f: f64| {
            progress.store(f.clamp(0.0, 1.0).to_bits(), Ordering::Relaxed);
            if let Ok(mut g) = stage.lock() {
                if g.as_str() != s {
                    *g = s.to_string();
                }
            }
            let now = now_ms();
            if now - last_saved.load(Ordering::Relaxed) > 500 {
                last_saved.store(now, Ordering::Relaxed);
                let _ = j.store.set_progress(&jid, f);
            }
        };
        let report = texture::process_bytes(
            &served.model,
            &bytes,
            &name,
            &work,
            &opts,
            &on_progress,
            &cancel,
        )?;
        Ok::<_, TextureError>((report, work))
    })
    .await;
    jobs.live
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .remove(id);

    match result {
        Ok(Ok((report, work))) => match publish(jobs, id, &report, &work) {
            Ok(artifacts) => {
                let report_json = serde_json::to_string(&report).unwrap_or_else(|_| "{}".into());
                match jobs.store.finish_done(id, &artifacts, &report_json) {
                    Ok(true) => {
                        tracing::info!(job = id, artifacts = artifacts.len(), "job done");
                        let _ = std::fs::remove_file(jobs.upload_path(id));
                    }
                    Ok(false) => {
                        // Cancelled while finishing.
                        let _ = std::fs::remove_dir_all(jobs.artifact_dir(id));
                    }
                    Err(e) => tracing::error!(job = id, error = %e, "cannot record the result"),
                }
            }
            Err(e) => fail(format!("cannot store the artifacts: {e}")),
        },
        // A stage interrupted by the flag may report it as an I/O or encoder error.
        Ok(Err(_)) if cancel_raised.load(Ordering::Relaxed) && jobs.is_stopping() => {
            // Stays `running`: re-queued on the next start; keep the upload.
            tracing::info!(
                job = id,
                "job interrupted by shutdown; it runs again on restart"
            );
            let _ = std::fs::remove_dir_all(jobs.work_dir(id));
        }
        Ok(Err(_)) if cancel_raised.load(Ordering::Relaxed) => {
            tracing::info!(job = id, "job cancelled");
            let _ = std::fs::remove_dir_all(jobs.work_dir(id));
            let _ = std::fs::remove_file(jobs.upload_path(id));
        }
        Ok(Err(e)) => {
            let _ = std::fs::remove_dir_all(jobs.work_dir(id));
            let msg = match &e {
                TextureError::Io { source, .. } => {
                    format!("storage error: {e} ({:?})", source.kind())
                }
                _ => e.to_string(),
            };
            fail(msg)
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(jobs.work_dir(id));
            fail(format!("the pipeline crashed (a bug): {e}"))
        }
    }
}

/// Moves a complete work directory into place as the job's artifacts.
fn publish(
    jobs: &Jobs,
    id: &str,
    report: &texture::TextureReport,
    work: &Path,
) -> std::io::Result<Vec<Artifact>> {
    let mut artifacts = Vec::new();
    for p in &report.outputs {
        let Some(name) = p.file_name().and_then(|n| n.to_str()) else {
            continue;
        };
        let bytes = std::fs::metadata(work.join(name))?.len();
        artifacts.push(Artifact {
            name: name.to_string(),
            bytes,
            content_type: content_type(name).to_string(),
        });
    }
    let dest = jobs.artifact_dir(id);
    if dest.exists() {
        std::fs::remove_dir_all(&dest)?;
    }
    std::fs::rename(work, &dest)?;
    octree::atomic::sync_dir(&jobs.dir.join("artifacts"))?;
    Ok(artifacts)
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
