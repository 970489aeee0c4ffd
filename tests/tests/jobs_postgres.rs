//! The job API on PostgreSQL (`--jobs-db`): several `uplift-server` replicas share one
//! database and one data directory. Each test creates a database of its own on the server
//! `DATABASE_URL` names ([`TestDb`]) and skips, saying so, when the variable is unset.
//!
//! What they show: 30 jobs over 3 replicas each done exactly once, claims spread; a replica
//! killed with `-9` mid-job loses nothing (its job is claimed again after the lease and done
//! once, with one intact artifact directory); a replica frozen past its lease publishes
//! nothing when it wakes; cancel racing claim has a single outcome;
//! jobs carry on when every replica's database connection is terminated (a stand-in for a
//! PostgreSQL restart, which a test cannot do to the machine's server); concurrent starts
//! migrate once; a replica whose data directory is not the shared one refuses to start.

use serde_json::Value;
use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::time::{Duration, Instant};
use uplift_jobs::postgres::MIGRATIONS;
use uplift_spectral::spectrum::N_SAMPLES;
use uplift_tests::http::{request, Resp};
use uplift_tests::pg::TestDb;
use uplift_tests::server::Server;
use uplift_tests::test_png as png;
use uplift_tests::{binary, tiny_model, Scratch};

/// `n` replicas `r0`, `r1`, … started at the same time (their migrations race).
fn replicas(db: &TestDb, data: &Path, logs: &Path, n: usize, extra: &[&str]) -> Vec<Server> {
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..n)
            .map(|i| scope.spawn(move || db.replica(data, logs, &format!("r{i}"), extra)))
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("replica start"))
            .collect()
    })
}

fn upload(s: &Server, path: &str, body: &[u8]) -> Resp {
    request(
        s.addr,
        "POST",
        path,
        &[("Content-Type", "application/octet-stream")],
        Some(body),
    )
}

/// Submits `body` as texture `name` with `outputs`; returns the job id.
fn submit(s: &Server, name: &str, outputs: &str, body: &[u8]) -> String {
    let r = upload(
        s,
        &format!("/v1/jobs?model=tiny&name={name}&outputs={outputs}"),
        body,
    );
    assert_eq!(r.status, 202, "{}", r.text());
    r.json()["id"].as_str().expect("id").to_string()
}

fn status(s: &Server, id: &str) -> Value {
    let r = s.get(&format!("/v1/jobs/{id}"));
    assert_eq!(r.status, 200, "{}", r.text());
    r.json()
}

/// Polls `s` until job `id` is finished (at most `limit`); returns its status.
fn wait(s: &Server, id: &str, limit: Duration) -> Value {
    let start = Instant::now();
    loop {
        let v = status(s, id);
        if matches!(v["state"].as_str(), Some("done" | "failed" | "cancelled")) {
            return v;
        }
        assert!(
            start.elapsed() < limit,
            "job {id} not finished after {limit:?}: {v}"
        );
        std::thread::sleep(Duration::from_millis(25));
    }
}

/// The claim log: job → [(attempt, replica, outcome)], in attempt order.
fn claims(db: &TestDb) -> BTreeMap<String, Vec<(i64, String, Option<String>)>> {
    let mut c = db.connect();
    let mut out: BTreeMap<String, Vec<_>> = BTreeMap::new();
    for row in c
        .query(
            "SELECT job_id, attempt, replica, outcome FROM uplift_job_claims ORDER BY job_id, attempt",
            &[],
        )
        .expect("claims")
    {
        out.entry(row.get(0))
            .or_default()
            .push((row.get(1), row.get(2), row.get(3)));
    }
    out
}

/// Names under `data/<sub>` that belong to job `id` (`<id>.<attempt>`).
fn dirs_of(data: &Path, sub: &str, id: &str) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(data.join(sub))
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(&format!("{id}.")))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Asserts every job finished `done` exactly once: one claim with outcome `done`, at the
/// attempt the record shows, and one artifact directory, that attempt's.
fn assert_done_once(db: &TestDb, data: &Path, ids: &[String]) {
    let log = claims(db);
    let mut c = db.connect();
    for id in ids {
        let row = c
            .query_one(
                "SELECT state, attempts, artifact_dir FROM uplift_jobs WHERE id = $1",
                &[id],
            )
            .expect("job row");
        let (state, attempts, dir): (String, i64, Option<String>) =
            (row.get(0), row.get(1), row.get(2));
        assert_eq!(state, "done", "{id}");
        let entries = log.get(id).cloned().unwrap_or_default();
        let done: Vec<_> = entries
            .iter()
            .filter(|(_, _, o)| o.as_deref() == Some("done"))
            .collect();
        assert_eq!(done.len(), 1, "{id}: {entries:?}");
        assert_eq!(done[0].0, attempts, "{id}: {entries:?}");
        assert_eq!(dir, Some(format!("{id}.{attempts}")));
        assert_eq!(
            dirs_of(data, "artifacts", id),
            [format!("{id}.{attempts}")],
            "{id}"
        );
        assert!(dirs_of(data, "work", id).is_empty(), "{id}");
    }
}

#[test]
fn three_replicas_share_one_queue() {
    let Some(db) = TestDb::create("three_replicas_share_one_queue") else {
        return;
    };
    let dir = Scratch::new("pg-share");
    let data = dir.0.join("data");
    let rs = replicas(&db, &data, &dir.0, 3, &["--max-concurrent-jobs", "1"]);
    // Three concurrent starts applied each migration once.
    let mut c = db.connect();
    let n: i64 = c
        .query_one("SELECT count(*) FROM uplift_migrations", &[])
        .expect("migrations")
        .get(0);
    assert_eq!(n as usize, MIGRATIONS.len());

    let body = png(16, 16, 0);
    let ids: Vec<String> = (0..30)
        .map(|i| submit(&rs[i % 3], &format!("t{i}.png"), "exr,previews", &body))
        .collect();
    for (i, id) in ids.iter().enumerate() {
        // Asked of a replica that did not take the submission.
        let v = wait(&rs[(i + 1) % 3], id, Duration::from_secs(120));
        assert_eq!(v["state"], "done", "{v}");
    }
    assert_done_once(&db, &data, &ids);

    // Claims spread over the replicas.
    let mut per: BTreeMap<String, usize> = BTreeMap::new();
    for entries in claims(&db).values() {
        for (_, replica, _) in entries {
            *per.entry(replica.clone()).or_default() += 1;
        }
    }
    eprintln!("claims per replica: {per:?}");
    assert_eq!(
        per.keys().cloned().collect::<BTreeSet<_>>(),
        ["r0", "r1", "r2"].map(String::from).into_iter().collect()
    );
    assert_eq!(per.values().sum::<usize>(), 30);

    // Every replica lists and serves every job, whoever ran it.
    for s in &rs {
        let list = s.get("/v1/jobs?per_page=100").json();
        assert_eq!(list["total"], 30, "{list}");
    }
    for (i, id) in ids.iter().enumerate().step_by(7) {
        let s = &rs[(i + 2) % 3];
        let v = status(s, id);
        let a = &v["artifacts"][0];
        let r = s.get(a["url"].as_str().expect("url"));
        assert_eq!(r.status, 200);
        assert_eq!(a["bytes"].as_u64(), Some(r.body.len() as u64));
    }
}

#[test]
fn every_replica_shows_where_a_running_job_is() {
    let Some(db) = TestDb::create("every_replica_shows_where_a_running_job_is") else {
        return;
    };
    let dir = Scratch::new("pg-progress");
    let data = dir.0.join("data");
    let rs = replicas(&db, &data, &dir.0, 2, &[]);
    // Large enough to run for seconds with ZIP (a 512² job finished before the first heartbeat).
    let id = submit(&rs[0], "noise.png", "exr,previews", &png(1536, 1536, 11));
    // Polled on both: the replica running the job answers from the pipeline, the other from
    // the heartbeat (at least once a second).
    let mut staged = [0usize; 2];
    let start = Instant::now();
    loop {
        let vs: Vec<Value> = rs.iter().map(|r| status(r, &id)).collect();
        if vs
            .iter()
            .any(|v| v["state"] != "running" && v["state"] != "queued")
        {
            break;
        }
        for (i, v) in vs.iter().enumerate() {
            if v["state"] == "running" && v["stage"].is_string() {
                let f = v["stage_fraction"].as_f64().expect("stage_fraction");
                assert!((0.0..=1.0).contains(&f), "{v}");
                staged[i] += 1;
            }
        }
        assert!(start.elapsed() < Duration::from_secs(240), "{vs:?}");
        std::thread::sleep(Duration::from_millis(20));
    }
    let v = wait(&rs[1], &id, Duration::from_secs(60));
    assert_eq!(v["state"], "done", "{v}");
    assert!(v["stage"].is_null(), "{v}");
    eprintln!("polls showing a stage, per replica: {staged:?}");
    assert!(
        staged.iter().all(|n| *n > 0),
        "each replica should show the stage while the job runs: {staged:?} (a bigger texture?)"
    );
}

#[test]
fn a_killed_replica_s_job_is_claimed_again_after_its_lease() {
    let Some(db) = TestDb::create("a_killed_replica_s_job_is_claimed_again_after_its_lease") else {
        return;
    };
    let dir = Scratch::new("pg-kill");
    let data = dir.0.join("data");
    let lease = ["--job-lease-ms", "2000"];
    // Both replicas up before the submission, so the kill follows the claim within
    // milliseconds (starting a replica after the claim took longer than a small job).
    let mut rs = [
        db.replica(&data, &dir.0, "a", &lease),
        db.replica(&data, &dir.0, "b", &lease),
    ];
    let input = png(512, 512, 7);
    let id = submit(&rs[0], "noise.png", "exr,previews", &input);
    let start = Instant::now();
    let owner = loop {
        if let Some(entries) = claims(&db).get(&id) {
            break entries[0].1.clone();
        }
        assert!(start.elapsed() < Duration::from_secs(30), "never claimed");
        std::thread::sleep(Duration::from_millis(2));
    };
    let (killed, survivor) = if owner == "a" { (0, 1) } else { (1, 0) };
    let at_kill = status(&rs[killed], &id)["state"].clone();
    rs[killed].kill9();
    assert_eq!(
        at_kill, "running",
        "the job finished before the kill; use a bigger texture"
    );
    let b = &rs[survivor];
    let other = if owner == "a" { "b" } else { "a" };

    let v = wait(b, &id, Duration::from_secs(240));
    assert_eq!(v["state"], "done", "{v}\n{}", b.log());
    assert_eq!(v["attempts"], 2, "{v}");
    let log = claims(&db);
    let entries = &log[&id];
    assert_eq!(
        entries,
        &vec![
            (1, owner.clone(), Some("expired".to_string())),
            (2, other.to_string(), Some("done".to_string()))
        ]
    );
    assert_done_once(&db, &data, std::slice::from_ref(&id));

    // The artifacts are whole: sizes as recorded, the EXR holds the library's spectra.
    for art in v["artifacts"].as_array().expect("artifacts") {
        let r = b.get(art["url"].as_str().expect("url"));
        assert_eq!(r.status, 200);
        assert_eq!(art["bytes"].as_u64(), Some(r.body.len() as u64), "{art}");
        let name = art["name"].as_str().expect("name");
        if name.ends_with(".png") {
            let img = image::load_from_memory(&r.body).expect("a whole PNG");
            assert_eq!((img.width(), img.height()), (512, 512));
        } else {
            let path = dir.0.join("back.exr");
            std::fs::write(&path, &r.body).expect("write");
            let (w, h, lambdas, spectra) =
                uplift_texture::read_spectral_exr(&path).expect("a whole EXR");
            assert_eq!((w, h, lambdas.len()), (512, 512, N_SAMPLES));
            let decoded = image::load_from_memory(&input).expect("png").to_rgb8();
            for (x, y) in [(0u32, 0u32), (511, 511), (100, 250)] {
                let mut want = [0f32; N_SAMPLES];
                tiny_model()
                    .model
                    .uplift_srgb8(decoded.get_pixel(x, y).0, &mut want);
                let got = &spectra[(y * w + x) as usize];
                for (g, e) in got.iter().zip(want.iter()) {
                    assert!((g - e).abs() < 2e-3, "texel ({x},{y}): {g} vs {e}");
                }
            }
        }
    }
}

#[test]
fn a_stalled_replica_that_lost_its_lease_publishes_nothing() {
    let Some(db) = TestDb::create("a_stalled_replica_that_lost_its_lease_publishes_nothing") else {
        return;
    };
    let dir = Scratch::new("pg-stall");
    let data = dir.0.join("data");
    let lease = ["--job-lease-ms", "1500"];
    let a = db.replica(&data, &dir.0, "a", &lease);
    let id = submit(&a, "noise.png", "exr,previews", &png(384, 384, 11));
    let start = Instant::now();
    while status(&a, &id)["state"] == "queued" {
        assert!(start.elapsed() < Duration::from_secs(30), "never ran");
        std::thread::sleep(Duration::from_millis(5));
    }
    // a freezes mid-job (SIGSTOP); b takes the job after the lease and finishes it.
    a.signal("-STOP");
    let b = db.replica(&data, &dir.0, "b", &lease);
    let v = wait(&b, &id, Duration::from_secs(240));
    a.signal("-CONT");
    assert_eq!(v["state"], "done", "{v}");
    assert_eq!(v["attempts"], 2, "{v}");
    // a wakes holding a stale attempt: its heartbeat or its commit finds attempt 2.
    let start = Instant::now();
    while !(a.log().contains("lease lost") || a.log().contains("this result is dropped")) {
        assert!(start.elapsed() < Duration::from_secs(60), "{}", a.log());
        std::thread::sleep(Duration::from_millis(50));
    }
    // It stops and removes its own work directory.
    let start = Instant::now();
    while !dirs_of(&data, "work", &id).is_empty() {
        assert!(start.elapsed() < Duration::from_secs(60), "{}", a.log());
        std::thread::sleep(Duration::from_millis(50));
    }
    assert_done_once(&db, &data, std::slice::from_ref(&id));
    let log = claims(&db);
    assert_eq!(log[&id][0].2.as_deref(), Some("expired"), "{log:?}");
    assert_eq!(status(&a, &id)["attempts"], 2);
}

#[test]
fn cancel_racing_claim_has_one_outcome() {
    let Some(db) = TestDb::create("cancel_racing_claim_has_one_outcome") else {
        return;
    };
    let dir = Scratch::new("pg-cancel");
    let data = dir.0.join("data");
    let rs = replicas(&db, &data, &dir.0, 3, &[]);
    let body = png(16, 16, 0);
    let mut outcomes = BTreeMap::new();
    for i in 0..24u64 {
        let id = submit(&rs[0], &format!("c{i}.png"), "exr", &body);
        // From another replica, after 0 to ~70 ms: before, during or after the claim.
        std::thread::sleep(Duration::from_millis((i % 8) * 10));
        let r = rs[1 + (i as usize % 2)].delete(&format!("/v1/jobs/{id}"));
        if r.status == 204 {
            // It finished first, and the DELETE removed it: record, claims and files.
            rs[0]
                .get(&format!("/v1/jobs/{id}"))
                .problem(404, "unknown-job");
            assert!(!claims(&db).contains_key(&id));
            assert!(dirs_of(&data, "artifacts", &id).is_empty());
            *outcomes.entry("removed".to_string()).or_insert(0) += 1;
            continue;
        }
        let v = wait(&rs[2 - (i as usize % 2)], &id, Duration::from_secs(60));
        let log = claims(&db).get(&id).cloned().unwrap_or_default();
        let done_claims = log
            .iter()
            .filter(|(_, _, o)| o.as_deref() == Some("done"))
            .count();
        match r.status {
            200 => {
                assert_eq!(v["state"], "cancelled", "{v}");
                assert!(
                    v["artifacts"].as_array().is_some_and(|a| a.is_empty()),
                    "{v}"
                );
                assert_eq!(done_claims, 0, "{log:?}");
                // Whatever attempt ran stops, and leaves no artifacts behind.
                let start = Instant::now();
                while !(dirs_of(&data, "artifacts", &id).is_empty()
                    && dirs_of(&data, "work", &id).is_empty())
                {
                    assert!(start.elapsed() < Duration::from_secs(20), "{id} left files");
                    std::thread::sleep(Duration::from_millis(20));
                }
            }
            other => panic!("DELETE answered {other}: {}", r.text()),
        }
        *outcomes
            .entry(v["state"].as_str().unwrap_or("?").to_string())
            .or_insert(0) += 1;
    }
    eprintln!("outcomes: {outcomes:?}");

    // A job running on one replica, cancelled through another: it stops.
    let id = submit(&rs[0], "big.png", "exr,previews", &png(384, 384, 3));
    let start = Instant::now();
    while status(&rs[0], &id)["state"] == "queued" {
        assert!(start.elapsed() < Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(5));
    }
    let mut c = db.connect();
    let runner: String = c
        .query_one("SELECT replica FROM uplift_jobs WHERE id = $1", &[&id])
        .expect("row")
        .get(0);
    let idx: usize = runner
        .trim_start_matches('r')
        .parse()
        .expect("replica index");
    let other = (idx + 1) % 3;
    let r = rs[other].delete(&format!("/v1/jobs/{id}"));
    if r.status == 200 {
        let v = wait(&rs[other], &id, Duration::from_secs(60));
        assert_eq!(v["state"], "cancelled");
        let start = Instant::now();
        while !rs[idx].log().contains("job cancelled") {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "{}",
                rs[idx].log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
        assert!(dirs_of(&data, "artifacts", &id).is_empty());
    } else {
        // It finished first, and the DELETE removed it.
        assert_eq!(r.status, 204, "{}", r.text());
    }
}

#[test]
fn jobs_carry_on_when_database_connections_are_cut() {
    let Some(db) = TestDb::create("jobs_carry_on_when_database_connections_are_cut") else {
        return;
    };
    let dir = Scratch::new("pg-cut");
    let data = dir.0.join("data");
    let rs = replicas(&db, &data, &dir.0, 3, &["--job-lease-ms", "3000"]);
    let body = png(24, 24, 0);
    let mut ids = Vec::new();
    let mut cut = 0;
    for i in 0..30 {
        ids.push(submit(
            &rs[i % 3],
            &format!("t{i}.png"),
            "exr,previews",
            &body,
        ));
        if i % 6 == 5 {
            // Every replica's pooled and listening connections, as a server restart would.
            cut += db.terminate_connections();
            std::thread::sleep(Duration::from_millis(50));
        }
    }
    assert!(cut >= 3, "terminated {cut} connections");
    for (i, id) in ids.iter().enumerate() {
        let v = wait(&rs[i % 3], id, Duration::from_secs(120));
        assert_eq!(v["state"], "done", "{v}");
    }
    assert_done_once(&db, &data, &ids);
    // A job submitted after the last cut is still woken by a notification, and done.
    db.terminate_connections();
    std::thread::sleep(Duration::from_millis(500));
    let last = submit(&rs[1], "last.png", "exr", &body);
    assert_eq!(
        wait(&rs[2], &last, Duration::from_secs(60))["state"],
        "done"
    );
    let logs: String = rs.iter().map(|s| s.log()).collect();
    assert!(
        logs.contains("notification connection closed") || logs.contains("cannot listen"),
        "{logs}"
    );
}

#[test]
fn a_replica_with_another_data_directory_refuses_to_start() {
    let Some(db) = TestDb::create("a_replica_with_another_data_directory_refuses_to_start") else {
        return;
    };
    let dir = Scratch::new("pg-dirs");
    let first = db.replica(&dir.0.join("shared"), &dir.0, "a", &[]);
    drop(first);
    let model = tiny_model().path.to_str().expect("utf-8 path").to_string();
    let other = dir.0.join("local");
    let out = std::process::Command::new(binary("uplift-server"))
        .args([
            "--listen",
            "127.0.0.1:0",
            "--jobs",
            "--model",
            &model,
            "--jobs-db",
            &db.url,
        ])
        .arg("--data-dir")
        .arg(&other)
        .env_remove("UPLIFT_JOBS_DB")
        .output()
        .expect("run uplift-server");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("every replica mounts"), "{err}");
    // And the flags say what they need.
    let out = std::process::Command::new(binary("uplift-server"))
        .args(["--jobs", "--jobs-db", &db.url])
        .output()
        .expect("run uplift-server");
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("--data-dir"));
}
