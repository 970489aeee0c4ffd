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
