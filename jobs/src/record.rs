//! What the store keeps and answers: the job records, their artifacts and heartbeats, and the
//! outcomes of the fenced writes.

use serde::{Deserialize, Serialize};
use uplift_api::JobState;

/// One artifact of a finished job.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Artifact {
    /// File name, as used in `/v1/jobs/{id}/artifacts/{name}`.
    pub name: String,
    /// Size in bytes.
    pub bytes: u64,
    /// Media type.
    pub content_type: String,
}

/// The bytes of `artifacts` together, as the stores keep it (an `i64` column).
pub(crate) fn total_bytes(artifacts: &[Artifact]) -> i64 {
    artifacts
        .iter()
        .fold(0u64, |n, a| n.saturating_add(a.bytes))
        .min(i64::MAX as u64) as i64
}

/// A job record as stored.
#[derive(Clone, Debug)]
pub struct JobRecord {
    /// Job id.
    pub id: String,
    /// Submission order.
    pub seq: i64,
    /// State.
    pub state: JobState,
    /// Last stored progress, 0..1.
    pub progress: f64,
    /// Model id asked for.
    pub model: String,
    /// Original file name (sanitised).
    pub name: String,
    /// The parameters as JSON (the server's `JobParams`).
    pub params: String,
    /// Upload size in bytes.
    pub input_bytes: u64,
    /// Unix milliseconds of submission.
    pub created_ms: i64,
    /// Unix milliseconds of the (last) start.
    pub started_ms: Option<i64>,
    /// Unix milliseconds of the end.
    pub finished_ms: Option<i64>,
    /// Times the job was claimed; the current attempt's number (the fencing token).
    pub attempts: i64,
    /// Why it failed.
    pub error: Option<String>,
    /// Artifacts, once done.
    pub artifacts: Vec<Artifact>,
    /// The pipeline's report (JSON), once done.
    pub report: Option<String>,
    /// The replica that claimed the job last.
    pub replica: Option<String>,
    /// Name of the artifact directory under `artifacts/`, once done (`<id>.<attempt>` with
    /// PostgreSQL); `None` for jobs finished by older versions (their directory is `<id>`).
    pub artifact_dir: Option<String>,
    /// Where the running attempt was at its last heartbeat (`fraction` is `progress`).
    pub beat: Beat,
}

impl JobRecord {
    /// The directory name of this job's artifacts under `artifacts/`.
    pub fn artifact_dir_name(&self) -> String {
        self.artifact_dir.clone().unwrap_or_else(|| self.id.clone())
    }
}

/// Where a running attempt is: what its heartbeat stores, so that every replica can show it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Beat {
    /// Fraction of the whole job done, 0..1.
    pub fraction: f64,
    /// The pipeline stage (`decode`, `distinct`, `uplift`, `encode`), once it has reported.
    pub stage: Option<String>,
    /// Fraction of that stage done, 0..1.
    pub stage_fraction: Option<f64>,
    /// Estimated seconds left.
    pub eta_s: Option<f64>,
}

/// A job this replica has claimed: its record (state running) and the attempt it holds.
#[derive(Clone, Debug)]
pub struct Claim {
    /// The record as claimed.
    pub record: JobRecord,
    /// The attempt number this claim holds (the fencing token of every later write).
    pub attempt: i64,
}

/// What a heartbeat found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Hold {
    /// The lease is renewed.
    Held,
    /// The job was cancelled: stop.
    Cancelled,
    /// Another attempt holds the job now (this one's lease expired): stop, and publish nothing.
    Lost,
}

/// What committing an outcome found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Commit {
    /// Recorded.
    Committed,
    /// The job was cancelled first.
    Cancelled,
    /// Another attempt holds the job (or finished it): this outcome is dropped.
    Lost,
}

/// A store event: something other replicas did that this one should react to (PostgreSQL
/// `LISTEN`; SQLite has none).
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Event {
    /// A job was queued (or released): idle workers should try to claim.
    Queued,
    /// Job `id` was cancelled: stop it if it runs here.
    Cancelled(String),
}

/// What the store's jobs hold on disk, and what the unfinished ones are expected to add.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Usage {
    /// Bytes of the artifacts of done jobs.
    pub held_bytes: u64,
    /// Estimated output bytes of queued and running jobs (0 for those given no estimate).
    pub pending_bytes: u64,
    /// Finished jobs (done, failed, cancelled) in the store.
    pub finished: u64,
}

/// A finished job as retention sees it: when it finished and what its artifacts hold.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Finished {
    /// Job id.
    pub id: String,
    /// Unix milliseconds of the end.
    pub finished_ms: i64,
    /// Bytes of its artifacts (0 unless done).
    pub bytes: u64,
}

/// What removing a job found.
#[derive(Clone, Debug)]
pub enum Removal {
    /// No such job (or another caller removed it first).
    Unknown,
    /// The job is queued or running: it stays.
    Unfinished(JobState),
    /// This call removed the record (given as it was); its files are the caller's to remove.
    Removed(Box<JobRecord>),
}
