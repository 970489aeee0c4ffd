//! Job records in SQLite (one table, WAL journal, synchronous writes), for one process: the
//! data directory's lock keeps other servers out, so a lease here only renews, never expires
//! into another replica's hands; on startup running jobs go back to the queue.
//!
//! - `queries`: the SQL, synchronous, on one shared connection;
//! - `retention`: what the jobs hold, the oldest finished, removing one;
//! - `store`: [`SqliteStore`], the [`crate::JobStore`] that runs them on tokio's blocking pool.

mod queries;
mod retention;
mod store;

pub use store::SqliteStore;
