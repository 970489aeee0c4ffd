//! Job records in SQLite (one table, WAL journal, synchronous writes), for one process: the
//! data directory's lock keeps other servers out, so a lease here only renews, never expires
//! into another replica's hands; on startup running jobs go back to the queue.
//!
//! - `queries`: the SQL, synchronous, on one shared connection;
//! - `store`: [`SqliteStore`], the [`crate::JobStore`] that runs them on tokio's blocking pool.

mod queries;
mod store;

pub use store::SqliteStore;
