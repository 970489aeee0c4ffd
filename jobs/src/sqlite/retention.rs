//! The SQL of retention in the SQLite engine: what the jobs hold, the oldest finished ones,
//! and the removal of one (a single `DELETE … RETURNING`, so it happens once).

use super::queries::{record, Table};
use crate::record::{Finished, Removal, Usage};
use crate::row::COLUMNS;
use rusqlite::{params, OptionalExtension};
use uplift_api::JobState;

/// The states a job can be removed in.
pub(crate) const FINISHED: &str = "('done', 'failed', 'cancelled')";

impl Table {
    /// Bytes held by done jobs and expected from queued and running ones.
    pub(super) fn usage(&self) -> rusqlite::Result<Usage> {
        self.with(|c| {
            c.query_row(
                &format!(
                    "SELECT
                    COALESCE(SUM(CASE WHEN state = 'done' THEN artifact_bytes END), 0),
                    COALESCE(SUM(CASE WHEN state IN ('queued', 'running')
                        THEN estimate_bytes END), 0),
                    COUNT(CASE WHEN state IN {FINISHED} THEN 1 END)
                 FROM jobs"
                ),
                [],
                |r| {
                    Ok(Usage {
                        held_bytes: r.get::<_, i64>(0)?.max(0) as u64,
                        pending_bytes: r.get::<_, i64>(1)?.max(0) as u64,
                        finished: r.get::<_, i64>(2)?.max(0) as u64,
                    })
                },
            )
        })
    }

    /// Finished jobs, oldest finished first: before `before_ms`, or (with `with_bytes`)
    /// holding artifacts.
    pub(super) fn finished_oldest(
        &self,
        before_ms: i64,
        with_bytes: bool,
        limit: u64,
    ) -> rusqlite::Result<Vec<Finished>> {
        self.with(|c| {
            let mut st = c.prepare(&format!(
                "SELECT id, COALESCE(finished_ms, created_ms), COALESCE(artifact_bytes, 0)
                 FROM jobs
                 WHERE state IN {FINISHED}
                   AND (COALESCE(finished_ms, created_ms) < ?1
                        OR (?2 AND COALESCE(artifact_bytes, 0) > 0))
                 ORDER BY COALESCE(finished_ms, created_ms), seq LIMIT ?3"
            ))?;
            let rows = st
                .query_map(
                    params![before_ms, with_bytes, limit.min(i64::MAX as u64) as i64],
                    |r| {
                        Ok(Finished {
                            id: r.get(0)?,
                            finished_ms: r.get(1)?,
                            bytes: r.get::<_, i64>(2)?.max(0) as u64,
                        })
                    },
                )?
                .collect::<rusqlite::Result<Vec<_>>>()?;
            Ok(rows)
        })
    }

    /// Removes job `id` if it is finished.
    pub(super) fn remove(&self, id: &str) -> rusqlite::Result<Removal> {
        self.with(|c| {
            let removed = c
                .query_row(
                    &format!(
                        "DELETE FROM jobs WHERE id = ?1 AND state IN {FINISHED}
                         RETURNING {COLUMNS}"
                    ),
                    [id],
                    record,
                )
                .optional()?;
            if let Some(rec) = removed {
                return Ok(Removal::Removed(Box::new(rec)));
            }
            let state: Option<String> = c
                .query_row("SELECT state FROM jobs WHERE id = ?1", [id], |r| r.get(0))
                .optional()?;
            Ok(match state {
                Some(s) => Removal::Unfinished(JobState::from_name(&s)),
                None => Removal::Unknown,
            })
        })
    }
}
