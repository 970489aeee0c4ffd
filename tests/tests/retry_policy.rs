//! The Python client states the retry policy of `uplift_api::retry` (the one statement of it):
//! its constants in `python/uplift/client.py` must carry the same numbers.

use uplift_api::{RetryPolicy, RETRY_STATUSES};

const CLIENT_PY: &str = include_str!("../../python/uplift/client.py");

/// The right-hand side of the module-level assignment `NAME = value`.
fn constant(name: &str) -> &'static str {
    let prefix = format!("{name} = ");
    CLIENT_PY
        .lines()
        .find_map(|l| l.strip_prefix(prefix.as_str()))
        .unwrap_or_else(|| panic!("python/uplift/client.py has no {name}"))
        .trim()
}

fn seconds(name: &str) -> f64 {
    let v = constant(name);
    v.parse()
        .unwrap_or_else(|e| panic!("{name} = {v} is not a number: {e}"))
}

#[test]
fn the_python_client_states_the_one_retry_policy() {
    let p = RetryPolicy::DEFAULT;
    let statuses: Vec<String> = RETRY_STATUSES.iter().map(u16::to_string).collect();
    assert_eq!(
        constant("RETRY_STATUSES"),
        format!("({})", statuses.join(", "))
    );
    assert_eq!(constant("RETRIES"), p.retries.to_string());
    assert_eq!(seconds("BACKOFF"), p.backoff.as_secs_f64());
    assert_eq!(seconds("MAX_BACKOFF"), p.max_backoff.as_secs_f64());
    assert_eq!(seconds("MAX_RETRY_AFTER"), p.max_retry_after.as_secs_f64());
    // The defaults of `Client(...)` are those constants.
    assert!(CLIENT_PY.contains("retries: int = RETRIES,"));
    assert!(CLIENT_PY.contains("backoff: float = BACKOFF,"));
}
