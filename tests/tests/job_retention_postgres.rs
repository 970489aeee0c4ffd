//! Retention with PostgreSQL replicas sharing one database and data directory (each test on a
//! database of its own; skipped, saying so, without `DATABASE_URL`): a `DELETE` through any
//! replica removes a finished job's record, claims and files; replicas sweeping at once remove
//! each expired job exactly once, with no error.

use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};
use uplift_tests::http::request;
use uplift_tests::pg::TestDb;
use uplift_tests::server::Server;
use uplift_tests::test_png as png;
use uplift_tests::Scratch;

fn submit(s: &Server, name: &str) -> String {
    let r = request(
        s.addr,
        "POST",
        &format!("/v1/jobs?model=tiny&name={name}&outputs=exr"),
        &[("Content-Type", "application/octet-stream")],
        Some(&png(16, 16, 2)),
    );
    assert_eq!(r.status, 202, "{}", r.text());
    r.json()["id"].as_str().expect("id").to_string()
}

fn wait_done(s: &Server, id: &str) -> Value {
    let start = Instant::now();
    loop {
        let v = s.get(&format!("/v1/jobs/{id}")).json();
        if v["state"] == "done" {
            return v;
        }
        assert!(start.elapsed() < Duration::from_secs(60), "{v}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Entries of `data/<sub>`.
fn entries(data: &Path, sub: &str) -> Vec<String> {
    std::fs::read_dir(data.join(sub))
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn a_delete_through_any_replica_removes_a_finished_job() {
    let Some(db) = TestDb::create("a_delete_through_any_replica_removes_a_finished_job") else {
        return;
    };
    let dir = Scratch::new("pg-retention-delete");
    let data = dir.0.join("data");
    let rs = [
        db.replica(&data, &dir.0, "r0", &[]),
        db.replica(&data, &dir.0, "r1", &[]),
    ];
    let id = submit(&rs[0], "a.png");
    let v = wait_done(&rs[0], &id);
    assert!(!entries(&data, "artifacts").is_empty(), "{v}");
    let r = rs[1].delete(&format!("/v1/jobs/{id}"));
    assert_eq!(r.status, 204, "{}", r.text());
    rs[0]
        .get(&format!("/v1/jobs/{id}"))
        .problem(404, "unknown-job");
    rs[0]
        .delete(&format!("/v1/jobs/{id}"))
        .problem(404, "unknown-job");
    assert!(entries(&data, "artifacts").is_empty());
    let mut c = db.connect();
    let claims: i64 = c
        .query_one("SELECT COUNT(*) FROM uplift_job_claims", &[])
        .expect("claims")
        .get(0);
    assert_eq!(claims, 0, "the claim log goes with the job");
    assert_eq!(rs[0].metric("uplift_job_artifact_bytes"), 0);
}

#[test]
fn replicas_sweeping_at_once_expire_each_job_once() {
    let Some(db) = TestDb::create("replicas_sweeping_at_once_expire_each_job_once") else {
        return;
    };
    let dir = Scratch::new("pg-retention-sweep");
    let data = dir.0.join("data");
    let flags = ["--job-retention", "1s", "--retention-sweep-ms", "20"];
    let rs = [
        db.replica(&data, &dir.0, "r0", &flags),
        db.replica(&data, &dir.0, "r1", &flags),
    ];
    let ids: Vec<String> = (0..20)
        .map(|i| submit(&rs[i % 2], &format!("{i}.png")))
        .collect();
    let start = Instant::now();
    while ids
        .iter()
        .any(|id| rs[0].get(&format!("/v1/jobs/{id}")).status != 404)
    {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "not all expired"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let (a, b) = (
        rs[0].metric("uplift_jobs_expired_total"),
        rs[1].metric("uplift_jobs_expired_total"),
    );
    eprintln!("expired by r0: {a}, by r1: {b}");
    assert_eq!(a + b, 20, "a job expired twice or not at all");
    for s in &rs {
        assert!(!s.log().contains("retention sweep failed"), "{}", s.log());
    }
    assert!(entries(&data, "artifacts").is_empty());
    assert!(entries(&data, "work").is_empty());
}
