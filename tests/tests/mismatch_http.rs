//! `GET /v1/models/{id}/mismatch` against the CLI's `uplift mismatch --json` on the same model,
//! and its bad-input answers.

use std::time::Duration;
use uplift_tests::server::Server;
use uplift_tests::{text, tiny_model, uplift};

#[test]
fn the_service_answers_the_mismatch_region_like_the_cli() {
    let s = Server::tiny(&[]);
    let r = s.get(
        "/v1/models/tiny/mismatch?rgb=0.2,0.4,0.6&encoding=linear&illuminant=FL11&directions=64",
    );
    assert_eq!(r.status, 200, "{}", r.text());
    let v = r.json();
    assert_eq!(v["model"], "tiny");
    assert_eq!(v["illuminant"], "F11");
    assert_eq!(v["boundary"].as_array().map(Vec::len), Some(64));
    assert_eq!(v["answer"]["inside"], true);
    let out = uplift(&[
        "mismatch",
        "--model",
        tiny_model().path.to_str().unwrap(),
        "--rgb",
        "0.2",
        "0.4",
        "0.6",
        "--encoding",
        "linear",
        "--under",
        "FL11",
        "--directions",
        "64",
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let cli: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // The same computation: the same boundary and extent, bit for bit.
    assert_eq!(v["boundary"], cli["boundary"]);
    assert_eq!(v["extent"], cli["extent"]);
    assert_eq!(v["answer"], cli["answer"]);

    for (query, needle) in [
        ("rgb=0.2,0.4,0.6&illuminant=F99", "F99"),
        ("rgb=0.2,0.4,1.6&illuminant=F11", "rgb[2]"),
        ("rgb=0.2,0.4&illuminant=F11", "3 comma-separated"),
        ("rgb=0.2,0.4,0.6&illuminant=F11&directions=2", "directions"),
    ] {
        let r = s.get(&format!("/v1/models/tiny/mismatch?{query}"));
        let detail = r.problem(422, "invalid-value");
        assert!(detail.contains(needle), "{query}: {detail}");
    }
    let r = s.get("/v1/models/tiny/mismatch?rgb=0.2,0.4,0.6");
    r.problem(400, "malformed-query");
    let r = s.get("/v1/models/nope/mismatch?rgb=0.2,0.4,0.6&illuminant=F11");
    r.problem(404, "unknown-model");
    s.wait_ready(Duration::from_secs(1));
}
