//! `uplift-server`'s connections: idle, slowloris and idle keep-alive connections are closed by
//! the header-read and keep-alive timeouts while the service keeps answering, and connections
//! past `--max-connections` wait until one closes; requests hyper cannot parse are answered with
//! problem documents too.

use std::io::{ErrorKind, Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};
use uplift_tests::http::{connect, parse_response, request};
use uplift_tests::server::Server;

/// True once the server has closed `s` (end of stream or reset); false while it stays open.
fn closed(s: &mut TcpStream) -> bool {
    s.set_nonblocking(true).expect("non-blocking");
    let mut buf = [0u8; 256];
    let shut = match s.read(&mut buf) {
        Ok(0) => true,
        Ok(_) => false,
        Err(e) => !matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut),
    };
    s.set_nonblocking(false).expect("blocking");
    shut
}

/// Reads one answer with a `Content-Length` off a kept-alive connection; returns its status.
fn read_kept_alive(s: &mut TcpStream) -> u16 {
    s.set_read_timeout(Some(Duration::from_secs(10)))
        .expect("timeout");
    let mut raw = Vec::new();
    let mut buf = [0u8; 4096];
    loop {
        let n = s.read(&mut buf).expect("read answer");
        assert!(n > 0, "closed before the answer ended");
        raw.extend_from_slice(&buf[..n]);
        if let Some(end) = raw.windows(4).position(|w| w == b"\r\n\r\n") {
            let head = String::from_utf8_lossy(&raw[..end]).to_ascii_lowercase();
            let len: usize = head
                .lines()
                .find_map(|l| l.strip_prefix("content-length:"))
                .and_then(|v| v.trim().parse().ok())
                .expect("content-length");
            if raw.len() >= end + 4 + len {
                return head
                    .split(' ')
                    .nth(1)
                    .and_then(|c| c.parse().ok())
                    .expect("status");
            }
        }
    }
}

#[test]
fn idle_slow_and_kept_alive_connections_are_closed_while_the_service_answers() {
    let s = Server::tiny(&[
        "--header-read-timeout-ms",
        "8000",
        "--keep-alive-timeout-ms",
        "3000",
    ]);
    let addr = s.addr;
    // Many connections that never send a byte.
    let mut idle: Vec<TcpStream> = (0..2000).map(|_| connect(addr)).collect();
    // One that answered a request and is kept alive.
    let mut kept = connect(addr);
    kept.write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\n\r\n")
        .expect("send");
    assert_eq!(read_kept_alive(&mut kept), 200);
    // A slowloris: a header line every 200 ms, never finishing the head.
    let slowloris = std::thread::spawn(move || {
        let mut c = connect(addr);
        let start = Instant::now();
        let _ = c.write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\n");
        while start.elapsed() < Duration::from_secs(25) {
            std::thread::sleep(Duration::from_millis(200));
            if c.write_all(b"X-Slow: 1\r\n").is_err() || closed(&mut c) {
                return Some(start.elapsed());
            }
        }
        None
    });

    // With all of them open, the service answers (the slowest answer is printed; the bound
    // asserted is loose, for a shared machine).
    let mut slowest = Duration::ZERO;
    for _ in 0..10 {
        for path in [
            "/healthz",
            "/v1/models/tiny/uplift?rgb=0.2,0.4,0.6&encoding=srgb",
        ] {
            let t = Instant::now();
            let r = s.get(path);
            assert_eq!(r.status, 200, "{}", r.text());
            slowest = slowest.max(t.elapsed());
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    eprintln!("2,000 idle connections and a slowloris open: slowest answer {slowest:?}");
    assert!(slowest < Duration::from_secs(2), "{slowest:?}");
    let open_now = idle.iter_mut().map(closed).filter(|c| !c).count();
    assert!(
        open_now > 1900,
        "idle connections are kept until the header-read timeout: {open_now} open"
    );

    // Then the timeouts close every one of them.
    let start = Instant::now();
    loop {
        idle.retain_mut(|c| !closed(c));
        let kept_closed = closed(&mut kept);
        if idle.is_empty() && kept_closed {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(20),
            "{} idle connections still open, kept-alive closed: {kept_closed}",
            idle.len()
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let took = slowloris.join().expect("slowloris thread");
    assert!(
        took.is_some(),
        "the slowloris connection was still open after 25 s"
    );
    // And the service still answers afterwards.
    assert_eq!(s.get("/healthz").status, 200);
}

#[test]
fn connections_past_the_cap_wait_until_one_closes() {
    let s = Server::tiny(&["--max-connections", "8"]);
    std::thread::sleep(Duration::from_millis(200));
    let mut idle: Vec<TcpStream> = (0..8).map(|_| connect(s.addr)).collect();
    std::thread::sleep(Duration::from_millis(200));
    // The ninth connects (the kernel's backlog) but is not served while eight are open.
    let mut ninth = connect(s.addr);
    ninth
        .write_all(b"GET /healthz HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n")
        .expect("send");
    ninth
        .set_read_timeout(Some(Duration::from_millis(1000)))
        .expect("timeout");
    let mut buf = [0u8; 64];
    match ninth.read(&mut buf) {
        Err(e) if matches!(e.kind(), ErrorKind::WouldBlock | ErrorKind::TimedOut) => {}
        other => panic!("the ninth connection was served past --max-connections 8: {other:?}"),
    }
    // One closes: the ninth is served.
    drop(idle.pop());
    ninth
        .set_read_timeout(Some(Duration::from_secs(10)))
        .expect("timeout");
    let mut raw = Vec::new();
    let _ = ninth.read_to_end(&mut raw);
    assert!(
        raw.starts_with(b"HTTP/1.1 200"),
        "{:?}",
        String::from_utf8_lossy(&raw)
    );
    drop(idle);
    assert_eq!(request(s.addr, "GET", "/healthz", &[], None).status, 200);
}

/// Sends raw bytes on a new connection and reads until the server closes it.
fn raw_exchange(addr: std::net::SocketAddr, bytes: &[u8]) -> Vec<u8> {
    let mut s = connect(addr);
    s.set_read_timeout(Some(Duration::from_secs(20)))
        .expect("timeout");
    // A server that answers before reading everything may reset the rest: not an error here.
    let _ = s.write_all(bytes);
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    raw
}

#[test]
fn requests_hyper_cannot_parse_get_problem_documents() {
    let s = Server::tiny(&[]);
    let many_headers: String = (0..200).map(|i| format!("X-H{i}: v\r\n")).collect();
    let cases: Vec<(&str, Vec<u8>, u16, &str)> = vec![
        (
            "a NUL byte in a header",
            b"GET /healthz HTTP/1.1\r\nHost: x\r\nX-Bad: a\x00b\r\n\r\n".to_vec(),
            400,
            "malformed-request",
        ),
        (
            "two differing Content-Length headers",
            b"POST /v1/models/default/uplift HTTP/1.1\r\nHost: x\r\nContent-Length: 3\r\nContent-Length: 5\r\n\r\nabc"
                .to_vec(),
            400,
            "malformed-request",
        ),
        (
            "200 headers",
            format!("GET /healthz HTTP/1.1\r\nHost: x\r\n{many_headers}\r\n").into_bytes(),
            431,
            "headers-too-large",
        ),
        (
            "a 2 MB header",
            format!("GET /healthz HTTP/1.1\r\nHost: x\r\nX-Big: {}\r\n\r\n", "a".repeat(2 << 20))
                .into_bytes(),
            431,
            "headers-too-large",
        ),
        (
            "a 70 kB URI",
            format!("GET /{} HTTP/1.1\r\nHost: x\r\n\r\n", "a".repeat(70_000)).into_bytes(),
            414,
            "uri-too-long",
        ),
    ];
    for (what, bytes, status, slug) in cases {
        let raw = raw_exchange(s.addr, &bytes);
        assert!(!raw.is_empty(), "{what}: no answer");
        let r = parse_response(&raw);
        assert_eq!(r.status, status, "{what}: {}", r.text());
        assert_eq!(
            r.header("content-type"),
            Some("application/problem+json"),
            "{what}"
        );
        assert_eq!(r.header("connection"), Some("close"), "{what}");
        let p = r.json();
        assert_eq!(
            p["type"],
            format!("urn:uplift:problem:{slug}"),
            "{what}: {p}"
        );
        assert_eq!(p["status"], status, "{what}: {p}");
        assert!(
            p["detail"].as_str().is_some_and(|d| !d.is_empty()),
            "{what}"
        );
        assert_eq!(p["request_id"].as_str(), r.header("x-request-id"), "{what}");
    }
    // A good request answered before a bad one on the same connection keeps its own answer.
    let raw = raw_exchange(
        s.addr,
        b"GET /healthz HTTP/1.1\r\nHost: x\r\n\r\nGET /he\x00 HTTP/1.1\r\n\r\n",
    );
    let text = String::from_utf8_lossy(&raw);
    assert!(text.starts_with("HTTP/1.1 200 OK\r\n"), "{text}");
    let second = text.find("HTTP/1.1 400").expect("the second answer");
    let r = parse_response(&raw[second..]);
    assert_eq!(r.json()["type"], "urn:uplift:problem:malformed-request");
    assert_eq!(request(s.addr, "GET", "/healthz", &[], None).status, 200);
}
