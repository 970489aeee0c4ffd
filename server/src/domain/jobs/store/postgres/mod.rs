//! Job records in PostgreSQL, shared by every replica (`--jobs-db postgres://…`).
//!
//! - **Schema** ([`schema`]): the embedded migrations ([`MIGRATIONS`]) run at start in one
//!   transaction under `pg_advisory_xact_lock`, so replicas starting together apply each exactly
//!   once; tables are prefixed `uplift_` so the database can be shared with other applications.
//! - **Claim:** one statement takes the oldest queued job, or a running one whose lease has
//!   expired, with `FOR UPDATE SKIP LOCKED` (replicas never wait on each other's rows), sets it
//!   running under a lease of `--job-lease-ms` by the database clock, bumps the attempt number
//!   and logs the claim in `uplift_job_claims`.
//! - **Fence:** heartbeats, the done/failed commit and the release all match on
//!   `attempts = <the claim's attempt>`; a re-claim bumps it, so a replica that lost its lease
//!   can change nothing. The done commit and its claim log are one transaction.
//! - **Wake-ups:** submissions, releases and cancellations `NOTIFY uplift_jobs`; each replica
//!   `LISTEN`s on a connection of its own ([`PgStore::listen`], [`listen`]), reconnecting with
//!   backoff.
//! - **Connections:** a deadpool pool; connections found closed (a restarted or terminated
//!   server) are replaced, and operations that met a broken connection are retried.

mod listen;
pub mod schema;

pub use schema::{DATA_DIR_TOKEN, MIGRATIONS};

use super::{
    now_ms, record_from_row, Artifact, Beat, Claim, Commit, Event, Hold, JobRecord, StoreError,
    CLEAR_STAGE, COLUMNS,
};
use deadpool_postgres::{Manager, ManagerConfig, Pool, RecyclingMethod, Runtime};
use std::path::Path;
use std::time::Duration;
use tokio::sync::mpsc;
use tokio_postgres::{NoTls, Row};
use uplift_api::JobState;

/// The notification channel.
const CHANNEL: &str = "uplift_jobs";

/// Retries after a broken connection, per operation.
const RETRIES: u32 = 3;

fn record(row: &Row) -> Result<JobRecord, StoreError> {
    record_from_row!(row, try_get)
}

impl StoreError {
    /// True for a broken or refused connection (worth retrying on a new one).
    pub fn is_transient(&self) -> bool {
        match self {
            StoreError::Pool(_) => true,
            StoreError::Postgres(e) => {
                e.is_closed()
                    || e.as_db_error().is_none_or(|d| {
                        let code = d.code().code();
                        code.starts_with("08") || code.starts_with("57P")
                    })
            }
            _ => false,
        }
    }
}

/// Runs `$op` (an async expression) again after a broken connection, at most [`RETRIES`]
/// times with growing pauses.
macro_rules! retry {
    ($what:expr, $op:expr) => {{
        let mut tries = 0u32;
        loop {
            match $op.await {
                Err(e) if e.is_transient() && tries < RETRIES => {
                    tries += 1;
                    tracing::warn!(operation = $what, error = %e, tries, "job database: retrying");
                    tokio::time::sleep(Duration::from_millis(100 << tries)).await;
                }
                r => break r,
            }
        }
    }};
}

/// An error with the server's message and SQLSTATE, or the I/O cause (tokio-postgres's own
/// text is often just "db error").
pub fn describe(e: &tokio_postgres::Error) -> String {
    if let Some(db) = e.as_db_error() {
        return format!("{} ({})", db.message(), db.code().code());
    }
    match std::error::Error::source(e) {
        Some(cause) => format!("{e}: {cause}"),
        None => e.to_string(),
    }
}

/// The shared job tables.
pub struct PgStore {
    pool: Pool,
    config: tokio_postgres::Config,
}

/// The URL without its password, for logs and errors.
pub fn redact(url: &str) -> String {
    match (url.find("://"), url.rfind('@')) {
        (Some(s), Some(at)) if at > s => {
            let creds = &url[s + 3..at];
            match creds.split_once(':') {
                Some((user, _)) => format!("{}{user}:***{}", &url[..s + 3], &url[at..]),
                None => url.to_string(),
            }
        }
        _ => url.to_string(),
    }
}

impl PgStore {
    /// Connects to `url`, applies the migrations and checks that `data_dir` is the directory
    /// the database's other replicas use (writing its token on first use).
    pub async fn open(url: &str, replica: &str, data_dir: &Path) -> Result<PgStore, StoreError> {
        let mut config: tokio_postgres::Config = url
            .parse()
            .map_err(|e| StoreError::Other(format!("{}: {e}", redact(url))))?;
        if config.get_connect_timeout().is_none() {
            config.connect_timeout(Duration::from_secs(5));
        }
        if config.get_application_name().is_none() {
            config.application_name(format!("uplift-server {replica}"));
        }
        let manager = Manager::from_config(
            config.clone(),
            NoTls,
            ManagerConfig {
                recycling_method: RecyclingMethod::Fast,
            },
        );
        let pool = Pool::builder(manager)
            .max_size(16)
            .runtime(Runtime::Tokio1)
            .wait_timeout(Some(Duration::from_secs(10)))
            .create_timeout(Some(Duration::from_secs(5)))
            .recycle_timeout(Some(Duration::from_secs(5)))
            .build()
            .map_err(|e| StoreError::Other(format!("connection pool: {e}")))?;
        let store = PgStore { pool, config };
        retry!("migrate", schema::migrate(&store.pool, data_dir))?;
        Ok(store)
    }

    /// Inserts a queued job and notifies the replicas; returns its sequence number.
    pub async fn insert(
        &self,
        id: &str,
        model: &str,
        name: &str,
        params: &str,
        input_bytes: u64,
    ) -> Result<i64, StoreError> {
        let r = retry!(
            "insert",
            self.insert_once(id, model, name, params, input_bytes)
        );
        match r {
            // A retry after a lost acknowledgement finds its own row.
            Err(StoreError::Postgres(e))
                if e.code() == Some(&tokio_postgres::error::SqlState::UNIQUE_VIOLATION) =>
            {
                match self.get(id).await? {
                    Some(rec) if rec.params == params => Ok(rec.seq),
                    _ => Err(StoreError::Postgres(e)),
                }
            }
            r => r,
        }
    }

    async fn insert_once(
        &self,
        id: &str,
        model: &str,
        name: &str,
        params: &str,
        input_bytes: u64,
    ) -> Result<i64, StoreError> {
        let mut client = self.pool.get().await?;
        let tx = client.transaction().await?;
        let row = tx
            .query_one(
                "INSERT INTO uplift_jobs (id, state, model, name, params, input_bytes, created_ms)
                 VALUES ($1, 'queued', $2, $3, $4, $5, $6) RETURNING seq",
                &[
                    &id,
                    &model,
                    &name,
                    &params,
                    &(input_bytes.min(i64::MAX as u64) as i64),
                    &now_ms(),
                ],
            )
            .await?;
        tx.execute("SELECT pg_notify($1, 'queued')", &[&CHANNEL])
            .await?;
        tx.commit().await?;
        Ok(row.try_get(0)?)
    }

    /// One job.
    pub async fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        retry!("get", self.get_once(id))
    }

    async fn get_once(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        let client = self.pool.get().await?;
        let st = client
            .prepare_cached(&format!("SELECT {COLUMNS} FROM uplift_jobs WHERE id = $1"))
            .await?;
        client
            .query_opt(&st, &[&id])
            .await?
            .as_ref()
            .map(record)
            .transpose()
    }

    /// A page of jobs, newest first, and the total count.
    pub async fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError> {
        retry!("list", self.list_once(offset, limit))
    }

    async fn list_once(
        &self,
        offset: u64,
        limit: u64,
    ) -> Result<(Vec<JobRecord>, u64), StoreError> {
        let client = self.pool.get().await?;
        let total: i64 = client
            .query_one("SELECT COUNT(*) FROM uplift_jobs", &[])
            .await?
            .try_get(0)?;
        let rows = client
            .query(
                &format!("SELECT {COLUMNS} FROM uplift_jobs ORDER BY seq DESC LIMIT $1 OFFSET $2"),
                &[
                    &(limit.min(i64::MAX as u64) as i64),
                    &(offset.min(i64::MAX as u64) as i64),
                ],
            )
            .await?;
        let rows = rows.iter().map(record).collect::<Result<Vec<_>, _>>()?;
        Ok((rows, total.max(0) as u64))
    }

    /// Claims the oldest queued job, or the oldest running one whose lease has expired.
    pub async fn claim(&self, replica: &str, lease: Duration) -> Result<Option<Claim>, StoreError> {
        // Not retried here: after a lost acknowledgement a second claim would take a second
        // job; the runner's next round claims again, and an orphaned claim expires.
        let client = self.pool.get().await?;
        let st = client
            .prepare_cached(&format!(
                "WITH picked AS (
                    SELECT id FROM uplift_jobs
                    WHERE state = 'queued'
                       OR (state = 'running' AND lease_expires_at < clock_timestamp())
                    ORDER BY seq
                    FOR UPDATE SKIP LOCKED
                    LIMIT 1
                 ), claimed AS (
                    UPDATE uplift_jobs j SET state = 'running', progress = 0,
                    {CLEAR_STAGE}, started_ms = $3,
                        attempts = j.attempts + 1, replica = $1,
                        lease_expires_at = clock_timestamp() + $2::float8 * interval '1 millisecond'
                    FROM picked WHERE j.id = picked.id
                    RETURNING {}
                 ), expired AS (
                    UPDATE uplift_job_claims c SET outcome = 'expired', ended_ms = $3
                    FROM claimed
                    WHERE c.job_id = claimed.id AND c.attempt < claimed.attempts
                      AND c.outcome IS NULL
                 ), logged AS (
                    INSERT INTO uplift_job_claims (job_id, attempt, replica, claimed_ms)
                    SELECT id, attempts, $1, $3 FROM claimed
                 )
                 SELECT {COLUMNS} FROM claimed",
                COLUMNS
                    .split(", ")
                    .map(|c| format!("j.{c}"))
                    .collect::<Vec<_>>()
                    .join(", ")
            ))
            .await?;
        let lease_ms = lease.as_millis().min(i64::MAX as u128) as f64;
        let row = client
            .query_opt(&st, &[&replica, &lease_ms, &now_ms()])
            .await?;
        let Some(row) = row else {
            return Ok(None);
        };
        let record = record(&row)?;
        Ok(Some(Claim {
            attempt: record.attempts,
            record,
        }))
    }

    /// Why a fenced write matched nothing: cancelled, or another attempt holds the job.
    async fn why_not(
        client: &impl tokio_postgres::GenericClient,
        id: &str,
    ) -> Result<(Option<String>, i64, Option<String>), StoreError> {
        let row = client
            .query_opt(
                "SELECT state, attempts, artifact_dir FROM uplift_jobs WHERE id = $1",
                &[&id],
            )
            .await?;
        Ok(match row {
            Some(r) => (Some(r.try_get(0)?), r.try_get(1)?, r.try_get(2)?),
            None => (None, 0, None),
        })
    }

    /// Renews the lease and stores where the attempt is.
    pub async fn heartbeat(
        &self,
        id: &str,
        attempt: i64,
        beat: &Beat,
        lease: Duration,
    ) -> Result<Hold, StoreError> {
        retry!("heartbeat", self.heartbeat_once(id, attempt, beat, lease))
    }

    async fn heartbeat_once(
        &self,
        id: &str,
        attempt: i64,
        beat: &Beat,
        lease: Duration,
    ) -> Result<Hold, StoreError> {
        let client = self.pool.get().await?;
        let st = client
            .prepare_cached(
                "UPDATE uplift_jobs SET progress = $3,
                    lease_expires_at = clock_timestamp() + $4::float8 * interval '1 millisecond',
                    stage = $5, stage_fraction = $6, eta_s = $7
                 WHERE id = $1 AND attempts = $2 AND state = 'running'",
            )
            .await?;
        let lease_ms = lease.as_millis().min(i64::MAX as u128) as f64;
        let n = client
            .execute(
                &st,
                &[
                    &id,
                    &attempt,
                    &beat.fraction,
                    &lease_ms,
                    &beat.stage,
                    &beat.stage_fraction,
                    &beat.eta_s,
                ],
            )
            .await?;
        if n == 1 {
            return Ok(Hold::Held);
        }
        let (state, _, _) = Self::why_not(&**client, id).await?;
        Ok(if state.as_deref() == Some("cancelled") {
            Hold::Cancelled
        } else {
            Hold::Lost
        })
    }

    /// running → done, with the claim log, in one transaction fenced by the attempt.
    pub async fn finish_done(
        &self,
        id: &str,
        attempt: i64,
        artifacts: &[Artifact],
        report: &str,
        dir: &str,
    ) -> Result<Commit, StoreError> {
        let a = serde_json::to_string(artifacts).unwrap_or_else(|_| "[]".into());
        retry!(
            "finish",
            self.finish_once(id, attempt, "done", Some((&a, report, dir)), None)
        )
    }

    /// running → failed, fenced by the attempt.
    pub async fn finish_failed(
        &self,
        id: &str,
        attempt: i64,
        error: &str,
    ) -> Result<Commit, StoreError> {
        retry!(
            "fail",
            self.finish_once(id, attempt, "failed", None, Some(error))
        )
    }

    async fn finish_once(
        &self,
        id: &str,
        attempt: i64,
        outcome: &str,
        done: Option<(&str, &str, &str)>,
        error: Option<&str>,
    ) -> Result<Commit, StoreError> {
        let mut client = self.pool.get().await?;
        let tx = client.transaction().await?;
        let now = now_ms();
        let n = match done {
            Some((artifacts, report, dir)) => {
                tx.execute(
                    &format!(
                        "UPDATE uplift_jobs SET state = 'done', progress = 1,
                    {CLEAR_STAGE}, finished_ms = $3,
                        artifacts = $4, report = $5, artifact_dir = $6, lease_expires_at = NULL
                     WHERE id = $1 AND attempts = $2 AND state = 'running'"
                    ),
                    &[&id, &attempt, &now, &artifacts, &report, &dir],
                )
                .await?
            }
            None => {
                tx.execute(
                    "UPDATE uplift_jobs SET state = 'failed', finished_ms = $3, error = $4,
                        lease_expires_at = NULL
                     WHERE id = $1 AND attempts = $2 AND state = 'running'",
                    &[&id, &attempt, &now, &error],
                )
                .await?
            }
        };
        if n == 1 {
            tx.execute(
                "UPDATE uplift_job_claims SET outcome = $3, ended_ms = $4
                 WHERE job_id = $1 AND attempt = $2",
                &[&id, &attempt, &outcome, &now],
            )
            .await?;
            tx.commit().await?;
            return Ok(Commit::Committed);
        }
        let (state, attempts, artifact_dir) = Self::why_not(&*tx, id).await?;
        tx.rollback().await?;
        // A retry after a commit whose acknowledgement was lost finds its own outcome.
        let mine = attempts == attempt
            && state.as_deref() == Some(outcome)
            && (done.is_none() || artifact_dir.as_deref() == done.map(|d| d.2));
        Ok(if mine {
            Commit::Committed
        } else if state.as_deref() == Some("cancelled") {
            Commit::Cancelled
        } else {
            Commit::Lost
        })
    }

    /// running → queued (shutdown), fenced by the attempt; notifies the replicas.
    pub async fn release(&self, id: &str, attempt: i64) -> Result<bool, StoreError> {
        retry!("release", self.release_once(id, attempt))
    }

    async fn release_once(&self, id: &str, attempt: i64) -> Result<bool, StoreError> {
        let mut client = self.pool.get().await?;
        let tx = client.transaction().await?;
        let n = tx
            .execute(
                &format!(
                    "UPDATE uplift_jobs SET state = 'queued', progress = 0,
                    {CLEAR_STAGE}, started_ms = NULL,
                    lease_expires_at = NULL
                 WHERE id = $1 AND attempts = $2 AND state = 'running'"
                ),
                &[&id, &attempt],
            )
            .await?;
        if n == 1 {
            tx.execute(
                "UPDATE uplift_job_claims SET outcome = 'released', ended_ms = $3
                 WHERE job_id = $1 AND attempt = $2",
                &[&id, &attempt, &now_ms()],
            )
            .await?;
            tx.execute("SELECT pg_notify($1, 'queued')", &[&CHANNEL])
                .await?;
        }
        tx.commit().await?;
        Ok(n == 1)
    }

    /// queued or running → cancelled (row-locked, so a concurrent claim either took the job
    /// first and sees the cancel, or skips it); notifies the replica that runs it.
    pub async fn cancel(&self, id: &str) -> Result<Option<JobState>, StoreError> {
        retry!("cancel", self.cancel_once(id))
    }

    async fn cancel_once(&self, id: &str) -> Result<Option<JobState>, StoreError> {
        let mut client = self.pool.get().await?;
        let tx = client.transaction().await?;
        let row = tx
            .query_opt(
                "SELECT state FROM uplift_jobs WHERE id = $1 FOR UPDATE",
                &[&id],
            )
            .await?;
        let Some(row) = row else {
            return Ok(None);
        };
        let state = JobState::from_name(&row.try_get::<_, String>(0)?);
        if !state.is_finished() {
            let now = now_ms();
            tx.execute(
                "UPDATE uplift_jobs SET state = 'cancelled', finished_ms = $2,
                    lease_expires_at = NULL WHERE id = $1",
                &[&id, &now],
            )
            .await?;
            tx.execute(
                "UPDATE uplift_job_claims SET outcome = 'cancelled', ended_ms = $2
                 WHERE job_id = $1 AND outcome IS NULL",
                &[&id, &now],
            )
            .await?;
            tx.execute("SELECT pg_notify($1, 'cancel ' || $2)", &[&CHANNEL, &id])
                .await?;
        }
        tx.commit().await?;
        Ok(Some(state))
    }

    /// Starts listening for other replicas' events on a connection of its own; reconnects
    /// with backoff (after each reconnection it reports [`Event::Queued`], since
    /// notifications sent meanwhile are lost). Stops when the receiver is dropped.
    pub fn listen(&self) -> mpsc::UnboundedReceiver<Event> {
        let (tx, rx) = mpsc::unbounded_channel();
        let config = self.config.clone();
        tokio::spawn(async move {
            let mut pause = Duration::from_millis(100);
            let mut first = true;
            while !tx.is_closed() {
                match listen::listen_once(&config, &tx, &mut first).await {
                    Ok(()) => {
                        tracing::warn!(
                            "job database: notification connection closed; reconnecting"
                        );
                        pause = Duration::from_millis(100);
                    }
                    Err(e) => {
                        tracing::warn!(error = %describe(&e), retry_in_ms = pause.as_millis() as u64,
                            "job database: cannot listen for notifications");
                        pause = (pause * 2).min(Duration::from_secs(5));
                    }
                }
                tokio::time::sleep(pause).await;
            }
        });
        rx
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn passwords_are_redacted() {
        assert_eq!(
            redact("postgres://uplift:s3cret@db:5432/jobs"),
            "postgres://uplift:***@db:5432/jobs"
        );
        assert_eq!(
            redact("postgres://postgres@127.0.0.1/test"),
            "postgres://postgres@127.0.0.1/test"
        );
        assert_eq!(redact("postgres:///test"), "postgres:///test");
    }
}
