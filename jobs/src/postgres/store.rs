//! [`PgStore`]: the PostgreSQL engine behind [`JobStore`], on a deadpool connection pool.

use super::listen::{self, CHANNEL};
use super::retry::retry;
use super::schema;
use super::url::redact;
use crate::clock::now_ms;
use crate::error::StoreError;
use crate::record::{
    Artifact, Beat, Claim, Commit, Event, Finished, Hold, JobRecord, Removal, Usage,
};
use crate::row::{record_from_row, CLEAR_STAGE, COLUMNS};
use crate::store::{Engine, JobStore};
use deadpool_postgres::{Manager, ManagerConfig, Pool, RecyclingMethod, Runtime};
use std::path::Path;
use std::time::Duration;
use tokio::sync::mpsc::UnboundedReceiver;
use tokio_postgres::{NoTls, Row};
use uplift_api::JobState;

pub(super) fn record(row: &Row) -> Result<JobRecord, StoreError> {
    record_from_row!(row, try_get)
}

/// The shared job tables.
pub struct PgStore {
    pub(super) pool: Pool,
    config: tokio_postgres::Config,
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

    async fn insert_once(
        &self,
        id: &str,
        model: &str,
        name: &str,
        params: &str,
        bytes: (u64, u64),
    ) -> Result<i64, StoreError> {
        let (input_bytes, estimate_bytes) = bytes;
        let mut client = self.pool.get().await?;
        let tx = client.transaction().await?;
        let row = tx
            .query_one(
                "INSERT INTO uplift_jobs (id, state, model, name, params, input_bytes, created_ms,
                    estimate_bytes)
                 VALUES ($1, 'queued', $2, $3, $4, $5, $6, $7) RETURNING seq",
                &[
                    &id,
                    &model,
                    &name,
                    &params,
                    &(input_bytes.min(i64::MAX as u64) as i64),
                    &now_ms(),
                    &(estimate_bytes.min(i64::MAX as u64) as i64),
                ],
            )
            .await?;
        tx.execute("SELECT pg_notify($1, 'queued')", &[&CHANNEL])
            .await?;
        tx.commit().await?;
        Ok(row.try_get(0)?)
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

    async fn finish_once(
        &self,
        id: &str,
        attempt: i64,
        outcome: &str,
        done: Option<(&str, &str, &str, i64)>,
        error: Option<&str>,
    ) -> Result<Commit, StoreError> {
        let mut client = self.pool.get().await?;
        let tx = client.transaction().await?;
        let now = now_ms();
        let n = match done {
            Some((artifacts, report, dir, bytes)) => {
                tx.execute(
                    &format!(
                        "UPDATE uplift_jobs SET state = 'done', progress = 1,
                    {CLEAR_STAGE}, finished_ms = $3,
                        artifacts = $4, report = $5, artifact_dir = $6, lease_expires_at = NULL,
                        artifact_bytes = $7
                     WHERE id = $1 AND attempts = $2 AND state = 'running'"
                    ),
                    &[&id, &attempt, &now, &artifacts, &report, &dir, &bytes],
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
}

#[async_trait::async_trait]
impl JobStore for PgStore {
    fn engine(&self) -> Engine {
        Engine::Postgres
    }

    /// Inserts a queued job and notifies the replicas; returns its sequence number.
    async fn insert_estimated(
        &self,
        id: &str,
        model: &str,
        name: &str,
        params: &str,
        input_bytes: u64,
        estimate_bytes: u64,
    ) -> Result<i64, StoreError> {
        let bytes = (input_bytes, estimate_bytes);
        let r = retry!("insert", self.insert_once(id, model, name, params, bytes));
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

    /// One job.
    async fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        retry!("get", self.get_once(id))
    }

    /// A page of jobs, newest first, and the total count.
    async fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError> {
        retry!("list", self.list_once(offset, limit))
    }

    /// Claims the oldest queued job, or the oldest running one whose lease has expired.
    async fn claim(&self, replica: &str, lease: Duration) -> Result<Option<Claim>, StoreError> {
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

    /// Renews the lease and stores where the attempt is.
    async fn heartbeat(
        &self,
        id: &str,
        attempt: i64,
        beat: &Beat,
        lease: Duration,
    ) -> Result<Hold, StoreError> {
        retry!("heartbeat", self.heartbeat_once(id, attempt, beat, lease))
    }

    /// running → done, with the claim log, in one transaction fenced by the attempt.
    async fn finish_done(
        &self,
        id: &str,
        attempt: i64,
        artifacts: &[Artifact],
        report: &str,
        dir: &str,
    ) -> Result<Commit, StoreError> {
        let a = serde_json::to_string(artifacts).unwrap_or_else(|_| "[]".into());
        let bytes = crate::record::total_bytes(artifacts);
        retry!(
            "finish",
            self.finish_once(id, attempt, "done", Some((&a, report, dir, bytes)), None)
        )
    }

    /// running → failed, fenced by the attempt.
    async fn finish_failed(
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

    /// running → queued (shutdown), fenced by the attempt; notifies the replicas.
    async fn release(&self, id: &str, attempt: i64) -> Result<bool, StoreError> {
        retry!("release", self.release_once(id, attempt))
    }

    /// queued or running → cancelled (row-locked, so a concurrent claim either took the job
    /// first and sees the cancel, or skips it); notifies the replica that runs it.
    async fn cancel(&self, id: &str) -> Result<Option<JobState>, StoreError> {
        retry!("cancel", self.cancel_once(id))
    }

    /// Bytes held by done jobs and expected from queued and running ones.
    async fn usage(&self) -> Result<Usage, StoreError> {
        retry!("usage", self.usage_once())
    }

    /// Finished jobs, oldest finished first.
    async fn finished_oldest(
        &self,
        before_ms: i64,
        with_bytes: bool,
        limit: u64,
    ) -> Result<Vec<Finished>, StoreError> {
        retry!(
            "finished",
            self.finished_oldest_once(before_ms, with_bytes, limit)
        )
    }

    /// Removes a finished job: one `DELETE … RETURNING`, which of replicas racing on the
    /// row only one sees return it (the other waits on its lock, then finds it gone).
    async fn remove(&self, id: &str) -> Result<Removal, StoreError> {
        retry!("remove", self.remove_once(id))
    }

    /// Listens for other replicas' events on a connection of its own, reconnecting with
    /// backoff (after each reconnection it reports [`Event::Queued`], since notifications
    /// sent meanwhile are lost). Stops when the receiver is dropped.
    fn events(&self) -> Option<UnboundedReceiver<Event>> {
        Some(listen::spawn(self.config.clone()))
    }
}
