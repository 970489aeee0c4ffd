//! The job records behind one interface, [`Store`], with two engines:
//!
//! - [`sqlite`]: an embedded SQLite file in the data directory, for one process (the default);
//! - [`postgres`]: a PostgreSQL database shared by many replicas (`--jobs-db postgres://…`).
//!
//! Both claim the oldest queued job atomically, hold it under a lease renewed by heartbeats,
//! and fence every outcome with the attempt number the claim returned: a job is marked done
//! only by the attempt that still holds it, so an attempt whose lease expired (and whose job
//! another replica took) can no longer finish it.

pub mod postgres;
pub mod sqlite;

use serde::{Deserialize, Serialize};
use std::time::{Duration, SystemTime, UNIX_EPOCH};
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
    /// The parameters as JSON ([`super::JobParams`]).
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

impl Beat {
    /// The pipeline's progress report as stored.
    pub fn of(u: &uplift_texture::Update) -> Beat {
        Beat {
            fraction: u.fraction.clamp(0.0, 1.0),
            stage: Some(u.stage.name().to_string()),
            stage_fraction: Some(u.stage_fraction.clamp(0.0, 1.0)),
            eta_s: u.eta_s.filter(|e| e.is_finite()).map(|e| e.max(0.0)),
        }
    }
}

impl JobRecord {
    /// The directory name of this job's artifacts under `artifacts/`.
    pub fn artifact_dir_name(&self) -> String {
        self.artifact_dir.clone().unwrap_or_else(|| self.id.clone())
    }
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

/// A job store failure (the database or its pool).
#[derive(Debug, thiserror::Error)]
pub enum StoreError {
    /// SQLite.
    #[error("sqlite: {0}")]
    Sqlite(#[from] rusqlite::Error),
    /// PostgreSQL.
    #[error("postgres: {}", postgres::describe(.0))]
    Postgres(#[from] tokio_postgres::Error),
    /// No PostgreSQL connection could be had from the pool.
    #[error("postgres pool: {0}")]
    Pool(#[from] deadpool_postgres::PoolError),
    /// Anything else (setup, a bad value in the database).
    #[error("{0}")]
    Other(String),
}

/// The columns every record query selects, in the order [`record_from_row!`] reads them.
pub(crate) const COLUMNS: &str = "id, seq, state, progress, model, name, params, input_bytes, \
                                  created_ms, started_ms, finished_ms, attempts, error, artifacts, \
                                  report, replica, artifact_dir, stage, stage_fraction, eta_s";

/// The assignments that clear a heartbeat's stage: every move out of `running` makes them.
pub(crate) const CLEAR_STAGE: &str = "stage = NULL, stage_fraction = NULL, eta_s = NULL";

/// A [`JobRecord`] from a row selected with [`COLUMNS`]. `$get` names the driver's fallible
/// getter by position (`get` for rusqlite, `try_get` for tokio-postgres), so both engines read
/// one column list one way; the caller's error type takes each `?`.
macro_rules! record_from_row {
    ($row:expr, $get:ident) => {{
        let row = $row;
        let state: String = row.$get(2)?;
        let artifacts: Option<String> = row.$get(13)?;
        Ok($crate::domain::jobs::store::JobRecord {
            id: row.$get(0)?,
            seq: row.$get(1)?,
            state: uplift_api::JobState::from_name(&state),
            progress: row.$get(3)?,
            model: row.$get(4)?,
            name: row.$get(5)?,
            params: row.$get(6)?,
            input_bytes: row.$get::<_, i64>(7)?.max(0) as u64,
            created_ms: row.$get(8)?,
            started_ms: row.$get(9)?,
            finished_ms: row.$get(10)?,
            attempts: row.$get(11)?,
            error: row.$get(12)?,
            artifacts: artifacts
                .and_then(|a| serde_json::from_str(&a).ok())
                .unwrap_or_default(),
            report: row.$get(14)?,
            replica: row.$get(15)?,
            artifact_dir: row.$get(16)?,
            beat: $crate::domain::jobs::store::Beat {
                fraction: row.$get(3)?,
                stage: row.$get(17)?,
                stage_fraction: row.$get(18)?,
                eta_s: row.$get(19)?,
            },
        })
    }};
}
pub(crate) use record_from_row;

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// The job records: SQLite in the data directory, or a shared PostgreSQL database.
pub enum Store {
    /// One process, one file.
    Sqlite(sqlite::SqliteStore),
    /// Many replicas, one database.
    Postgres(Box<postgres::PgStore>),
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

/// Runs a SQLite call on tokio's blocking pool: its writes wait for an fsync, which must not
/// hold an async worker thread.
async fn blocking<T: Send + 'static>(
    s: &sqlite::SqliteStore,
    f: impl FnOnce(&sqlite::SqliteStore) -> rusqlite::Result<T> + Send + 'static,
) -> Result<T, StoreError> {
    let s = s.clone();
    tokio::task::spawn_blocking(move || f(&s))
        .await
        .map_err(|e| StoreError::Other(format!("a job database call crashed: {e}")))?
        .map_err(StoreError::from)
}

impl Store {
    /// `sqlite` or `postgres`.
    pub fn engine(&self) -> &'static str {
        match self {
            Store::Sqlite(_) => "sqlite",
            Store::Postgres(_) => "postgres",
        }
    }

    /// Inserts a queued job and tells idle replicas; returns its sequence number.
    pub async fn insert(
        &self,
        id: &str,
        model: &str,
        name: &str,
        params: &str,
        input_bytes: u64,
    ) -> Result<i64, StoreError> {
        match self {
            Store::Sqlite(s) => {
                let (id, model, name, params) = (
                    id.to_string(),
                    model.to_string(),
                    name.to_string(),
                    params.to_string(),
                );
                blocking(s, move |s| {
                    s.insert(&id, &model, &name, &params, input_bytes)
                })
                .await
            }
            Store::Postgres(s) => s.insert(id, model, name, params, input_bytes).await,
        }
    }

    /// One job.
    pub async fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        match self {
            Store::Sqlite(s) => {
                let id = id.to_string();
                blocking(s, move |s| s.get(&id)).await
            }
            Store::Postgres(s) => s.get(id).await,
        }
    }

    /// A page of jobs, newest first, and the total count.
    pub async fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError> {
        match self {
            Store::Sqlite(s) => blocking(s, move |s| s.list(offset, limit)).await,
            Store::Postgres(s) => s.list(offset, limit).await,
        }
    }

    /// Claims the oldest claimable job (queued, or running with an expired lease) for
    /// `replica`, holding it for `lease`.
    pub async fn claim(&self, replica: &str, lease: Duration) -> Result<Option<Claim>, StoreError> {
        match self {
            Store::Sqlite(s) => {
                let replica = replica.to_string();
                blocking(s, move |s| s.claim(&replica, lease)).await
            }
            Store::Postgres(s) => s.claim(replica, lease).await,
        }
    }

    /// Renews the lease of attempt `attempt` on job `id` and stores where it is.
    pub async fn heartbeat(
        &self,
        id: &str,
        attempt: i64,
        beat: &Beat,
        lease: Duration,
    ) -> Result<Hold, StoreError> {
        match self {
            Store::Sqlite(s) => {
                let (id, beat) = (id.to_string(), beat.clone());
                blocking(s, move |s| s.heartbeat(&id, attempt, &beat, lease)).await
            }
            Store::Postgres(s) => s.heartbeat(id, attempt, beat, lease).await,
        }
    }

    /// Marks job `id` done with its artifacts (in `artifacts/<dir>`) and report, in one
    /// transaction, if attempt `attempt` still holds it.
    pub async fn finish_done(
        &self,
        id: &str,
        attempt: i64,
        artifacts: &[Artifact],
        report: &str,
        dir: &str,
    ) -> Result<Commit, StoreError> {
        match self {
            Store::Sqlite(s) => {
                let (id, artifacts) = (id.to_string(), artifacts.to_vec());
                let (report, dir) = (report.to_string(), dir.to_string());
                blocking(s, move |s| {
                    s.finish_done(&id, attempt, &artifacts, &report, &dir)
                })
                .await
            }
            Store::Postgres(s) => s.finish_done(id, attempt, artifacts, report, dir).await,
        }
    }

    /// Marks job `id` failed with `error` if attempt `attempt` still holds it.
    pub async fn finish_failed(
        &self,
        id: &str,
        attempt: i64,
        error: &str,
    ) -> Result<Commit, StoreError> {
        match self {
            Store::Sqlite(s) => {
                let (id, error) = (id.to_string(), error.to_string());
                blocking(s, move |s| s.finish_failed(&id, attempt, &error)).await
            }
            Store::Postgres(s) => s.finish_failed(id, attempt, error).await,
        }
    }

    /// Gives job `id` back to the queue (shutdown) if attempt `attempt` still holds it.
    pub async fn release(&self, id: &str, attempt: i64) -> Result<bool, StoreError> {
        match self {
            Store::Sqlite(s) => {
                let id = id.to_string();
                blocking(s, move |s| s.release(&id, attempt)).await
            }
            Store::Postgres(s) => s.release(id, attempt).await,
        }
    }

    /// queued or running → cancelled, telling the replica that runs it; returns the state
    /// before, or `None` for an unknown id.
    pub async fn cancel(&self, id: &str) -> Result<Option<JobState>, StoreError> {
        match self {
            Store::Sqlite(s) => {
                let id = id.to_string();
                blocking(s, move |s| s.cancel(&id)).await
            }
            Store::Postgres(s) => s.cancel(id).await,
        }
    }

    /// The events of other replicas, for the runner (PostgreSQL `LISTEN`, reconnecting with
    /// backoff); `None` for SQLite, which has no other writers.
    pub fn events(&self) -> Option<tokio::sync::mpsc::UnboundedReceiver<Event>> {
        match self {
            Store::Sqlite(_) => None,
            Store::Postgres(s) => Some(s.listen()),
        }
    }
}
