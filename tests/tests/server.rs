//! `uplift-server` as pipelines use it: the real binary on an ephemeral port, every route, every
//! documented error, the limits, the bearer token, background loading of the default model, and
//! graceful shutdown with a request in flight.
//!
//! A small model (depth 3, a few CIE test colours) is fitted once per run through the library;
//! the HTTP client is a few lines over `TcpStream` so tests can also send partial bodies.

use integration_tests::{binary, Scratch};
use octree::spectrum::{WavelengthGrid, N_SAMPLES};
use octree::{Encoding, FitConfig, Model};
use serde_json::{json, Value};
use std::io::{BufRead, BufReader, Read, Write};
use std::net::{SocketAddr, TcpStream};
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

// ---------------------------------------------------------------------------------------------
// Fixture model
// ---------------------------------------------------------------------------------------------

struct Fixture {
    _dir: Scratch,
    path: PathBuf,
    model: Model,
}

/// Fitted once per run: base depth 3 with TCS01–TCS04 as constraints.
fn fixture() -> &'static Fixture {
    static F: OnceLock<Fixture> = OnceLock::new();
    F.get_or_init(|| {
        let dir = Scratch::new("server-model");
        let (all, _) = formats::builtin("tcs").expect("built-in tcs");
        let constraints: Vec<_> = all.into_iter().take(4).collect();
        let config = FitConfig {
            base_depth: 3,
            ..Default::default()
        };
        let model = Model::fit(&config, &constraints, &|_, _, _| {}).expect("fit");
        let path = dir.0.join("tiny.uplift");
        model.save(&path).expect("save");
        let model = Model::load(&path).expect("reload");
        Fixture {
            _dir: dir,
            path,
            model,
        }
    })
}

/// The library's answer, for comparison.
fn expected(rgb: [f64; 3], encoding: Option<Encoding>) -> ([f32; N_SAMPLES], Option<String>) {
    let m = &fixture().model;
    let mut out = [0f32; N_SAMPLES];
    let lin = match encoding {
        Some(e) => rgb.map(|v| e.to_linear(v)),
        None => rgb,
    };
    let hit = m.uplift(lin, &mut out);
    (
        out,
        hit.constraint
            .and_then(|k| m.constraint_name(k))
            .map(String::from),
    )
}

fn expected_srgb8(q: [u8; 3]) -> ([f32; N_SAMPLES], Option<String>) {
    let m = &fixture().model;
    let mut out = [0f32; N_SAMPLES];
    let hit = m.uplift_srgb8(q, &mut out);
    (
        out,
        hit.constraint
            .and_then(|k| m.constraint_name(k))
            .map(String::from),
    )
}

// ---------------------------------------------------------------------------------------------
// Server process
// ---------------------------------------------------------------------------------------------

struct Server {
    child: Child,
    addr: SocketAddr,
    stderr: PathBuf,
    _dir: Scratch,
}

impl Server {
    /// Starts `uplift-server` with `args` (plus `--listen 127.0.0.1:0`) and `env`, and waits for
    /// its `listening on ADDR` line.
    fn start(args: &[&str], env: &[(&str, &str)]) -> Server {
        let dir = Scratch::new("server");
        let stderr = dir.0.join("stderr.log");
        let mut cmd = Command::new(binary("uplift-server"));
        let has_listen = env.iter().any(|(k, _)| *k == "UPLIFT_LISTEN");
        if !has_listen {
            cmd.args(["--listen", "127.0.0.1:0"]);
        }
        cmd.args(args);
        for (k, _) in std::env::vars() {
            if k.starts_with("UPLIFT_") || k == "RUST_LOG" {
                cmd.env_remove(k);
            }
        }
        cmd.envs(env.iter().copied());
        cmd.stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(&stderr).expect("stderr file"));
        let mut child = cmd.spawn().expect("spawn uplift-server");
        let stdout = child.stdout.take().expect("stdout");
        let mut line = String::new();
        BufReader::new(stdout)
            .read_line(&mut line)
            .expect("read stdout");
        let Some(addr) = line.trim().strip_prefix("listening on ") else {
            let _ = child.wait();
            panic!(
                "server did not start: stdout {line:?}, stderr:\n{}",
                std::fs::read_to_string(&stderr).unwrap_or_default()
            );
        };
        let addr: SocketAddr = addr.parse().expect("bound address");
        Server {
            child,
            addr,
            stderr,
            _dir: dir,
        }
    }

    /// A server on the fixture model (id `tiny`), ready.
    fn tiny(extra: &[&str]) -> Server {
        let path = fixture().path.to_str().expect("utf-8 path").to_string();
        let mut args = vec!["--model", path.as_str()];
        args.extend_from_slice(extra);
        let s = Server::start(&args, &[]);
        s.wait_ready(Duration::from_secs(10));
        s
    }

    fn wait_ready(&self, limit: Duration) {
        let start = Instant::now();
        loop {
            if TcpStream::connect(self.addr).is_err() {
                panic!("cannot connect to {}; stderr:\n{}", self.addr, self.log());
            }
            if self.get("/readyz").status == 200 {
                return;
            }
            assert!(
                start.elapsed() < limit,
                "not ready after {limit:?}; stderr:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn get(&self, path: &str) -> Resp {
        request(self.addr, "GET", path, &[], None)
    }

    fn post_json(&self, path: &str, body: &Value) -> Resp {
        let b = serde_json::to_vec(body).expect("json");
        request(
            self.addr,
            "POST",
            path,
            &[("Content-Type", "application/json")],
            Some(&b),
        )
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.stderr).unwrap_or_default()
    }

    fn pid(&self) -> u32 {
        self.child.id()
    }

    fn signal(&self, sig: &str) {
        let ok = Command::new("kill")
            .args([sig, &self.pid().to_string()])
            .status()
            .expect("run kill");
        assert!(ok.success(), "kill {sig} failed");
    }

    /// Waits for the process to exit (at most `limit`).
    fn wait_exit(&mut self, limit: Duration) -> ExitStatus {
        let start = Instant::now();
        loop {
            if let Some(status) = self.child.try_wait().expect("try_wait") {
                return status;
            }
            assert!(
                start.elapsed() < limit,
                "server still running after {limit:?}; stderr:\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

// ---------------------------------------------------------------------------------------------
// Minimal HTTP/1.1 client
// ---------------------------------------------------------------------------------------------

#[derive(Debug)]
struct Resp {
    status: u16,
    headers: Vec<(String, String)>,
    body: Vec<u8>,
}

impl Resp {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(name))
            .map(|(_, v)| v.as_str())
    }

    fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|e| {
            panic!(
                "body is not JSON ({e}): {}",
                String::from_utf8_lossy(&self.body)
            )
        })
    }

    fn text(&self) -> String {
        String::from_utf8_lossy(&self.body).into_owned()
    }

    /// Asserts an RFC 9457 problem with this status and slug; returns its detail.
    fn problem(&self, status: u16, slug: &str) -> String {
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

fn connect(addr: SocketAddr) -> TcpStream {
    let s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(30)))
        .expect("timeout");
    s
}

fn head(method: &str, path: &str, headers: &[(&str, &str)], len: Option<usize>) -> String {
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

fn read_response(mut s: TcpStream) -> Resp {
    let mut raw = Vec::new();
    s.read_to_end(&mut raw).expect("read response");
    parse_response(&raw)
}

fn parse_response(raw: &[u8]) -> Resp {
    let split = raw
        .windows(4)
        .position(|w| w == b"\r\n\r\n")
        .unwrap_or_else(|| panic!("no header end in {raw:?}"));
    let head = String::from_utf8_lossy(&raw[..split]).into_owned();
    let mut lines = head.split("\r\n");
    let status_line = lines.next().expect("status line");
    let status: u16 = status_line
        .split(' ')
        .nth(1)
        .and_then(|s| s.parse().ok())
        .expect("status code");
    let headers: Vec<(String, String)> = lines
        .filter_map(|l| {
            l.split_once(':')
                .map(|(k, v)| (k.trim().to_ascii_lowercase(), v.trim().to_string()))
        })
        .collect();
    let body = raw[split + 4..].to_vec();
    let r = Resp {
        status,
        headers,
        body,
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

fn request(
    addr: SocketAddr,
    method: &str,
    path: &str,
    headers: &[(&str, &str)],
    body: Option<&[u8]>,
) -> Resp {
    let mut s = connect(addr);
    let mut msg = head(method, path, headers, body.map(|b| b.len())).into_bytes();
    if let Some(b) = body {
        msg.extend_from_slice(b);
    }
    s.write_all(&msg).expect("send request");
    read_response(s)
}

/// Sends a POST head announcing `total` body bytes and the first `sent` bytes of `body`.
fn start_partial(addr: SocketAddr, path: &str, body: &[u8], sent: usize) -> TcpStream {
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
fn padded_body(len: usize) -> Vec<u8> {
    let mut b = serde_json::to_vec(&json!({"rgb": [[0.25, 0.5, 0.75]]})).expect("json");
    assert!(b.len() <= len);
    b.resize(len, b' ');
    b
}

fn f32s(v: &Value) -> Vec<f32> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number") as f32)
        .collect()
}

fn le_f32s(b: &[u8]) -> Vec<f32> {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect()
}

const UPLIFT: &str = "/v1/models/tiny/uplift";

// ---------------------------------------------------------------------------------------------
// Tests
// ---------------------------------------------------------------------------------------------

#[test]
fn routes_answer_like_the_library() {
    let fx = fixture();
    // A second model from --models-dir, with its own id.
    let dir = Scratch::new("server-models-dir");
    std::fs::copy(&fx.path, dir.0.join("second.uplift")).expect("copy model");
    std::fs::write(dir.0.join("notes.txt"), "not a model").expect("write");
    let path = fx.path.to_str().expect("utf-8");
    let s = Server::start(
        &[
            "--model",
            path,
            "--models-dir",
            dir.0.to_str().expect("utf-8"),
            "--log-json",
        ],
        &[("RUST_LOG", "info,server=debug")],
    );
    s.wait_ready(Duration::from_secs(10));

    // Health and readiness.
    let r = s.get("/healthz");
    assert_eq!((r.status, r.json()), (200, json!({"status": "ok"})));
    let r = s.get("/readyz");
    assert_eq!(r.status, 200);
    assert_eq!(r.json()["models"], json!(["tiny", "second"]));

    // Models.
    let r = s.get("/v1/models");
    assert_eq!(r.status, 200);
    let list = r.json();
    let models = list["models"].as_array().expect("models");
    assert_eq!(models.len(), 2);
    let summary = fx.model.summary();
    let tiny = &models[0];
    assert_eq!(tiny["id"], "tiny");
    assert_eq!(tiny["default"], true);
    assert_eq!(tiny["file"], "tiny.uplift");
    assert_eq!(tiny["gamut"], "srgb");
    assert_eq!(tiny["base_cells"], 8);
    assert_eq!(tiny["constraints"], summary.constraints);
    assert_eq!(tiny["nodes"], summary.nodes);
    assert_eq!(
        tiny["bytes"]["cached_spectra"],
        summary.bytes.cached_spectra
    );
    assert!(tiny["report"]["constraints_kept"].is_number(), "{tiny}");
    assert_eq!(models[1]["id"], "second");
    assert_eq!(models[1]["default"], false);
    let detail = s.get("/v1/models/tiny").json();
    let names: Vec<&str> = fx
        .model
        .constraints()
        .iter()
        .map(|c| c.name.as_str())
        .collect();
    assert_eq!(detail["constraint_names"], json!(names));
    assert_eq!(detail["nodes"], summary.nodes);
    assert_eq!(
        s.get("/v1/models/default").json()["id"],
        "tiny",
        "`default` names the first model"
    );

    // Single colour, each encoding, against the library.
    let r = s.get("/v1/models/tiny/uplift?rgb=0.2,0.4,0.6");
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(r.header("content-type"), Some("application/json"));
    let v = r.json();
    assert_eq!(v["model"], "tiny");
    assert_eq!(v["wavelengths"].as_array().map(|a| a.len()), Some(81));
    assert_eq!(v["wavelengths"][0], 380.0);
    assert_eq!(v["wavelengths"][80], 780.0);
    let (want, hit) = expected([0.2, 0.4, 0.6], Some(Encoding::Srgb));
    assert_eq!(f32s(&v["spectra"][0]), want.to_vec());
    assert_eq!(v["constraints"], json!([hit]));
    let v = s
        .get("/v1/models/tiny/uplift?rgb=0.2,0.4,0.6&encoding=linear")
        .json();
    assert_eq!(
        f32s(&v["spectra"][0]),
        expected([0.2, 0.4, 0.6], None).0.to_vec()
    );
    let v = s
        .get("/v1/models/default/uplift?rgb=51,102,153&encoding=srgb8")
        .json();
    assert_eq!(
        f32s(&v["spectra"][0]),
        expected_srgb8([51, 102, 153]).0.to_vec()
    );
    assert_eq!(v["model"], "tiny");

    // Resampled grid.
    let v = s
        .get("/v1/models/tiny/uplift?rgb=0.2,0.4,0.6&wavelengths=400:700:10")
        .json();
    let grid = WavelengthGrid::new(400.0, 700.0, 10.0).expect("grid");
    let mut want_rs = Vec::new();
    grid.resample_into(
        &expected([0.2, 0.4, 0.6], Some(Encoding::Srgb)).0,
        &mut want_rs,
    );
    assert_eq!(f32s(&v["spectra"][0]), want_rs);
    assert_eq!(v["wavelengths"].as_array().map(|a| a.len()), Some(31));

    // Batch with a constraint's own colour: reported by name.
    let k = 1u32;
    let p = fx
        .model
        .constraint_rgb(k)
        .expect("constraint rgb")
        .to_array();
    let name = fx.model.constraint_name(k).expect("name");
    let colours = [[0.1, 0.2, 0.3], p, [1.0, 1.0, 1.0], [0.0, 0.0, 0.0]];
    let body = json!({"rgb": colours, "encoding": "linear"});
    let r = s.post_json(UPLIFT, &body);
    assert_eq!(r.status, 200, "{}", r.text());
    let v = r.json();
    assert_eq!(v["spectra"].as_array().map(|a| a.len()), Some(4));
    for (i, c) in colours.iter().enumerate() {
        let (want, hit) = expected(*c, None);
        assert_eq!(f32s(&v["spectra"][i]), want.to_vec(), "colour {i}");
        assert_eq!(v["constraints"][i], json!(hit), "colour {i}");
    }
    assert_eq!(
        v["constraints"][1], name,
        "the constraint's RGB falls in its voxel"
    );
    let measured = &fx.model.constraints()[k as usize];
    let got = f32s(&v["spectra"][1]);
    let spectrum = measured.representation.spectrum().expect("stored spectrum");
    let worst = got
        .iter()
        .zip(spectrum.iter())
        .map(|(a, b)| (*a as f64 - b).abs())
        .fold(0.0, f64::max);
    assert!(
        worst < 0.02,
        "the constraint's spectrum comes back at its RGB (worst {worst})"
    );

    // Binary rows, equal to the JSON ones.
    let b = serde_json::to_vec(&body).expect("json");
    let r = request(
        s.addr,
        "POST",
        UPLIFT,
        &[
            ("Content-Type", "application/json"),
            ("Accept", "application/octet-stream"),
        ],
        Some(&b),
    );
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(r.header("content-type"), Some("application/octet-stream"));
    assert_eq!(r.header("x-spectrum-rows"), Some("4"));
    assert_eq!(r.header("x-spectrum-samples"), Some("81"));
    assert_eq!(r.header("x-wavelengths"), Some("380:780:5"));
    assert_eq!(r.header("x-model"), Some("tiny"));
    assert_eq!(r.header("x-constraint-hits"), Some("1"));
    assert_eq!(r.body.len(), 4 * 81 * 4);
    let rows = le_f32s(&r.body);
    for (i, c) in colours.iter().enumerate() {
        assert_eq!(
            &rows[i * 81..(i + 1) * 81],
            &expected(*c, None).0[..],
            "binary row {i}"
        );
    }
    // Binary with a custom grid and the GET form.
    let r = request(
        s.addr,
        "GET",
        "/v1/models/tiny/uplift?rgb=0.2,0.4,0.6&wavelengths=400:700:10",
        &[("Accept", "application/octet-stream")],
        None,
    );
    assert_eq!(r.header("x-wavelengths"), Some("400:700:10"));
    assert_eq!(le_f32s(&r.body), want_rs);
    // Accept preferences: JSON wins unless binary is preferred.
    let r = request(
        s.addr,
        "GET",
        "/v1/models/tiny/uplift?rgb=0,0,0",
        &[("Accept", "application/octet-stream;q=0.5, application/json")],
        None,
    );
    assert_eq!(r.header("content-type"), Some("application/json"));
    let r = request(
        s.addr,
        "GET",
        "/v1/models/tiny/uplift?rgb=0,0,0",
        &[("Accept", "text/html,*/*;q=0.8")],
        None,
    );
    assert_eq!(r.header("content-type"), Some("application/json"));

    // A large batch (computed in parallel chunks on the pool) matches colour by colour.
    let big: Vec<[f64; 3]> = (0..6000)
        .map(|i| {
            [
                (i % 17) as f64 / 16.0,
                (i % 29) as f64 / 28.0,
                (i % 7) as f64 / 6.0,
            ]
        })
        .collect();
    let b = serde_json::to_vec(&json!({"rgb": big, "encoding": "srgb"})).expect("json");
    let r = request(
        s.addr,
        "POST",
        UPLIFT,
        &[("Accept", "application/octet-stream")],
        Some(&b),
    );
    assert_eq!(r.status, 200, "{}", r.text());
    let rows = le_f32s(&r.body);
    assert_eq!(rows.len(), 6000 * 81);
    for i in [0, 1, 511, 512, 2999, 5999] {
        assert_eq!(
            &rows[i * 81..(i + 1) * 81],
            &expected(big[i], Some(Encoding::Srgb)).0[..],
            "row {i}"
        );
    }
    let r = request(s.addr, "POST", UPLIFT, &[], Some(&b));
    let v = r.json();
    assert_eq!(v["spectra"].as_array().map(|a| a.len()), Some(6000));
    assert_eq!(
        f32s(&v["spectra"][5999]),
        expected(big[5999], Some(Encoding::Srgb)).0.to_vec()
    );
    assert_eq!(v["constraints"].as_array().map(|a| a.len()), Some(6000));
    // An empty batch is answered.
    let v = s.post_json(UPLIFT, &json!({"rgb": []})).json();
    assert_eq!(
        (v["spectra"].clone(), v["constraints"].clone()),
        (json!([]), json!([]))
    );

    // Request ids: echoed, or made.
    let r = request(
        s.addr,
        "GET",
        "/healthz",
        &[("X-Request-Id", "trace-abc-123")],
        None,
    );
    assert_eq!(r.header("x-request-id"), Some("trace-abc-123"));
    let r1 = s.get("/healthz");
    let r2 = s.get("/healthz");
    let (a, b) = (
        r1.header("x-request-id").expect("id"),
        r2.header("x-request-id").expect("id"),
    );
    assert!(!a.is_empty() && a != b, "{a} {b}");
    let r = request(
        s.addr,
        "GET",
        "/v1/models/tiny/uplift?rgb=9,9,9",
        &[("X-Request-Id", "trace-err-7")],
        None,
    );
    assert_eq!(r.json()["request_id"], "trace-err-7");

    // Metrics.
    let r = s.get("/metrics");
    assert_eq!(r.status, 200);
    assert!(r
        .header("content-type")
        .is_some_and(|c| c.starts_with("text/plain")));
    let m = r.text();
    for needle in [
        "uplift_http_requests_total{method=\"GET\",route=\"/v1/models/{id}/uplift\",status=\"200\"}",
        "uplift_http_requests_total{method=\"POST\",route=\"/v1/models/{id}/uplift\",status=\"200\"}",
        "uplift_http_requests_total{method=\"GET\",route=\"/v1/models/{id}/uplift\",status=\"422\"}",
        "uplift_http_request_duration_seconds_bucket{method=\"GET\",route=\"/healthz\",status=\"200\",le=\"+Inf\"}",
        "# TYPE uplift_http_request_duration_seconds histogram",
        "uplift_http_requests_in_flight 1",
        "uplift_ready 1",
        "uplift_model_info{model=\"tiny\",gamut=\"srgb\"",
        "uplift_model_info{model=\"second\"",
    ] {
        assert!(m.contains(needle), "metrics lack {needle}:\n{m}");
    }
    let colours_line = m
        .lines()
        .find(|l| l.starts_with("uplift_colours_served_total{model=\"tiny\"}"))
        .expect("colours");
    let served: u64 = colours_line
        .rsplit(' ')
        .next()
        .and_then(|n| n.parse().ok())
        .expect("count");
    assert!(served >= 12000 + 8 + 6, "colours served {served}");
    assert!(
        m.contains("uplift_queries_served_total{model=\"tiny\"}"),
        "{m}"
    );

    // OpenAPI covers every route, body and error.
    let r = s.get("/openapi.json");
    assert_eq!(r.status, 200);
    let doc = r.json();
    assert!(
        doc["openapi"]
            .as_str()
            .is_some_and(|v| v.starts_with("3.1")),
        "{}",
        doc["openapi"]
    );
    let paths = doc["paths"].as_object().expect("paths");
    for (path, method) in [
        ("/healthz", "get"),
        ("/readyz", "get"),
        ("/metrics", "get"),
        ("/openapi.json", "get"),
        ("/v1/models", "get"),
        ("/v1/models/{id}", "get"),
        ("/v1/models/{id}/uplift", "get"),
        ("/v1/models/{id}/uplift", "post"),
    ] {
        assert!(
            paths.get(path).and_then(|p| p.get(method)).is_some(),
            "{method} {path} missing from the document"
        );
    }
    // 7 above plus /v1/jobs, /v1/jobs/{id}, /v1/jobs/{id}/artifacts/{name} (tests/jobs.rs).
    assert_eq!(paths.len(), 10);
    let post = &paths["/v1/models/{id}/uplift"]["post"];
    for code in [
        "200", "400", "401", "404", "406", "413", "415", "422", "503",
    ] {
        assert!(
            post["responses"].get(code).is_some(),
            "POST uplift documents {code}"
        );
    }
    let ok = &post["responses"]["200"]["content"];
    assert!(
        ok.get("application/json").is_some() && ok.get("application/octet-stream").is_some(),
        "{ok}"
    );
    assert!(post["responses"]["422"]["content"]
        .get("application/problem+json")
        .is_some());
    let schemas = doc["components"]["schemas"].as_object().expect("schemas");
    for name in [
        "ProblemBody",
        "UpliftRequest",
        "UpliftResponse",
        "ModelList",
        "ModelInfo",
        "ModelDetail",
        "RgbEncoding",
        "Wavelengths",
    ] {
        assert!(schemas.contains_key(name), "schema {name} missing");
    }
    assert!(doc["components"]["securitySchemes"].get("bearer").is_some());
    let get_params = paths["/v1/models/{id}/uplift"]["get"]["parameters"].to_string();
    for p in ["\"rgb\"", "\"encoding\"", "\"wavelengths\"", "\"id\""] {
        assert!(
            get_params.contains(p),
            "GET uplift documents {p}: {get_params}"
        );
    }

    // Logs are JSON lines carrying the request id.
    let log = s.log();
    let first = log.lines().next().expect("a log line");
    let parsed: Value = serde_json::from_str(first)
        .unwrap_or_else(|e| panic!("log line is not JSON ({e}): {first}"));
    assert!(parsed.get("level").is_some(), "{parsed}");
    assert!(log.contains("trace-abc-123"), "request id logged:\n{log}");
}

#[test]
fn errors_are_precise_problems() {
    let s = Server::tiny(&[]);
    let post = |body: &[u8]| {
        request(
            s.addr,
            "POST",
            UPLIFT,
            &[("Content-Type", "application/json")],
            Some(body),
        )
    };

    let d = post(b"{\"rgb\": [[0.1, 0.2").problem(400, "malformed-json");
    assert!(d.contains("EOF"), "{d}");
    let d = post(b"{rgb: 1}").problem(400, "malformed-json");
    assert!(d.contains("line 1"), "{d}");
    post(b"").problem(400, "malformed-json");

    let d = post(br#"{"rgb": [[0.1, 0.2, 0.3], [0.4, 0.5]]}"#).problem(422, "invalid-value");
    assert!(d.starts_with("rgb[1] has 2 values; expected 3"), "{d}");
    let d = post(br#"{"rgb": [[0.1, 0.2, 0.3, 0.4]]}"#).problem(422, "invalid-value");
    assert!(d.starts_with("rgb[0] has 4 values; expected 3"), "{d}");
    let d = post(br#"{"rgb": [[0,0,0],[0,0,0],[0,0,0],[0.5, 1.2, 0.3]]}"#)
        .problem(422, "invalid-value");
    assert_eq!(d, "rgb[3][1] = 1.2 lies outside [0, 1]");
    let d = post(br#"{"rgb": [[0.5, -0.25, 0.3]], "encoding": "linear"}"#)
        .problem(422, "invalid-value");
    assert_eq!(d, "rgb[0][1] = -0.25 lies outside [0, 1]");
    let d = post(br#"{"rgb": [[0.1, "red", 0.3]]}"#).problem(422, "invalid-value");
    assert!(d.contains("expected a number at rgb[0][1]"), "{d}");
    let d = post(br#"{"rgb": [[0.1, null, 0.3]]}"#).problem(422, "invalid-value");
    assert!(d.contains("rgb[0][1]"), "{d}");
    let d =
        post(br#"{"rgb": [[12, 250.5, 3]], "encoding": "srgb8"}"#).problem(422, "invalid-value");
    assert_eq!(
        d,
        "rgb[0][1] = 250.5 is not an integer in 0..=255 (encoding srgb8)"
    );
    let d = post(br#"{"rgb": [[12, 256, 3]], "encoding": "srgb8"}"#).problem(422, "invalid-value");
    assert!(d.starts_with("rgb[0][1] = 256"), "{d}");
    let d =
        post(br#"{"rgb": [[0.1, 0.2, 0.3]], "encoding": "rec709"}"#).problem(422, "invalid-value");
    assert!(d.contains("unknown variant `rec709`"), "{d}");
    let d = post(br#"{"rgb": [[0.1, 0.2, 0.3]], "colour": 1}"#).problem(422, "invalid-value");
    assert!(d.contains("unknown field `colour`"), "{d}");
    let d = post(br#"{"encoding": "srgb"}"#).problem(422, "invalid-value");
    assert!(d.contains("missing field `rgb`"), "{d}");
    let d = post(br#"{"rgb": 5}"#).problem(422, "invalid-value");
    assert!(d.contains("an array of [r, g, b] arrays"), "{d}");
    let d = post(
        br#"{"rgb": [[0.1, 0.2, 0.3]], "wavelengths": {"start": 300, "end": 700, "step": 5}}"#,
    )
    .problem(422, "invalid-value");
    assert!(d.starts_with("wavelengths: "), "{d}");
    let d = post(
        br#"{"rgb": [[0.1, 0.2, 0.3]], "wavelengths": {"start": 400, "end": 700, "step": 0}}"#,
    )
    .problem(422, "invalid-value");
    assert!(d.starts_with("wavelengths: "), "{d}");

    // Query form.
    let d = s
        .get("/v1/models/tiny/uplift?rgb=0.2,NaN,0.6")
        .problem(422, "invalid-value");
    assert_eq!(d, "rgb[1] = NaN is not a finite number");
    let d = s
        .get("/v1/models/tiny/uplift?rgb=0.2,0.4,1.6")
        .problem(422, "invalid-value");
    assert_eq!(d, "rgb[2] = 1.6 lies outside [0, 1]");
    let d = s
        .get("/v1/models/tiny/uplift?rgb=0.2,0.4")
        .problem(422, "invalid-value");
    assert!(d.contains("3 comma-separated numbers"), "{d}");
    let d = s
        .get("/v1/models/tiny/uplift?rgb=0.2,abc,0.6")
        .problem(422, "invalid-value");
    assert_eq!(d, "rgb[1] = \"abc\" is not a number");
    let d = s
        .get("/v1/models/tiny/uplift?rgb=0.2,0.4,0.6&encoding=cmyk")
        .problem(422, "invalid-value");
    assert!(d.contains("unknown variant `cmyk`"), "{d}");
    let d = s
        .get("/v1/models/tiny/uplift?rgb=0.2,0.4,0.6&wavelengths=380:780")
        .problem(422, "invalid-value");
    assert!(d.starts_with("wavelengths: "), "{d}");
    let d = s
        .get("/v1/models/tiny/uplift")
        .problem(400, "malformed-query");
    assert!(d.contains("missing field `rgb`"), "{d}");
    let d = s
        .get("/v1/models/tiny/uplift?rgb=0,0,0&colour=red")
        .problem(400, "malformed-query");
    assert!(d.contains("unknown field `colour`"), "{d}");

    // Unknown model, route, method; content negotiation.
    let d = s
        .get("/v1/models/nope/uplift?rgb=0,0,0")
        .problem(404, "unknown-model");
    assert!(d.contains("\"nope\"") && d.contains("tiny"), "{d}");
    s.get("/v1/models/nope").problem(404, "unknown-model");
    s.post_json(
        "/v1/models/..%2F..%2Fetc%2Fpasswd/uplift",
        &json!({"rgb": []}),
    )
    .problem(404, "unknown-model");
    let d = s.get("/v2/everything").problem(404, "not-found");
    assert!(d.contains("/v2/everything"), "{d}");
    let r = request(s.addr, "DELETE", "/v1/models", &[], None);
    r.problem(405, "method-not-allowed");
    assert!(
        r.header("allow").is_some_and(|a| a.contains("GET")),
        "{:?}",
        r.headers
    );
    let r = request(
        s.addr,
        "GET",
        "/v1/models/tiny/uplift?rgb=0,0,0",
        &[("Accept", "image/png")],
        None,
    );
    let d = r.problem(406, "not-acceptable");
    assert!(d.contains("application/octet-stream"), "{d}");
    let r = request(
        s.addr,
        "POST",
        UPLIFT,
        &[("Content-Type", "text/csv")],
        Some(b"0.1,0.2,0.3"),
    );
    let d = r.problem(415, "unsupported-media-type");
    assert!(d.contains("text/csv"), "{d}");

    // A grid finer than the library allows.
    let d = s
        .get("/v1/models/tiny/uplift?rgb=0,0,0&wavelengths=380:780:0.05")
        .problem(422, "invalid-value");
    assert!(d.contains("4001"), "{d}");

    // None of these was a server error, and the server still answers.
    let m = s.get("/metrics").text();
    let server_errors: Vec<&str> = m
        .lines()
        .filter(|l| {
            l.starts_with("uplift_http_requests_total")
                && l.contains("status=\"5")
                && !l.contains("/readyz")
        })
        .collect();
    assert!(server_errors.is_empty(), "{server_errors:?}");
    assert_eq!(s.get("/healthz").status, 200);
}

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
fn bearer_token_guards_every_non_health_route() {
    let fx = fixture();
    // Configuration from the environment: model list, listen address, token.
    let dir = Scratch::new("server-env");
    let other = dir.0.join("other.uplift");
    std::fs::copy(&fx.path, &other).expect("copy");
    let models = format!("{},{}", fx.path.display(), other.display());
    let s = Server::start(
        &[],
        &[
            ("UPLIFT_TOKEN", "s3cret-token"),
            ("UPLIFT_MODEL", &models),
            ("UPLIFT_LISTEN", "127.0.0.1:0"),
        ],
    );
    s.wait_ready(Duration::from_secs(10));
    assert_eq!(s.get("/healthz").status, 200);
    for path in [
        "/metrics",
        "/openapi.json",
        "/v1/models",
        "/v1/models/tiny",
        "/v1/models/other/uplift?rgb=0,0,0",
        "/nowhere",
    ] {
        let r = s.get(path);
        let d = r.problem(401, "unauthorized");
        assert!(d.contains("Bearer"), "{d}");
        assert_eq!(
            r.header("www-authenticate"),
            Some("Bearer realm=\"uplift\""),
            "{path}"
        );
        let r = request(
            s.addr,
            "GET",
            path,
            &[("Authorization", "Bearer wrong-token")],
            None,
        );
        assert_eq!(r.problem(401, "unauthorized"), "the bearer token is wrong");
        let r = request(
            s.addr,
            "GET",
            path,
            &[("Authorization", "Basic czNjcmV0LXRva2Vu")],
            None,
        );
        r.problem(401, "unauthorized");
    }
    let auth = [("Authorization", "Bearer s3cret-token")];
    let r = request(s.addr, "GET", "/v1/models", &auth, None);
    assert_eq!(r.status, 200);
    let ids: Vec<Value> = r.json()["models"]
        .as_array()
        .expect("models")
        .iter()
        .map(|m| m["id"].clone())
        .collect();
    assert_eq!(ids, vec![json!("tiny"), json!("other")]);
    assert_eq!(
        request(
            s.addr,
            "GET",
            "/v1/models/other/uplift?rgb=0.1,0.2,0.3",
            &auth,
            None
        )
        .status,
        200
    );
    assert_eq!(request(s.addr, "GET", "/metrics", &auth, None).status, 200);
    assert_eq!(
        request(s.addr, "GET", "/openapi.json", &auth, None).status,
        200
    );
    let b = br#"{"rgb": [[0.1, 0.2, 0.3]]}"#;
    let r = request(
        s.addr,
        "POST",
        "/v1/models/tiny/uplift",
        &[
            ("Authorization", "Bearer s3cret-token"),
            ("Content-Type", "application/json"),
        ],
        Some(b),
    );
    assert_eq!(r.status, 200, "{}", r.text());
    request(
        s.addr,
        "POST",
        "/v1/models/tiny/uplift",
        &[("Content-Type", "application/json")],
        Some(b),
    )
    .problem(401, "unauthorized");
    assert_eq!(s.get("/readyz").status, 200, "readiness needs no token");
    assert!(
        !s.log().contains("s3cret-token"),
        "the token is never logged"
    );
}

#[test]
fn graceful_shutdown_finishes_the_request_in_flight() {
    let mut s = Server::tiny(&[]);
    let body = padded_body(300);
    let mut slow = start_partial(s.addr, UPLIFT, &body, 100);
    std::thread::sleep(Duration::from_millis(200));
    s.signal("-TERM");
    // No new connections are taken once the signal is handled.
    let start = Instant::now();
    loop {
        if TcpStream::connect_timeout(&s.addr, Duration::from_millis(200)).is_err() {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(5),
            "still accepting connections after SIGTERM"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    assert!(
        s.child.try_wait().expect("try_wait").is_none(),
        "exited with a request in flight"
    );
    // The in-flight request completes with a full answer, then the server exits 0.
    slow.write_all(&body[100..]).expect("rest of body");
    let r = read_response(slow);
    assert_eq!(r.status, 200, "{}", r.text());
    let (want, _) = expected([0.25, 0.5, 0.75], Some(Encoding::Srgb));
    assert_eq!(f32s(&r.json()["spectra"][0]), want.to_vec());
    let status = s.wait_exit(Duration::from_secs(10));
    assert_eq!(status.code(), Some(0), "stderr:\n{}", s.log());
    let log = s.log();
    assert!(log.contains("SIGTERM") && log.contains("stopped"), "{log}");

    // SIGINT works too, with nothing in flight.
    let mut s = Server::tiny(&[]);
    s.signal("-INT");
    assert_eq!(s.wait_exit(Duration::from_secs(10)).code(), Some(0));
}

#[test]
fn big_batches_do_not_starve_health_checks() {
    let s = Server::tiny(&["--compute-threads", "1"]);
    let addr = s.addr;
    let big: Vec<[f64; 3]> = (0..40_000)
        .map(|i| {
            [
                (i % 101) as f64 / 100.0,
                (i % 37) as f64 / 36.0,
                (i % 11) as f64 / 10.0,
            ]
        })
        .collect();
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

#[test]
fn default_model_loads_in_the_background() {
    let cache = Scratch::new("server-cache");
    let cache_dir = cache.0.to_str().expect("utf-8").to_string();
    let mut s = Server::start(&["--cache-dir", &cache_dir], &[]);
    // Bound at once: alive, not ready while the default model fits.
    let start = Instant::now();
    assert_eq!(s.get("/healthz").status, 200);
    let r = s.get("/readyz");
    r.problem(503, "not-ready");
    assert_eq!(r.header("retry-after"), Some("1"));
    s.get("/v1/models").problem(503, "not-ready");
    s.get("/v1/models/default/uplift?rgb=0,0,0")
        .problem(503, "not-ready");
    assert!(s.get("/metrics").text().contains("uplift_ready 0"));
    s.wait_ready(Duration::from_secs(90));
    let fit_time = start.elapsed();
    let v = s.get("/v1/models").json();
    assert_eq!(v["models"][0]["id"], "default");
    assert!(
        v["models"][0]["constraints"]
            .as_u64()
            .is_some_and(|n| n > 1000),
        "Munsell-constrained: {v}"
    );
    let r = s.get("/v1/models/default/uplift?rgb=0.5,0.2,0.1");
    assert_eq!(r.status, 200);
    assert!(
        s.log().contains("fitting the default model"),
        "progress logged:\n{}",
        s.log()
    );
    s.signal("-TERM");
    assert_eq!(s.wait_exit(Duration::from_secs(10)).code(), Some(0));
    // The second start reuses the cached fit.
    let s2 = Server::start(&["--cache-dir", &cache_dir], &[]);
    let start = Instant::now();
    s2.wait_ready(Duration::from_secs(30));
    assert!(
        start.elapsed() < fit_time,
        "reuse ({:?}) is faster than fitting ({fit_time:?})",
        start.elapsed()
    );
    assert!(s2.log().contains("reused from cache"), "{}", s2.log());
    assert_eq!(
        s2.get("/v1/models/default/uplift?rgb=0.5,0.2,0.1").body,
        r.body
    );
}

#[test]
fn bad_configuration_fails_fast() {
    let run = |args: &[&str]| -> (Option<i32>, String) {
        let out = Command::new(binary("uplift-server"))
            .args(["--listen", "127.0.0.1:0"])
            .args(args)
            .env_remove("UPLIFT_MODEL")
            .env_remove("UPLIFT_MODELS_DIR")
            .output()
            .expect("run");
        (
            out.status.code(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    };
    let dir = Scratch::new("server-bad");
    let missing = dir.0.join("missing.uplift");
    let (code, err) = run(&["--model", missing.to_str().expect("utf-8")]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("missing.uplift"), "{err}");
    let (code, err) = run(&["--models-dir", dir.0.to_str().expect("utf-8")]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("no *.uplift files"), "{err}");
    let a = dir.0.join("a");
    std::fs::create_dir_all(&a).expect("mkdir");
    std::fs::copy(&fixture().path, a.join("tiny.uplift")).expect("copy");
    let (code, err) = run(&[
        "--model",
        fixture().path.to_str().expect("utf-8"),
        "--models-dir",
        a.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("\"tiny\""), "{err}");
    let (code, err) = run(&[
        "--max-colours",
        "0",
        "--model",
        fixture().path.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--max-colours"), "{err}");
    // A damaged model file: the server binds, fails to load it, and exits 1 saying why.
    let bad = dir.0.join("broken.uplift");
    std::fs::write(&bad, b"UPLIFTOC\x01\x00\x00\x00garbage").expect("write");
    let mut s = Server::start(&["--model", bad.to_str().expect("utf-8")], &[]);
    let status = s.wait_exit(Duration::from_secs(10));
    assert_eq!(status.code(), Some(1), "{}", s.log());
    assert!(s.log().contains("broken"), "{}", s.log());
}
