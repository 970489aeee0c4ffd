//! What only the PostgreSQL store does (the contract both engines keep is in `contract.rs`),
//! on a fresh database of the server `DATABASE_URL` names (skipped, saying so, when it is
//! unset): the fencing of an attempt whose lease expired, `SKIP LOCKED` claims from many
//! workers at once, cancel racing claim across replicas, and two replicas removing the same
//! finished jobs at once, each checked deterministically
//! through the store's answers.

mod support;

use std::collections::BTreeSet;
use std::sync::Arc;
use std::time::Duration;
use support::{runtime, Scratch, TestDb};
use uplift_api::JobState;
use uplift_jobs::{Beat, Commit, Hold, JobStore, PgStore, Removal};

async fn open(db: &TestDb, dir: &Scratch, replica: &str) -> PgStore {
    PgStore::open(&db.url, replica, &dir.0)
        .await
        .expect("open store")
}

#[test]
fn a_stale_attempt_can_neither_renew_nor_commit() {
    let Some(db) = TestDb::create("a_stale_attempt_can_neither_renew_nor_commit") else {
        return;
    };
    let dir = Scratch::new("pg-store-fence");
    runtime().block_on(async {
        let (a, b) = (open(&db, &dir, "a").await, open(&db, &dir, "b").await);
        a.insert("j1", "m", "t.png", "{}", 1).await.expect("insert");
        let short = Duration::from_millis(300);
        let ca = a.claim("a", short).await.expect("claim").expect("a claims");
        assert_eq!(ca.attempt, 1);
        // Held: nobody else can claim it.
        assert!(b.claim("b", short).await.expect("claim").is_none());
        tokio::time::sleep(Duration::from_millis(400)).await;
        // Expired: b takes it as attempt 2.
        let cb = b
            .claim("b", Duration::from_secs(30))
            .await
            .expect("claim")
            .expect("b claims");
        assert_eq!((cb.record.id.as_str(), cb.attempt), ("j1", 2));
        assert_eq!(cb.record.replica.as_deref(), Some("b"));
        // a's attempt is fenced out, even while b still runs.
        assert_eq!(
            a.heartbeat("j1", 1, &Beat::default(), short)
                .await
                .expect("hb"),
            Hold::Lost
        );
        assert_eq!(
            a.finish_done("j1", 1, &[], "{}", "j1.1")
                .await
                .expect("finish"),
            Commit::Lost
        );
        assert!(!a.release("j1", 1).await.expect("release"));
        let beat = Beat {
            fraction: 0.6,
            stage: Some("encode".into()),
            stage_fraction: Some(0.2),
            eta_s: Some(4.5),
        };
        assert_eq!(
            b.heartbeat("j1", 2, &beat, short).await.expect("hb"),
            Hold::Held
        );
        // Every replica sees where the attempt is.
        let seen = a.get("j1").await.expect("get").expect("j1");
        assert_eq!(seen.beat, beat);
        assert_eq!(
            b.finish_done("j1", 2, &[], "{}", "j1.2")
                .await
                .expect("finish"),
            Commit::Committed
        );
        // A retried commit (its acknowledgement lost) is recognised as its own.
        assert_eq!(
            b.finish_done("j1", 2, &[], "{}", "j1.2")
                .await
                .expect("finish"),
            Commit::Committed
        );
        // The stale attempt, waking after b finished, fails (b removed the upload): fenced too.
        assert_eq!(
            a.finish_failed("j1", 1, "storage error: upload gone")
                .await
                .expect("fail"),
            Commit::Lost
        );
        let rec = a.get("j1").await.expect("get").expect("j1");
        assert_eq!(rec.state, JobState::Done);
        assert_eq!(rec.error, None);
        assert_eq!(rec.artifact_dir.as_deref(), Some("j1.2"));
        // Once done, nothing claims it again.
        tokio::time::sleep(Duration::from_millis(400)).await;
        assert!(a.claim("a", short).await.expect("claim").is_none());
    });
    let mut c = db.connect();
    let rows: Vec<(i64, String, Option<String>)> = c
        .query(
            "SELECT attempt, replica, outcome FROM uplift_job_claims WHERE job_id = 'j1' ORDER BY attempt",
            &[],
        )
        .expect("claims")
        .iter()
        .map(|r| (r.get(0), r.get(1), r.get(2)))
        .collect();
    assert_eq!(
        rows,
        vec![
            (1, "a".into(), Some("expired".into())),
            (2, "b".into(), Some("done".into()))
        ]
    );
}

#[test]
fn concurrent_claims_take_each_job_once() {
    let Some(db) = TestDb::create("concurrent_claims_take_each_job_once") else {
        return;
    };
    let dir = Scratch::new("pg-store-claims");
    runtime().block_on(async {
        let store = Arc::new(open(&db, &dir, "setup").await);
        for i in 0..200 {
            store
                .insert(&format!("j{i:03}"), "m", "t.png", "{}", 1)
                .await
                .expect("insert");
        }
        let mut tasks = Vec::new();
        for w in 0..8 {
            let s = store.clone();
            tasks.push(tokio::spawn(async move {
                let mut mine = Vec::new();
                while let Some(c) = s
                    .claim(&format!("w{w}"), Duration::from_secs(60))
                    .await
                    .expect("claim")
                {
                    assert_eq!(c.attempt, 1);
                    mine.push(c.record.id);
                }
                mine
            }));
        }
        let mut all = Vec::new();
        let mut busy = 0;
        for t in tasks {
            let mine = t.await.expect("task");
            busy += usize::from(!mine.is_empty());
            all.extend(mine);
        }
        let distinct: BTreeSet<_> = all.iter().cloned().collect();
        assert_eq!(all.len(), 200, "a job claimed twice or missed");
        assert_eq!(distinct.len(), 200);
        assert!(busy >= 2, "only {busy} workers claimed anything");
    });
}

#[test]
fn cancel_racing_claim_gives_one_outcome() {
    let Some(db) = TestDb::create("cancel_racing_claim_gives_one_outcome") else {
        return;
    };
    let dir = Scratch::new("pg-store-cancel");
    runtime().block_on(async {
        let a = Arc::new(open(&db, &dir, "a").await);
        let b = Arc::new(open(&db, &dir, "b").await);
        let (mut cancelled_queued, mut cancelled_running) = (0, 0);
        for i in 0..100 {
            let id = format!("c{i:03}");
            a.insert(&id, "m", "t.png", "{}", 1).await.expect("insert");
            let (ac, bc) = (a.clone(), b.clone());
            let claim = tokio::spawn(async move { ac.claim("a", Duration::from_secs(60)).await });
            let idc = id.clone();
            let cancel = tokio::spawn(async move { bc.cancel(&idc).await });
            let claimed = claim.await.expect("task").expect("claim");
            let was = cancel
                .await
                .expect("task")
                .expect("cancel")
                .expect("known job");
            let rec = a.get(&id).await.expect("get").expect("job");
            assert_eq!(rec.state, JobState::Cancelled, "{id}");
            match was {
                // Cancel first: the claim found nothing.
                JobState::Queued => {
                    assert!(claimed.is_none(), "{id}: claimed a cancelled job");
                    cancelled_queued += 1;
                }
                // Claim first: the runner learns on its next heartbeat and commits nothing.
                JobState::Running => {
                    let c = claimed.expect("the claim won");
                    assert_eq!(c.record.id, id);
                    assert_eq!(
                        a.heartbeat(&id, c.attempt, &Beat::default(), Duration::from_secs(60))
                            .await
                            .expect("hb"),
                        Hold::Cancelled
                    );
                    assert_eq!(
                        a.finish_done(&id, c.attempt, &[], "{}", "x")
                            .await
                            .expect("finish"),
                        Commit::Cancelled
                    );
                    cancelled_running += 1;
                }
                other => panic!("{id}: cancel saw {other:?}"),
            }
        }
        eprintln!("cancel first: {cancelled_queued}, claim first: {cancelled_running}");
        assert_eq!(cancelled_queued + cancelled_running, 100);
    });
}

#[test]
fn replicas_removing_at_once_remove_each_job_once() {
    let Some(db) = TestDb::create("replicas_removing_at_once_remove_each_job_once") else {
        return;
    };
    let dir = Scratch::new("pg-store-remove");
    runtime().block_on(async {
        let a = Arc::new(open(&db, &dir, "a").await);
        let b = Arc::new(open(&db, &dir, "b").await);
        for i in 0..100 {
            let id = format!("d{i:03}");
            a.insert(&id, "m", "t.png", "{}", 1).await.expect("insert");
            a.cancel(&id).await.expect("cancel");
        }
        // Both sweep the same oldest-first list at once, as two replicas' sweeps would.
        let sweep = |s: Arc<PgStore>| {
            tokio::spawn(async move {
                let list = s
                    .finished_oldest(i64::MAX, false, 1000)
                    .await
                    .expect("list");
                let mut mine = 0;
                for f in list {
                    match s.remove(&f.id).await.expect("remove never errors") {
                        Removal::Removed(_) => mine += 1,
                        Removal::Unknown => {}
                        Removal::Unfinished(st) => panic!("{}: {st:?}", f.id),
                    }
                }
                mine
            })
        };
        let (ta, tb) = (sweep(a.clone()), sweep(b.clone()));
        let (na, nb) = (ta.await.expect("task"), tb.await.expect("task"));
        eprintln!("replica a removed {na}, b removed {nb}");
        assert_eq!(na + nb, 100, "a job removed twice or missed");
        assert_eq!(a.list(0, 10).await.expect("list").1, 0);
    });
}
