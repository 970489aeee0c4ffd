//! A minimal HTTP/1.1 client over `TcpStream`, enough for the whole-flow tests: one request per
//! connection, partial bodies, every answer checked to carry a matching `Content-Length`, and
//! RFC 9457 problems checked.

use serde_json::{json, Value};
use std::io::{Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::time::Duration;

/// An answer: status, headers (names lower-cased), body.
#[derive(Debug)]
pub struct Resp {
    /// Status code.
    pub status: u16,
    /// Headers in order, names lower-cased.
    pub headers: Vec<(String, String)>,
    /// The body.
    pub body: Vec<u8>,
}

impl Resp {
    /// The first value of header `name`.
    pub fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    /// The body as JSON (panics with the body when it is not).
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body)
            .unwrap_or_else(|e| panic!("body is not JSON ({e}): {}", self.text()))
    }

    /// The body as text.
    pub fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }

    /// Asserts an RFC 9457 problem with this status and slug (and every member the service
    /// writes); returns its detail.
    pub fn problem(&self, status: u16, slug: &str) -> String {
        assert_eq!(self.status, status, "status; body {}", self.text());
        assert_eq!(
            self.header("content-type"),
            Some("application/problem+json"),
            "{}",
            self.text()
        );
        let p = self.json();
        assert_eq!(p["type"], format!("urn:uplift:problem:{slug}"), "{p}");
        assert_eq!(p["status"], status, "{p}");
        assert!(p["title"].as_str().is_some_and(|t| !t.is_empty()), "{p}");
        assert!(
            p["instance"].as_str().is_some_and(|t| t.starts_with('/')),
            "{p}"
        );
        assert_eq!(p["request_id"].as_str(), self.header("x-request-id"), "{p}");
        p["detail"].as_str().expect("detail").to_string()
    }
}

/// A connection with a 60 s read timeout.
pub fn connect(addr: SocketAddr) -> TcpStream {
    let s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(60)))
        .expect("timeout");
    s
}

/// A request head (`Connection: close`), with `Content-Length` when `len` is given.
pub fn head(method: &str, path: &str, headers: &[(&str, &str)], len: Option<usize>) -> String {
    let mut h = format!("{method} {path} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n");
    for (k, v) in headers {
        h.push_str(&format!("{k}: {v}\r\n"));
    }
    if let Some(n) = len {
        h.push_str(&format!("Content-Length: {n}\r\n"));
    }
    h.push_str("\r\n");
    h
}

/// Reads an answer to its end (the server closes the connection).
pub fn read_response(mut s: TcpStream) -> Resp {
    let mut raw = Vec::new();
    let _ = s.read_to_end(&mut raw);
    parse_response(&raw)
}

/// Parses a raw answer, asserting it is not chunked and its `Content-Length` is right.
pub fn parse_response(raw: &[u8]) -> Resp {
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .unwrap_or_else(|| panic!("no header end in {:?}", String::from_utf8_lossy(raw)));
    let head = String::from_utf8_lossy(&raw[..split]).into_owned();
    let mut lines = head.split("\r\n");
    let status: u16 = lines
        .next()
        .and_then(|l| l.split(' ').nth(1))
        .and_then(|c| c.parse().ok())
        .expect("status code");
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| l.split_once(':'))
        .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
        .collect();
    let r = Resp {
        status,
        headers,
        body: raw[split + 4..].to_vec(),
    };
    assert_ne!(
        r.header("transfer-encoding"),
        Some("chunked"),
        "responses have a Content-Length"
    );
    if let Some(n) = r.header("content-length") {
        assert_eq!(
            n.parse::<usize>().ok(),
            Some(r.body.len()),
            "Content-Length matches the body"
        );
    }
    r
}

/// Sends one request and reads the answer. A body the server cuts short (an early 413) is
/// not an error: the answer says what happened.
pub fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: Option<&[u8]>,
) -> Resp {
    let mut s = connect(addr);
    s.write_all(head(method, path, headers, body.map(|b| b.len())).as_bytes())
        .expect("send head");
    if let Some(b) = body {
        let _ = s.write_all(b);
    }
    read_response(s)
}

/// Little-endian `f32` values.
pub fn le_f32s(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

/// Sends a POST head announcing `total` body bytes and the first `sent` bytes of `body`.
pub fn start_partial(addr: SocketAddr, path: &str, body: &[u8], sent: usize) -> TcpStream {
    let mut s = connect(addr);
    let h = head(
        "POST",
        path,
        &[("Content-Type", "application/json")],
        Some(body.len()),
    );
    s.write_all(h.as_bytes()).expect("send head");
    s.write_all(&body[..sent]).expect("send part");
    s.flush().expect("flush");
    s
}

/// A JSON body of exactly `len` bytes (padded with spaces) asking for one colour.
pub fn padded_body(len: usize) -> Vec<u8> {
    let mut b = serde_json::to_vec(&json!({"rgb": [[0.25, 0.5, 0.75]]})).expect("json");
    assert!(b.len() <= len);
    b.resize(len, b' ');
    b
}

/// A JSON array of numbers as `f32`s.
pub fn f32s(v: &Value) -> Vec<f32> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number") as f32)
        .collect()
}
