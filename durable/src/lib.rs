//! Durable file writes, shared by the model files, the texture pipeline, the service's job store
//! and the client's downloads, and the cache the CLI and the service keep fitted models in.
//!
//! - [`atomic`]: the one atomic (and durable) file write: temporary file, sync, rename, sync the
//!   directory.
//! - [`direct`]: a buffered writer and reader whose whole pieces go to and from the file with
//!   `O_DIRECT` (Linux), for files of gigabytes that should not pass through the page cache.
//! - [`cache`]: the cache directory (`UPLIFT_CACHE_DIR`, XDG) and "load, else make and store".
//! - [`private`]: files and directories private to the user from their creation (the umask).
//! - [`space`]: the free space of a file system.

pub mod atomic;
pub mod cache;
pub mod direct;
pub mod private;
pub mod space;

pub use atomic::{sync_dir, write_atomic, write_atomic_with};
pub use direct::{DirectReader, DirectWriter};
