//! The page the service serves (`/`, `/assets/{version}/…`): content types, the
//! Content-Security-Policy, caching, 404s, no token needed; and `GET /v1/models/{id}/compare`,
//! which its explorer plots, against the uplift route and its own bad-input answers.

use uplift_tests::server::Server;

const CSP: &str = "default-src 'self'; script-src 'self'; style-src 'self'; img-src 'self' blob: data:; \
    connect-src 'self'; object-src 'none'; base-uri 'none'; frame-ancestors 'none'; form-action 'none'";

/// The asset URLs the HTML names (`/assets/…` in `href` and `src`).
fn asset_urls(html: &str) -> Vec<String> {
    html.split("\"/assets/")
        .skip(1)
        .map(|rest| format!("/assets/{}", rest.split('"').next().unwrap_or("")))
        .collect()
}

#[test]
fn the_page_and_its_assets_are_served_with_their_types_policy_and_caching() {
    let s = Server::tiny(&[]);
    let page = s.get("/");
    assert_eq!(page.status, 200);
    assert_eq!(
        page.header("content-type"),
        Some("text/html; charset=utf-8")
    );
    assert_eq!(page.header("cache-control"), Some("no-cache"));
    assert_eq!(page.header("content-security-policy"), Some(CSP));
    assert_eq!(page.header("x-content-type-options"), Some("nosniff"));
    let html = page.text();
    assert!(!html.contains("<script>") && !html.contains(" style="));
    let urls = asset_urls(&html);
    assert!(urls.len() >= 4, "{urls:?}");
    let version = urls[0].split('/').nth(2).unwrap_or("").to_string();
    assert_eq!(version.len(), 12, "{urls:?}");
    for url in &urls {
        assert!(url.starts_with(&format!("/assets/{version}/")), "{url}");
        let r = s.get(url);
        assert_eq!(r.status, 200, "{url}");
        let want = match url.rsplit('.').next() {
            Some("js") => "text/javascript; charset=utf-8",
            Some("css") => "text/css; charset=utf-8",
            Some("svg") => "image/svg+xml",
            other => panic!("unexpected asset {url} ({other:?})"),
        };
        assert_eq!(r.header("content-type"), Some(want), "{url}");
        assert_eq!(
            r.header("cache-control"),
            Some("public, max-age=31536000, immutable"),
            "{url}"
        );
        assert_eq!(r.header("content-security-policy"), Some(CSP), "{url}");
        assert_eq!(r.header("x-content-type-options"), Some("nosniff"), "{url}");
    }
    // The modules app.js imports are served under the same version.
    for module in [
        "api.js",
        "explorer.js",
        "jobs.js",
        "models.js",
        "vendor/uPlot.esm.js",
    ] {
        let r = s.get(&format!("/assets/{version}/{module}"));
        assert_eq!(r.status, 200, "{module}");
        assert!(r.text().contains("export"), "{module}");
    }
    let licence = s.get(&format!("/assets/{version}/vendor/LICENSE"));
    assert!(licence.text().contains("MIT"));
    // Unknown names and other builds' versions are 404 problems.
    let r = s.get(&format!("/assets/{version}/nope.js"));
    assert!(r.problem(404, "not-found").contains("nope.js"));
    let r = s.get("/assets/000000000000/app.js");
    assert!(r.problem(404, "not-found").contains("reload"));
    let r = s.get("/index.html");
    r.problem(404, "not-found");
    // The page is not an API operation: not in the OpenAPI document.
    let doc = s.get("/openapi.json").json();
    let paths = doc["paths"].as_object().expect("paths");
    assert!(paths
        .keys()
        .all(|p| p.starts_with("/v1/") || !p.starts_with("/assets")));
    assert!(!paths.contains_key("/"));
    assert!(paths.contains_key("/v1/models/{id}/compare"));
}

#[test]
fn behind_a_token_the_page_loads_and_the_api_still_refuses() {
    let s = Server::start(
        &["--model", uplift_tests::tiny_model().path.to_str().unwrap()],
        &[("UPLIFT_TOKEN", "s3cret")],
    );
    s.wait_ready(std::time::Duration::from_secs(10));
    let page = s.get("/");
    assert_eq!(page.status, 200);
    for url in asset_urls(&page.text()) {
        assert_eq!(s.get(&url).status, 200, "{url}");
    }
    s.get("/v1/models").problem(401, "unauthorized");
    s.get("/v1/models/tiny/compare?rgb=0.2,0.4,0.6")
        .problem(401, "unauthorized");
}

fn spectrum(v: &serde_json::Value) -> Vec<f64> {
    v.as_array()
        .expect("array")
        .iter()
        .map(|x| x.as_f64().expect("number"))
        .collect()
}

#[test]
fn compare_gives_the_uplift_answer_the_sigmoid_and_the_constraint() {
    let s = Server::tiny(&[]);
    let r = s.get("/v1/models/tiny/compare?rgb=0.2,0.4,0.6&encoding=linear");
    assert_eq!(r.status, 200, "{}", r.text());
    let v = r.json();
    let up = s
        .get("/v1/models/tiny/uplift?rgb=0.2,0.4,0.6&encoding=linear")
        .json();
    assert_eq!(v["wavelengths"], up["wavelengths"]);
    assert_eq!(v["spectra"][0]["method"], "model");
    assert_eq!(v["spectra"][1]["method"], "sigmoid");
    // The model's spectrum is the uplift route's, sample for sample (f32 both).
    let (ours, theirs) = (
        spectrum(&v["spectra"][0]["spectrum"]),
        spectrum(&up["spectra"][0]),
    );
    assert!(ours
        .iter()
        .zip(&theirs)
        .all(|(a, b)| *a as f32 == *b as f32));
    assert!(v["constraint"].is_null());
    assert_eq!(v["spectra"].as_array().map(Vec::len), Some(2));
    let lights: Vec<&str> = v["lights"]
        .as_array()
        .unwrap()
        .iter()
        .map(|l| l["illuminant"].as_str().unwrap())
        .collect();
    assert_eq!(lights, ["D65", "F11", "LED-B3", "A"]);
    // Under D65 both methods have the colour's RGB: the display shows the input, and the two
    // agree; under F11 they differ (metamers).
    let d65 = &v["lights"][0];
    for (c, lin) in [0.2f64, 0.4, 0.6].iter().enumerate() {
        let encoded = if *lin <= 0.0031308 {
            12.92 * lin
        } else {
            1.055 * lin.powf(1.0 / 2.4) - 0.055
        };
        let shown = d65["swatches"][0]["srgb"][c].as_f64().unwrap();
        assert!((shown - encoded).abs() < 2e-3, "{c}: {shown} vs {encoded}");
    }
    let de = |l: &serde_json::Value| l["differences"][0]["delta_e2000"].as_f64().unwrap();
    assert!(de(d65) < 0.05, "{}", de(d65));
    assert!(de(&v["lights"][1]) > de(d65));

    // At a constraint's RGB: its stored spectrum, which the model reproduces there.
    let detail = s.get("/v1/models/tiny").json();
    let rgb = &detail["constraint_rgb"][0];
    let q = format!(
        "rgb={},{},{}&encoding=linear&illuminants=D65,FL11",
        rgb[0], rgb[1], rgb[2]
    );
    let v = s.get(&format!("/v1/models/tiny/compare?{q}")).json();
    assert_eq!(v["constraint"]["name"], detail["constraint_names"][0]);
    assert_eq!(v["constraint"]["in_leaf"], true);
    assert_eq!(v["spectra"][2]["method"], "constraint");
    let (model, stored) = (
        spectrum(&v["spectra"][0]["spectrum"]),
        spectrum(&v["spectra"][2]["spectrum"]),
    );
    let worst = model
        .iter()
        .zip(&stored)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst < 2e-3, "{worst}");
    for light in v["lights"].as_array().unwrap() {
        let pairs = light["differences"].as_array().unwrap();
        assert_eq!(pairs.len(), 3);
        assert_eq!(
            (pairs[1]["a"].as_str(), pairs[1]["b"].as_str()),
            (Some("model"), Some("constraint"))
        );
        assert!(pairs[1]["delta_e2000"].as_f64().unwrap() < 0.1, "{light}");
    }

    // Beside it, outside its leaf but within its support radius: still its neighbourhood, named
    // with the distance (the largest per-channel difference).
    let radius = v["constraint"]["radius"].as_f64().unwrap();
    let step = radius / 2.0;
    let near: Vec<f64> = (0..3)
        .map(|c| {
            let x = rgb[c].as_f64().unwrap();
            if x + step <= 1.0 {
                x + step
            } else {
                x - step
            }
        })
        .collect();
    let q = format!("rgb={},{},{}&encoding=linear", near[0], near[1], near[2]);
    let v = s.get(&format!("/v1/models/tiny/compare?{q}")).json();
    assert_eq!(
        v["constraint"]["name"], detail["constraint_names"][0],
        "{v}"
    );
    assert_eq!(v["constraint"]["in_leaf"], false);
    let distance = v["constraint"]["distance"].as_f64().unwrap();
    assert!((distance - step).abs() < 1e-9, "{distance} vs {step}");
    assert_eq!(v["spectra"][2]["method"], "constraint");
}

#[test]
fn compare_refuses_bad_input_by_name() {
    let s = Server::tiny(&[]);
    for (query, needle) in [
        ("rgb=0.2,0.4,0.6&illuminants=D65,moon", "moon"),
        (
            "rgb=0.2,0.4,0.6&illuminants=D65,,A",
            "illuminants[1] is empty",
        ),
        (
            "rgb=0.2,0.4,0.6&illuminants=D65,D50,E,A,F1,F2,F3,F4,F5",
            "at most 8",
        ),
        ("rgb=0.2,0.4,1.6", "rgb[2]"),
        ("rgb=0.2,0.4", "3 comma-separated"),
        ("rgb=300,0,0&encoding=srgb8", "r"),
    ] {
        let detail = s
            .get(&format!("/v1/models/tiny/compare?{query}"))
            .problem(422, "invalid-value");
        assert!(detail.contains(needle), "{query}: {detail}");
    }
    s.get("/v1/models/tiny/compare")
        .problem(400, "malformed-query");
    s.get("/v1/models/tiny/compare?rgb=0.2,0.4,0.6&colour=red")
        .problem(400, "malformed-query");
    s.get("/v1/models/nope/compare?rgb=0.2,0.4,0.6")
        .problem(404, "unknown-model");
}
