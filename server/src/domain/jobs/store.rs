//! Job records in SQLite (one table, WAL journal, synchronous writes).

use api::JobState;
use rusqlite::{params, Connection, OptionalExtension, Row};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::sync::Mutex;
use std::time::{SystemTime, UNIX_EPOCH};

/// One artifact of a finished job.
#[derive(Clone, Debug, Serialize, Deserialize)]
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
    /// Times the job was (re)started.
    pub attempts: i64,
    /// Why it failed.
    pub error: Option<String>,
    /// Artifacts (JSON list), once done.
    pub artifacts: Vec<Artifact>,
    /// The pipeline's report (JSON), once done.
    pub report: Option<String>,
}

/// Milliseconds since the Unix epoch.
pub fn now_ms() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// The job table.
pub struct Store {
    conn: Mutex<Connection>,
}

const COLUMNS: &str = "id, seq, state, progress, model, name, params, input_bytes, created_ms, \
                       started_ms, finished_ms, attempts, error, artifacts, report";

fn record(row: &Row<'_>) -> rusqlite::Result<JobRecord> {
    let state: String = row.get(2)?;
    let artifacts: Option<String> = row.get(13)?;
    Ok(JobRecord {
        id: row.get(0)?,
        seq: row.get(1)?,
        state: JobState::from_name(&state),
        progress: row.get(3)?,
        model: row.get(4)?,
        name: row.get(5)?,
        params: row.get(6)?,
        input_bytes: row.get::<_, i64>(7)?.max(0) as u64,
        created_ms: row.get(8)?,
        started_ms: row.get(9)?,
        finished_ms: row.get(10)?,
        attempts: row.get(11)?,
        error: row.get(12)?,
        artifacts: artifacts
            .and_then(|a| serde_json::from_str(&a).ok())
            .unwrap_or_default(),
        report: row.get(14)?,
    })
}

impl Store {
    /// Opens (creating) the database at `path`.
    pub fn open(path: &Path) -> rusqlite::Result<Store> {
        let conn = Connection::open(path)?;
        conn.busy_timeout(std::time::Duration::from_secs(5))?;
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
        Ok(Store {
            conn: Mutex::new(conn),
        })
    }

    fn with<T>(&self, f: impl FnOnce(&Connection) -> rusqlite::Result<T>) -> rusqlite::Result<T> {
        let conn = self.conn.lock().unwrap_or_else(|p| p.into_inner());
        f(&conn)
    }

    /// Inserts a queued job; returns its sequence number.
    pub fn insert(
        &self,
        id: &str,
        model: &str,
        name: &str,
        params: &str,
        input_bytes: u64,
    ) -> rusqlite::Result<i64> {
        self.with(|c| {
            let seq: i64 = c.query_row("SELECT COALESCE(MAX(seq), 0) + 1 FROM jobs", [], |r| {
                r.get(0)
            })?;
            c.execute(
                "INSERT INTO jobs (id, seq, state, model, name, params, input_bytes, created_ms)
                 VALUES (?1, ?2, 'queued', ?3, ?4, ?5, ?6, ?7)",
                params![id, seq, model, name, params, input_bytes as i64, now_ms()],
            )?;
            Ok(seq)
        })
    }

    /// One job.
    pub fn get(&self, id: &str) -> rusqlite::Result<Option<JobRecord>> {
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
    pub fn list(&self, offset: u64, limit: u64) -> rusqlite::Result<(Vec<JobRecord>, u64)> {
        self.with(|c| {
            let total: i64 = c.query_row("SELECT COUNT(*) FROM jobs", [], |r| r.get(0))?;
            let mut st = c.prepare(&format!(
                "SELECT {COLUMNS} FROM jobs ORDER BY seq DESC LIMIT ?1 OFFSET ?2"
            ))?;
            let rows = st
                .query_map(params![limit as i64, offset as i64], record)?
                .collect::<rusqlite::Result<Vec<_>>>()?;
            Ok((rows, total.max(0) as u64))
        })
    }

    /// Ids of queued jobs in submission order.
    pub fn queued(&self) -> rusqlite::Result<Vec<String>> {
        self.with(|c| {
            let mut st = c.prepare("SELECT id FROM jobs WHERE state = 'queued' ORDER BY seq")?;
            let rows = st
                .query_map([], |r| r.get(0))?
                .collect::<rusqlite::Result<Vec<String>>>()?;
            Ok(rows)
        })
    }

    /// After a crash: running jobs go back to the queue; returns how many.
    pub fn requeue_running(&self) -> rusqlite::Result<usize> {
        self.with(|c| {
            c.execute(
                "UPDATE jobs SET state = 'queued', progress = 0, started_ms = NULL WHERE state = 'running'",
                [],
            )
        })
    }

    /// queued → running; false if the job is no longer queued (cancelled meanwhile).
    pub fn start(&self, id: &str) -> rusqlite::Result<bool> {
        self.with(|c| {
            let n = c.execute(
                "UPDATE jobs SET state = 'running', progress = 0, started_ms = ?2, attempts = attempts + 1
                 WHERE id = ?1 AND state = 'queued'",
                params![id, now_ms()],
            )?;
            Ok(n == 1)
        })
    }

    /// running → done with its artifacts and report.
    pub fn finish_done(
        &self,
        id: &str,
        artifacts: &[Artifact],
        report: &str,
    ) -> rusqlite::Result<bool> {
        let a = serde_json::to_string(artifacts).unwrap_or_else(|_| "[]".into());
        self.with(|c| {
            let n = c.execute(
                "UPDATE jobs SET state = 'done', progress = 1, finished_ms = ?2, artifacts = ?3, report = ?4
                 WHERE id = ?1 AND state = 'running'",
                params![id, now_ms(), a, report],
            )?;
            Ok(n == 1)
        })
    }

    /// running (or queued) → failed with an error.
    pub fn finish_failed(&self, id: &str, error: &str) -> rusqlite::Result<bool> {
        self.with(|c| {
            let n = c.execute(
                "UPDATE jobs SET state = 'failed', finished_ms = ?2, error = ?3
                 WHERE id = ?1 AND state IN ('running', 'queued')",
                params![id, now_ms(), error],
            )?;
            Ok(n == 1)
        })
    }

    /// queued or running → cancelled; returns the state before, or `None` for an unknown id.
    pub fn cancel(&self, id: &str) -> rusqlite::Result<Option<JobState>> {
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
                    "UPDATE jobs SET state = 'cancelled', finished_ms = ?2 WHERE id = ?1",
                    params![id, now_ms()],
                )?;
            }
            tx.commit()?;
            Ok(Some(state))
        })
    }

    /// Stores progress of a running job.
    pub fn set_progress(&self, id: &str, progress: f64) -> rusqlite::Result<()> {
        self.with(|c| {
            c.execute(
                "UPDATE jobs SET progress = ?2 WHERE id = ?1 AND state = 'running'",
                params![id, progress],
            )
            .map(|_| ())
        })
    }
}
