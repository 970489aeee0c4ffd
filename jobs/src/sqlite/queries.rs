//! The SQL of the SQLite engine: each call one statement (or one transaction) on the
//! table's one connection, synchronous; `super::store` runs them off the async threads.

use crate::clock::now_ms;
use crate::record::{Artifact, Beat, Claim, Commit, Hold, JobRecord};
use crate::row::{record_from_row, CLEAR_STAGE, COLUMNS};
use rusqlite::{params, Connection, OptionalExtension, Row};
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use uplift_api::JobState;

/// The job table (cheap to clone: one shared connection), with synchronous calls.
#[derive(Clone)]
pub(super) struct Table {
    conn: Arc<Mutex<Connection>>,
}

/// Columns added since the first version of the table, with their types.
const ADDED: [(&str, &str); 8] = [
    ("replica", "TEXT"),
    ("artifact_dir", "TEXT"),
    ("lease_expires_ms", "INTEGER"),
    ("stage", "TEXT"),
    ("stage_fraction", "REAL"),
    ("eta_s", "REAL"),
    ("artifact_bytes", "INTEGER"),
    ("estimate_bytes", "INTEGER"),
];

pub(super) fn record(row: &Row<'_>) -> rusqlite::Result<JobRecord> {
    record_from_row!(row, get)
}

impl Table {
    /// Opens (creating, or adding the newer columns to) the database at `path`.
    pub(super) fn open(path: &Path) -> rusqlite::Result<Table> {
        let conn = Connection::open(path)?;
        conn.busy_timeout(Duration::from_secs(5))?;
        conn.pragma_update(None, "journal_mode", "WAL")?;
        conn.pragma_update(None, "synchronous", "FULL")?;
        conn.execute_batch(
            "CREATE TABLE IF NOT EXISTS jobs (
                id TEXT PRIMARY KEY,
                seq INTEGER NOT NULL UNIQUE,
                state TEXT NOT NULL,
                progress REAL NOT NULL DEFAULT 0,
                model TEXT NOT NULL,
                name TEXT NOT NULL,
                params TEXT NOT NULL,
                input_bytes INTEGER NOT NULL,
                created_ms INTEGER NOT NULL,
                started_ms INTEGER,
                finished_ms INTEGER,
                attempts INTEGER NOT NULL DEFAULT 0,
                error TEXT,
                artifacts TEXT,
                report TEXT
            );
            CREATE INDEX IF NOT EXISTS jobs_state ON jobs(state, seq);",
        )?;
        let have: Vec<String> = {
            let mut st = conn.prepare("SELECT name FROM pragma_table_info('jobs')")?;
            let names = st
                .query_map([], |r| r.get(0))?
                .collect::<rusqlite::Result<Vec<String>>>()?;
            names
        };
        for (name, ty) in ADDED {
            if !have.iter().any(|h| h == name) {
                conn.execute_batch(&format!("ALTER TABLE jobs ADD COLUMN {name} {ty}"))?;
            }
        }
        // Jobs finished before artifact_bytes existed: their bytes from the artifact list.
        conn.execute_batch(
            "UPDATE jobs SET artifact_bytes = (SELECT COALESCE(SUM(json_extract(value, '$.bytes')), 0)
                FROM json_each(jobs.artifacts))
             WHERE artifact_bytes IS NULL AND artifacts IS NOT NULL AND json_valid(artifacts);
             CREATE INDEX IF NOT EXISTS jobs_finished ON jobs(finished_ms);",
        )?;
        Ok(Table {
            conn: Arc::new(Mutex::new(conn)),
        })
    }

    pub(super) fn with<T>(
        &self,
        f: impl FnOnce(&Connection) -> rusqlite::Result<T>,
    ) -> rusqlite::Result<T> {
        let conn = self.conn.lock().unwrap_or_else(|p| p.into_inner());
        f(&conn)
    }

    /// Inserts a queued job with its estimated output bytes; returns its sequence number.
    pub(super) fn insert(
        &self,
        id: &str,
        model: &str,
        name: &str,
        params: &str,
        input_bytes: u64,
        estimate_bytes: u64,
    ) -> rusqlite::Result<i64> {
        self.with(|c| {
            let seq: i64 = c.query_row("SELECT COALESCE(MAX(seq), 0) + 1 FROM jobs", [], |r| {
                r.get(0)
            })?;
            c.execute(
                "INSERT INTO jobs (id, seq, state, model, name, params, input_bytes, created_ms,
                    estimate_bytes)
                 VALUES (?1, ?2, 'queued', ?3, ?4, ?5, ?6, ?7, ?8)",
                params![
                    id,
                    seq,
                    model,
                    name,
                    params,
                    input_bytes.min(i64::MAX as u64) as i64,
                    now_ms(),
                    estimate_bytes.min(i64::MAX as u64) as i64
                ],
            )?;
            Ok(seq)
        })
    }

    /// One job.
    pub(super) fn get(&self, id: &str) -> rusqlite::Result<Option<JobRecord>> {
        self.with(|c| {
            c.query_row(
                &format!("SELECT {COLUMNS} FROM jobs WHERE id = ?1"),
                [id],
                record,
            )
            .optional()
        })
    }

    /// A page of jobs, newest first, and the total count.
    pub(super) fn list(&self, offset: u64, limit: u64) -> rusqlite::Result<(Vec<JobRecord>, u64)> {
        self.with(|c| {
            let total: i64 = c.query_row("SELECT COUNT(*) FROM jobs", [], |r| r.get(0))?;
            let mut st = c.prepare(&format!(
                "SELECT {COLUMNS} FROM jobs ORDER BY seq DESC LIMIT ?1 OFFSET ?2"
            ))?;
            let rows = st
                .query_map(
                    params![
                        limit.min(i64::MAX as u64) as i64,
                        offset.min(i64::MAX as u64) as i64
                    ],
                    record,
                )?
                .collect::<rusqlite::Result<Vec<_>>>()?;
            Ok((rows, total.max(0) as u64))
        })
    }

    /// Number of queued jobs.
    pub(super) fn queued_count(&self) -> rusqlite::Result<usize> {
        self.with(|c| {
            c.query_row(
                "SELECT COUNT(*) FROM jobs WHERE state = 'queued'",
                [],
                |r| r.get::<_, i64>(0),
            )
            .map(|n| n.max(0) as usize)
        })
    }

    /// After a crash: running jobs go back to the queue; returns how many.
    pub(super) fn requeue_running(&self) -> rusqlite::Result<usize> {
        self.with(|c| {
            c.execute(
                &format!(
                    "UPDATE jobs SET state = 'queued', progress = 0,
                    {CLEAR_STAGE}, started_ms = NULL,
                 lease_expires_ms = NULL WHERE state = 'running'"
                ),
                [],
            )
        })
    }

    /// The oldest queued job → running, attempt + 1, for `replica`.
    pub(super) fn claim(&self, replica: &str, lease: Duration) -> rusqlite::Result<Option<Claim>> {
        let now = now_ms();
        self.with(|c| {
            c.query_row(
                &format!(
                    "UPDATE jobs SET state = 'running', progress = 0,
                    {CLEAR_STAGE}, started_ms = ?1,
                        attempts = attempts + 1, replica = ?2, lease_expires_ms = ?3
                     WHERE id = (SELECT id FROM jobs WHERE state = 'queued' ORDER BY seq LIMIT 1)
                     RETURNING {COLUMNS}"
                ),
                params![now, replica, now + lease.as_millis() as i64],
                record,
            )
            .optional()
        })
        .map(|r| {
            r.map(|record| Claim {
                attempt: record.attempts,
                record,
            })
        })
    }

    /// What became of attempt `attempt` on job `id` when a fenced write matched nothing.
    fn lost_or_cancelled(c: &Connection, id: &str) -> rusqlite::Result<Hold> {
        let state: Option<String> = c
            .query_row("SELECT state FROM jobs WHERE id = ?1", [id], |r| r.get(0))
            .optional()?;
        Ok(match state.as_deref() {
            Some("cancelled") => Hold::Cancelled,
            _ => Hold::Lost,
        })
    }

    /// Renews the lease and stores where the attempt is.
    pub(super) fn heartbeat(
        &self,
        id: &str,
        attempt: i64,
        beat: &Beat,
        lease: Duration,
    ) -> rusqlite::Result<Hold> {
        self.with(|c| {
            let n = c.execute(
                "UPDATE jobs SET progress = ?3, lease_expires_ms = ?4, stage = ?5,
                    stage_fraction = ?6, eta_s = ?7
                 WHERE id = ?1 AND attempts = ?2 AND state = 'running'",
                params![
                    id,
                    attempt,
                    beat.fraction,
                    now_ms() + lease.as_millis() as i64,
                    beat.stage,
                    beat.stage_fraction,
                    beat.eta_s
                ],
            )?;
            if n == 1 {
                Ok(Hold::Held)
            } else {
                Self::lost_or_cancelled(c, id)
            }
        })
    }

    /// running → done with its artifacts and report, fenced by the attempt.
    pub(super) fn finish_done(
        &self,
        id: &str,
        attempt: i64,
        artifacts: &[Artifact],
        report: &str,
        dir: &str,
    ) -> rusqlite::Result<Commit> {
        let a = serde_json::to_string(artifacts).unwrap_or_else(|_| "[]".into());
        let bytes = crate::record::total_bytes(artifacts);
        self.with(|c| {
            let n = c.execute(
                &format!(
                    "UPDATE jobs SET state = 'done', progress = 1,
                    {CLEAR_STAGE}, finished_ms = ?3, artifacts = ?4,
                    report = ?5, artifact_dir = ?6, lease_expires_ms = NULL, artifact_bytes = ?7
                 WHERE id = ?1 AND attempts = ?2 AND state = 'running'"
                ),
                params![id, attempt, now_ms(), a, report, dir, bytes],
            )?;
            if n == 1 {
                return Ok(Commit::Committed);
            }
            Ok(match Self::lost_or_cancelled(c, id)? {
                Hold::Cancelled => Commit::Cancelled,
                _ => Commit::Lost,
            })
        })
    }

    /// running → failed with an error, fenced by the attempt.
    pub(super) fn finish_failed(
        &self,
        id: &str,
        attempt: i64,
        error: &str,
    ) -> rusqlite::Result<Commit> {
        self.with(|c| {
            let n = c.execute(
                "UPDATE jobs SET state = 'failed', finished_ms = ?3, error = ?4,
                    lease_expires_ms = NULL
                 WHERE id = ?1 AND attempts = ?2 AND state = 'running'",
                params![id, attempt, now_ms(), error],
            )?;
            if n == 1 {
                return Ok(Commit::Committed);
            }
            Ok(match Self::lost_or_cancelled(c, id)? {
                Hold::Cancelled => Commit::Cancelled,
                _ => Commit::Lost,
            })
        })
    }

    /// running → queued (shutdown), fenced by the attempt.
    pub(super) fn release(&self, id: &str, attempt: i64) -> rusqlite::Result<bool> {
        self.with(|c| {
            c.execute(
                &format!(
                    "UPDATE jobs SET state = 'queued', progress = 0,
                    {CLEAR_STAGE}, started_ms = NULL,
                    lease_expires_ms = NULL
                 WHERE id = ?1 AND attempts = ?2 AND state = 'running'"
                ),
                params![id, attempt],
            )
            .map(|n| n == 1)
        })
    }

    /// queued or running → cancelled; returns the state before, or `None` for an unknown id.
    pub(super) fn cancel(&self, id: &str) -> rusqlite::Result<Option<JobState>> {
        self.with(|c| {
            let tx = c.unchecked_transaction()?;
            let state: Option<String> = tx
                .query_row("SELECT state FROM jobs WHERE id = ?1", [id], |r| r.get(0))
                .optional()?;
            let Some(state) = state.map(|s| JobState::from_name(&s)) else {
                return Ok(None);
            };
            if !state.is_finished() {
                tx.execute(
                    "UPDATE jobs SET state = 'cancelled', finished_ms = ?2,
                        lease_expires_ms = NULL WHERE id = ?1",
                    params![id, now_ms()],
                )?;
            }
            tx.commit()?;
            Ok(Some(state))
        })
    }
}
