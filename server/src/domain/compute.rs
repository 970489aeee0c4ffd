//! The compute pool large batches run on: rayon threads apart from the async runtime's, at most
//! `threads` batches at once, each with a [`Cancel`] flag raised when its caller goes away.

use std::panic::AssertUnwindSafe;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use tokio::sync::{oneshot, Semaphore};

/// Why the pool gave no result.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ComputeError {
    /// The pool is closed (the server is stopping).
    #[error("the compute pool is closed")]
    Closed,
    /// The work panicked (a bug).
    #[error("the computation failed (a bug); see the server log")]
    Crashed,
}

/// A flag a running batch polls; set when its request is dropped (timeout, client gone).
#[derive(Clone, Default)]
pub struct Cancel(Arc<AtomicBool>);

impl Cancel {
    /// True once the request no longer wants the result.
    pub fn is_cancelled(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }

    /// Asks the batch to stop.
    pub fn cancel(&self) {
        self.0.store(true, Ordering::Relaxed);
    }
}

/// Raises the flag when the waiting future is dropped.
struct CancelOnDrop(Cancel);

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        self.0.cancel();
    }
}

/// The pool: `threads` rayon threads and as many permits (more batches wait for one).
pub struct Compute {
    pool: rayon::ThreadPool,
    permits: Semaphore,
    threads: usize,
}

impl Compute {
    /// A pool of `threads` threads.
    pub fn new(threads: usize) -> Result<Compute, rayon::ThreadPoolBuildError> {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .thread_name(|i| format!("uplift-compute-{i}"))
            .build()?;
        Ok(Compute {
            pool,
            permits: Semaphore::new(threads),
            threads,
        })
    }

    /// Threads in the pool.
    pub fn threads(&self) -> usize {
        self.threads
    }

    /// Runs `f` on the pool (waiting for a permit) and returns its result; a panic becomes
    /// [`ComputeError::Crashed`]. `f` may use rayon's parallel iterators: they run on this pool.
    pub async fn run<T, E, F>(&self, f: F) -> Result<T, E>
    where
        T: Send + 'static,
        E: From<ComputeError> + Send + 'static,
        F: FnOnce(&Cancel) -> Result<T, E> + Send + 'static,
    {
        let _permit = self
            .permits
            .acquire()
            .await
            .map_err(|_| E::from(ComputeError::Closed))?;
        let cancel = Cancel::default();
        let _guard = CancelOnDrop(cancel.clone());
        let (tx, rx) = oneshot::channel();
        self.pool.spawn(move || {
            let r = std::panic::catch_unwind(AssertUnwindSafe(|| f(&cancel)));
            let _ = tx.send(r);
        });
        match rx.await {
            Ok(Ok(r)) => r,
            Ok(Err(_)) | Err(_) => Err(E::from(ComputeError::Crashed)),
        }
    }
}
