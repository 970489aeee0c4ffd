//! Durable file writes, shared by the model files, the texture pipeline, the service's job store
//! and the client's downloads.
//!
//! - [`atomic`]: the one atomic (and durable) file write: temporary file, sync, rename, sync the
//!   directory.
//! - [`direct`]: a buffered writer and reader whose whole pieces go to and from the file with
//!   `O_DIRECT` (Linux), for files of gigabytes that should not pass through the page cache.

pub mod atomic;
pub mod direct;

pub use atomic::{sync_dir, write_atomic, write_atomic_with};
pub use direct::{DirectReader, DirectWriter};
