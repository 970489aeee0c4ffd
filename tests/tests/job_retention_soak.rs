//! The retention soak (ignored by default; run it by hand, release-like debug binaries are
//! enough): 1,000 jobs through one SQLite server with a byte quota of about ten jobs' output,
//! submitted by four clients that retry on 503/507 with the server's Retry-After (shortened),
//! while a watcher measures what `artifacts/` and `work/` hold on disk every 20 ms.
//!
//!     cargo build -p uplift-server && \
//!     cargo test -p uplift-tests --test job_retention_soak -- --ignored --nocapture
//!
//! It prints the jobs accepted, refused (507) and expired, the peak bytes on disk against the
//! quota, and the time taken; it asserts that every job was accepted once and finished done,
//! that no answer was a 5xx other than 507, and that the disk never held more than the quota.

use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};
use uplift_tests::http::request;
use uplift_tests::server::Server;
use uplift_tests::test_png as png;
use uplift_tests::Scratch;

const JOBS: usize = 1000;
const CLIENTS: usize = 4;

/// Bytes of every file under `dir`, recursively.
fn bytes_under(dir: &Path) -> u64 {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .flatten()
        .map(|e| match e.file_type() {
            Ok(t) if t.is_dir() => bytes_under(&e.path()),
            _ => e.metadata().map(|m| m.len()).unwrap_or(0),
        })
        .sum()
}

fn submit(s: &Server, name: &str, body: &[u8]) -> uplift_tests::http::Resp {
    request(
        s.addr,
        "POST",
        &format!("/v1/jobs?model=tiny&name={name}&outputs=exr,previews"),
        &[("Content-Type", "application/octet-stream")],
        Some(body),
    )
}

#[test]
#[ignore = "a soak of 1,000 jobs: run by hand (see the module comment)"]
fn a_thousand_jobs_hold_the_byte_quota() {
    let dir = Scratch::new("retention-soak");
    let data = dir.0.join("data");
    let inputs: Vec<Vec<u8>> = vec![png(48, 32, 1), png(32, 32, 2), png(64, 24, 3)];
    // The largest output, from a server with no quota (then removed).
    let probe = Server::tiny_jobs(&data, &[]);
    let mut largest = 0;
    for (i, body) in inputs.iter().enumerate() {
        let r = submit(&probe, &format!("probe{i}.png"), body);
        let id = r.json()["id"].as_str().expect("id").to_string();
        let v = loop {
            let v = probe.get(&format!("/v1/jobs/{id}")).json();
            if v["state"] == "done" {
                break v;
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let bytes: u64 = v["artifacts"]
            .as_array()
            .expect("artifacts")
            .iter()
            .map(|a| a["bytes"].as_u64().expect("bytes"))
            .sum();
        largest = largest.max(bytes);
        assert_eq!(probe.delete(&format!("/v1/jobs/{id}")).status, 204);
    }
    drop(probe);
    let quota = largest * 10;
    let s = Arc::new(Server::tiny_jobs(
        &data,
        &[
            "--max-artifact-bytes",
            &quota.to_string(),
            "--retention-sweep-ms",
            "200",
            "--max-concurrent-jobs",
            "2",
        ],
    ));

    let stop = Arc::new(AtomicBool::new(false));
    let peak = Arc::new(AtomicU64::new(0));
    let watcher = {
        let (stop, peak, data) = (stop.clone(), peak.clone(), data.clone());
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                let held = bytes_under(&data.join("artifacts")) + bytes_under(&data.join("work"));
                peak.fetch_max(held, Ordering::Relaxed);
                std::thread::sleep(Duration::from_millis(20));
            }
        })
    };
    let t = Instant::now();
    let refused = Arc::new(AtomicU64::new(0));
    let clients: Vec<_> = (0..CLIENTS)
        .map(|c| {
            let (s, refused, inputs) = (s.clone(), refused.clone(), inputs.clone());
            std::thread::spawn(move || {
                let mut ids = vec![];
                for n in (c..JOBS).step_by(CLIENTS) {
                    loop {
                        let r = submit(&s, &format!("{n}.png"), &inputs[n % inputs.len()]);
                        match r.status {
                            202 => {
                                ids.push(r.json()["id"].as_str().expect("id").to_string());
                                break;
                            }
                            507 | 503 => {
                                assert!(r.header("retry-after").is_some(), "{}", r.text());
                                if r.status == 507 {
                                    refused.fetch_add(1, Ordering::Relaxed);
                                }
                                std::thread::sleep(Duration::from_millis(20));
                            }
                            other => panic!("submission answered {other}: {}", r.text()),
                        }
                    }
                }
                ids
            })
        })
        .collect();
    let ids: Vec<String> = clients
        .into_iter()
        .flat_map(|h| h.join().expect("client"))
        .collect();
    // Every job ends done: still listed, or expired to make room.
    let (mut done, mut expired) = (0, 0);
    for id in &ids {
        loop {
            let r = s.get(&format!("/v1/jobs/{id}"));
            if r.status == 404 {
                expired += 1;
                break;
            }
            let v = r.json();
            match v["state"].as_str() {
                Some("done") => {
                    done += 1;
                    break;
                }
                Some("queued" | "running") => std::thread::sleep(Duration::from_millis(20)),
                _ => panic!("{v}"),
            }
        }
    }
    let elapsed = t.elapsed();
    stop.store(true, Ordering::Relaxed);
    watcher.join().expect("watcher");
    let peak = peak.load(Ordering::Relaxed);
    let expired_total = s.metric("uplift_jobs_expired_total");
    let held = s.metric("uplift_job_artifact_bytes");
    let on_disk = bytes_under(&data.join("artifacts"));
    println!(
        "soak: {} jobs accepted in {:.1} s ({} refused with 507 and retried); {done} kept, \
         {expired} expired (metrics: {expired_total}); quota {quota} B (10 × the largest job, \
         {largest} B); peak on disk (artifacts + work) {peak} B = {:.3} of the quota; held at \
         the end {held} B ({on_disk} B on disk)",
        ids.len(),
        elapsed.as_secs_f64(),
        refused.load(Ordering::Relaxed),
        peak as f64 / quota as f64,
    );
    assert_eq!(ids.len(), JOBS);
    assert_eq!(done + expired, JOBS);
    assert_eq!(expired as u64, expired_total);
    assert!(peak <= quota, "peak {peak} B over the quota {quota} B");
    assert_eq!(held, on_disk);
}
