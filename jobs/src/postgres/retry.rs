//! Retrying an operation that met a broken connection.

/// Retries after a broken connection, per operation.
pub(super) const RETRIES: u32 = 3;

/// Runs `$op` (an async expression) again after a broken connection, at most [`RETRIES`]
/// times with growing pauses.
macro_rules! retry {
    ($what:expr, $op:expr) => {{
        let mut tries = 0u32;
        loop {
            match $op.await {
                Err(e) if e.is_transient() && tries < $crate::postgres::retry::RETRIES => {
                    tries += 1;
                    tracing::warn!(operation = $what, error = %e, tries, "job database: retrying");
                    tokio::time::sleep(std::time::Duration::from_millis(100 << tries)).await;
                }
                r => break r,
            }
        }
    }};
}
pub(super) use retry;
