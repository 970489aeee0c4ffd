//! Retention through the real `uplift-server` (SQLite): `DELETE` of a finished job removes it
//! and its artifacts (204); `--job-retention` expires finished jobs; `--max-artifact-bytes`
//! removes the oldest finished first to make room, and refuses (507) a job whose estimated
//! output cannot fit; `--min-free-bytes` refuses one the disk cannot hold; `/metrics` counts
//! it all. The PostgreSQL replicas' side is in `job_retention_postgres.rs`.

use serde_json::Value;
use std::time::{Duration, Instant};
use uplift_tests::http::{request, Resp};
use uplift_tests::server::Server;
use uplift_tests::test_png as png;
use uplift_tests::{binary, Scratch};

fn upload(s: &Server, name: &str, body: &[u8]) -> Resp {
    request(
        s.addr,
        "POST",
        &format!("/v1/jobs?model=tiny&name={name}&outputs=exr,previews"),
        &[("Content-Type", "application/octet-stream")],
        Some(body),
    )
}

/// Submits `body`, waits until the job is done; returns its status.
fn run(s: &Server, name: &str, body: &[u8]) -> Value {
    let r = upload(s, name, body);
    assert_eq!(r.status, 202, "{}", r.text());
    let id = r.json()["id"].as_str().expect("id").to_string();
    let start = Instant::now();
    loop {
        let v = s.get(&format!("/v1/jobs/{id}")).json();
        match v["state"].as_str() {
            Some("done") => return v,
            Some("queued" | "running") => {}
            _ => panic!("{v}"),
        }
        assert!(start.elapsed() < Duration::from_secs(60), "{v}");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn id_of(v: &Value) -> &str {
    v["id"].as_str().expect("id")
}

fn bytes_of(v: &Value) -> u64 {
    v["artifacts"]
        .as_array()
        .expect("artifacts")
        .iter()
        .map(|a| a["bytes"].as_u64().expect("bytes"))
        .sum()
}

fn gone(s: &Server, id: &str) -> bool {
    s.get(&format!("/v1/jobs/{id}")).status == 404
}

#[test]
fn deleting_a_finished_job_removes_it_and_its_artifacts() {
    let dir = Scratch::new("retention-delete");
    let data = dir.0.join("data");
    let s = Server::tiny_jobs(&data, &[]);
    let v = run(&s, "a.png", &png(24, 16, 1));
    let id = id_of(&v);
    let artifacts = data.join("artifacts").join(id);
    assert!(artifacts.is_dir());
    assert_eq!(s.metric("uplift_job_artifact_bytes"), bytes_of(&v));
    let r = s.delete(&format!("/v1/jobs/{id}"));
    assert_eq!(r.status, 204, "{}", r.text());
    assert!(r.body.is_empty());
    s.get(&format!("/v1/jobs/{id}")).problem(404, "unknown-job");
    s.delete(&format!("/v1/jobs/{id}"))
        .problem(404, "unknown-job");
    assert!(!artifacts.exists(), "the artifacts are left");
    assert_eq!(s.get("/v1/jobs").json()["total"], 0);
    assert_eq!(s.metric("uplift_job_artifact_bytes"), 0);
    assert_eq!(s.metric("uplift_jobs_deleted_total"), 1);

    // A failed job is finished too.
    let r = upload(&s, "junk.png", b"not an image");
    let id = r.json()["id"].as_str().expect("id").to_string();
    let start = Instant::now();
    while s.get(&format!("/v1/jobs/{id}")).json()["state"] != "failed" {
        assert!(start.elapsed() < Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(20));
    }
    assert_eq!(s.delete(&format!("/v1/jobs/{id}")).status, 204);
    assert!(gone(&s, &id));
    assert_eq!(s.metric("uplift_jobs_deleted_total"), 2);
    assert_eq!(s.metric("uplift_jobs_expired_total"), 0);
}

#[test]
fn finished_jobs_expire_after_job_retention() {
    let dir = Scratch::new("retention-age");
    let data = dir.0.join("data");
    let s = Server::tiny_jobs(
        &data,
        &["--job-retention", "1s", "--retention-sweep-ms", "100"],
    );
    // Not `run`: on a loaded machine the job may finish and expire between two polls.
    let r = upload(&s, "a.png", &png(24, 16, 1));
    assert_eq!(r.status, 202, "{}", r.text());
    let id = r.json()["id"].as_str().expect("id").to_string();
    let start = Instant::now();
    while !gone(&s, &id) {
        let state = s.get(&format!("/v1/jobs/{id}")).json()["state"].clone();
        assert!(state != "failed" && state != "cancelled", "{state}");
        assert!(start.elapsed() < Duration::from_secs(30), "not expired");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(!data.join("artifacts").join(&id).exists());
    assert_eq!(s.metric("uplift_jobs_expired_total"), 1);
    assert_eq!(s.metric("uplift_job_artifact_bytes"), 0);
}

#[test]
fn a_bad_retention_is_a_clear_start_up_error() {
    for (flag, value, says) in [
        ("--job-retention", "7w", "not a duration"),
        ("--job-retention", "12", "not a duration"),
        ("--max-artifact-bytes", "0", "at least 1"),
    ] {
        let out = std::process::Command::new(binary("uplift-server"))
            .args(["--jobs", "--listen", "127.0.0.1:0", flag, value])
            .output()
            .expect("run uplift-server");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{flag} {value} started");
        assert!(err.contains(says), "{flag} {value}: {err}");
    }
}

#[test]
fn the_byte_quota_removes_the_oldest_finished_jobs_first() {
    let dir = Scratch::new("retention-bytes");
    let data = dir.0.join("data");
    let input = png(24, 16, 1);
    // The size of one job's artifacts, from a server with no quota.
    let s = Server::tiny_jobs(&data, &[]);
    let first = run(&s, "0.png", &input);
    let one = bytes_of(&first);
    drop(s);
    let quota = (one * 5 / 2).to_string();
    let s = Server::tiny_jobs(
        &data,
        &[
            "--max-artifact-bytes",
            &quota,
            "--retention-sweep-ms",
            "100",
        ],
    );
    let mut ids = vec![id_of(&first).to_string()];
    for i in 1..5 {
        let v = run(&s, &format!("{i}.png"), &input);
        assert_eq!(bytes_of(&v), one);
        ids.push(id_of(&v).to_string());
        let held = s.metric("uplift_job_artifact_bytes");
        assert!(held <= one * 5 / 2, "{held} bytes held over {quota}");
    }
    // Two fit: the three oldest made room, oldest first, their files with them.
    let kept: Vec<bool> = ids.iter().map(|id| !gone(&s, id)).collect();
    assert_eq!(kept, [false, false, false, true, true]);
    for (id, kept) in ids.iter().zip(&kept) {
        assert_eq!(data.join("artifacts").join(id).exists(), *kept, "{id}");
    }
    assert_eq!(s.metric("uplift_jobs_expired_total"), 3);
    drop(s);

    // The periodic sweep: a quota lower than what is held, on restart.
    let s = Server::tiny_jobs(
        &data,
        &[
            "--max-artifact-bytes",
            &one.to_string(),
            "--retention-sweep-ms",
            "100",
        ],
    );
    let start = Instant::now();
    while !gone(&s, &ids[3]) {
        assert!(start.elapsed() < Duration::from_secs(30), "not swept");
        std::thread::sleep(Duration::from_millis(50));
    }
    assert!(!gone(&s, &ids[4]), "the newest fits and stays");
    assert_eq!(s.metric("uplift_job_artifact_bytes"), one);
}

#[test]
fn a_job_that_cannot_fit_is_refused_with_507() {
    let dir = Scratch::new("retention-507");
    let data = dir.0.join("data");
    let s = Server::tiny_jobs(&data, &["--max-artifact-bytes", "1000"]);
    let r = upload(&s, "a.png", &png(24, 16, 1));
    let d = r.problem(507, "insufficient-storage");
    assert!(d.contains("--max-artifact-bytes"), "{d}");
    assert_eq!(r.header("retry-after"), None, "it can never fit");
    assert_eq!(s.get("/v1/jobs").json()["total"], 0);
    let uploads = std::fs::read_dir(data.join("uploads"))
        .expect("uploads")
        .count();
    assert_eq!(uploads, 0, "the refused upload is left");
    assert_eq!(s.metric("uplift_job_submissions_refused_storage_total"), 1);
    drop(s);

    // A disk that cannot keep the margin: refused, to be retried later.
    let s = Server::tiny_jobs(&data, &["--min-free-bytes", "1000000000000000000"]);
    let r = upload(&s, "a.png", &png(24, 16, 1));
    let d = r.problem(507, "insufficient-storage");
    assert!(d.contains("free") && d.contains("--min-free-bytes"), "{d}");
    assert!(r.header("retry-after").is_some());
    assert_eq!(s.get("/v1/jobs").json()["total"], 0);
    drop(s);

    // With room, the same upload is accepted.
    let s = Server::tiny_jobs(
        &data,
        &["--max-artifact-bytes", "100000000", "--min-free-bytes", "1"],
    );
    run(&s, "a.png", &png(24, 16, 1));
}
