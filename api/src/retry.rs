//! The retry policy of the service's clients, stated once: the Rust client (`uplift-client`)
//! follows [`RetryPolicy::DEFAULT`], and the Python client (`python/uplift/client.py`) states
//! the same numbers (a test in `uplift-tests` fails if the two disagree).
//!
//! Every call the clients make is safe to repeat (reads, and uplifts, which are pure). A call
//! that meets a busy service — `429 Too Many Requests` or `503 Service Unavailable`
//! ([`RETRY_STATUSES`]; the server sends 503 with `Retry-After: 1` when overloaded or timed out,
//! and while its models load) — or a refused or dropped connection is tried again, at most
//! [`RetryPolicy::retries`] more times. Before each new try it waits the answer's `Retry-After`
//! seconds when given (at most [`RetryPolicy::max_retry_after`]), else [`RetryPolicy::backoff`]
//! doubled for every try already made (at most [`RetryPolicy::max_backoff`]).

use std::time::Duration;

/// Statuses that mean "busy, ask again": too many requests, service unavailable.
pub const RETRY_STATUSES: [u16; 2] = [429, 503];

/// How often and how long a client tries a call again (see the [module](self)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RetryPolicy {
    /// Tries after the first.
    pub retries: u32,
    /// Wait before the second try when the service names none; doubled for every later one.
    pub backoff: Duration,
    /// Longest wait computed from `backoff`.
    pub max_backoff: Duration,
    /// Longest wait honoured from `Retry-After`.
    pub max_retry_after: Duration,
}

impl RetryPolicy {
    /// The clients' defaults: 4 retries, 200 ms doubled up to 10 s, `Retry-After` up to 30 s.
    pub const DEFAULT: RetryPolicy = RetryPolicy {
        retries: 4,
        backoff: Duration::from_millis(200),
        max_backoff: Duration::from_secs(10),
        max_retry_after: Duration::from_secs(30),
    };

    /// Whether an answer with `status` is tried again (while retries remain).
    pub fn retries_status(status: u16) -> bool {
        RETRY_STATUSES.contains(&status)
    }

    /// The wait before try `attempt + 2` (after `attempt + 1` tries), given the answer's
    /// `Retry-After` header (seconds; a date or anything unreadable counts as absent).
    pub fn delay(&self, attempt: u32, retry_after: Option<&str>) -> Duration {
        let named = retry_after
            .and_then(|v| v.trim().parse::<f64>().ok())
            .filter(|s| s.is_finite() && *s >= 0.0)
            .map(|s| Duration::from_secs_f64(s.min(self.max_retry_after.as_secs_f64())));
        named.unwrap_or_else(|| {
            self.backoff
                .saturating_mul(1u32 << attempt.min(16))
                .min(self.max_backoff)
        })
    }
}

impl Default for RetryPolicy {
    fn default() -> RetryPolicy {
        RetryPolicy::DEFAULT
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn retry_after_wins_within_its_cap_and_backoff_doubles_to_its_cap() {
        let p = RetryPolicy::DEFAULT;
        assert_eq!(p.delay(0, Some("1")), Duration::from_secs(1));
        assert_eq!(p.delay(3, Some(" 0 ")), Duration::ZERO);
        assert_eq!(p.delay(0, Some("3600")), Duration::from_secs(30));
        assert_eq!(p.delay(0, None), Duration::from_millis(200));
        assert_eq!(p.delay(2, Some("soon")), Duration::from_millis(800));
        assert_eq!(p.delay(2, Some("-1")), Duration::from_millis(800));
        assert_eq!(p.delay(40, None), Duration::from_secs(10));
        assert!(RetryPolicy::retries_status(429) && RetryPolicy::retries_status(503));
        assert!(!RetryPolicy::retries_status(500));
    }
}
