//! Emission models over HTTP (`uplift-server --emission-model`): the listing, a lamp's own RGB
//! giving back its measured spectrum (up to scale), refused radiance as problem documents, and
//! the routes in the OpenAPI document.

use serde_json::{json, Value};
use std::path::Path;
use uplift_emission::{builtin_lamps, EmissionSpace};
use uplift_spectral::colour::Gamut;
use uplift_spectral::spectrum::N_SAMPLES;
use uplift_tests::server::Server;
use uplift_tests::{text, tiny_model, uplift, Scratch};

/// `uplift fit --emission` (the built-in lamps, sRGB) into `dir/lamps.uplift`.
fn fit(dir: &Path) -> String {
    let path = dir.join("lamps.uplift").display().to_string();
    let run = uplift(&["fit", "--emission", "--out", &path]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    path
}

/// The server on the tiny reflectance model and the emission model at `lights`.
fn start(lights: &str) -> Server {
    let model = tiny_model().path.to_str().expect("utf-8").to_string();
    let s = Server::start(&["--model", &model, "--emission-model", lights], &[]);
    s.wait_ready(std::time::Duration::from_secs(20));
    s
}

/// `got` (a JSON array) equals `want · scale` within 1e-3 of the scaled peak.
fn assert_spectrum(got: &Value, want: &[f64; N_SAMPLES], scale: f64) {
    let got: Vec<f64> = got
        .as_array()
        .expect("array")
        .iter()
        .map(|v| v.as_f64().expect("number"))
        .collect();
    assert_eq!(got.len(), N_SAMPLES);
    let peak = want.iter().cloned().fold(0.0, f64::max) * scale;
    for (g, w) in got.iter().zip(want) {
        assert!((g - w * scale).abs() <= 1e-3 * peak, "{g} vs {}", w * scale);
    }
}

#[test]
fn a_lamps_own_rgb_gives_its_spectrum_back() {
    let dir = Scratch::new("emission-http");
    let s = start(&fit(&dir.0));
    let list = s.get("/v1/lights");
    assert_eq!(list.status, 200, "{}", list.text());
    let list = list.json();
    assert_eq!(list["lights"][0]["id"], "lamps", "{list}");
    assert_eq!(list["lights"][0]["gamut"], "srgb", "{list}");
    let lamps = list["lights"][0]["lamps"].as_array().expect("lamps");
    assert!(lamps.iter().any(|l| l == "F11"), "{list}");
    assert_eq!(s.get("/v1/lights/lamps").json(), list["lights"][0]);

    let space = EmissionSpace::new(Gamut::Srgb);
    let all = builtin_lamps();
    let lamp = |n: &str| all.iter().find(|l| l.name == n).expect("lamp").spd;
    let (f11, led) = (lamp("F11"), lamp("LED-B3"));
    let a = space.rgb(&f11) * 1e3;
    let r = s.get(&format!(
        "/v1/lights/lamps/spectrum?rgb={},{},{}",
        a.x, a.y, a.z
    ));
    assert_eq!(r.status, 200, "{}", r.text());
    let v = r.json();
    assert_eq!(v["light"], "lamps");
    assert_eq!(v["wavelengths"].as_array().map(Vec::len), Some(N_SAMPLES));
    assert_spectrum(&v["spectra"][0], &f11, 1e3);

    // A batch: F11 and LED-B3 at their own RGB, HDR white at 1e6; on a coarser grid too.
    let b = space.rgb(&led);
    let body = json!({"rgb": [[a.x, a.y, a.z], [b.x, b.y, b.z], [1e6, 1e6, 1e6]]});
    let r = s.post_json("/v1/lights/lamps/spectrum", &body);
    assert_eq!(r.status, 200, "{}", r.text());
    let v = r.json();
    assert_spectrum(&v["spectra"][0], &f11, 1e3);
    assert_spectrum(&v["spectra"][1], &led, 1.0);
    let y = v["luminance"][2].as_f64().expect("luminance");
    assert!((y - 1e6).abs() < 1e-6 * 1e6, "{v}");
    let r = s.get("/v1/lights/lamps/spectrum?rgb=1,1,1&wavelengths=400:700:100");
    assert_eq!(r.json()["wavelengths"], json!([400.0, 500.0, 600.0, 700.0]));
}

#[test]
fn bad_radiance_gets_a_problem_document() {
    let dir = Scratch::new("emission-http-bad");
    let s = start(&fit(&dir.0));
    for (rgb, needle) in [
        ("-1,0.5,0.5", "negative"),
        ("NaN,1,1", "NaN"),
        ("1,inf,1", "infinite"),
        ("0,0,0", "zero"),
        ("1,1", "3 comma-separated"),
        ("1,x,1", "rgb[1]"),
    ] {
        let r = s.get(&format!("/v1/lights/lamps/spectrum?rgb={rgb}"));
        let detail = r.problem(422, "invalid-value");
        assert!(detail.contains(needle), "{rgb}: {detail}");
    }
    let r = s.get("/v1/lights/lamps/spectrum?rgb=1,1,1&wavelengths=300:900:5");
    assert!(r.problem(422, "invalid-value").contains("wavelengths"));
    let r = s.get("/v1/lights/lamps/spectrum?rgb=1,1,1&gain=2");
    r.problem(400, "malformed-query");
    for (body, needle) in [
        (json!({"rgb": [[1, 1, 1], [0, 0, 0]]}), "rgb[1]: "),
        (json!({"rgb": [[1, -2, 1]]}), "negative"),
        (json!({"rgb": [[1, 1, 1]], "encoding": "srgb"}), "encoding"),
    ] {
        let r = s.post_json("/v1/lights/lamps/spectrum", &body);
        let detail = r.problem(422, "invalid-value");
        assert!(detail.contains(needle), "{body}: {detail}");
    }
    let r = s.get("/v1/lights/nope/spectrum?rgb=1,1,1");
    assert!(r.problem(404, "unknown-model").contains("lamps"));
    // A server without emission models lists none and says how to serve one.
    let plain = Server::tiny(&[]);
    assert_eq!(plain.get("/v1/lights").json(), json!({"lights": []}));
    let r = plain.get("/v1/lights/lamps/spectrum?rgb=1,1,1");
    assert!(r.problem(404, "unknown-model").contains("--emission-model"));
}

#[test]
fn the_openapi_document_lists_the_light_routes() {
    let s = Server::tiny(&[]);
    let doc = s.get("/openapi.json").json();
    let paths = &doc["paths"];
    assert!(paths["/v1/lights"]["get"].is_object(), "{paths}");
    assert!(paths["/v1/lights/{id}"]["get"].is_object(), "{paths}");
    let spectrum = &paths["/v1/lights/{id}/spectrum"];
    assert!(
        spectrum["get"]["responses"]["422"].is_object(),
        "{spectrum}"
    );
    assert!(
        spectrum["post"]["responses"]["422"].is_object(),
        "{spectrum}"
    );
    let rgb = &doc["components"]["schemas"]["LightRequest"]["properties"]["rgb"];
    assert_eq!(rgb["items"]["items"]["minimum"], 0.0, "{rgb}");
    assert_eq!(rgb["items"]["maxItems"], 3, "{rgb}");
    let names: Vec<&str> = spectrum["get"]["parameters"]
        .as_array()
        .expect("parameters")
        .iter()
        .filter_map(|p| p["name"].as_str())
        .collect();
    assert_eq!(names, ["id", "rgb", "wavelengths"]);
}
