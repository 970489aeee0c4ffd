//! Texture uploads to `POST /v1/jobs` through the real `uplift-server`: streamed to disk (large
//! concurrent uploads keep the server's memory flat), bounded in number
//! (`--max-concurrent-uploads`) and in time (`--upload-timeout-ms`), and leaving no partial file.

use std::io::Write;
use std::path::Path;
use std::sync::Arc;
use std::time::{Duration, Instant};
use uplift_tests::http::{connect, head, read_response, request, start_partial};
use uplift_tests::server::Server;
use uplift_tests::Scratch;

/// The server's peak resident memory (`VmHWM`), bytes.
fn peak_rss(pid: u32) -> u64 {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).expect("proc status");
    let kb: u64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("VmHWM");
    kb * 1024
}

/// Files in the uploads directory (finished uploads and any temporaries).
fn upload_files(data: &Path) -> Vec<String> {
    std::fs::read_dir(data.join("uploads"))
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .collect()
        })
        .unwrap_or_default()
}

#[test]
#[cfg(target_os = "linux")]
fn concurrent_large_uploads_are_streamed_to_disk() {
    // The hardening issue's case: 8 concurrent uploads of 256 MiB (2 GiB through the server).
    const UPLOADS: usize = 8;
    const SIZE: usize = 256 << 20;
    let dir = Scratch::new("jobs-stream");
    let data = dir.0.join("data");
    let s = Server::tiny_jobs(
        &data,
        &[
            "--max-upload-bytes",
            "300000000",
            "--max-concurrent-uploads",
            "8",
        ],
    );
    let before = peak_rss(s.pid());
    // Not an image: each job fails when it runs, one at a time, after its upload is stored.
    let body: Arc<Vec<u8>> = Arc::new((0..SIZE).map(|i| (i % 251) as u8).collect());
    let start = Instant::now();
    let threads: Vec<_> = (0..UPLOADS)
        .map(|i| {
            let body = body.clone();
            let addr = s.addr;
            std::thread::spawn(move || {
                let path = format!("/v1/jobs?model=tiny&name=big{i}.png");
                request(
                    addr,
                    "POST",
                    &path,
                    &[("Content-Type", "application/octet-stream")],
                    Some(&body),
                )
            })
        })
        .collect();
    for t in threads {
        let r = t.join().expect("upload thread");
        assert_eq!(r.status, 202, "{}", r.text());
    }
    assert!(
        start.elapsed() < Duration::from_secs(300),
        "{:?}",
        start.elapsed()
    );
    let peak = peak_rss(s.pid());
    eprintln!(
        "peak RSS {} MB before, {} MB after {UPLOADS} concurrent {} MiB uploads",
        before >> 20,
        peak >> 20,
        SIZE >> 20
    );
    assert!(
        peak <= 400 << 20,
        "peak RSS {} MB after {UPLOADS} concurrent uploads of {} MiB",
        peak >> 20,
        SIZE >> 20
    );
}

#[test]
fn uploads_are_bounded_in_number_and_time() {
    let dir = Scratch::new("jobs-slow");
    let data = dir.0.join("data");
    let s = Server::tiny_jobs(
        &data,
        &[
            "--max-concurrent-uploads",
            "2",
            "--upload-timeout-ms",
            "3000",
            "--min-upload-rate",
            "0",
        ],
    );
    let body = vec![1u8; 10_000];
    let path = "/v1/jobs?model=tiny&name=slow.png";
    // Two uploads that stall after 100 bytes hold both slots.
    let a = start_partial(s.addr, path, &body, 100);
    let b = start_partial(s.addr, path, &body, 100);
    std::thread::sleep(Duration::from_millis(300));
    // A third is refused at once.
    let mut c = connect(s.addr);
    c.write_all(head("POST", path, &[], Some(body.len())).as_bytes())
        .expect("head");
    let _ = c.write_all(&body);
    let r = read_response(c);
    let d = r.problem(503, "overloaded");
    assert!(d.contains("--max-concurrent-uploads"), "{d}");
    assert_eq!(r.header("retry-after"), Some("1"));
    // The stalled ones time out (408: the client's body, not the server, is slow), and leave
    // no partial file behind.
    for stalled in [a, b] {
        let r = read_response(stalled);
        let d = r.problem(408, "upload-too-slow");
        assert!(d.contains("--upload-timeout-ms"), "{d}");
    }
    let start = Instant::now();
    while !upload_files(&data).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{:?}",
            upload_files(&data)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // The slots are free again.
    let r = request(
        s.addr,
        "POST",
        path,
        &[("Content-Type", "application/octet-stream")],
        Some(&body),
    );
    assert_eq!(r.status, 202, "{}", r.text());
}

#[test]
fn a_trickling_upload_is_cut_by_the_least_pace_and_a_steady_one_kept() {
    let dir = Scratch::new("jobs-pace");
    let data = dir.0.join("data");
    // 1,000 bytes/s over windows of 400 ms; the overall limit far away.
    let s = Server::tiny_jobs(
        &data,
        &[
            "--max-concurrent-uploads",
            "1",
            "--upload-timeout-ms",
            "60000",
            "--min-upload-rate",
            "1000",
            "--upload-rate-window-ms",
            "400",
        ],
    );
    let path = "/v1/jobs?model=tiny&name=slow.png";
    let body = vec![1u8; 10_000];
    // 100 bytes, then nothing: cut after the grace window and one more, not after 60 s.
    let started = Instant::now();
    let stalled = start_partial(s.addr, path, &body, 100);
    let r = read_response(stalled);
    let d = r.problem(408, "upload-too-slow");
    assert!(
        d.contains("--min-upload-rate") && d.contains("0 bytes in 400 ms"),
        "{d}"
    );
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "{:?}",
        started.elapsed()
    );
    // Its one slot is free again, and its partial file gone.
    let start = Instant::now();
    while !upload_files(&data).is_empty() {
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "{:?}",
            upload_files(&data)
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // A steady upload, 500 bytes every 100 ms (5× the pace) for about 2 s: kept.
    let mut c = connect(s.addr);
    c.write_all(head("POST", path, &[], Some(body.len())).as_bytes())
        .expect("head");
    for piece in body.chunks(500) {
        c.write_all(piece).expect("piece");
        std::thread::sleep(Duration::from_millis(100));
    }
    let r = read_response(c);
    assert_eq!(r.status, 202, "{}", r.text());
}

/// A connection to `addr` from the loopback address `from` (Linux answers all of 127/8).
fn connect_from(from: &str, addr: std::net::SocketAddr) -> std::net::TcpStream {
    use socket2::{Domain, Socket, Type};
    let s = Socket::new(Domain::IPV4, Type::STREAM, None).expect("socket");
    let local: std::net::SocketAddr = format!("{from}:0").parse().expect("address");
    s.bind(&local.into()).expect("bind");
    s.connect(&addr.into()).expect("connect");
    let s: std::net::TcpStream = s.into();
    s.set_read_timeout(Some(Duration::from_secs(60)))
        .expect("timeout");
    s
}

#[test]
fn one_client_holds_at_most_its_share_of_the_upload_slots() {
    let dir = Scratch::new("jobs-share");
    let data = dir.0.join("data");
    let s = Server::tiny_jobs(
        &data,
        &[
            "--max-concurrent-uploads",
            "3",
            "--max-uploads-per-client",
            "1",
            // Long enough for the other client's upload on a machine busy with builds (3 s
            // was not, once, in CI's copy: its 10 kB took longer to be stored).
            "--upload-timeout-ms",
            "8000",
            "--min-upload-rate",
            "0",
        ],
    );
    let path = "/v1/jobs?model=tiny&name=share.png";
    let body = vec![1u8; 10_000];
    // One client's upload stalls and holds its one slot...
    let mut stalled = connect_from("127.0.0.1", s.addr);
    stalled
        .write_all(head("POST", path, &[], Some(body.len())).as_bytes())
        .expect("head");
    stalled.write_all(&body[..100]).expect("part");
    std::thread::sleep(Duration::from_millis(300));
    // ...so its second is refused, naming the share,
    let mut again = connect_from("127.0.0.1", s.addr);
    again
        .write_all(head("POST", path, &[], Some(body.len())).as_bytes())
        .expect("head");
    let _ = again.write_all(&body);
    let r = read_response(again);
    let d = r.problem(503, "overloaded");
    assert!(d.contains("--max-uploads-per-client"), "{d}");
    // while another client still gets a slot.
    let mut other = connect_from("127.0.0.2", s.addr);
    other
        .write_all(head("POST", path, &[], Some(body.len())).as_bytes())
        .expect("head");
    other.write_all(&body).expect("body");
    let r = read_response(other);
    assert_eq!(r.status, 202, "{}", r.text());
    // The stalled one ends by its timeout, and gives its slot back.
    read_response(stalled).problem(408, "upload-too-slow");
    let r = request(s.addr, "POST", path, &[], Some(&body));
    assert_eq!(r.status, 202, "{}", r.text());
}
