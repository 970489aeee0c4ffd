//! The OpenAPI document agrees with the server: what it types as nullable comes back null, the
//! bounds and enums it states are the ones the server enforces, and its examples are accepted.

use serde_json::{json, Value};
use std::time::{Duration, Instant};
use uplift_spectral::spectrum::{LAMBDA_MAX, LAMBDA_MIN, MIN_GRID_STEP};
use uplift_tests::http::request;
use uplift_tests::server::Server;
use uplift_tests::{tiny_model, Scratch};

/// The server on the tiny model with the job API on.
fn start(dir: &Scratch) -> Server {
    let model = tiny_model().path.to_str().expect("utf-8").to_string();
    let data = dir.0.join("data").to_str().expect("utf-8").to_string();
    let s = Server::start(&["--jobs", "--model", &model, "--data-dir", &data], &[]);
    s.wait_ready(Duration::from_secs(20));
    s
}

fn upload(s: &Server, query: &str, body: &[u8]) -> uplift_tests::http::Resp {
    request(
        s.addr,
        "POST",
        &format!("/v1/jobs?{query}"),
        &[("Content-Type", "application/octet-stream")],
        Some(body),
    )
}

/// True when `schema` admits JSON null (`type` naming "null", or a null branch of `oneOf`).
fn allows_null(schema: &Value) -> bool {
    let t = &schema["type"];
    t == "null"
        || t.as_array().is_some_and(|a| a.iter().any(|x| x == "null"))
        || ["oneOf", "anyOf"].iter().any(|k| {
            schema[*k]
                .as_array()
                .is_some_and(|a| a.iter().any(allows_null))
        })
}

/// The schema of query parameter `name` of `method path`.
fn param(doc: &Value, path: &str, method: &str, name: &str) -> Value {
    doc["paths"][path][method]["parameters"]
        .as_array()
        .expect("parameters")
        .iter()
        .find(|p| p["name"] == name)
        .unwrap_or_else(|| panic!("no parameter {name} on {method} {path}"))["schema"]
        .clone()
}

#[test]
fn nullable_members_bounds_and_enums_match_the_server() {
    let dir = Scratch::new("openapi-contract");
    let s = start(&dir);
    let doc = s.get("/openapi.json").json();
    let schemas = &doc["components"]["schemas"];

    // `report` and `timings.stages` are null until a job is done, and typed so.
    let id = {
        let r = upload(&s, "model=tiny&name=junk.png", b"not an image");
        assert_eq!(r.status, 202, "{}", r.text());
        r.json()["id"].as_str().expect("id").to_string()
    };
    let start = Instant::now();
    let v = loop {
        let v = s.get(&format!("/v1/jobs/{id}")).json();
        if v["state"] == "failed" {
            break v;
        }
        assert!(start.elapsed() < Duration::from_secs(30), "{v}");
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(
        v["report"].is_null() && v["timings"]["stages"].is_null(),
        "{v}"
    );
    assert!(
        allows_null(&schemas["JobStatus"]["properties"]["report"]),
        "{}",
        schemas["JobStatus"]
    );
    assert!(
        allows_null(&schemas["JobTimings"]["properties"]["stages"]),
        "{}",
        schemas["JobTimings"]
    );

    // `page` and `per_page` carry the bounds the server enforces.
    let per_page = param(&doc, "/v1/jobs", "get", "per_page");
    assert_eq!(per_page["minimum"], 1, "{per_page}");
    assert_eq!(per_page["maximum"], 100, "{per_page}");
    let page = param(&doc, "/v1/jobs", "get", "page");
    assert_eq!(page["minimum"], 1, "{page}");
    for (q, status) in [
        ("per_page=0", 422),
        ("per_page=101", 422),
        ("per_page=1", 200),
        ("per_page=100", 200),
        ("page=0", 422),
        ("page=1", 200),
    ] {
        let r = s.get(&format!("/v1/jobs?{q}"));
        assert_eq!(r.status, status, "{q}: {}", r.text());
    }

    // The job `encoding` is an enum of exactly what the server accepts.
    let enc = param(&doc, "/v1/jobs", "post", "encoding");
    let names: Vec<&str> = enc["enum"]
        .as_array()
        .unwrap_or_else(|| panic!("encoding is not an enum: {enc}"))
        .iter()
        .filter_map(|x| x.as_str())
        .collect();
    assert_eq!(names, ["srgb", "linear"]);
    for name in names {
        let r = upload(&s, &format!("model=tiny&encoding={name}"), b"x");
        assert_eq!(r.status, 202, "{name}: {}", r.text());
    }
    let d = upload(&s, "model=tiny&encoding=gamma", b"x").problem(422, "invalid-value");
    assert!(d.contains("gamma"), "{d}");

    // An empty heat-map light is refused, and the schema says a name has a letter at least.
    let heatmap = param(&doc, "/v1/jobs", "post", "heatmap");
    assert_eq!(heatmap["minLength"], 1, "{heatmap}");
    upload(&s, "model=tiny&outputs=heatmap&heatmap=", b"x").problem(422, "invalid-value");

    // The mismatch region's direction count: the schema's bounds are the server's.
    let dirs = param(&doc, "/v1/models/{id}/mismatch", "get", "directions");
    assert_eq!(
        (dirs["minimum"].as_u64(), dirs["maximum"].as_u64()),
        (
            Some(uplift_appearance::MIN_DIRECTIONS as u64),
            Some(uplift_appearance::MAX_DIRECTIONS as u64)
        ),
        "{dirs}"
    );
    for (n, status) in [(3, 422), (4, 200), (2000, 200), (2001, 422)] {
        let q = format!("/v1/models/tiny/mismatch?rgb=0.2,0.3,0.4&illuminant=F11&directions={n}");
        assert_eq!(s.get(&q).status, status, "{n} directions");
    }

    // A wavelength grid: start and end within 380–780 nm, the step at least the server's least.
    let w = &schemas["Wavelengths"]["properties"];
    for end in ["start", "end"] {
        assert_eq!(w[end]["minimum"].as_f64(), Some(LAMBDA_MIN), "{w}");
        assert_eq!(w[end]["maximum"].as_f64(), Some(LAMBDA_MAX), "{w}");
    }
    assert_eq!(w["step"]["minimum"].as_f64(), Some(MIN_GRID_STEP), "{w}");
    for (grid, status) in [
        ("380:780:0.1", 200),
        ("380:780:0.09", 422),
        ("379.9:780:5", 422),
        ("380:780.1:5", 422),
    ] {
        let q = format!("/v1/models/tiny/uplift?rgb=0.2,0.3,0.4&wavelengths={grid}");
        assert_eq!(s.get(&q).status, status, "{grid}");
    }
}

#[test]
fn a_wrongly_typed_encoding_is_a_value_error_not_malformed_json() {
    let s = Server::tiny(&[]);
    for bad in [json!(null), json!(5), json!(true), json!(["srgb"])] {
        let r = s.post_json(
            "/v1/models/tiny/uplift",
            &json!({"rgb": [[0, 0, 0]], "encoding": bad}),
        );
        let d = r.problem(422, "invalid-value");
        assert!(d.contains("encoding"), "{bad}: {d}");
    }
    // Still: unknown names are value errors, and leaving it out means srgb.
    let r = s.post_json(
        "/v1/models/tiny/uplift",
        &json!({"rgb": [[0, 0, 0]], "encoding": "nope"}),
    );
    r.problem(422, "invalid-value");
    let r = s.post_json("/v1/models/tiny/uplift", &json!({"rgb": [[0, 0, 0]]}));
    assert_eq!(r.status, 200, "{}", r.text());
    // Broken JSON stays malformed.
    let r = request(
        s.addr,
        "POST",
        "/v1/models/tiny/uplift",
        &[("Content-Type", "application/json")],
        Some(b"{\"rgb\": [[0, 0, 0]], \"encoding\": }"),
    );
    r.problem(400, "malformed-json");
}

#[test]
fn every_uplift_body_example_is_accepted_and_srgb8_is_typed_as_integers() {
    let s = Server::tiny(&[]);
    let doc = s.get("/openapi.json").json();
    let body = &doc["components"]["schemas"]["UpliftRequest"];
    let branches = body["oneOf"].as_array().expect("oneOf of shapes");
    let mut examples = vec![body["example"].clone()];
    examples.extend(branches.iter().map(|b| b["example"].clone()));
    let mut encodings = vec![];
    for b in branches {
        let wl = &b["properties"]["wavelengths"]["oneOf"][1]["$ref"];
        assert_eq!(wl, "#/components/schemas/Wavelengths", "{b}");
        for e in b["properties"]["encoding"]["enum"]
            .as_array()
            .expect("enum")
        {
            encodings.push(e.as_str().expect("name").to_string());
        }
    }
    assert!(doc["components"]["schemas"]["Wavelengths"].is_object());
    encodings.sort();
    assert_eq!(encodings, ["linear", "srgb", "srgb8"]);
    for e in &examples {
        assert!(e.is_object(), "{body}");
        let r = s.post_json("/v1/models/tiny/uplift", e);
        assert_eq!(r.status, 200, "{e}: {}", r.text());
    }
    assert!(examples.iter().any(|e| e["encoding"] == "srgb8"), "{body}");
    // The 8-bit shape takes integers 0..=255 only, as the server does.
    let eight = branches
        .iter()
        .find(|b| b["properties"]["encoding"]["enum"][0] == "srgb8")
        .expect("an srgb8 shape");
    let item = &eight["properties"]["rgb"]["items"]["items"];
    assert_eq!(item["type"], "integer", "{eight}");
    assert_eq!(item["maximum"], 255, "{eight}");
    let r = s.post_json(
        "/v1/models/tiny/uplift",
        &json!({"rgb": [[0.2, 0.4, 0.6]], "encoding": "srgb8"}),
    );
    r.problem(422, "invalid-value");
}

/// Each operation of `doc`: (path, method, operation).
fn operations(doc: &Value) -> Vec<(String, String, Value)> {
    let mut out = vec![];
    for (path, item) in doc["paths"].as_object().expect("paths") {
        for (method, op) in item.as_object().expect("path item") {
            out.push((path.clone(), method.clone(), op.clone()));
        }
    }
    out
}

#[test]
fn with_a_token_the_document_requires_it_and_lists_401() {
    let dir = Scratch::new("openapi-token");
    let model = tiny_model().path.to_str().expect("utf-8").to_string();
    let data = dir.0.join("data").to_str().expect("utf-8").to_string();
    let args = ["--jobs", "--model", &model, "--data-dir", &data];
    let auth = [("Authorization", "Bearer s3cret")];
    for token in [false, true] {
        let env: &[(&str, &str)] = if token {
            &[("UPLIFT_TOKEN", "s3cret")]
        } else {
            &[]
        };
        let s = Server::start(&args, env);
        s.wait_ready(Duration::from_secs(20));
        let doc = request(s.addr, "GET", "/openapi.json", &auth, None).json();
        let ops = operations(&doc);
        assert!(ops.iter().any(|(p, _, _)| p == "/v1/jobs/{id}"), "{doc}");
        for (path, method, op) in ops {
            if path == "/healthz" || path == "/readyz" {
                assert!(op.get("security").is_none(), "{method} {path}: {op}");
                continue;
            }
            let want = if token {
                json!([{"bearer": []}])
            } else {
                json!([{}, {"bearer": []}])
            };
            assert_eq!(op["security"], want, "{method} {path} (token {token})");
            assert!(
                op["responses"]["401"].is_object(),
                "{method} {path}: no 401"
            );
        }
        if token {
            // And the server does refuse the job routes without it.
            s.get("/v1/jobs").problem(401, "unauthorized");
            let r = request(s.addr, "GET", "/v1/jobs", &auth, None);
            assert_eq!(r.status, 200, "{}", r.text());
        }
    }
}

#[test]
fn the_document_carries_the_colour_limit_and_non_black_radiances() {
    let s = Server::tiny(&["--max-colours", "2"]);
    let doc = s.get("/openapi.json").json();
    let schemas = &doc["components"]["schemas"];
    for shape in schemas["UpliftRequest"]["oneOf"]
        .as_array()
        .expect("shapes")
    {
        assert_eq!(shape["properties"]["rgb"]["maxItems"], 2, "{shape}");
    }
    let radiances = &schemas["LightRequest"]["properties"]["rgb"];
    assert_eq!(radiances["maxItems"], 2, "{radiances}");
    assert_eq!(
        radiances["items"]["contains"]["exclusiveMinimum"], 0,
        "{radiances}"
    );
    let two = json!({"rgb": [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6]]});
    assert_eq!(s.post_json("/v1/models/tiny/uplift", &two).status, 200);
    let three = json!({"rgb": [[0.1, 0.2, 0.3], [0.4, 0.5, 0.6], [0.7, 0.8, 0.9]]});
    s.post_json("/v1/models/tiny/uplift", &three)
        .problem(413, "too-many-colours");
}

/// The pattern of query parameter `name` of `method path`, compiled.
fn pattern(doc: &Value, path: &str, method: &str, name: &str) -> regex::Regex {
    let schema = param(doc, path, method, name);
    let p = schema["pattern"]
        .as_str()
        .unwrap_or_else(|| panic!("{method} {path} {name}: no pattern: {schema}"));
    regex::Regex::new(p).unwrap_or_else(|e| panic!("{p}: {e}"))
}

#[test]
fn query_patterns_admit_what_the_server_accepts_and_no_more() {
    let dir = Scratch::new("openapi-patterns");
    let s = start(&dir);
    let doc = s.get("/openapi.json").json();
    let uplift = "/v1/models/{id}/uplift";
    let get = |q: &str| s.get(&format!("/v1/models/tiny/uplift?{q}")).status;

    // A colour: fractions (srgb, linear) or bytes (srgb8); the pattern and the server agree.
    let rgb = pattern(&doc, uplift, "get", "rgb");
    for (value, encoding, status) in [
        ("0.2,0.4,0.6", "srgb", 200),
        ("1,0,1.0", "linear", 200),
        ("51,102,255", "srgb8", 200),
        ("1.5,0,0", "srgb", 422),
        ("256,0,0", "srgb8", 422),
        ("0.2,0.4", "srgb", 422),
        ("-0.1,0,0", "linear", 422),
    ] {
        assert_eq!(rgb.is_match(value), status == 200, "pattern on {value}");
        assert_eq!(
            get(&format!("rgb={value}&encoding={encoding}")),
            status,
            "{value} {encoding}"
        );
    }
    let grid = pattern(&doc, uplift, "get", "wavelengths");
    for (value, status) in [
        ("400:700:10", 200),
        ("380:780:0.1", 200),
        ("380:780:0.09", 422),
        ("379:780:5", 422),
        ("380:781:5", 422),
        ("380:780", 422),
    ] {
        assert_eq!(grid.is_match(value), status == 200, "pattern on {value}");
        assert_eq!(get(&format!("rgb=0.2,0.3,0.4&wavelengths={value}")), status);
    }

    // Illuminants: every name the pattern lists is one the server takes, from its own list.
    let one = pattern(&doc, "/v1/models/{id}/mismatch", "get", "illuminant");
    let names = uplift_api::patterns::illuminant_names();
    assert!(names.len() > 40, "{names:?}");
    for n in &names {
        assert!(one.is_match(n), "{n}");
        let q = format!("/v1/models/tiny/mismatch?rgb=0.2,0.3,0.4&illuminant={n}&directions=4");
        assert_eq!(s.get(&q).status, 200, "{n}");
    }
    assert!(!one.is_match("D66"));
    let q = "/v1/models/tiny/mismatch?rgb=0.2,0.3,0.4&illuminant=D66&directions=4";
    s.get(q).problem(422, "invalid-value");
    let many = pattern(&doc, "/v1/models/{id}/compare", "get", "illuminants");
    let nine = names[..9].join(",");
    assert!(many.is_match(&names[..8].join(",")) && !many.is_match(&nine));
    let q = format!("/v1/models/tiny/compare?rgb=0.2,0.3,0.4&illuminants={nine}");
    s.get(&q).problem(422, "invalid-value");

    // A job's outputs, previews and heat-map light.
    let outputs = pattern(&doc, "/v1/jobs", "post", "outputs");
    assert!(outputs.is_match("exr,heatmap") && !outputs.is_match("jpeg"));
    upload(&s, "model=tiny&outputs=jpeg", b"x").problem(422, "invalid-value");
    let previews = pattern(&doc, "/v1/jobs", "post", "previews");
    assert!(previews.is_match("D65,FL11") && !previews.is_match("D66"));
    upload(&s, "model=tiny&previews=D66", b"x").problem(422, "invalid-value");
    let r = upload(
        &s,
        "model=tiny&outputs=exr,heatmap&heatmap=F11&previews=D65,FL11",
        b"x",
    );
    assert_eq!(r.status, 202, "{}", r.text());

    // A compressed upload is refused with 415, which the document lists.
    let jobs = &doc["paths"]["/v1/jobs"]["post"]["responses"];
    assert!(jobs["415"].is_object(), "{jobs}");
    let headers = [
        ("Content-Type", "application/octet-stream"),
        ("Content-Encoding", "gzip"),
    ];
    request(s.addr, "POST", "/v1/jobs?model=tiny", &headers, Some(b"x"))
        .problem(415, "unsupported-media-type");
}
