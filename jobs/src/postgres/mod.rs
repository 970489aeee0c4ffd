//! Job records in PostgreSQL, shared by every replica (`--jobs-db postgres://…`).
//!
//! - **Schema** ([`schema`]): the embedded migrations ([`MIGRATIONS`]) run at start in one
//!   transaction under `pg_advisory_xact_lock`, so replicas starting together apply each exactly
//!   once; tables are prefixed `uplift_` so the database can be shared with other applications.
//! - **Claim:** one statement takes the oldest queued job, or a running one whose lease has
//!   expired, with `FOR UPDATE SKIP LOCKED` (replicas never wait on each other's rows), sets it
//!   running under a lease of `--job-lease-ms` by the database clock, bumps the attempt number
//!   and logs the claim in `uplift_job_claims`.
//! - **Fence:** heartbeats, the done/failed commit and the release all match on
//!   `attempts = <the claim's attempt>`; a re-claim bumps it, so a replica that lost its lease
//!   can change nothing. The done commit and its claim log are one transaction.
//! - **Wake-ups:** submissions, releases and cancellations `NOTIFY uplift_jobs`; each replica
//!   `LISTEN`s on a connection of its own (`listen`, behind [`crate::JobStore::events`]),
//!   reconnecting with backoff.
//! - **Retention:** a finished job is removed by one `DELETE … RETURNING` (`retention`), a
//!   claim: of replicas removing it at once exactly one gets the row and removes its files.
//! - **Connections:** a deadpool pool; connections found closed (a restarted or terminated
//!   server) are replaced, and operations that met a broken connection are retried.

mod listen;
mod retention;
mod retry;
pub mod schema;
mod store;
mod url;

pub use schema::{DATA_DIR_TOKEN, MIGRATIONS};
pub use store::PgStore;
pub use url::redact;
