//! Figures of the job API on PostgreSQL (not a test: it prints measurements). Needs
//! `DATABASE_URL` and the built binaries of the same profile:
//!
//! ```sh
//! cargo build -p uplift-server -p uplift-cli
//! DATABASE_URL=postgres://postgres@127.0.0.1:5432/test \
//!   cargo run -p uplift-tests --example jobs_pg_bench [-- latency|throughput|pinned [ROUNDS]|lease|kill]
//! ```
//!
//! - latency: queued → running on an idle 3-replica cluster, 200 jobs one at a time;
//! - throughput: 1,000 jobs of 64² textures on 1 replica, then on 3;
//! - pinned: the same 1,000 jobs on 1 replica pinned to core 0 (`taskset`), then on 2 replicas
//!   pinned to cores 0 and 1 (scale-out as nodes see it: a replica per core), with the queue's
//!   own cost per job: the gap between a replica's commit and its next claim, and the CPU time
//!   PostgreSQL spent per job;
//! - lease: kill -9 of the replica running a job → the re-claim, for 2 s and 5 s leases;
//! - kill: 10 rounds of kill -9 (and restart) of a busy replica while 3 replicas work through
//!   jobs; counts jobs lost and jobs finished twice.
//!
//! Times are the servers' own (`created_ms`, the claim's `claimed_ms`, `finished_ms` in the
//! database; one machine, one clock).

use std::time::{Duration, Instant};
use uplift_tests::http::request;
use uplift_tests::pg::TestDb;
use uplift_tests::server::Server;
use uplift_tests::test_png as png;
use uplift_tests::Scratch;

fn submit(s: &Server, name: &str, body: &[u8]) -> String {
    let r = request(
        s.addr,
        "POST",
        &format!("/v1/jobs?model=tiny&name={name}"),
        &[("Content-Type", "application/octet-stream")],
        Some(body),
    );
    assert_eq!(r.status, 202, "{}", r.text());
    r.json()["id"].as_str().expect("id").to_string()
}

/// Jobs not yet finished.
fn unfinished(db: &TestDb) -> i64 {
    db.connect()
        .query_one(
            "SELECT count(*) FROM uplift_jobs WHERE state IN ('queued', 'running')",
            &[],
        )
        .expect("count")
        .get(0)
}

/// Waits until every job is finished, polling every 20 ms on one connection (a new connection
/// per poll would start a PostgreSQL backend 50 times a second on the cores being measured).
fn wait_all(db: &TestDb, limit: Duration) {
    let start = Instant::now();
    let mut c = db.connect();
    let count = "SELECT count(*) FROM uplift_jobs WHERE state IN ('queued', 'running')";
    while c.query_one(count, &[]).expect("count").get::<_, i64>(0) > 0 {
        assert!(
            start.elapsed() < limit,
            "jobs still unfinished after {limit:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    let i = ((sorted.len() as f64 - 1.0) * p).round() as usize;
    sorted[i.min(sorted.len() - 1)]
}

fn latency() {
    let Some(db) = TestDb::create("latency") else {
        return;
    };
    let dir = Scratch::new("bench-latency");
    let data = dir.0.join("data");
    let rs: Vec<Server> = (0..3)
        .map(|i| db.replica(&data, &dir.0, &format!("r{i}"), &[]))
        .collect();
    let body = png(16, 16, 1);
    for i in 0..200 {
        submit(&rs[i % 3], &format!("l{i}.png"), &body);
        wait_all(&db, Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(30));
    }
    let mut c = db.connect();
    let rows = c
        .query(
            "SELECT c.claimed_ms - j.created_ms FROM uplift_job_claims c
             JOIN uplift_jobs j ON j.id = c.job_id WHERE c.attempt = 1",
            &[],
        )
        .expect("claims");
    let mut ms: Vec<f64> = rows.iter().map(|r| r.get::<_, i64>(0) as f64).collect();
    ms.sort_by(f64::total_cmp);
    let other: i64 = c
        .query_one(
            "SELECT count(*) FROM uplift_job_claims c JOIN uplift_jobs j ON j.id = c.job_id
             WHERE split_part(substr(j.name, 2), '.', 1)::int % 3 <> substr(c.replica, 2)::int",
            &[],
        )
        .map(|r| r.get(0))
        .unwrap_or(-1);
    println!(
        "latency: {} jobs, queued -> running p50 {:.0} ms, p99 {:.0} ms, max {:.0} ms; {other} claimed by a replica other than the one that took the upload",
        ms.len(),
        percentile(&ms, 0.5),
        percentile(&ms, 0.99),
        ms.last().copied().unwrap_or(0.0)
    );
}

/// What one throughput run measured.
struct Run {
    /// Jobs done per second, first submission to last finish.
    rate: f64,
    /// Median time from one attempt's end to the same replica's next claim, ms.
    gap_ms: f64,
    /// Median time from an attempt's claim to its end (the job's work and its commit), ms.
    span_ms: f64,
    /// CPU time PostgreSQL's processes spent per job, ms.
    db_cpu_ms: f64,
    /// User and system CPU time the replicas spent per job, ms.
    replica_cpu_ms: (f64, f64),
}

/// Pins the calling thread (and so the processes it starts) to `cpus` (a `taskset` list such as
/// `0`, `1` or `0-1`).
fn pin_this_thread(cpus: &str) {
    let me = std::fs::read_link("/proc/thread-self").expect("/proc/thread-self");
    let tid = me
        .file_name()
        .and_then(|t| t.to_str())
        .expect("thread id")
        .to_string();
    let ok = std::process::Command::new("taskset")
        .args(["-p", "-c", cpus, &tid])
        .stdout(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success());
    assert!(
        ok,
        "taskset -p -c {cpus} {tid} failed (util-linux's taskset is needed)"
    );
}

/// User and system CPU time of the process whose `/proc/PID/stat` is `stat`, ms (100 ticks/s).
fn cpu_split_ms(stat: &str) -> (f64, f64) {
    let Some((_, rest)) = stat.rsplit_once(") ") else {
        return (0.0, 0.0);
    };
    // Fields after the command: state is the 3rd field of the line, utime the 14th, stime the 15th.
    let f: Vec<&str> = rest.split(' ').collect();
    let tick = |i: usize| f.get(i).and_then(|v| v.parse::<u64>().ok()).unwrap_or(0) as f64;
    (tick(11) * 10.0, tick(12) * 10.0)
}

/// User + system CPU time of the process whose `/proc/PID/stat` is `stat`, ms.
fn cpu_ms_of(stat: &str) -> f64 {
    let (user, system) = cpu_split_ms(stat);
    user + system
}

/// CPU time of every PostgreSQL process, ms.
fn db_cpu_ms() -> f64 {
    let mut ms = 0.0;
    for e in std::fs::read_dir("/proc").into_iter().flatten().flatten() {
        if let Ok(stat) = std::fs::read_to_string(e.path().join("stat")) {
            if stat.contains(" (postgres") {
                ms += cpu_ms_of(&stat);
            }
        }
    }
    ms
}

/// User and system CPU time of these replicas, ms.
fn replicas_cpu_ms(rs: &[Server]) -> (f64, f64) {
    rs.iter()
        .filter_map(|r| std::fs::read_to_string(format!("/proc/{}/stat", r.pid())).ok())
        .map(|stat| cpu_split_ms(&stat))
        .fold((0.0, 0.0), |(u, s), (a, b)| (u + a, s + b))
}

/// Jobs per second for 1,000 64² textures over replicas placed by `cores` (one replica per
/// entry, pinned to that core when given): through HTTP (submissions and processing overlap),
/// or queued all at once (uploads written and rows inserted in one transaction while the
/// replicas idle: the queue's drain rate alone).
fn throughput_on(cores: &[Option<usize>], prequeued: bool) -> Run {
    let n = cores.len();
    let db = TestDb::create("throughput").expect("DATABASE_URL");
    let dir = Scratch::new("bench-throughput");
    let data = dir.0.join("data");
    let rs: Vec<Server> = cores
        .iter()
        .enumerate()
        .map(|(i, core)| {
            if let Some(c) = core {
                pin_this_thread(&c.to_string());
            }
            let r = db.replica(&data, &dir.0, &format!("r{i}"), &[]);
            if core.is_some() {
                pin_this_thread(&format!("0-{}", num_cpus() - 1));
            }
            r
        })
        .collect();
    let bodies: Vec<Vec<u8>> = (0..8).map(|k| png(64, 64, k + 10)).collect();
    let started = now_ms();
    let cpu_before = db_cpu_ms();
    let replicas_before = replicas_cpu_ms(&rs);
    if prequeued {
        let params = r#"{"encoding":null,"wavelengths":[380.0,780.0,5.0],"half":true,"exr":true,"previews":["D65","FL11","A"],"heatmap":null}"#;
        let mut c = db.connect();
        let mut tx = c.transaction().expect("begin");
        for i in 0..1000 {
            let id = format!("jbench{i:05}");
            let body = &bodies[i % 8];
            std::fs::write(data.join("uploads").join(&id), body).expect("upload");
            tx.execute(
                "INSERT INTO uplift_jobs (id, state, model, name, params, input_bytes, created_ms)
                 VALUES ($1, 'queued', 'tiny', $2, $3, $4, $5)",
                &[
                    &id,
                    &format!("t{i}.png"),
                    &params,
                    &(body.len() as i64),
                    &now_ms(),
                ],
            )
            .expect("insert");
        }
        tx.execute("SELECT pg_notify('uplift_jobs', 'queued')", &[])
            .expect("notify");
        tx.commit().expect("commit");
    } else {
        std::thread::scope(|scope| {
            for t in 0..4 {
                let rs = &rs;
                let bodies = &bodies;
                scope.spawn(move || {
                    for i in (t..1000).step_by(4) {
                        submit(&rs[i % rs.len()], &format!("t{i}.png"), &bodies[i % 8]);
                    }
                });
            }
        });
    }
    let submitted = now_ms();
    wait_all(&db, Duration::from_secs(1200));
    let db_cpu = db_cpu_ms() - cpu_before;
    let replicas_after = replicas_cpu_ms(&rs);
    let mut c = db.connect();
    let row = c
        .query_one(
            "SELECT min(created_ms), max(finished_ms), count(*) FILTER (WHERE state = 'done') FROM uplift_jobs",
            &[],
        )
        .expect("span");
    let (first, last, done): (i64, i64, i64) = (row.get(0), row.get(1), row.get(2));
    // Commit → next claim, per replica, from the claim log.
    let gaps = c
        .query(
            "SELECT claimed_ms - lag(ended_ms) OVER (PARTITION BY replica ORDER BY claimed_ms)
             FROM uplift_job_claims",
            &[],
        )
        .expect("claims");
    let mut gaps: Vec<f64> = gaps
        .iter()
        .filter_map(|r| r.get::<_, Option<i64>>(0))
        .map(|g| g as f64)
        .collect();
    gaps.sort_by(f64::total_cmp);
    let spans = c
        .query(
            "SELECT ended_ms - claimed_ms FROM uplift_job_claims WHERE ended_ms IS NOT NULL",
            &[],
        )
        .expect("claims");
    let mut spans: Vec<f64> = spans.iter().map(|r| r.get::<_, i64>(0) as f64).collect();
    spans.sort_by(f64::total_cmp);
    let secs = (last - first) as f64 / 1000.0;
    let run = Run {
        rate: done as f64 / secs,
        gap_ms: if gaps.is_empty() {
            0.0
        } else {
            percentile(&gaps, 0.5)
        },
        span_ms: if spans.is_empty() {
            0.0
        } else {
            percentile(&spans, 0.5)
        },
        db_cpu_ms: db_cpu / done.max(1) as f64,
        replica_cpu_ms: (
            (replicas_after.0 - replicas_before.0) / done.max(1) as f64,
            (replicas_after.1 - replicas_before.1) / done.max(1) as f64,
        ),
    };
    let how = if prequeued {
        "queued at once"
    } else {
        "submitted over HTTP"
    };
    let pins: Vec<String> = cores
        .iter()
        .map(|c| c.map_or("any".to_string(), |c| format!("core {c}")))
        .collect();
    println!(
        "throughput: {n} replica(s) [{}], {done} jobs {how} (submission took {:.1} s) done in {secs:.1} s: {:.1} jobs/s; claim→end median {:.0} ms, end→next claim median {:.0} ms; CPU per job: replicas {:.2} ms user + {:.2} ms system, PostgreSQL {:.2} ms",
        pins.join(", "),
        (submitted - started) as f64 / 1000.0,
        run.rate,
        run.span_ms,
        run.gap_ms,
        run.replica_cpu_ms.0,
        run.replica_cpu_ms.1,
        run.db_cpu_ms,
    );
    run
}

fn num_cpus() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

fn throughput() {
    for prequeued in [true, false] {
        let one = throughput_on(&[None], prequeued).rate;
        let three = throughput_on(&[None, None, None], prequeued).rate;
        println!("throughput: 3 replicas / 1 replica = {:.2}x", three / one);
    }
}

/// One replica on core 0 against two on cores 0 and 1, alternating, `rounds` times each way.
fn pinned(rounds: usize) {
    assert!(num_cpus() >= 2, "pinned scale-out needs two cores");
    for prequeued in [true, false] {
        let mut ratios = Vec::new();
        for r in 0..rounds {
            let (one, two) = if r % 2 == 0 {
                let one = throughput_on(&[Some(0)], prequeued);
                (one, throughput_on(&[Some(0), Some(1)], prequeued))
            } else {
                let two = throughput_on(&[Some(0), Some(1)], prequeued);
                (throughput_on(&[Some(0)], prequeued), two)
            };
            ratios.push(two.rate / one.rate);
            println!(
                "pinned: round {r}: 2 replicas (a core each) / 1 replica (one core) = {:.2}x",
                two.rate / one.rate
            );
        }
        ratios.sort_by(f64::total_cmp);
        println!(
            "pinned: {}: median {:.2}x over {rounds} rounds (range {:.2}-{:.2}x)",
            if prequeued {
                "queued at once"
            } else {
                "over HTTP"
            },
            percentile(&ratios, 0.5),
            ratios[0],
            ratios[ratios.len() - 1]
        );
    }
}

fn now_ms() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as i64)
        .unwrap_or(0)
}

/// The replica running job `id`, once it runs.
fn runner_of(db: &TestDb, id: &str) -> String {
    let mut c = db.connect();
    let start = Instant::now();
    loop {
        let row = c
            .query_one(
                "SELECT state, replica FROM uplift_jobs WHERE id = $1",
                &[&id],
            )
            .expect("row");
        let (state, who): (String, Option<String>) = (row.get(0), row.get(1));
        if state == "running" {
            return who.expect("a running job has a replica");
        }
        assert!(state == "queued", "job {id} is {state} before the kill");
        assert!(start.elapsed() < Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(2));
    }
}

fn lease() {
    for lease_ms in [2000u64, 5000] {
        let Some(db) = TestDb::create("lease") else {
            return;
        };
        let dir = Scratch::new("bench-lease");
        let data = dir.0.join("data");
        let lease = lease_ms.to_string();
        let flags = ["--job-lease-ms", lease.as_str()];
        let mut names = ["r0".to_string(), "r1".to_string()];
        let mut rs: Vec<Server> = names
            .iter()
            .map(|n| db.replica(&data, &dir.0, n, &flags))
            .collect();
        let mut waits = Vec::new();
        for round in 0..5u64 {
            let id = submit(&rs[0], &format!("k{round}.png"), &png(448, 448, round + 20));
            let who = runner_of(&db, &id);
            let k = names.iter().position(|n| *n == who).expect("known replica");
            let killed = now_ms();
            rs[k].kill9();
            wait_all(&db, Duration::from_secs(120));
            let claimed: i64 = db
                .connect()
                .query_one(
                    "SELECT claimed_ms FROM uplift_job_claims WHERE job_id = $1 AND attempt = 2",
                    &[&id],
                )
                .expect("second claim")
                .get(0);
            waits.push(claimed - killed);
            names[k] = format!("r{}", 2 + round);
            rs[k] = db.replica(&data, &dir.0, &names[k], &flags);
        }
        waits.sort();
        println!(
            "lease {lease_ms} ms: kill -9 -> re-claim {waits:?} ms over {} rounds (bound: lease + 1 s poll)",
            waits.len()
        );
    }
}

fn kills() {
    let Some(db) = TestDb::create("kill") else {
        return;
    };
    let dir = Scratch::new("bench-kill");
    let data = dir.0.join("data");
    let flags = ["--job-lease-ms", "2000"];
    let mut names: Vec<String> = (0..3).map(|i| format!("r{i}")).collect();
    let mut rs: Vec<Server> = names
        .iter()
        .map(|n| db.replica(&data, &dir.0, n, &flags))
        .collect();
    let body = png(192, 192, 3);
    let total = 150;
    for i in 0..total {
        submit(&rs[i % 3], &format!("j{i}.png"), &body);
    }
    let mut c = db.connect();
    let mut rounds = 0;
    while rounds < 10 && unfinished(&db) > 0 {
        std::thread::sleep(Duration::from_millis(700));
        // A replica that is running a job right now.
        let busy: Vec<String> = c
            .query(
                "SELECT DISTINCT replica FROM uplift_jobs WHERE state = 'running'",
                &[],
            )
            .expect("running")
            .iter()
            .filter_map(|r| r.get::<_, Option<String>>(0))
            .collect();
        let Some(k) = names.iter().position(|n| busy.contains(n)) else {
            continue;
        };
        rs[k].kill9();
        names[k] = format!("r{}", 3 + rounds);
        rs[k] = db.replica(&data, &dir.0, &names[k], &flags);
        rounds += 1;
    }
    wait_all(&db, Duration::from_secs(600));
    let row = c
        .query_one(
            "SELECT count(*) FILTER (WHERE state <> 'done'), count(*) FILTER (WHERE attempts > 1) FROM uplift_jobs",
            &[],
        )
        .expect("jobs");
    let (lost, rerun): (i64, i64) = (row.get(0), row.get(1));
    let twice: i64 = c
        .query_one(
            "SELECT count(*) FROM (SELECT job_id FROM uplift_job_claims WHERE outcome = 'done'
             GROUP BY job_id HAVING count(*) > 1) t",
            &[],
        )
        .expect("twice")
        .get(0);
    let dirs = std::fs::read_dir(data.join("artifacts"))
        .map(|d| d.count())
        .unwrap_or(0);
    println!(
        "kill -9: {rounds} rounds, {total} jobs: {lost} lost (not done), {twice} finished twice, {rerun} claimed again after a kill, {dirs} artifact directories"
    );
}

fn main() {
    let which = std::env::args().nth(1).unwrap_or_else(|| "all".into());
    if std::env::var("DATABASE_URL").is_err() {
        eprintln!("DATABASE_URL is unset: nothing to measure");
        return;
    }
    if matches!(which.as_str(), "all" | "latency") {
        latency();
    }
    if matches!(which.as_str(), "all" | "throughput") {
        throughput();
    }
    if matches!(which.as_str(), "all" | "pinned") {
        let rounds = std::env::args()
            .nth(2)
            .and_then(|r| r.parse().ok())
            .unwrap_or(2);
        pinned(rounds);
    }
    if matches!(which.as_str(), "all" | "lease") {
        lease();
    }
    if matches!(which.as_str(), "all" | "kill") {
        kills();
    }
}
