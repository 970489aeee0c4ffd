//! What the job system is given: its limits, where the records live, and how this replica
//! takes part in the queue (built from the flags by the app, not read from them here).

use std::time::Duration;

/// Job limits, from the configuration.
#[derive(Clone, Debug)]
pub struct JobLimits {
    /// Largest upload, bytes.
    pub max_upload_bytes: usize,
    /// Largest texture, pixels (checked on the header before decoding).
    pub max_job_pixels: u64,
    /// Jobs processed at once; the rest wait in the queue.
    pub max_concurrent_jobs: usize,
    /// Uploads received at once; more are refused (503, retry later).
    pub max_concurrent_uploads: usize,
    /// Of those, the most one client (IP address) holds at once.
    pub max_uploads_per_client: usize,
    /// Longest time an upload's body may take to arrive.
    pub upload_timeout: Duration,
    /// The least pace an upload keeps ([`super::upload::Pace`]).
    pub upload_pace: UploadPace,
    /// How long finished jobs are kept, and how many bytes they may hold.
    pub retention: Retention,
}

/// Retention and the storage check of submissions ([`super::retention`]).
#[derive(Clone, Copy, Debug, Default)]
pub struct Retention {
    /// Finished jobs older than this are removed.
    pub max_age: Option<Duration>,
    /// Most bytes finished jobs' artifacts hold; also the quota submissions are checked
    /// against.
    pub max_bytes: Option<u64>,
    /// Free space a submission must leave on the data directory's file system.
    pub min_free_bytes: Option<u64>,
    /// How often the sweep runs.
    pub sweep_every: Duration,
}

impl Retention {
    /// True when submissions are estimated and checked against the quota and free space.
    pub fn checks_submissions(&self) -> bool {
        self.max_bytes.is_some() || self.min_free_bytes.is_some()
    }

    /// True when a periodic sweep has something to remove.
    pub fn sweeps(&self) -> bool {
        self.max_age.is_some() || self.max_bytes.is_some()
    }
}

/// The least pace of an upload: `min_rate` bytes per second over each `window` after the first.
#[derive(Clone, Copy, Debug)]
pub struct UploadPace {
    /// Bytes per second; 0 turns the rule off.
    pub min_rate: u64,
    /// The window the rate is held over (the first is a grace period).
    pub window: Duration,
}

/// Where the job records live.
#[derive(Clone, Debug)]
pub enum Backend {
    /// `jobs.sqlite` in the data directory (one process).
    Sqlite,
    /// A PostgreSQL database shared by every replica (`postgres://…`).
    Postgres(String),
}

/// How this replica takes part in the queue.
#[derive(Clone, Debug)]
pub struct Claiming {
    /// This replica's name, recorded on its claims.
    pub replica: String,
    /// How long a claim holds without a heartbeat (heartbeats every third of it).
    pub lease: Duration,
    /// Longest wait between claim attempts of an idle worker (notifications wake it sooner).
    pub poll: Duration,
}
