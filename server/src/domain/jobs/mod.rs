//! Batch texture jobs (the domain side; the routes are in `http::jobs`): uploads become durable
//! jobs that run the local texture pipeline ([`uplift_texture::process_file`], streaming a PNG upload
//! from disk) on blocking threads,
//! at most `--max-concurrent-jobs` at once per replica, and leave their artifacts in the data
//! directory.
//!
//! The job records are the `uplift-jobs` crate's (one [`uplift_jobs::JobStore`], in SQLite for
//! one process or PostgreSQL for many replicas). Here:
//!
//! - [`options`]: what the app gives the job system (limits, store, claiming);
//! - [`params`]: a job's stored options ([`JobParams`]) and the pipeline options they give;
//! - [`texture_jobs`]: [`TextureJobs`], the job system of this replica (store, data directory,
//!   running jobs);
//! - [`upload`]: streaming an upload to disk, its least pace; [`slots`]: upload slots per
//!   client; [`files`]: ids, media types, private directories;
//! - [`runner`]: the workers (claim, heartbeat, run, commit);
//! - [`retention`]: removing finished jobs (`DELETE`, age, bytes) and the storage check of a
//!   submission ([`estimate`]: its output, by the dry run's estimate); [`tally`]: its counts.
//!
//! Layout of `--data-dir` (with PostgreSQL, one shared volume every replica mounts), private to
//! the server's user from creation (the process's umask is 077 once jobs are on):
//! - `.uplift-data-dir`: marks the directory as the server's own; a directory holding anything
//!   else is refused, never chmodded ([`files::claim_data_dir`]);
//! - `jobs.sqlite`: the job records, with SQLite ([`uplift_jobs::sqlite`]);
//! - `store-id`: with PostgreSQL, the token the database also keeps, so a replica with some
//!   other directory refuses to start ([`uplift_jobs::postgres`]);
//! - `uploads/<id>`: the uploaded bytes (written to a hidden `.<id>.*.tmp`, synced, renamed);
//! - `work/<id>.<attempt>/`: outputs of a running attempt (each file written atomically);
//!   with SQLite, `work/<id>/`;
//! - `artifacts/<id>.<attempt>/`: outputs of the attempt that finished the job (the work
//!   directory, renamed when complete, then committed in the store); with SQLite, whose one
//!   process never runs two attempts at once, `artifacts/<id>/`;
//! - `lock`: with SQLite, held while a server uses the directory.
//!
//! A job is claimed by one worker at a time, under a lease renewed by heartbeats; if its
//! replica dies the lease expires and another claims it again as a new attempt. Only the
//! attempt that still holds the job can commit it, so each job is done exactly once, and an
//! abandoned attempt's directories are never served and are removed later. With SQLite (one
//! process) running jobs go back to the queue on startup instead; queued jobs run in
//! submission order; finished artifacts are left alone.

mod estimate;
mod files;
mod options;
mod params;
mod retention;
mod runner;
mod slots;
mod tally;
mod texture_jobs;
mod upload;

pub(crate) use estimate::estimate_output;
pub(crate) use files::{content_type, default_replica_id, new_id};
pub(crate) use options::{Backend, Claiming, JobLimits, Retention, UploadPace};
pub use params::JobParams;
pub(crate) use retention::{start_retention, Refusal};
pub(crate) use runner::start;
pub(crate) use texture_jobs::TextureJobs;
pub(crate) use upload::{Pace, TooSlow, UploadSink};
