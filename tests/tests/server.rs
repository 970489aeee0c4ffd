//! `uplift-server` as pipelines use it: the real binary on an ephemeral port, every route
//! against the library, and every documented error. Limits are in `server_limits.rs`; the token,
//! shutdown, background loading and configuration in `server_lifecycle.rs`.
//!
//! The model is the harness's tiny one (depth 3, a few CIE test colours, fitted once per run
//! through the library); the HTTP client is the harness's few lines over `TcpStream`.

use serde_json::{json, Value};
use std::time::Duration;
use uplift_spectral::colour::Encoding;
use uplift_spectral::spectrum::WavelengthGrid;
use uplift_tests::http::{f32s, le_f32s, request};
use uplift_tests::server::Server;
use uplift_tests::{spread_colours, tiny_model, Scratch};

const UPLIFT: &str = "/v1/models/tiny/uplift";

#[test]
fn routes_answer_like_the_library() {
    let fx = tiny_model();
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
        &[("RUST_LOG", "info,uplift_server=debug")],
    );
    s.wait_ready(Duration::from_secs(10));

    health_and_models(&s);
    let want_rs = single_colours(&s);
    batches_and_binary(&s, &want_rs);
    accept_and_large_batches(&s);
    request_ids(&s);
    metrics_after_the_above(&s);
    openapi_document(&s);
    json_logs(&s);
}

/// Health, readiness, the two models and their details.
fn health_and_models(s: &Server) {
    let fx = tiny_model();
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
}

/// Single colours in each encoding, and a resampled grid, against the library; returns the
/// resampled spectrum (400:700:10 of 0.2, 0.4, 0.6) for the binary form to match.
fn single_colours(s: &Server) -> Vec<f32> {
    // Single colour, each encoding, against the library.
    let r = s.get("/v1/models/tiny/uplift?rgb=0.2,0.4,0.6");
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(r.header("content-type"), Some("application/json"));
    let v = r.json();
    assert_eq!(v["model"], "tiny");
    assert_eq!(v["wavelengths"].as_array().map(|a| a.len()), Some(81));
    assert_eq!(v["wavelengths"][0], 380.0);
    assert_eq!(v["wavelengths"][80], 780.0);
    let (want, hit) = tiny_model().expected([0.2, 0.4, 0.6], Some(Encoding::Srgb));
    assert_eq!(f32s(&v["spectra"][0]), want.to_vec());
    assert_eq!(v["constraints"], json!([hit]));
    let v = s
        .get("/v1/models/tiny/uplift?rgb=0.2,0.4,0.6&encoding=linear")
        .json();
    assert_eq!(
        f32s(&v["spectra"][0]),
        tiny_model().expected([0.2, 0.4, 0.6], None).0.to_vec()
    );
    let v = s
        .get("/v1/models/default/uplift?rgb=51,102,153&encoding=srgb8")
        .json();
    assert_eq!(
        f32s(&v["spectra"][0]),
        tiny_model().expected_srgb8([51, 102, 153]).0.to_vec()
    );
    assert_eq!(v["model"], "tiny");

    // Resampled grid.
    let v = s
        .get("/v1/models/tiny/uplift?rgb=0.2,0.4,0.6&wavelengths=400:700:10")
        .json();
    let grid = WavelengthGrid::new(400.0, 700.0, 10.0).expect("grid");
    let mut want_rs = Vec::new();
    grid.resample_into(
        &tiny_model()
            .expected([0.2, 0.4, 0.6], Some(Encoding::Srgb))
            .0,
        &mut want_rs,
    );
    assert_eq!(f32s(&v["spectra"][0]), want_rs);
    assert_eq!(v["wavelengths"].as_array().map(|a| a.len()), Some(31));
    want_rs
}

/// Batches: constraint names, binary rows equal to the JSON ones, custom grids.
fn batches_and_binary(s: &Server, want_rs: &[f32]) {
    let fx = tiny_model();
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
        let (want, hit) = tiny_model().expected(*c, None);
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
            &tiny_model().expected(*c, None).0[..],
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
}

/// Accept preferences, a large batch on the pool, an empty batch.
fn accept_and_large_batches(s: &Server) {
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
    let big = spread_colours(6000, [17, 29, 7]);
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
            &tiny_model().expected(big[i], Some(Encoding::Srgb)).0[..],
            "row {i}"
        );
    }
    let r = request(s.addr, "POST", UPLIFT, &[], Some(&b));
    let v = r.json();
    assert_eq!(v["spectra"].as_array().map(|a| a.len()), Some(6000));
    assert_eq!(
        f32s(&v["spectra"][5999]),
        tiny_model()
            .expected(big[5999], Some(Encoding::Srgb))
            .0
            .to_vec()
    );
    assert_eq!(v["constraints"].as_array().map(|a| a.len()), Some(6000));
    // An empty batch is answered.
    let v = s.post_json(UPLIFT, &json!({"rgb": []})).json();
    assert_eq!(
        (v["spectra"].clone(), v["constraints"].clone()),
        (json!([]), json!([]))
    );
}

/// Request ids: echoed, or made; problems carry them.
fn request_ids(s: &Server) {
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
}

/// Metrics, after the requests above.
fn metrics_after_the_above(s: &Server) {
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
}

/// The OpenAPI document covers every route, body and error.
fn openapi_document(s: &Server) {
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
        ("/v1/models/{id}/mismatch", "get"),
        ("/v1/models/{id}/compare", "get"),
        ("/v1/lights", "get"),
        ("/v1/lights/{id}", "get"),
        ("/v1/lights/{id}/spectrum", "get"),
        ("/v1/lights/{id}/spectrum", "post"),
    ] {
        assert!(
            paths.get(path).and_then(|p| p.get(method)).is_some(),
            "{method} {path} missing from the document"
        );
    }
    // The 12 paths above; the job paths are served and documented only with --jobs
    // (tests/openapi_contract.rs reads them from such a server).
    assert_eq!(paths.len(), 12, "{:?}", paths.keys().collect::<Vec<_>>());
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
}

/// Logs are JSON lines carrying the request id.
fn json_logs(s: &Server) {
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
    // A compressed body is refused, not parsed as if it were plain.
    let r = request(
        s.addr,
        "POST",
        UPLIFT,
        &[
            ("Content-Type", "application/json"),
            ("Content-Encoding", "gzip"),
        ],
        Some(br#"{"rgb": [[0.1, 0.2, 0.3]]}"#),
    );
    let d = r.problem(415, "unsupported-media-type");
    assert!(d.contains("gzip"), "{d}");
    let r = request(
        s.addr,
        "POST",
        UPLIFT,
        &[
            ("Content-Type", "application/json"),
            ("Content-Encoding", "identity"),
        ],
        Some(br#"{"rgb": [[0.1, 0.2, 0.3]]}"#),
    );
    assert_eq!(r.status, 200, "{}", r.text());

    // A grid finer than the library allows, and one so fine it once wrapped to 0 samples.
    for step in ["0.05", "1e-20"] {
        let d = s
            .get(&format!(
                "/v1/models/tiny/uplift?rgb=0,0,0&wavelengths=380:780:{step}"
            ))
            .problem(422, "invalid-value");
        assert!(d.contains("step >= 0.1 nm"), "{d}");
    }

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
