//! The SQL of retention in the PostgreSQL engine: what the jobs hold, the oldest finished
//! ones, and the removal of one as a claim (`DELETE … RETURNING`: of replicas sweeping at
//! once, only the one whose statement deleted the row removes its files).

use super::store::{record, PgStore};
use crate::error::StoreError;
use crate::record::{Finished, Removal, Usage};
use crate::row::COLUMNS;
use uplift_api::JobState;

/// The states a job can be removed in.
const FINISHED: &str = "('done', 'failed', 'cancelled')";

impl PgStore {
    pub(super) async fn usage_once(&self) -> Result<Usage, StoreError> {
        let client = self.pool.get().await?;
        let row = client
            .query_one(
                &format!(
                    "SELECT
                    COALESCE(SUM(artifact_bytes) FILTER (WHERE state = 'done'), 0)::bigint,
                    COALESCE(SUM(estimate_bytes)
                        FILTER (WHERE state IN ('queued', 'running')), 0)::bigint,
                    COUNT(*) FILTER (WHERE state IN {FINISHED})
                 FROM uplift_jobs"
                ),
                &[],
            )
            .await?;
        Ok(Usage {
            held_bytes: row.try_get::<_, i64>(0)?.max(0) as u64,
            pending_bytes: row.try_get::<_, i64>(1)?.max(0) as u64,
            finished: row.try_get::<_, i64>(2)?.max(0) as u64,
        })
    }

    pub(super) async fn finished_oldest_once(
        &self,
        before_ms: i64,
        with_bytes: bool,
        limit: u64,
    ) -> Result<Vec<Finished>, StoreError> {
        let client = self.pool.get().await?;
        let rows = client
            .query(
                &format!(
                    "SELECT id, COALESCE(finished_ms, created_ms), COALESCE(artifact_bytes, 0)
                 FROM uplift_jobs
                 WHERE state IN {FINISHED}
                   AND (COALESCE(finished_ms, created_ms) < $1
                        OR ($2 AND COALESCE(artifact_bytes, 0) > 0))
                 ORDER BY COALESCE(finished_ms, created_ms), seq LIMIT $3"
                ),
                &[
                    &before_ms,
                    &with_bytes,
                    &(limit.min(i64::MAX as u64) as i64),
                ],
            )
            .await?;
        rows.iter()
            .map(|r| {
                Ok(Finished {
                    id: r.try_get(0)?,
                    finished_ms: r.try_get(1)?,
                    bytes: r.try_get::<_, i64>(2)?.max(0) as u64,
                })
            })
            .collect()
    }

    pub(super) async fn remove_once(&self, id: &str) -> Result<Removal, StoreError> {
        let client = self.pool.get().await?;
        let removed = client
            .query_opt(
                &format!(
                    "DELETE FROM uplift_jobs WHERE id = $1 AND state IN {FINISHED}
                     RETURNING {COLUMNS}"
                ),
                &[&id],
            )
            .await?;
        if let Some(row) = removed {
            return Ok(Removal::Removed(Box::new(record(&row)?)));
        }
        let state = client
            .query_opt("SELECT state FROM uplift_jobs WHERE id = $1", &[&id])
            .await?;
        Ok(match state {
            Some(r) => Removal::Unfinished(JobState::from_name(&r.try_get::<_, String>(0)?)),
            None => Removal::Unknown,
        })
    }
}
