//! The contract every engine keeps, written once and run against each: SQLite in a scratch
//! directory, and PostgreSQL on a fresh database of the server `DATABASE_URL` names (skipped,
//! saying so, when it is unset).

mod support;

use std::time::Duration;
use support::{runtime, Scratch, TestDb};
use uplift_api::JobState;
use uplift_jobs::{Artifact, Beat, Commit, Hold, JobStore, PgStore, Removal, SqliteStore, Usage};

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
    only_finished_jobs_are_removed_and_once,
    usage_counts_held_and_pending_bytes,
    finished_jobs_come_oldest_first,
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

fn exr(bytes: u64) -> Vec<Artifact> {
    vec![Artifact {
        name: "t.exr".into(),
        bytes,
        content_type: "image/x-exr".into(),
    }]
}

/// Inserts job `id` (estimated at `estimate` bytes), claims it and finishes it done with
/// `bytes` of artifacts.
async fn done(s: &dyn JobStore, id: &str, estimate: u64, bytes: u64) {
    s.insert_estimated(id, "m", "t.png", "{}", 1, estimate)
        .await
        .expect("insert");
    let c = s.claim("r1", LEASE).await.expect("claim").expect("claimed");
    assert_eq!(c.record.id, id);
    let r = s.finish_done(id, c.attempt, &exr(bytes), "{}", id).await;
    assert_eq!(r.expect("finish"), Commit::Committed);
}

async fn only_finished_jobs_are_removed_and_once(s: &dyn JobStore) {
    assert!(matches!(
        s.remove("nope").await.expect("remove"),
        Removal::Unknown
    ));
    done(s, "d", 0, 10).await;
    s.insert("q", "m", "q.png", "{}", 1).await.expect("insert");
    s.insert("r", "m", "r.png", "{}", 1).await.expect("insert");
    let running = s.claim("r1", LEASE).await.expect("claim").expect("q");
    assert!(matches!(
        s.remove("q").await.expect("remove"),
        Removal::Unfinished(JobState::Running)
    ));
    assert!(matches!(
        s.remove("r").await.expect("remove"),
        Removal::Unfinished(JobState::Queued)
    ));
    match s.remove("d").await.expect("remove") {
        Removal::Removed(rec) => {
            assert_eq!((rec.id.as_str(), rec.state), ("d", JobState::Done));
            assert_eq!(rec.artifacts, exr(10));
            assert_eq!(rec.artifact_dir_name(), "d");
        }
        other => panic!("{other:?}"),
    }
    assert!(s.get("d").await.expect("get").is_none());
    assert!(
        matches!(s.remove("d").await.expect("remove"), Removal::Unknown),
        "removed twice"
    );
    // Failed and cancelled jobs are finished too; the running one stays until it ends.
    let f = s.finish_failed("q", running.attempt, "bad").await;
    assert_eq!(f.expect("fail"), Commit::Committed);
    assert!(matches!(
        s.remove("q").await.expect("remove"),
        Removal::Removed(_)
    ));
    s.cancel("r").await.expect("cancel");
    assert!(matches!(
        s.remove("r").await.expect("remove"),
        Removal::Removed(_)
    ));
    assert_eq!(s.list(0, 10).await.expect("list").1, 0);
}

async fn usage_counts_held_and_pending_bytes(s: &dyn JobStore) {
    assert_eq!(s.usage().await.expect("usage"), Usage::default());
    done(s, "a", 500, 300).await;
    done(s, "b", 500, 200).await;
    s.insert_estimated("q", "m", "q.png", "{}", 1, 70)
        .await
        .expect("insert");
    s.insert("p", "m", "p.png", "{}", 1).await.expect("insert");
    let u = s.usage().await.expect("usage");
    assert_eq!((u.held_bytes, u.pending_bytes, u.finished), (500, 70, 2));
    s.remove("a").await.expect("remove");
    s.cancel("q").await.expect("cancel");
    let u = s.usage().await.expect("usage");
    assert_eq!((u.held_bytes, u.pending_bytes, u.finished), (200, 0, 2));
}

async fn finished_jobs_come_oldest_first(s: &dyn JobStore) {
    done(s, "a", 0, 5).await;
    tokio::time::sleep(Duration::from_millis(5)).await;
    s.insert("f", "m", "f.png", "{}", 1).await.expect("insert");
    s.cancel("f").await.expect("cancel");
    tokio::time::sleep(Duration::from_millis(5)).await;
    done(s, "b", 0, 7).await;
    s.insert("q", "m", "q.png", "{}", 1).await.expect("insert");
    let ids = |v: Vec<uplift_jobs::Finished>| v.into_iter().map(|f| f.id).collect::<Vec<_>>();
    let far = i64::MAX;
    let all = s.finished_oldest(far, false, 10).await.expect("finished");
    assert_eq!(
        ids(all),
        ["a", "f", "b"],
        "every finished job, never the queued one"
    );
    let some = s.finished_oldest(far, false, 2).await.expect("finished");
    assert_eq!(ids(some), ["a", "f"]);
    // Nothing finished before the epoch; with bytes, those holding artifacts.
    let held = s.finished_oldest(0, true, 10).await.expect("finished");
    assert_eq!(held[1].bytes, 7);
    assert_eq!(ids(held), ["a", "b"]);
    assert!(s.finished_oldest(0, false, 10).await.expect("f").is_empty());
}
