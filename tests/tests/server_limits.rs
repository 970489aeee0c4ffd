//! `uplift-server`'s limits: body size, colours and samples per request, requests in flight,
//! request time, and health checks that stay fast under big batches.

use serde_json::json;
use std::io::Write;
use std::time::{Duration, Instant};
use uplift_tests::http::{connect, padded_body, read_response, request, start_partial};
use uplift_tests::server::Server;
use uplift_tests::spread_colours;

const UPLIFT: &str = "/v1/models/tiny/uplift";

#[test]
fn limits_on_body_colours_and_samples() {
    let s = Server::tiny(&["--max-body-bytes", "300", "--max-colours", "4"]);
    // Body over the limit, announced by Content-Length.
    let big = format!("{{\"rgb\": [{}]}}", vec!["[0.5,0.5,0.5]"; 30].join(","));
    assert!(big.len() > 300);
    let d = request(
        s.addr,
        "POST",
        UPLIFT,
        &[("Content-Type", "application/json")],
        Some(big.as_bytes()),
    )
    .problem(413, "body-too-large");
    assert!(d.contains("300 bytes"), "{d}");
    // Body over the limit, streamed in chunks without a length.
    let mut st = connect(s.addr);
    let h = "POST /v1/models/tiny/uplift HTTP/1.1\r\nHost: x\r\nConnection: close\r\nContent-Type: application/json\r\nTransfer-Encoding: chunked\r\n\r\n";
    let mut msg = h.as_bytes().to_vec();
    for part in big.as_bytes().chunks(100) {
        msg.extend_from_slice(format!("{:x}\r\n", part.len()).as_bytes());
        msg.extend_from_slice(part);
        msg.extend_from_slice(b"\r\n");
    }
    msg.extend_from_slice(b"0\r\n\r\n");
    let _ = st.write_all(&msg);
    read_response(st).problem(413, "body-too-large");
    // Colours over --max-colours (body under the size limit).
    let five = json!({"rgb": [[0,0,0],[0,0,0],[0,0,0],[0,0,0],[0,0,0]], "encoding": "linear"});
    let d = s.post_json(UPLIFT, &five).problem(413, "too-many-colours");
    assert_eq!(
        d,
        "rgb has 5 colours; at most 4 are allowed per request (--max-colours)"
    );
    // Four colours pass, but not on a grid of more samples than 4 × 81.
    let four = json!({"rgb": [[0,0,0],[0,0,0],[0,0,0],[0,0,0]], "encoding": "linear"});
    assert_eq!(s.post_json(UPLIFT, &four).status, 200);
    let fine = json!({"rgb": [[0,0,0],[0,0,0],[0,0,0],[0,0,0]], "wavelengths": {"start": 380, "end": 780, "step": 1}});
    let d = s.post_json(UPLIFT, &fine).problem(413, "too-many-colours");
    assert!(d.contains("1604 samples") && d.contains("324"), "{d}");
    // Still healthy.
    assert_eq!(s.get("/healthz").status, 200);
}

#[test]
fn concurrency_limit_sheds_load_but_not_health() {
    let s = Server::tiny(&["--max-concurrent", "1"]);
    let body = padded_body(200);
    // One request in flight: head sent, body incomplete.
    let mut slow = start_partial(s.addr, UPLIFT, &body, 50);
    std::thread::sleep(Duration::from_millis(300));
    let r = s.get("/v1/models");
    let d = r.problem(503, "overloaded");
    assert!(d.contains("--max-concurrent"), "{d}");
    assert_eq!(r.header("retry-after"), Some("1"));
    s.get("/v1/models/tiny/uplift?rgb=0,0,0")
        .problem(503, "overloaded");
    // Health, readiness and metrics are not limited.
    assert_eq!(s.get("/healthz").status, 200);
    assert_eq!(s.get("/readyz").status, 200);
    assert_eq!(s.get("/metrics").status, 200);
    // The slow request completes normally, and then there is room again.
    slow.write_all(&body[50..]).expect("rest of body");
    let r = read_response(slow);
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(r.json()["spectra"].as_array().map(|a| a.len()), Some(1));
    assert_eq!(s.get("/v1/models").status, 200);
}

#[test]
fn slow_requests_time_out() {
    let s = Server::tiny(&["--timeout-ms", "300"]);
    let body = padded_body(200);
    let slow = start_partial(s.addr, UPLIFT, &body, 20);
    let start = Instant::now();
    let r = read_response(slow);
    let d = r.problem(503, "timeout");
    assert!(d.contains("--timeout-ms"), "{d}");
    assert!(
        start.elapsed() < Duration::from_secs(5),
        "{:?}",
        start.elapsed()
    );
    // Quick requests are unaffected.
    assert_eq!(s.get("/v1/models/tiny/uplift?rgb=0.5,0.5,0.5").status, 200);
}

#[test]
fn big_batches_do_not_starve_health_checks() {
    let s = Server::tiny(&["--compute-threads", "1"]);
    let addr = s.addr;
    let big = spread_colours(40_000, [101, 37, 11]);
    let body = serde_json::to_vec(&json!({"rgb": big})).expect("json");
    let load = std::thread::spawn(move || {
        let mut n = 0;
        let start = Instant::now();
        while start.elapsed() < Duration::from_millis(1500) {
            let r = request(addr, "POST", UPLIFT, &[], Some(&body));
            assert_eq!(r.status, 200);
            n += 1;
        }
        n
    });
    std::thread::sleep(Duration::from_millis(100));
    let mut worst = Duration::ZERO;
    for _ in 0..20 {
        let t = Instant::now();
        assert_eq!(s.get("/healthz").status, 200);
        worst = worst.max(t.elapsed());
        std::thread::sleep(Duration::from_millis(40));
    }
    let batches = load.join().expect("load thread");
    assert!(batches >= 1);
    assert!(
        worst < Duration::from_millis(250),
        "a health check took {worst:?} during big batches"
    );
}
