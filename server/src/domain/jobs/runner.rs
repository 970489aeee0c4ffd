//! Running jobs: `--max-concurrent-jobs` workers per replica each claim the oldest claimable
//! job from the store, run the texture pipeline on a blocking thread while a heartbeat renews
//! the lease, and commit the outcome fenced by the attempt number.
//!
//! An idle worker waits for a wake-up (a submission here, a notification from another
//! replica) or the poll interval, whichever comes first; the poll also picks up jobs whose
//! lease expired. Store errors (a database restart) are logged and retried with backoff.

use super::files::{content_type, private_dir, sync_dir};
use super::params::JobParams;
use super::texture_jobs::{beat_of, Live, TextureJobs};
use crate::domain::models::ModelSource;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use uplift_jobs::{Artifact, Claim, Commit, Event, Hold, StoreError};
use uplift_texture::TextureError;

/// Longest pause between heartbeats, which renew the lease (every third of it) and store the
/// progress other replicas show.
const BEAT_EVERY: Duration = Duration::from_secs(1);

/// Longest pause between retries after a store error.
const MAX_BACKOFF: Duration = Duration::from_secs(5);

/// Why a heartbeat stopped the job ([`Stopped`] values in an `AtomicU8`).
const RUNNING: u8 = 0;
const CANCELLED: u8 = 1;
const LOST: u8 = 2;

/// Starts the workers, and the task that turns other replicas' events into wake-ups and
/// cancel flags.
pub(crate) fn start(jobs: Arc<TextureJobs>, models: Arc<ModelSource>) {
    if let Some(mut events) = jobs.store.events() {
        let j = jobs.clone();
        tokio::spawn(async move {
            while let Some(event) = events.recv().await {
                match event {
                    Event::Queued => j.wake.notify_waiters(),
                    Event::Cancelled(id) => j.stop_live(&id),
                }
            }
        });
    }
    for worker in 0..jobs.limits.max_concurrent_jobs.max(1) {
        let jobs = jobs.clone();
        let models = models.clone();
        tokio::spawn(async move { work(jobs, models, worker).await });
    }
}

/// One worker: claims and runs jobs until shutdown.
async fn work(jobs: Arc<TextureJobs>, models: Arc<ModelSource>, worker: usize) {
    while !models.is_loaded() && !jobs.is_stopping() {
        tokio::time::sleep(Duration::from_millis(50)).await;
    }
    let mut pause = Duration::from_millis(100);
    let c = &jobs.claiming;
    loop {
        if jobs.is_stopping() {
            return;
        }
        // Registered before the claim, so a wake-up during it is not lost.
        let notified = jobs.wake.notified();
        tokio::pin!(notified);
        notified.as_mut().enable();
        match jobs.store.claim(&c.replica, c.lease).await {
            Ok(Some(claim)) => {
                pause = Duration::from_millis(100);
                run_one(&jobs, &models, claim).await;
            }
            Ok(None) => {
                pause = Duration::from_millis(100);
                let _ = tokio::time::timeout(c.poll, notified).await;
            }
            Err(e) => {
                tracing::warn!(worker, error = %e, retry_in_ms = pause.as_millis() as u64,
                    "cannot claim a job; retrying");
                tokio::time::sleep(pause).await;
                pause = (pause * 2).min(MAX_BACKOFF);
            }
        }
    }
}

/// Removes the work and artifact directories of job `id`'s other attempts: with `keep`,
/// every one but that (its commit succeeded); without, those before `before` (they can no
/// longer commit).
/// (in the data directory `data_dir`).
pub(super) fn remove_attempts(data_dir: &Path, id: &str, keep: Option<i64>, before: i64) {
    let prefix = format!("{id}.");
    for sub in ["work", "artifacts"] {
        let Ok(entries) = std::fs::read_dir(data_dir.join(sub)) else {
            continue;
        };
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            let Some(n) = name
                .strip_prefix(&prefix)
                .and_then(|n| n.parse::<i64>().ok())
            else {
                continue;
            };
            let stale = match keep {
                Some(k) => n != k,
                None => n < before,
            };
            if stale {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
}

/// Runs `op` until it succeeds, retrying store errors with backoff (at most `tries` times).
async fn persist<T, F, Fut>(what: &str, id: &str, tries: u32, op: F) -> Option<T>
where
    F: Fn() -> Fut,
    Fut: std::future::Future<Output = Result<T, StoreError>>,
{
    let mut pause = Duration::from_millis(100);
    for n in 1..=tries {
        match op().await {
            Ok(v) => return Some(v),
            Err(e) => {
                tracing::warn!(job = id, error = %e, attempt = n, "cannot record {what}; retrying");
                tokio::time::sleep(pause).await;
                pause = (pause * 2).min(MAX_BACKOFF);
            }
        }
    }
    tracing::error!(
        job = id,
        "gave up recording {what}; the lease will expire and the job run again"
    );
    None
}

/// Records a failure (fenced) and removes the upload once it is recorded.
async fn fail(jobs: &TextureJobs, id: &str, attempt: i64, msg: String) {
    let r = persist("the failure", id, 20, || {
        jobs.store.finish_failed(id, attempt, &msg)
    })
    .await;
    match r {
        Some(Commit::Committed) => {
            tracing::info!(job = id, attempt, error = %msg, "job failed");
            let _ = std::fs::remove_file(jobs.upload_path(id));
        }
        Some(Commit::Cancelled) => {
            tracing::info!(job = id, attempt, error = %msg, "job cancelled while failing");
            let _ = std::fs::remove_file(jobs.upload_path(id));
        }
        // A stale attempt (frozen past its lease) may fail only because the attempt that
        // took the job over has finished and removed the upload: its failure is not the job's.
        Some(Commit::Lost) => tracing::warn!(
            job = id,
            attempt,
            error = %msg,
            "another attempt holds the job; this result is dropped"
        ),
        // Not recorded ([`persist`] has said so): the lease expires and the job runs again.
        None => {}
    }
}

/// Removes attempt `attempt`'s live entry of job `id` when dropped (at the end of [`run_one`],
/// whichever way it ends).
struct Forget<'a> {
    jobs: &'a TextureJobs,
    id: &'a str,
    attempt: i64,
}

impl Drop for Forget<'_> {
    fn drop(&mut self) {
        let mut live = self.jobs.live.lock().unwrap_or_else(|p| p.into_inner());
        if live.get(self.id).is_some_and(|l| l.attempt == self.attempt) {
            live.remove(self.id);
        }
    }
}

/// The progress sink of a running job: keeps the pipeline's last report for status reads and
/// the heartbeat.
struct Report(Arc<Mutex<Option<uplift_texture::Update>>>);

impl uplift_texture::Progress for Report {
    fn update(&self, u: uplift_texture::Update) {
        *self.0.lock().unwrap_or_else(|p| p.into_inner()) = Some(u);
    }
}

/// Runs one claimed attempt to its end and records the outcome.
async fn run_one(jobs: &Arc<TextureJobs>, models: &ModelSource, claim: Claim) {
    let Claim {
        record: rec,
        attempt,
    } = claim;
    let id = rec.id.as_str();
    tracing::info!(job = id, model = %rec.model, name = %rec.name, attempt,
        replica = %jobs.claiming.replica, "job running");
    remove_attempts(&jobs.dir, id, None, attempt);
    let served = match models.get(&rec.model) {
        Ok(s) => s,
        Err(e) => return fail(jobs, id, attempt, e.to_string()).await,
    };
    let opts = match serde_json::from_str::<JobParams>(&rec.params)
        .map_err(|e| format!("stored parameters unreadable: {e}"))
        .and_then(|p| p.options(jobs.limits.max_job_pixels))
    {
        Ok(o) => o,
        Err(e) => return fail(jobs, id, attempt, e).await,
    };
    let live = Live {
        attempt,
        cancel: Arc::new(AtomicBool::new(false)),
        progress: Arc::new(Mutex::new(None)),
    };
    let cancel = live.cancel.clone();
    let progress = live.progress.clone();
    jobs.live
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .insert(id.to_string(), live);
    // Status reads see this attempt's progress until its outcome is recorded.
    let _live = Forget { jobs, id, attempt };
    // The heartbeat: renews the lease every third of it (at least every second) and stores
    // where the attempt is; raises the
    // cancel flag when the job was cancelled or another attempt holds it. Its first beat is
    // at once, so a cancel that raced the claim (and its notification) is seen now.
    let stopped = Arc::new(AtomicU8::new(RUNNING));
    let heartbeat = {
        let jobs = jobs.clone();
        let id = id.to_string();
        let cancel = cancel.clone();
        let progress = progress.clone();
        let stopped = stopped.clone();
        tokio::spawn(async move {
            let lease = jobs.claiming.lease;
            let every = (lease / 3).min(BEAT_EVERY);
            let mut first = true;
            loop {
                if !first {
                    tokio::time::sleep(every).await;
                }
                first = false;
                let beat = progress
                    .lock()
                    .ok()
                    .and_then(|u| u.map(|u| beat_of(&u)))
                    .unwrap_or_default();
                match jobs.store.heartbeat(&id, attempt, &beat, lease).await {
                    Ok(Hold::Held) => {}
                    Ok(hold) => {
                        let why = if hold == Hold::Cancelled {
                            CANCELLED
                        } else {
                            LOST
                        };
                        stopped.store(why, Ordering::Relaxed);
                        cancel.store(true, Ordering::Relaxed);
                        if why == LOST {
                            tracing::warn!(job = %id, attempt,
                                "lease lost: another attempt holds the job; stopping this one");
                        }
                        return;
                    }
                    Err(e) => {
                        tracing::warn!(job = %id, attempt, error = %e, "heartbeat failed; retrying")
                    }
                }
            }
        })
    };

    let upload = jobs.upload_path(id);
    let work = jobs.work_dir(id, attempt);
    let name = rec.name.clone();
    let flag = cancel.clone();
    let result = tokio::task::spawn_blocking(move || {
        let _ = std::fs::remove_dir_all(&work);
        private_dir(&work).map_err(|e| TextureError::Io {
            path: work.clone(),
            source: e,
        })?;
        let on_progress = Report(progress);
        let report = uplift_texture::process_file(
            &served.model,
            &upload,
            &name,
            &work,
            &opts,
            &on_progress,
            &flag,
        )?;
        Ok::<_, TextureError>((report, work))
    })
    .await;
    heartbeat.abort();
    let work = jobs.work_dir(id, attempt);
    if stopped.load(Ordering::Relaxed) == LOST {
        // Another attempt runs the job: leave everything to it.
        let _ = std::fs::remove_dir_all(&work);
        return;
    }
    let cancelled = cancel.load(Ordering::Relaxed);
    match result {
        Ok(Ok((report, work))) => finish(jobs, id, attempt, &report, &work).await,
        // A stage interrupted by the flag may report it as an I/O or encoder error.
        Ok(Err(_))
            if cancelled && jobs.is_stopping() && stopped.load(Ordering::Relaxed) != CANCELLED =>
        {
            let _ = std::fs::remove_dir_all(&work);
            // Back to the queue (keeping the upload): another replica takes it now, or this
            // one on its next start; if the release is lost the lease expires.
            let released = jobs.store.release(id, attempt).await;
            tracing::info!(
                job = id,
                attempt,
                released = released.unwrap_or(false),
                "job interrupted by shutdown; it runs again"
            );
        }
        Ok(Err(_)) if cancelled => {
            tracing::info!(job = id, attempt, "job cancelled");
            let _ = std::fs::remove_dir_all(&work);
            let _ = std::fs::remove_file(jobs.upload_path(id));
        }
        Ok(Err(e)) => {
            let _ = std::fs::remove_dir_all(&work);
            let msg = match &e {
                TextureError::Io { source, .. } => {
                    format!("storage error: {e} ({:?})", source.kind())
                }
                _ => e.to_string(),
            };
            fail(jobs, id, attempt, msg).await
        }
        Err(e) => {
            let _ = std::fs::remove_dir_all(&work);
            fail(
                jobs,
                id,
                attempt,
                format!("the pipeline crashed (a bug): {e}"),
            )
            .await
        }
    }
}

/// Publishes a finished attempt's outputs as `artifacts/<id>.<attempt>` and commits them.
async fn finish(
    jobs: &TextureJobs,
    id: &str,
    attempt: i64,
    report: &uplift_texture::TextureReport,
    work: &Path,
) {
    let dir = jobs.attempt_dir(id, attempt);
    let artifacts = match publish(jobs, &dir, report, work) {
        Ok(a) => a,
        Err(e) => {
            let _ = std::fs::remove_dir_all(work);
            return fail(
                jobs,
                id,
                attempt,
                format!("cannot store the artifacts: {e}"),
            )
            .await;
        }
    };
    let dest = jobs.dir.join("artifacts").join(&dir);
    let report_json = serde_json::to_string(report).unwrap_or_else(|_| "{}".into());
    let r = persist("the result", id, 20, || {
        jobs.store
            .finish_done(id, attempt, &artifacts, &report_json, &dir)
    })
    .await;
    match r {
        Some(Commit::Committed) => {
            tracing::info!(job = id, attempt, artifacts = artifacts.len(), "job done");
            let _ = std::fs::remove_file(jobs.upload_path(id));
            remove_attempts(&jobs.dir, id, Some(attempt), 0);
        }
        Some(Commit::Cancelled) => {
            tracing::info!(job = id, attempt, "job cancelled while finishing");
            let _ = std::fs::remove_dir_all(&dest);
            let _ = std::fs::remove_file(jobs.upload_path(id));
        }
        Some(Commit::Lost) => {
            tracing::warn!(
                job = id,
                attempt,
                "another attempt holds the job; this result is dropped"
            );
            let _ = std::fs::remove_dir_all(&dest);
        }
        // Not recorded: the directory stays (nothing refers to it) and the job runs again.
        None => {}
    }
}

/// Moves a complete work directory to `artifacts/<dir>` and lists its files.
fn publish(
    jobs: &TextureJobs,
    dir: &str,
    report: &uplift_texture::TextureReport,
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
    let dest: PathBuf = jobs.dir.join("artifacts").join(dir);
    if dest.exists() {
        std::fs::remove_dir_all(&dest)?;
    }
    std::fs::rename(work, &dest)?;
    sync_dir(&jobs.dir.join("artifacts"))?;
    Ok(artifacts)
}
