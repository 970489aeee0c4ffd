//! The contract every engine keeps, written once and run against each: SQLite in a scratch
//! directory, and PostgreSQL on a fresh database of the server `DATABASE_URL` names (skipped,
//! saying so, when it is unset).

mod support;

use std::time::Duration;
use support::{runtime, Scratch, TestDb};
use uplift_api::JobState;
use uplift_jobs::{Beat, Commit, Hold, JobStore, PgStore, SqliteStore};

/// Runs each named contract test (an `async fn(&dyn JobStore)`) as one test per engine.
macro_rules! contract {
    ($($name:ident),* $(,)?) => {
        mod sqlite {
            $(
                #[test]
                fn $name() {
                    let dir = super::Scratch::new("sqlite");
                    let store = super::SqliteStore::open(&dir.0.join("jobs.sqlite"))
                        .expect("open store");
                    super::runtime().block_on(super::$name(&store));
                }
            )*
        }

        mod postgres {
            $(
                #[test]
                fn $name() {
                    let Some(db) = super::TestDb::create(concat!("postgres::", stringify!($name)))
                    else {
                        return;
                    };
                    let dir = super::Scratch::new("postgres");
                    super::runtime().block_on(async {
                        let store = super::PgStore::open(&db.url, "r1", &dir.0)
                            .await
                            .expect("open store");
                        super::$name(&store).await
                    });
                }
            )*
        }
    };
}

contract!(
    claims_in_order_and_fences_by_attempt,
    release_requeues_and_the_next_claim_is_a_new_attempt,
    lists_newest_first_with_the_total,
    a_failure_is_recorded_once,
    cancel_reports_the_state_before,
);

const LEASE: Duration = Duration::from_secs(30);

async fn claims_in_order_and_fences_by_attempt(s: &dyn JobStore) {
    s.insert("a", "m", "a.png", "{}", 1).await.expect("insert");
    s.insert("b", "m", "b.png", "{}", 1).await.expect("insert");
    let ca = s.claim("r1", LEASE).await.expect("claim").expect("a");
    assert_eq!((ca.record.id.as_str(), ca.attempt), ("a", 1));
    assert_eq!(ca.record.replica.as_deref(), Some("r1"));
    let cb = s.claim("r1", LEASE).await.expect("claim").expect("b");
    assert_eq!(cb.record.id, "b");
    assert!(s.claim("r1", LEASE).await.expect("claim").is_none());
    // A stale attempt can neither renew nor finish.
    let half = Beat {
        fraction: 0.5,
        stage: Some("encode".into()),
        stage_fraction: Some(0.25),
        eta_s: Some(12.0),
    };
    let hb = s.heartbeat("a", 0, &half, LEASE).await.expect("hb");
    assert_eq!(hb, Hold::Lost);
    let done = s.finish_done("a", 0, &[], "{}", "a.0").await.expect("done");
    assert_eq!(done, Commit::Lost);
    let hb = s.heartbeat("a", 1, &half, LEASE).await.expect("hb");
    assert_eq!(hb, Hold::Held);
    assert_eq!(s.get("a").await.expect("get").expect("a").beat, half);
    let done = s.finish_done("a", 1, &[], "{}", "a.1").await.expect("done");
    assert_eq!(done, Commit::Committed);
    let a = s.get("a").await.expect("get").expect("a");
    assert_eq!(a.state, JobState::Done);
    assert_eq!(a.artifact_dir_name(), "a.1");
    assert_eq!(a.beat.stage, None, "a finished job keeps no stage");
    // Cancel wins over a later finish.
    assert_eq!(
        s.cancel("b").await.expect("cancel"),
        Some(JobState::Running)
    );
    let hb = s.heartbeat("b", 1, &half, LEASE).await.expect("hb");
    assert_eq!(hb, Hold::Cancelled);
    let done = s.finish_done("b", 1, &[], "{}", "b.1").await.expect("done");
    assert_eq!(done, Commit::Cancelled);
}

async fn release_requeues_and_the_next_claim_is_a_new_attempt(s: &dyn JobStore) {
    s.insert("a", "m", "a.png", "{}", 1).await.expect("insert");
    let c = s.claim("r1", LEASE).await.expect("claim").expect("a");
    assert!(s.release("a", c.attempt).await.expect("release"));
    assert!(
        !s.release("a", c.attempt).await.expect("release"),
        "released twice"
    );
    let c2 = s.claim("r2", LEASE).await.expect("claim").expect("a again");
    assert_eq!(c2.attempt, 2);
    assert_eq!(c2.record.replica.as_deref(), Some("r2"));
    assert_eq!(
        c2.record.beat,
        Beat::default(),
        "a new attempt starts afresh"
    );
}

async fn lists_newest_first_with_the_total(s: &dyn JobStore) {
    for (i, id) in ["a", "b", "c"].into_iter().enumerate() {
        let seq = s
            .insert(id, "m", "t.png", "{\"k\":1}", 7)
            .await
            .expect("insert");
        assert_eq!(seq, i as i64 + 1);
    }
    let (page, total) = s.list(1, 5).await.expect("list");
    let ids: Vec<&str> = page.iter().map(|r| r.id.as_str()).collect();
    assert_eq!((ids, total), (vec!["b", "a"], 3));
    let b = &page[0];
    assert_eq!(b.state, JobState::Queued);
    assert_eq!((b.model.as_str(), b.name.as_str()), ("m", "t.png"));
    assert_eq!((b.params.as_str(), b.input_bytes), ("{\"k\":1}", 7));
    assert_eq!((b.attempts, b.started_ms, b.finished_ms), (0, None, None));
    assert!(s.get("nope").await.expect("get").is_none());
}

async fn a_failure_is_recorded_once(s: &dyn JobStore) {
    s.insert("a", "m", "a.png", "{}", 1).await.expect("insert");
    let c = s.claim("r1", LEASE).await.expect("claim").expect("a");
    let failed = s.finish_failed("a", c.attempt, "bad").await.expect("fail");
    assert_eq!(failed, Commit::Committed);
    let a = s.get("a").await.expect("get").expect("a");
    assert_eq!(
        (a.state, a.error.as_deref()),
        (JobState::Failed, Some("bad"))
    );
    assert!(a.finished_ms.is_some());
    let hb = s.heartbeat("a", c.attempt, &Beat::default(), LEASE).await;
    assert_eq!(
        hb.expect("hb"),
        Hold::Lost,
        "a finished job is held by no one"
    );
}

async fn cancel_reports_the_state_before(s: &dyn JobStore) {
    assert_eq!(s.cancel("nope").await.expect("cancel"), None);
    s.insert("q", "m", "q.png", "{}", 1).await.expect("insert");
    assert_eq!(s.cancel("q").await.expect("cancel"), Some(JobState::Queued));
    assert!(s.claim("r1", LEASE).await.expect("claim").is_none());
    // Cancelling a finished job changes nothing.
    assert_eq!(
        s.cancel("q").await.expect("cancel"),
        Some(JobState::Cancelled)
    );
    let q = s.get("q").await.expect("get").expect("q");
    assert_eq!(q.state, JobState::Cancelled);
}
