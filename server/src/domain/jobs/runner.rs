//! Running jobs: the dispatcher takes queued ids in order, waits for a worker slot and the
//! models, runs the texture pipeline on a blocking thread and records the outcome.

use super::store::{now_ms, Artifact};
use super::{content_type, sync_dir, JobParams, Live, Queue, TextureJobs};
use crate::domain::models::ModelSource;
use api::JobState;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;
use texture::TextureError;
use tokio::sync::Semaphore;

/// Starts the dispatcher: takes queued ids in order and runs each on a blocking thread once a
/// worker slot is free and the models are loaded.
pub fn start(jobs: Arc<TextureJobs>, queue: Queue, models: Arc<ModelSource>) {
    let mut rx = queue.0;
    let slots = Arc::new(Semaphore::new(jobs.limits.max_concurrent_jobs.max(1)));
    tokio::spawn(async move {
        while let Some(id) = rx.recv().await {
            let Ok(permit) = slots.clone().acquire_owned().await else {
                return;
            };
            while !models.is_loaded() && !jobs.is_stopping() {
                tokio::time::sleep(Duration::from_millis(50)).await;
            }
            if jobs.is_stopping() {
                return;
            }
            let jobs = jobs.clone();
            let models = models.clone();
            tokio::spawn(async move {
                run_one(&jobs, &models, &id).await;
                drop(permit);
            });
        }
    });
}

/// Runs one job to its end and records the outcome.
async fn run_one(jobs: &Arc<TextureJobs>, models: &ModelSource, id: &str) {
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
    let served = match models.get(&rec.model) {
        Ok(s) => s,
        Err(e) => return fail(e.to_string()),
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
        super::private_dir(&work).map_err(|e| TextureError::Io {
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
    jobs: &TextureJobs,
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
    sync_dir(&jobs.dir.join("artifacts"))?;
    Ok(artifacts)
}
