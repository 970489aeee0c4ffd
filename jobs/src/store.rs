//! The one interface to the job records, [`JobStore`], that every engine implements.

use crate::error::StoreError;
use crate::record::{
    Artifact, Beat, Claim, Commit, Event, Finished, Hold, JobRecord, Removal, Usage,
};
use std::time::Duration;
use tokio::sync::mpsc::UnboundedReceiver;
use uplift_api::JobState;

/// Which engine keeps the records.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Engine {
    /// An embedded SQLite file, for one process.
    Sqlite,
    /// A PostgreSQL database shared by many replicas.
    Postgres,
}

impl Engine {
    /// `sqlite` or `postgres`.
    pub fn name(self) -> &'static str {
        match self {
            Engine::Sqlite => "sqlite",
            Engine::Postgres => "postgres",
        }
    }

    /// True when many replicas share the records, so attempts of one job may overlap (each
    /// then needs directories of its own).
    pub fn is_shared(self) -> bool {
        self == Engine::Postgres
    }
}

/// The job records: insert, read, and the claim → heartbeat → commit cycle of an attempt,
/// every write after the claim fenced by the attempt number it returned.
///
/// Object-safe (through `async_trait`'s boxed futures), so the server holds one
/// `Box<dyn JobStore>` whichever engine the flags chose; a boxed future per call is nothing
/// next to a database round trip.
#[async_trait::async_trait]
pub trait JobStore: Send + Sync {
    /// Which engine this is.
    fn engine(&self) -> Engine;

    /// Inserts a queued job and tells idle replicas; returns its sequence number.
    async fn insert(
        &self,
        id: &str,
        model: &str,
        name: &str,
        params: &str,
        input_bytes: u64,
    ) -> Result<i64, StoreError> {
        self.insert_estimated(id, model, name, params, input_bytes, 0)
            .await
    }

    /// [`JobStore::insert`], with the job's estimated output bytes (counted in
    /// [`Usage::pending_bytes`] until it finishes).
    async fn insert_estimated(
        &self,
        id: &str,
        model: &str,
        name: &str,
        params: &str,
        input_bytes: u64,
        estimate_bytes: u64,
    ) -> Result<i64, StoreError>;

    /// One job.
    async fn get(&self, id: &str) -> Result<Option<JobRecord>, StoreError>;

    /// A page of jobs, newest first, and the total count.
    async fn list(&self, offset: u64, limit: u64) -> Result<(Vec<JobRecord>, u64), StoreError>;

    /// Claims the oldest claimable job (queued, or with a shared store running with an
    /// expired lease) for `replica`, holding it for `lease`.
    async fn claim(&self, replica: &str, lease: Duration) -> Result<Option<Claim>, StoreError>;

    /// Renews the lease of attempt `attempt` on job `id` and stores where it is.
    async fn heartbeat(
        &self,
        id: &str,
        attempt: i64,
        beat: &Beat,
        lease: Duration,
    ) -> Result<Hold, StoreError>;

    /// Marks job `id` done with its artifacts (in `artifacts/<dir>`) and report, in one
    /// transaction, if attempt `attempt` still holds it.
    async fn finish_done(
        &self,
        id: &str,
        attempt: i64,
        artifacts: &[Artifact],
        report: &str,
        dir: &str,
    ) -> Result<Commit, StoreError>;

    /// Marks job `id` failed with `error` if attempt `attempt` still holds it.
    async fn finish_failed(
        &self,
        id: &str,
        attempt: i64,
        error: &str,
    ) -> Result<Commit, StoreError>;

    /// Gives job `id` back to the queue (shutdown) if attempt `attempt` still holds it.
    async fn release(&self, id: &str, attempt: i64) -> Result<bool, StoreError>;

    /// queued or running → cancelled, telling the replica that runs it; returns the state
    /// before, or `None` for an unknown id.
    async fn cancel(&self, id: &str) -> Result<Option<JobState>, StoreError>;

    /// Bytes held by done jobs' artifacts and expected from the unfinished ones.
    async fn usage(&self) -> Result<Usage, StoreError>;

    /// Finished jobs, oldest finished first, at most `limit`: those that finished before
    /// `before_ms`, and with `with_bytes` also any whose artifacts hold bytes.
    async fn finished_oldest(
        &self,
        before_ms: i64,
        with_bytes: bool,
        limit: u64,
    ) -> Result<Vec<Finished>, StoreError>;

    /// Removes the record of job `id` if it is finished, as one atomic claim: of callers
    /// racing on one job (replicas sweeping at once), exactly one gets [`Removal::Removed`]
    /// and then removes its files.
    async fn remove(&self, id: &str) -> Result<Removal, StoreError>;

    /// The events of other replicas, for the runner; `None` for an engine with no other
    /// writers.
    fn events(&self) -> Option<UnboundedReceiver<Event>>;
}
