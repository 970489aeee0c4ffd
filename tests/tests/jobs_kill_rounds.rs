//! Repeated `kill -9` of the single-node (SQLite) job server in the middle of jobs: six rounds,
//! each killing the server while a job runs (at a different point of its progress) and
//! restarting it on the same data directory, with more jobs submitted to the restarted
//! servers. Afterwards no job is lost (every one is done, the list holds them all, each
//! interrupted job ran again) and every artifact is byte-identical to the one an uninterrupted
//! server made from the same upload.

use integration_tests::http::{request, Resp};
use integration_tests::server::Server;
use integration_tests::{test_png, tiny_model, Scratch};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

/// Rounds of `kill -9` while a job runs.
const ROUNDS: usize = 6;

fn start(data: &Path, logs: &Path, n: usize) -> Server {
    let model = tiny_model().path.to_str().expect("utf-8 path");
    let data = data.to_str().expect("utf-8 path");
    let args = [
        "--jobs",
        "--model",
        model,
        "--data-dir",
        data,
        "--max-concurrent-jobs",
        "1",
    ];
    let s = Server::start_logging(&args, &[], &logs.join(format!("stderr-{n}.log")));
    s.wait_ready(Duration::from_secs(20));
    s
}

fn submit(s: &Server, q: &str, body: &[u8]) -> String {
    let r: Resp = request(
        s.addr,
        "POST",
        &format!("/v1/jobs?{q}"),
        &[("Content-Type", "application/octet-stream")],
        Some(body),
    );
    assert_eq!(r.status, 202, "{}", r.text());
    r.json()["id"].as_str().expect("id").to_string()
}

fn status(s: &Server, id: &str) -> Value {
    let r = s.get(&format!("/v1/jobs/{id}"));
    assert_eq!(r.status, 200, "{}", r.text());
    r.json()
}

fn wait_all(s: &Server, ids: &[String], limit: Duration) -> Vec<Value> {
    let start = Instant::now();
    loop {
        let all: Vec<Value> = ids.iter().map(|id| status(s, id)).collect();
        if all
            .iter()
            .all(|v| matches!(v["state"].as_str(), Some("done" | "failed" | "cancelled")))
        {
            return all;
        }
        assert!(
            start.elapsed() < limit,
            "jobs not finished after {limit:?}: {all:?}\n{}",
            s.log()
        );
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Every artifact of a finished job, by name.
fn artifacts(s: &Server, v: &Value) -> BTreeMap<String, Vec<u8>> {
    v["artifacts"]
        .as_array()
        .expect("artifacts")
        .iter()
        .map(|a| {
            let r = s.get(a["url"].as_str().expect("url"));
            assert_eq!(r.status, 200, "{a}");
            assert_eq!(a["bytes"].as_u64(), Some(r.body.len() as u64), "{a}");
            (a["name"].as_str().expect("name").to_string(), r.body)
        })
        .collect()
}

/// The jobs: noisy textures (many colours, so each runs long enough to be killed in) with
/// different outputs and grids.
fn jobs() -> Vec<(String, Vec<u8>)> {
    let q = |name: &str, extra: &str| format!("model=tiny&name={name}&{extra}");
    vec![
        (q("a.png", "outputs=exr,previews"), test_png(288, 288, 1)),
        (q("b.png", "outputs=exr"), test_png(256, 256, 2)),
        (
            q("c.png", "outputs=exr,previews&wavelengths=400:700:10&half=false"),
            test_png(256, 224, 3),
        ),
        (q("d.png", "outputs=previews&previews=D65,A"), test_png(288, 256, 4)),
        (q("e.png", "outputs=exr,previews"), test_png(64, 48, 0)),
        (q("f.png", "outputs=exr,previews"), test_png(272, 272, 5)),
    ]
}

/// How far the running job should be when round `r` kills the server.
fn kill_at(r: usize) -> f64 {
    [0.0, 0.5, 0.2, 0.8, 0.05, 0.65][r % 6]
}

#[test]
fn six_rounds_of_kill_9_mid_job_lose_nothing_and_change_no_byte() {
    let jobs = jobs();
    // The reference: one server, never interrupted.
    let dir = Scratch::new("kill-rounds");
    let logs = dir.0.clone();
    let reference = {
        let s = start(&dir.0.join("reference"), &logs, 100);
        let ids: Vec<String> = jobs.iter().map(|(q, b)| submit(&s, q, b)).collect();
        let done = wait_all(&s, &ids, Duration::from_secs(600));
        done.iter()
            .map(|v| {
                assert_eq!(v["state"], "done", "{v}");
                assert_eq!(v["attempts"], 1, "{v}");
                artifacts(&s, v)
            })
            .collect::<Vec<_>>()
    };

    // The same jobs on a server killed six times: half submitted at first, the rest one by one
    // to the restarted servers.
    let data = dir.0.join("crashed");
    let mut n = 0;
    let mut s = start(&data, &logs, n);
    let first = jobs.len() / 2;
    let mut ids: Vec<String> = jobs[..first].iter().map(|(q, b)| submit(&s, q, b)).collect();
    let mut killed: Vec<(usize, String, f64)> = vec![];
    for round in 0..ROUNDS {
        let target = kill_at(round);
        let start_wait = Instant::now();
        let (victim, progress) = loop {
            let running = ids.iter().enumerate().find_map(|(i, id)| {
                let v = status(&s, id);
                let p = v["progress"].as_f64().unwrap_or(0.0);
                (v["state"] == "running" && p >= target && p < 1.0).then_some((i, p))
            });
            if let Some(r) = running {
                break r;
            }
            assert!(
                start_wait.elapsed() < Duration::from_secs(120),
                "round {round}: no job running past {target} of its progress: {:?}\n{}",
                ids.iter().map(|id| status(&s, id)).collect::<Vec<_>>(),
                s.log()
            );
            std::thread::sleep(Duration::from_millis(2));
        };
        s.kill9();
        killed.push((victim, ids[victim].clone(), progress));
        eprintln!("round {round}: kill -9 with job {victim} running at {progress:.2}");
        n += 1;
        s = start(&data, &logs, n);
        if first + round < jobs.len() {
            let (q, b) = &jobs[first + round];
            ids.push(submit(&s, q, b));
        }
    }
    assert_eq!(ids.len(), jobs.len());
    let done = wait_all(&s, &ids, Duration::from_secs(600));
    assert!(s.log().contains("resuming jobs"), "{}", s.log());

    // Nothing lost: every job done, all of them listed.
    for v in &done {
        assert_eq!(v["state"], "done", "{v}\n{}", s.log());
    }
    let list = s.get("/v1/jobs?per_page=100").json();
    assert_eq!(list["total"], jobs.len(), "{list}");
    // Each interrupted job ran again: one more attempt per kill that hit it.
    for (i, v) in done.iter().enumerate() {
        let kills = killed.iter().filter(|(k, _, _)| *k == i).count() as i64;
        assert_eq!(v["attempts"].as_i64(), Some(1 + kills), "job {i}: {v}");
    }
    // And its artifacts are the uninterrupted server's, byte for byte.
    for (i, v) in done.iter().enumerate() {
        let got = artifacts(&s, v);
        let want = &reference[i];
        assert_eq!(
            got.keys().collect::<Vec<_>>(),
            want.keys().collect::<Vec<_>>(),
            "job {i}"
        );
        for (name, bytes) in want {
            assert!(got[name] == *bytes, "job {i}: {name} differs after the kills");
        }
    }
    // No attempt's work directory is left behind.
    let left: Vec<_> = std::fs::read_dir(data.join("work"))
        .map(|d| d.flatten().map(|e| e.file_name()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "work directories left: {left:?}");
}
