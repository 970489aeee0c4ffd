//! Retention: finished jobs removed by `DELETE`, by age (`--job-retention`) and by the bytes
//! they hold (`--max-artifact-bytes`, oldest finished first), and the storage check of a
//! submission (its estimated output against that quota and the free space).
//!
//! Every removal is a claim in the store ([`uplift_jobs::JobStore::remove`]): only a finished
//! job's record can be removed, and of replicas removing one at once exactly one gets it and
//! removes its directories, so sweeps on replicas sharing a data directory never double-delete
//! and a running job is never touched. The record goes first, then the files: a crash between
//! the two leaves an unlisted directory, never a listed job without its artifacts.

use super::runner::remove_attempts;
use super::texture_jobs::TextureJobs;
use std::sync::atomic::Ordering;
use std::sync::Arc;
use tokio::sync::MutexGuard;
use uplift_jobs::{now_ms, JobRecord, Removal, StoreError};

/// Finished jobs read per page of a sweep.
const PAGE: u64 = 100;

/// Why a submission was refused for storage.
#[derive(Debug, thiserror::Error)]
pub enum Refusal {
    /// The estimated output alone is larger than the quota.
    #[error("this job's estimated output, {estimate} bytes, is larger than the server's --max-artifact-bytes ({quota} bytes)")]
    NeverFits {
        /// Estimated output bytes.
        estimate: u64,
        /// `--max-artifact-bytes`.
        quota: u64,
    },
    /// Queued and running jobs already expect the rest of the quota.
    #[error("the quota is taken: this job's estimated output, {estimate} bytes, does not fit in the {room} bytes of --max-artifact-bytes that queued and running jobs leave; retry when some finish")]
    QuotaTaken {
        /// Estimated output bytes.
        estimate: u64,
        /// Quota left after the unfinished jobs' estimates.
        room: u64,
    },
    /// The file system has too little space left.
    #[error("the data directory's disk has {free} bytes free; this job's estimated output, {estimate} bytes, with the unfinished jobs' {pending} and the --min-free-bytes margin of {margin}, does not fit")]
    Disk {
        /// Bytes free.
        free: u64,
        /// Estimated output bytes.
        estimate: u64,
        /// Estimated output of queued and running jobs.
        pending: u64,
        /// `--min-free-bytes`.
        margin: u64,
    },
    /// The store or the file system could not be asked.
    #[error("{0}")]
    Unknown(String),
}

impl Refusal {
    /// True when retrying later may succeed (jobs finish, retention frees room).
    pub fn is_transient(&self) -> bool {
        !matches!(self, Refusal::NeverFits { .. })
    }
}

impl From<StoreError> for Refusal {
    fn from(e: StoreError) -> Refusal {
        Refusal::Unknown(format!("job database: {e}"))
    }
}

/// The storage check passed: held until the job is inserted, so this replica's next check
/// counts it.
pub struct Admitted<'a> {
    _held: MutexGuard<'a, ()>,
}

impl TextureJobs {
    /// Removes finished job `id` and its files (`Removal::Removed` only for the caller that
    /// removed it); a queued or running job stays.
    pub async fn remove_finished(&self, id: &str) -> Result<Removal, StoreError> {
        let removal = self.store.remove(id).await?;
        if let Removal::Removed(rec) = &removal {
            self.remove_files(rec).await;
        }
        Ok(removal)
    }

    /// `DELETE` of a finished job: [`TextureJobs::remove_finished`], counted.
    pub async fn delete_finished(&self, id: &str) -> Result<Removal, StoreError> {
        let removal = self.remove_finished(id).await?;
        if let Removal::Removed(_) = removal {
            self.tally.deleted.fetch_add(1, Ordering::Relaxed);
        }
        Ok(removal)
    }

    /// Removes a removed job's artifact directory, any attempt's work or artifact
    /// directories, and its upload.
    async fn remove_files(&self, rec: &JobRecord) {
        let dir = self.artifact_dir(rec);
        let upload = self.upload_path(&rec.id);
        let id = rec.id.clone();
        let jobs_dir = self.dir.clone();
        let _ = tokio::task::spawn_blocking(move || {
            let _ = std::fs::remove_dir_all(&dir);
            let _ = std::fs::remove_file(&upload);
            let _ = std::fs::remove_dir_all(jobs_dir.join("work").join(&id));
            remove_attempts(&jobs_dir, &id, None, i64::MAX);
        })
        .await;
    }

    /// One sweep: removes every finished job older than `--job-retention`, then the oldest
    /// finished jobs holding artifacts while they hold more than `target` bytes. Returns how
    /// many this call removed.
    pub async fn sweep(&self, target: Option<u64>) -> Result<u64, StoreError> {
        let cutoff = match self.limits.retention.max_age {
            Some(age) => now_ms().saturating_sub(age.as_millis().min(i64::MAX as u128) as i64),
            None => i64::MIN,
        };
        let mut held = match target {
            Some(_) => self.store.usage().await?.held_bytes,
            None => 0,
        };
        let over = |held: u64| target.is_some_and(|t| held > t);
        let mut removed = 0;
        loop {
            let page = self.store.finished_oldest(cutoff, over(held), PAGE).await?;
            if page.is_empty() {
                return Ok(removed);
            }
            let mut gone = 0;
            for f in page {
                if f.finished_ms >= cutoff && !over(held) {
                    return Ok(removed);
                }
                match self.remove_finished(&f.id).await? {
                    Removal::Removed(_) => {
                        removed += 1;
                        self.tally.expired.fetch_add(1, Ordering::Relaxed);
                        tracing::info!(job = %f.id, bytes = f.bytes, "job expired");
                    }
                    // Removed by another replica sweeping (or a DELETE) at once.
                    Removal::Unknown => {}
                    // Finished jobs stay finished; should one not, it stays, and so does
                    // the sweep's page: stop rather than read it again.
                    Removal::Unfinished(_) => continue,
                }
                gone += 1;
                held = held.saturating_sub(f.bytes);
            }
            if gone == 0 {
                return Ok(removed);
            }
        }
    }

    /// The storage check of a submission whose output is estimated at `estimate` bytes: the
    /// quota (making room by removing the oldest finished jobs when that is enough) and the
    /// free space. Hold the answer until the job is inserted.
    pub async fn admit(&self, estimate: u64) -> Result<Admitted<'_>, Refusal> {
        let guard = self.tally.admission.lock().await;
        let r = self.check(estimate).await;
        if r.is_err() {
            self.tally.refused.fetch_add(1, Ordering::Relaxed);
        }
        r.map(|()| Admitted { _held: guard })
    }

    async fn check(&self, estimate: u64) -> Result<(), Refusal> {
        let policy = self.limits.retention;
        let mut usage = self.store.usage().await?;
        if let Some(quota) = policy.max_bytes {
            if estimate > quota {
                return Err(Refusal::NeverFits { estimate, quota });
            }
            let room = quota.saturating_sub(usage.pending_bytes);
            if estimate > room {
                return Err(Refusal::QuotaTaken { estimate, room });
            }
            if usage.held_bytes > room - estimate {
                self.sweep(Some(room - estimate)).await?;
                usage = self.store.usage().await?;
                if usage.held_bytes.saturating_add(usage.pending_bytes) + estimate > quota {
                    let room = quota.saturating_sub(usage.pending_bytes);
                    return Err(Refusal::QuotaTaken { estimate, room });
                }
            }
        }
        let margin = policy.min_free_bytes.unwrap_or(0);
        let dir = self.dir.clone();
        let free =
            tokio::task::spawn_blocking(move || uplift_durable::space::available_bytes(&dir))
                .await
                .map_err(|e| Refusal::Unknown(format!("free space: {e}")))?
                .map_err(|e| Refusal::Unknown(format!("free space of the data directory: {e}")))?;
        let need = estimate
            .saturating_add(usage.pending_bytes)
            .saturating_add(margin);
        if free < need {
            return Err(Refusal::Disk {
                free,
                estimate,
                pending: usage.pending_bytes,
                margin,
            });
        }
        Ok(())
    }
}

/// Starts the periodic sweep when retention has something to do (`--job-retention`,
/// `--max-artifact-bytes`); it stops at shutdown.
pub(crate) fn start_retention(jobs: Arc<TextureJobs>) {
    let policy = jobs.limits.retention;
    if !policy.sweeps() {
        return;
    }
    tokio::spawn(async move {
        loop {
            tokio::time::sleep(policy.sweep_every).await;
            if jobs.is_stopping() {
                return;
            }
            match jobs.sweep(policy.max_bytes).await {
                Ok(0) => {}
                Ok(n) => tracing::info!(removed = n, "retention sweep"),
                Err(e) => tracing::warn!(error = %e, "retention sweep failed; retrying later"),
            }
        }
    });
}
