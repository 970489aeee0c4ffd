//! Repeated `kill -9` of the single-node (SQLite) job server in the middle of jobs: six rounds,
//! each killing the server while a job runs (after a different delay) and
//! restarting it on the same data directory, with more jobs submitted to the restarted
//! servers. Afterwards no job is lost (every one is done, the list holds them all, each
//! interrupted job ran again) and every artifact is byte-identical to the one an uninterrupted
//! server made from the same upload.

use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};
use uplift_tests::http::{request, Resp};
use uplift_tests::server::Server;
use uplift_tests::{test_png, tiny_model, Scratch};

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

/// The jobs: noisy textures (many colours, so each runs long enough to be killed in: about half a
/// million texels, a few hundred milliseconds since the encode's second round) with different
/// outputs and grids, and one tiny one.
fn jobs() -> Vec<(String, Vec<u8>)> {
    let q = |name: &str, extra: &str| format!("model=tiny&name={name}&{extra}");
    vec![
        (q("a.png", "outputs=exr,previews"), test_png(576, 576, 1)),
        (q("b.png", "outputs=exr"), test_png(512, 512, 2)),
        (
            q(
                "c.png",
                "outputs=exr,previews&wavelengths=400:700:10&half=false",
            ),
            test_png(512, 448, 3),
        ),
        (
            q("d.png", "outputs=previews&previews=D65,A"),
            test_png(576, 512, 4),
        ),
        (q("e.png", "outputs=exr,previews"), test_png(512, 480, 6)),
        (q("f.png", "outputs=exr,previews"), test_png(544, 544, 5)),
        (
            q("g.png", "outputs=exr,previews&half=false"),
            test_png(512, 512, 7),
        ),
        (q("h.png", "outputs=exr,previews"), test_png(64, 48, 0)),
        (q("i.png", "outputs=exr,previews"), test_png(576, 512, 8)),
        (q("j.png", "outputs=exr"), test_png(544, 512, 9)),
        (
            q("k.png", "outputs=exr,previews&tiled=true"),
            test_png(512, 512, 10),
        ),
        (q("l.png", "outputs=exr,previews"), test_png(512, 544, 11)),
    ]
}

/// How long round `r` lets the running job go on before the kill.
fn delay(r: usize) -> Duration {
    // Shorter than a job (the 512² jobs run for a few hundred milliseconds).
    Duration::from_millis([0, 60, 15, 100, 35, 80][r % 6])
}

/// `requeued=N` of the server's "resuming jobs" line: jobs it found interrupted mid-run.
fn requeued(log: &str) -> usize {
    let mut plain = String::new();
    let mut chars = log.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            // An ANSI colour sequence: up to its final letter.
            for d in chars.by_ref() {
                if d.is_ascii_alphabetic() {
                    break;
                }
            }
        } else {
            plain.push(c);
        }
    }
    plain
        .lines()
        .filter(|l| l.contains("resuming jobs"))
        .filter_map(|l| l.split("requeued=").nth(1))
        .filter_map(|v| {
            v.split_whitespace()
                .next()
                .and_then(|n| n.parse::<usize>().ok())
        })
        .sum()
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

    // The same jobs on a server killed six times, each time in another job: three submitted at
    // first, then one whenever the queue runs dry, the rest to the last server.
    let data = dir.0.join("crashed");
    let mut n = 0;
    let mut s = start(&data, &logs, n);
    let first = 3;
    let mut ids: Vec<String> = jobs[..first]
        .iter()
        .map(|(q, b)| submit(&s, q, b))
        .collect();
    // A round counts when the restarted server found the job interrupted (a kill that lands
    // just as a job finishes does not, and the round is run again).
    let mut rounds = 0;
    let mut tries = 0;
    while rounds < ROUNDS {
        tries += 1;
        assert!(
            tries <= ROUNDS + 4,
            "only {rounds} of {tries} kills landed mid-job"
        );
        let start_wait = Instant::now();
        let (victim, progress) = loop {
            let states: Vec<Value> = ids
                .iter()
                .map(|id| status(&s, id)["state"].clone())
                .collect();
            let running = states.iter().position(|st| st == "running");
            // Jobs finish faster than rounds go: keep one in the queue while any is left.
            if running.is_none()
                && !states.iter().any(|st| st == "queued")
                && ids.len() < jobs.len()
            {
                let (q, b) = &jobs[ids.len()];
                ids.push(submit(&s, q, b));
                continue;
            }
            assert!(
                running.is_some() || states.iter().any(|st| st == "queued"),
                "the {} jobs ran out after {rounds} kills landed mid-job (jobs finish within \
                 the kill delays): {states:?}",
                jobs.len()
            );
            if let Some(i) = running {
                std::thread::sleep(delay(rounds));
                let v = status(&s, &ids[i]);
                if v["state"] == "running" {
                    break (i, v["progress"].as_f64().unwrap_or(0.0));
                }
            }
            assert!(
                start_wait.elapsed() < Duration::from_secs(60),
                "round {rounds}: no job running: {:?}\n{}",
                ids.iter().map(|id| status(&s, id)).collect::<Vec<_>>(),
                s.log()
            );
            std::thread::sleep(Duration::from_millis(2));
        };
        s.kill9();
        n += 1;
        s = start(&data, &logs, n);
        let found = requeued(&s.log());
        eprintln!(
            "kill {tries}: job {victim} running at {progress:.2}; the restarted server requeued {found}"
        );
        if found == 0 {
            continue;
        }
        assert_eq!(found, 1, "one job runs at a time");
        rounds += 1;
        // The next round kills another job: this one finishes first.
        let start_wait = Instant::now();
        while status(&s, &ids[victim])["state"] != "done" {
            assert!(
                start_wait.elapsed() < Duration::from_secs(120),
                "job {victim} never finished: {}\n{}",
                status(&s, &ids[victim]),
                s.log()
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }
    // The rest of the jobs go to the last server.
    for (q, b) in &jobs[ids.len()..] {
        ids.push(submit(&s, q, b));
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
    // Each interrupted run was run again: one more attempt per round.
    let attempts: i64 = done
        .iter()
        .map(|v| v["attempts"].as_i64().expect("attempts"))
        .sum();
    assert_eq!(attempts, (jobs.len() + ROUNDS) as i64, "{done:?}");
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
            assert!(
                got[name] == *bytes,
                "job {i}: {name} differs after the kills"
            );
        }
    }
    // No attempt's work directory is left behind.
    let left: Vec<_> = std::fs::read_dir(data.join("work"))
        .map(|d| d.flatten().map(|e| e.file_name()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "work directories left: {left:?}");
}
