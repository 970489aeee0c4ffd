//! The texture job records behind one interface, [`JobStore`], with two engines:
//!
//! - [`sqlite`]: an embedded SQLite file in the data directory, for one process (the default);
//! - [`postgres`]: a PostgreSQL database shared by many replicas (`--jobs-db postgres://…`).
//!
//! Both claim the oldest queued job atomically, hold it under a lease renewed by heartbeats,
//! and fence every outcome with the attempt number the claim returned: a job is marked done
//! only by the attempt that still holds it, so an attempt whose lease expired (and whose job
//! another replica took) can no longer finish it.
//!
//! The trait is written with `async_trait`, not native `async fn` in traits: those are not
//! dyn-compatible, and the server picks the engine at run time and holds a
//! `Box<dyn JobStore>` (a generic store would reach every handler's type).
//!
//! Modules: [`record`] (what is stored), [`store`] (the trait), [`error`], [`clock`], and the
//! engines. The contract both engines keep is tested once, against each, in `tests/`.

#![warn(missing_docs)]

pub mod clock;
pub mod error;
pub mod postgres;
pub mod record;
mod row;
pub mod sqlite;
pub mod store;

pub use clock::now_ms;
pub use error::StoreError;
pub use postgres::PgStore;
pub use record::{Artifact, Beat, Claim, Commit, Event, Finished, Hold, JobRecord, Removal, Usage};
pub use sqlite::SqliteStore;
pub use store::{Engine, JobStore};
