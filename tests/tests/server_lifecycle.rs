//! `uplift-server` around its requests: the bearer token, graceful shutdown with a request in
//! flight, the default model loading in the background, and bad configuration failing fast.

use serde_json::{json, Value};
use std::io::Write;
use std::net::TcpStream;
use std::process::Command;
use std::time::{Duration, Instant};
use uplift_spectral::colour::Encoding;
use uplift_tests::http::{f32s, padded_body, read_response, request, start_partial};
use uplift_tests::server::Server;
use uplift_tests::{binary, tiny_model, Scratch};

const UPLIFT: &str = "/v1/models/tiny/uplift";

#[test]
fn bearer_token_guards_every_non_health_route() {
    let fx = tiny_model();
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
    // The scheme in any letter case (RFC 9110 §11.1); the token itself exactly.
    for scheme in ["bearer", "BEARER", "BeArEr"] {
        let value = format!("{scheme} s3cret-token");
        let r = request(
            s.addr,
            "GET",
            "/v1/models",
            &[("Authorization", &value)],
            None,
        );
        assert_eq!(r.status, 200, "{scheme}");
    }
    let r = request(
        s.addr,
        "GET",
        "/v1/models",
        &[("Authorization", "Bearer S3CRET-TOKEN")],
        None,
    );
    r.problem(401, "unauthorized");
    // RFC 6750 §2.1: `Bearer 1*SP b64token`, the field's trailing whitespace not part of it.
    for value in ["Bearer  s3cret-token", "Bearer s3cret-token "] {
        let r = request(
            s.addr,
            "GET",
            "/v1/models",
            &[("Authorization", value)],
            None,
        );
        assert_eq!(r.status, 200, "{value:?}");
    }
    for value in ["Bearer s3cret-token extra", "Bearer s3cret!token", "Bearer"] {
        let r = request(
            s.addr,
            "GET",
            "/v1/models",
            &[("Authorization", value)],
            None,
        );
        r.problem(401, "unauthorized");
    }
    // Two Authorization headers, the right token first or second: refused, not guessed.
    for pair in [
        ["Bearer s3cret-token", "Bearer wrong-token"],
        ["Bearer wrong-token", "Bearer s3cret-token"],
    ] {
        let headers = [("Authorization", pair[0]), ("Authorization", pair[1])];
        let r = request(s.addr, "GET", "/v1/models", &headers, None);
        assert!(r
            .problem(401, "unauthorized")
            .contains("one Authorization header"));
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
    assert!(s.is_running(), "exited with a request in flight");
    // The in-flight request completes with a full answer, then the server exits 0.
    slow.write_all(&body[100..]).expect("rest of body");
    let r = read_response(slow);
    assert_eq!(r.status, 200, "{}", r.text());
    let (want, _) = tiny_model().expected([0.25, 0.5, 0.75], Some(Encoding::Srgb));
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
    std::fs::copy(&tiny_model().path, a.join("tiny.uplift")).expect("copy");
    let (code, err) = run(&[
        "--model",
        tiny_model().path.to_str().expect("utf-8"),
        "--models-dir",
        a.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("\"tiny\""), "{err}");
    let (code, err) = run(&[
        "--max-colours",
        "0",
        "--model",
        tiny_model().path.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--max-colours"), "{err}");
    // A token no client could send after `Bearer ` (not an RFC 6750 b64token).
    let out = Command::new(binary("uplift-server"))
        .args(["--listen", "127.0.0.1:0", "--model"])
        .arg(&tiny_model().path)
        .env("UPLIFT_TOKEN", "two words")
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("UPLIFT_TOKEN") && err.contains("b64token"),
        "{err}"
    );
    // The job store's directory without the job API: jobs are opt-in.
    let (code, err) = run(&[
        "--data-dir",
        dir.0.to_str().expect("utf-8"),
        "--model",
        tiny_model().path.to_str().expect("utf-8"),
    ]);
    assert_eq!(code, Some(2), "{err}");
    assert!(err.contains("--jobs"), "{err}");
    // A damaged model file: the server binds, fails to load it, and exits 1 saying why.
    let bad = dir.0.join("broken.uplift");
    std::fs::write(&bad, b"UPLIFTOC\x01\x00\x00\x00garbage").expect("write");
    let mut s = Server::start(&["--model", bad.to_str().expect("utf-8")], &[]);
    let status = s.wait_exit(Duration::from_secs(10));
    assert_eq!(status.code(), Some(1), "{}", s.log());
    assert!(s.log().contains("broken"), "{}", s.log());
}
