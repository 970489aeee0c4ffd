//! [`SqliteStore`]: the SQLite engine behind [`JobStore`], each call on tokio's blocking pool.

use super::queries::Table;
use crate::error::StoreError;
use crate::record::{
    Artifact, Beat, Claim, Commit, Event, Finished, Hold, JobRecord, Removal, Usage,
};
use crate::store::{Engine, JobStore};
use std::path::Path;
use std::time::Duration;
use tokio::sync::mpsc::UnboundedReceiver;
use uplift_api::JobState;

/// The job table in one SQLite file (cheap to clone: one shared connection).
#[derive(Clone)]
pub struct SqliteStore {
    table: Table,
}

impl SqliteStore {
    /// Opens (creating, or adding the newer columns to) the database at `path`.
    pub fn open(path: &Path) -> rusqlite::Result<SqliteStore> {
        Ok(SqliteStore {
            table: Table::open(path)?,
        })
    }

    /// Number of queued jobs (synchronous: for start-up).
    pub fn queued_count(&self) -> rusqlite::Result<usize> {
        self.table.queued_count()
    }

    /// After a crash: running jobs go back to the queue; returns how many (synchronous: for
    /// start-up, before any worker runs).
    pub fn requeue_running(&self) -> rusqlite::Result<usize> {
        self.table.requeue_running()
    }

    /// Runs a call on tokio's blocking pool: its writes wait for an fsync, which must not
    /// hold an async worker thread.
    async fn blocking<T: Send + 'static>(
        &self,
        f: impl FnOnce(&Table) -> rusqlite::Result<T> + Send + 'static,
    ) -> Result<T, StoreError> {
        let table = self.table.clone();
        tokio::task::spawn_blocking(move || f(&table))
            .await
            .map_err(|e| StoreError::Other(format!("a job database call crashed: {e}")))?
            .map_err(StoreError::from)
    }
}

#[async_trait::async_trait]
impl JobStore for SqliteStore {
    fn engine(&self) -> Engine {
        Engine::Sqlite
    }

    async fn insert_estimated(
        &self,
        id: &str,
        model: &str,
        name: &str,
        params: &str,
        input_bytes: u64,
        estimate_bytes: u64,
    ) -> Result<i64, StoreError> {
        let (id, model, name, params) = (
            id.to_string(),
            model.to_string(),
            name.to_string(),
            params.to_string(),
        );
        self.blocking(move |t| t.insert(&id, &model, &name, &params, input_bytes, estimate_bytes))
            .await
    }

    async fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError> {
        let id = id.to_string();
        self.blocking(move |t| t.get(&id)).await
    }

    async fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError> {
        self.blocking(move |t| t.list(offset, limit)).await
    }

    async fn claim(&self, replica: &str, lease: Duration) -> Result<Option<Claim>, StoreError> {
        let replica = replica.to_string();
        self.blocking(move |t| t.claim(&replica, lease)).await
    }

    async fn heartbeat(
        &self,
        id: &str,
        attempt: i64,
        beat: &Beat,
        lease: Duration,
    ) -> Result<Hold, StoreError> {
        let (id, beat) = (id.to_string(), beat.clone());
        self.blocking(move |t| t.heartbeat(&id, attempt, &beat, lease))
            .await
    }

    async fn finish_done(
        &self,
        id: &str,
        attempt: i64,
        artifacts: &[Artifact],
        report: &str,
        dir: &str,
    ) -> Result<Commit, StoreError> {
        let (id, artifacts) = (id.to_string(), artifacts.to_vec());
        let (report, dir) = (report.to_string(), dir.to_string());
        self.blocking(move |t| t.finish_done(&id, attempt, &artifacts, &report, &dir))
            .await
    }

    async fn finish_failed(
        &self,
        id: &str,
        attempt: i64,
        error: &str,
    ) -> Result<Commit, StoreError> {
        let (id, error) = (id.to_string(), error.to_string());
        self.blocking(move |t| t.finish_failed(&id, attempt, &error))
            .await
    }

    async fn release(&self, id: &str, attempt: i64) -> Result<bool, StoreError> {
        let id = id.to_string();
        self.blocking(move |t| t.release(&id, attempt)).await
    }

    async fn cancel(&self, id: &str) -> Result<Option<JobState>, StoreError> {
        let id = id.to_string();
        self.blocking(move |t| t.cancel(&id)).await
    }

    async fn usage(&self) -> Result<Usage, StoreError> {
        self.blocking(|t| t.usage()).await
    }

    async fn finished_oldest(
        &self,
        before_ms: i64,
        with_bytes: bool,
        limit: u64,
    ) -> Result<Vec<Finished>, StoreError> {
        self.blocking(move |t| t.finished_oldest(before_ms, with_bytes, limit))
            .await
    }

    async fn remove(&self, id: &str) -> Result<Removal, StoreError> {
        let id = id.to_string();
        self.blocking(move |t| t.remove(&id)).await
    }

    /// SQLite has no other writers: no events.
    fn events(&self) -> Option<UnboundedReceiver<Event>> {
        None
    }
}
