//! What retention and the storage check of submissions have done on this replica (for
//! `/metrics`), and the lock that makes this replica's storage checks one at a time.

use std::sync::atomic::{AtomicU64, Ordering};

/// Counters since start, and the admission lock.
#[derive(Default)]
pub struct Tally {
    /// Finished jobs removed by retention (age or bytes).
    pub(crate) expired: AtomicU64,
    /// Finished jobs removed by `DELETE`.
    pub(crate) deleted: AtomicU64,
    /// Submissions refused for want of quota or free space.
    pub(crate) refused: AtomicU64,
    /// Held from a submission's storage check to its insert, so two submissions on this
    /// replica never both count the same room.
    pub(crate) admission: tokio::sync::Mutex<()>,
}

impl Tally {
    /// Jobs removed by retention.
    pub fn expired(&self) -> u64 {
        self.expired.load(Ordering::Relaxed)
    }

    /// Jobs removed by `DELETE`.
    pub fn deleted(&self) -> u64 {
        self.deleted.load(Ordering::Relaxed)
    }

    /// Submissions refused for storage.
    pub fn refused(&self) -> u64 {
        self.refused.load(Ordering::Relaxed)
    }
}
