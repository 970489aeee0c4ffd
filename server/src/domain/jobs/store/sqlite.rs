//! Job records in SQLite (one table, WAL journal, synchronous writes), for one process: the
//! data directory's lock keeps other servers out, so a lease here only renews, never expires
//! into another replica's hands; on startup running jobs go back to the queue.

use super::{
    now_ms, record_from_row, Artifact, Beat, Claim, Commit, Hold, JobRecord, CLEAR_STAGE, COLUMNS,
};
use rusqlite::{params, Connection, OptionalExtension, Row};
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;
use uplift_api::JobState;

/// The job table (cheap to clone: one shared connection).
#[derive(Clone)]
pub struct SqliteStore {
    conn: Arc<Mutex<Connection>>,
}

/// Columns added since the first version of the table, with their types.
const ADDED: [(&str, &str); 6] = [
    ("replica", "TEXT"),
    ("artifact_dir", "TEXT"),
    ("lease_expires_ms", "INTEGER"),
    ("stage", "TEXT"),
    ("stage_fraction", "REAL"),
    ("eta_s", "REAL"),
];

fn record(row: &Row<'_>) -> rusqlite::Result<JobRecord> {
    record_from_row!(row, get)
}

impl SqliteStore {
    /// Opens (creating, or adding the newer columns to) the database at `path`.
    pub fn open(path: &Path) -> rusqlite::Result<SqliteStore> {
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
        Ok(SqliteStore {
            conn: Arc::new(Mutex::new(conn)),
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
    pub fn queued_count(&self) -> rusqlite::Result<usize> {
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
    pub fn requeue_running(&self) -> rusqlite::Result<usize> {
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
    pub fn claim(&self, replica: &str, lease: Duration) -> rusqlite::Result<Option<Claim>> {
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
    pub fn heartbeat(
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
    pub fn finish_done(
        &self,
        id: &str,
        attempt: i64,
        artifacts: &[Artifact],
        report: &str,
        dir: &str,
    ) -> rusqlite::Result<Commit> {
        let a = serde_json::to_string(artifacts).unwrap_or_else(|_| "[]".into());
        self.with(|c| {
            let n = c.execute(
                &format!(
                    "UPDATE jobs SET state = 'done', progress = 1,
                    {CLEAR_STAGE}, finished_ms = ?3, artifacts = ?4,
                    report = ?5, artifact_dir = ?6, lease_expires_ms = NULL
                 WHERE id = ?1 AND attempts = ?2 AND state = 'running'"
                ),
                params![id, attempt, now_ms(), a, report, dir],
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
    pub fn finish_failed(&self, id: &str, attempt: i64, error: &str) -> rusqlite::Result<Commit> {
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
    pub fn release(&self, id: &str, attempt: i64) -> rusqlite::Result<bool> {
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

#[cfg(test)]
mod tests {
    use super::*;

    fn store() -> (std::path::PathBuf, SqliteStore) {
        let dir = std::env::temp_dir().join(format!(
            "uplift-sqlite-store-{}-{}",
            std::process::id(),
            crate::domain::jobs::new_id()
        ));
        std::fs::create_dir_all(&dir).expect("dir");
        let s = SqliteStore::open(&dir.join("jobs.sqlite")).expect("open");
        (dir, s)
    }

    #[test]
    fn claims_in_order_and_fences_by_attempt() {
        let (dir, s) = store();
        let lease = Duration::from_secs(30);
        s.insert("a", "m", "a.png", "{}", 1).expect("insert");
        s.insert("b", "m", "b.png", "{}", 1).expect("insert");
        let ca = s.claim("r1", lease).expect("claim").expect("a");
        assert_eq!((ca.record.id.as_str(), ca.attempt), ("a", 1));
        assert_eq!(ca.record.replica.as_deref(), Some("r1"));
        let cb = s.claim("r1", lease).expect("claim").expect("b");
        assert_eq!(cb.record.id, "b");
        assert!(s.claim("r1", lease).expect("claim").is_none());
        // A stale attempt can neither renew nor finish.
        let half = Beat {
            fraction: 0.5,
            stage: Some("encode".into()),
            stage_fraction: Some(0.25),
            eta_s: Some(12.0),
        };
        assert_eq!(s.heartbeat("a", 0, &half, lease).expect("hb"), Hold::Lost);
        assert_eq!(
            s.finish_done("a", 0, &[], "{}", "a.0").expect("done"),
            Commit::Lost
        );
        assert_eq!(s.heartbeat("a", 1, &half, lease).expect("hb"), Hold::Held);
        assert_eq!(s.get("a").expect("get").expect("a").beat, half);
        assert_eq!(
            s.finish_done("a", 1, &[], "{}", "a.1").expect("done"),
            Commit::Committed
        );
        let a = s.get("a").expect("get").expect("a");
        assert_eq!(a.state, JobState::Done);
        assert_eq!(a.artifact_dir_name(), "a.1");
        assert_eq!(a.beat.stage, None, "a finished job keeps no stage");
        // Cancel wins over a later finish.
        assert_eq!(s.cancel("b").expect("cancel"), Some(JobState::Running));
        assert_eq!(
            s.heartbeat("b", 1, &half, lease).expect("hb"),
            Hold::Cancelled
        );
        assert_eq!(
            s.finish_done("b", 1, &[], "{}", "b.1").expect("done"),
            Commit::Cancelled
        );
        let _ = std::fs::remove_dir_all(dir);
    }

    #[test]
    fn release_requeues_and_the_next_claim_is_a_new_attempt() {
        let (dir, s) = store();
        let lease = Duration::from_secs(30);
        s.insert("a", "m", "a.png", "{}", 1).expect("insert");
        let c = s.claim("r1", lease).expect("claim").expect("a");
        assert!(s.release("a", c.attempt).expect("release"));
        let c2 = s.claim("r2", lease).expect("claim").expect("a again");
        assert_eq!(c2.attempt, 2);
        assert_eq!(c2.record.replica.as_deref(), Some("r2"));
        let _ = std::fs::remove_dir_all(dir);
    }
}
