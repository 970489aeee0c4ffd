//! Property-based fuzzing of the service's request parsers through the real axum router, in
//! process (no network): the uplift query string (`GET`), the JSON uplift body (`POST`), raw
//! and damaged bodies asking for the binary answer, and job submission (query and upload), with
//! the job status, artifact, cancel and list routes of each submitted job.
//!
//! The property for every request: never a 5xx (a panic in a handler is a 500 through the
//! panic catcher, in the compute pool an internal error), every 4xx an RFC 9457
//! `application/problem+json` body whose `status` is the response's, and every 200 or 202 the
//! documented shape (an [`uplift_api::UpliftResponse`] with one spectrum per colour at the listed
//! wavelengths, in [0, 1]; a binary answer of `X-Spectrum-Rows` × `X-Spectrum-Samples` f32; a
//! [`uplift_api::Submitted`] whose job then reads back as queued).
//!
//! The served model is the harness's tiny one (base depth 3, four constraints). CI runs a
//! short budget (a few seconds per target); `PROPTEST_CASES=N` runs N cases per target (see
//! the README's reliability table for the long run).

use axum::body::{Body, Bytes};
use axum::http::{HeaderMap, Method, Request, StatusCode};
use http_body_util::BodyExt;
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::OnceLock;
use tower::ServiceExt;
use uplift_api::{JobList, JobState, JobStatus, ProblemBody, Submitted, UpliftResponse};
use uplift_server::Config;
use uplift_spectral::spectrum::WavelengthGrid;
use uplift_tests::images::{mutate, mutations};
use uplift_tests::{tiny_model, Scratch};

mod requests;
use requests::{
    accept, content_type, encode, headers_of, json_body, model_id, number_text, splice_token,
    submit_query, uplift_query, upload_body,
};

/// Cases for a target: `PROPTEST_CASES` when set, else its short CI budget.
fn cases(default: u32) -> u32 {
    std::env::var("PROPTEST_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// Most colours per request, so that both limits (colours and body bytes) are reachable.
const MAX_COLOURS: usize = 400;
const MAX_BODY_BYTES: usize = 24 * 1024;
const MAX_UPLOAD_BYTES: usize = 64 * 1024;

/// The router on the tiny model with the job API (SQLite, no workers: submitted jobs stay
/// queued), and the runtime it runs on.
struct App {
    rt: tokio::runtime::Runtime,
    router: axum::Router,
    _dir: Scratch,
}

fn app() -> &'static App {
    static A: OnceLock<App> = OnceLock::new();
    A.get_or_init(|| {
        let rt = tokio::runtime::Builder::new_multi_thread()
            .worker_threads(2)
            .enable_all()
            .build()
            .expect("runtime");
        let dir = Scratch::new("fuzz-service");
        let config = Config {
            models: vec![tiny_model().path.clone()],
            compute_threads: Some(2),
            max_body_bytes: MAX_BODY_BYTES,
            max_colours: MAX_COLOURS,
            timeout_ms: 120_000,
            max_concurrent: 64,
            jobs: true,
            data_dir: Some(dir.0.join("jobs")),
            replica_id: Some("fuzz".into()),
            job_lease_ms: 60_000,
            max_upload_bytes: MAX_UPLOAD_BYTES,
            max_concurrent_uploads: 8,
            upload_timeout_ms: 60_000,
            max_job_pixels: 4096,
            max_concurrent_jobs: 1,
            ..Config::default()
        };
        let router = rt
            .block_on(uplift_server::in_process(&config))
            .expect("the service in process");
        App {
            rt,
            router,
            _dir: dir,
        }
    })
}

struct Answer {
    status: StatusCode,
    headers: HeaderMap,
    body: Bytes,
}

impl Answer {
    fn header(&self, name: &str) -> Option<&str> {
        self.headers.get(name).and_then(|v| v.to_str().ok())
    }

    fn content_type(&self) -> &str {
        self.header("content-type").unwrap_or("")
    }
}

/// Sends one request through the router.
fn send(req: Request<Body>) -> Answer {
    let a = app();
    a.rt.block_on(async {
        let res = a.router.clone().oneshot(req).await.expect("infallible");
        let (parts, body) = res.into_parts();
        let body = body.collect().await.expect("response body").to_bytes();
        Answer {
            status: parts.status,
            headers: parts.headers,
            body,
        }
    })
}

/// A request, or `None` when the generated URI or a header is not one HTTP can carry (hyper
/// refuses those before any router sees them).
fn request(
    method: Method,
    uri: &str,
    headers: &[(&str, &str)],
    body: Vec<u8>,
) -> Option<Request<Body>> {
    let mut b = Request::builder().method(method).uri(uri);
    for (k, v) in headers {
        b = b.header(*k, *v);
    }
    b.body(Body::from(body)).ok()
}

/// What every answer must be: no 5xx; a 4xx is a problem document agreeing with the status.
fn check_common(a: &Answer, what: &str) -> Result<(), TestCaseError> {
    let body = String::from_utf8_lossy(&a.body);
    prop_assert!(!a.status.is_server_error(), "{what}: {} {body}", a.status);
    prop_assert!(
        a.status.is_success() || a.status.is_client_error(),
        "{what}: unexpected {} {body}",
        a.status
    );
    prop_assert!(a.header("x-request-id").is_some(), "{what}: no request id");
    if a.status.is_client_error() {
        prop_assert_eq!(
            a.content_type(),
            "application/problem+json",
            "{}: {} {}",
            what,
            a.status,
            body
        );
        let p: ProblemBody = serde_json::from_slice(&a.body)
            .map_err(|e| TestCaseError::fail(format!("{what}: problem body {e}: {body}")))?;
        prop_assert_eq!(p.status, a.status.as_u16(), "{}: {}", what, body);
        prop_assert!(
            p.r#type
                .starts_with(uplift_api::problem::PROBLEM_TYPE_PREFIX),
            "{what}: {body}"
        );
        prop_assert!(
            !p.detail.is_empty() && !p.title.is_empty(),
            "{what}: {body}"
        );
        prop_assert_eq!(Some(p.request_id.as_str()), a.header("x-request-id"));
    }
    Ok(())
}

fn reflectance(v: f32) -> bool {
    v.is_finite() && (-1e-6..=1.0 + 1e-6).contains(&v)
}

/// A 200 from an uplift route: the JSON or binary shape, `rows` colours when known.
fn check_uplift_ok(a: &Answer, rows: Option<usize>, what: &str) -> Result<(), TestCaseError> {
    prop_assert_eq!(a.header("x-model"), Some("tiny"), "{}", what);
    match a.content_type() {
        "application/json" => {
            let r: UpliftResponse = serde_json::from_slice(&a.body).map_err(|e| {
                TestCaseError::fail(format!(
                    "{what}: answer {e}: {}",
                    String::from_utf8_lossy(&a.body)
                ))
            })?;
            prop_assert_eq!(&r.model, "tiny");
            let n = r.spectra.len();
            if let Some(rows) = rows {
                prop_assert_eq!(n, rows, "{}", what);
            }
            prop_assert_eq!(r.constraints.len(), n);
            prop_assert_eq!(r.modelled.len(), n);
            prop_assert!(!r.wavelengths.is_empty());
            prop_assert!(r.wavelengths.windows(2).all(|w| w[0] < w[1]), "{what}");
            prop_assert!(
                r.wavelengths
                    .iter()
                    .all(|l| (380.0..=780.0 + 1e-6).contains(l)),
                "{what}"
            );
            for s in &r.spectra {
                prop_assert_eq!(s.len(), r.wavelengths.len(), "{}", what);
                prop_assert!(s.iter().all(|v| reflectance(*v)), "{what}: {s:?}");
            }
        }
        "application/octet-stream" => {
            let num = |h: &str| -> Result<usize, TestCaseError> {
                a.header(h)
                    .and_then(|v| v.parse().ok())
                    .ok_or_else(|| TestCaseError::fail(format!("{what}: header {h}")))
            };
            let n = num("x-spectrum-rows")?;
            let samples = num("x-spectrum-samples")?;
            let hits = num("x-constraint-hits")?;
            if let Some(rows) = rows {
                prop_assert_eq!(n, rows, "{}", what);
            }
            prop_assert!(hits <= n);
            prop_assert_eq!(a.body.len(), n * samples * 4, "{}", what);
            let grid = a
                .header("x-wavelengths")
                .and_then(|g| WavelengthGrid::parse(g).ok())
                .ok_or_else(|| TestCaseError::fail(format!("{what}: X-Wavelengths")))?;
            prop_assert_eq!(grid.len(), samples, "{}", what);
            for c in a.body.chunks_exact(4) {
                let v = f32::from_le_bytes([c[0], c[1], c[2], c[3]]);
                prop_assert!(reflectance(v), "{what}: {v}");
            }
        }
        other => prop_assert!(false, "{what}: content type {other:?}"),
    }
    Ok(())
}

/// Counts of outcomes, printed after each target (how much of the input space got past the
/// parsers).
#[derive(Default)]
struct Tally(Vec<(String, AtomicU64)>);

impl Tally {
    fn new(names: &[&str]) -> Tally {
        Tally(
            names
                .iter()
                .map(|n| (n.to_string(), AtomicU64::new(0)))
                .collect(),
        )
    }

    fn add(&self, name: &str) {
        if let Some((_, c)) = self.0.iter().find(|(n, _)| n == name) {
            c.fetch_add(1, Ordering::Relaxed);
        }
    }

    fn status(&self, s: StatusCode) {
        self.add(&s.as_u16().to_string());
    }

    fn show(&self) -> String {
        self.0
            .iter()
            .map(|(n, c)| format!("{n}: {}", c.load(Ordering::Relaxed)))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

const STATUSES: [&str; 10] = [
    "200", "202", "400", "404", "405", "406", "409", "413", "415", "422",
];

/// [`uplift_tests::fuzz::run`] with this file's regressions and `tally`'s figures.
fn run<S: Strategy>(
    name: &str,
    cases: u32,
    strategy: S,
    tally: &Tally,
    test: impl Fn(S::Value) -> Result<(), TestCaseError>,
) {
    uplift_tests::fuzz::run(file!(), name, cases, strategy, || tally.show(), test)
}

#[test]
fn uplift_get_queries_never_fail_the_server() {
    app();
    let tally = Tally::new(&STATUSES);
    run(
        "uplift GET",
        cases(4096),
        (model_id(), uplift_query(), accept()),
        &tally,
        |(id, query, accept)| {
            let uri = format!("/v1/models/{id}/uplift?{query}");
            let headers = headers_of(&accept, &None);
            let Some(req) = request(Method::GET, &uri, &headers, vec![]) else {
                return Ok(());
            };
            let a = send(req);
            tally.status(a.status);
            let what = format!("GET {uri} {headers:?}");
            check_common(&a, &what)?;
            if a.status == StatusCode::OK {
                check_uplift_ok(&a, Some(1), &what)?;
            }
            Ok(())
        },
    );
}

#[test]
fn uplift_json_bodies_never_fail_the_server() {
    app();
    let tally = Tally::new(&STATUSES);
    let damage = prop::option::weighted(
        0.3,
        prop_oneof![3 => mutations(3), 1 => prop::collection::vec(splice_token(), 1..3)],
    );
    run(
        "uplift POST JSON",
        cases(4096),
        (model_id(), json_body(), damage, accept(), content_type()),
        &tally,
        |(id, (body, rows), damage, accept, ct)| {
            let text = serde_json::to_vec(&body).expect("serialise");
            let (bytes, rows) = match &damage {
                Some(m) if !m.is_empty() => (mutate(&text, m), None),
                _ => (text, rows),
            };
            let uri = format!("/v1/models/{id}/uplift");
            let headers = headers_of(&accept, &ct);
            let what = format!(
                "POST {uri} {headers:?} {}",
                String::from_utf8_lossy(&bytes[..bytes.len().min(400)])
            );
            let Some(req) = request(Method::POST, &uri, &headers, bytes) else {
                return Ok(());
            };
            let a = send(req);
            tally.status(a.status);
            check_common(&a, &what)?;
            if a.status == StatusCode::OK {
                check_uplift_ok(&a, rows, &what)?;
            }
            Ok(())
        },
    );
}

#[test]
fn raw_and_damaged_bodies_for_binary_answers_never_fail_the_server() {
    app();
    let tally = Tally::new(&STATUSES);
    let body = prop_oneof![
        2 => prop::collection::vec(any::<u8>(), 0..600),
        3 => (json_body(), mutations(6)).prop_map(|((v, _), m)| {
            mutate(&serde_json::to_vec(&v).expect("serialise"), &m)
        }),
        1 => (0usize..(MAX_BODY_BYTES + 4096)).prop_map(|n| {
            // Around the body limit: a valid start, then padding.
            let mut b = br#"{"rgb":[[0.1,0.2,0.3]]"#.to_vec();
            b.resize(n.max(b.len()), b' ');
            b.push(b'}');
            b
        }),
    ];
    let accept = prop_oneof![
        6 => Just(Some("application/octet-stream".to_string())),
        1 => accept(),
    ];
    run(
        "uplift POST raw bodies, binary answers",
        cases(4096),
        (body, accept, content_type()),
        &tally,
        |(bytes, accept, ct)| {
            let uri = "/v1/models/tiny/uplift";
            let headers = headers_of(&accept, &ct);
            let what = format!(
                "POST {uri} {headers:?} {:?}",
                &bytes[..bytes.len().min(200)]
            );
            let Some(req) = request(Method::POST, uri, &headers, bytes) else {
                return Ok(());
            };
            let a = send(req);
            tally.status(a.status);
            check_common(&a, &what)?;
            if a.status == StatusCode::OK {
                check_uplift_ok(&a, None, &what)?;
            }
            Ok(())
        },
    );
}

#[test]
fn job_submissions_never_fail_the_server() {
    app();
    let tally = Tally::new(&STATUSES);
    let list_query = (
        prop::option::of(prop_oneof![
            number_text(),
            Just("0".into()),
            Just("18446744073709551616".into())
        ]),
        prop::option::of(prop_oneof![
            number_text(),
            Just("1000".into()),
            Just("101".into())
        ]),
    );
    let artifact = prop_oneof![
        Just("texture.spectral.exr".to_string()),
        Just("..%2Fjobs.sqlite".to_string()),
        "[a-zA-Z0-9._-]{1,16}",
    ];
    run(
        "job submission",
        cases(512),
        (
            submit_query(),
            upload_body(),
            list_query,
            artifact,
            any::<bool>(),
        ),
        &tally,
        |(query, body, (page, per_page), artifact, cancel)| {
            let uri = format!("/v1/jobs?{query}");
            let len = body.len();
            let what = format!("POST {uri} ({len} bytes)");
            let headers = [("content-type", "application/octet-stream")];
            let Some(req) = request(Method::POST, &uri, &headers, body) else {
                return Ok(());
            };
            let a = send(req);
            tally.status(a.status);
            check_common(&a, &what)?;
            if a.status.is_success() {
                prop_assert_eq!(a.status, StatusCode::ACCEPTED, "{}", what);
                let s: Submitted = serde_json::from_slice(&a.body)
                    .map_err(|e| TestCaseError::fail(format!("{what}: {e}")))?;
                prop_assert_eq!(s.state, JobState::Queued);
                prop_assert_eq!(&s.url, &format!("/v1/jobs/{}", s.id));
                prop_assert_eq!(a.header("location"), Some(s.url.as_str()));
                // The job reads back (no worker runs here: it stays queued).
                let r = send(request(Method::GET, &s.url, &[], vec![]).expect("status request"));
                check_common(&r, &format!("{what}: GET {}", s.url))?;
                prop_assert_eq!(r.status, StatusCode::OK);
                let st: JobStatus = serde_json::from_slice(&r.body)
                    .map_err(|e| TestCaseError::fail(format!("{what}: status {e}")))?;
                prop_assert_eq!(st.state, JobState::Queued);
                prop_assert_eq!(st.input_bytes, len as u64);
                prop_assert!(st.artifacts.is_empty());
                // No artifacts yet: a problem, whatever the name.
                let uri = format!("{}/artifacts/{artifact}", s.url);
                if let Some(req) = request(Method::GET, &uri, &[], vec![]) {
                    let r = send(req);
                    check_common(&r, &format!("{what}: GET {uri}"))?;
                    prop_assert!(
                        r.status.is_client_error(),
                        "{what}: GET {uri}: {}",
                        r.status
                    );
                }
                if cancel {
                    let r =
                        send(request(Method::DELETE, &s.url, &[], vec![]).expect("cancel request"));
                    check_common(&r, &format!("{what}: DELETE"))?;
                    prop_assert!(r.status.is_success(), "{what}: DELETE {}", r.status);
                }
            }
            // A page of the list, with generated paging.
            let mut q = vec![];
            if let Some(p) = &page {
                q.push(format!("page={}", encode(p, false)));
            }
            if let Some(p) = &per_page {
                q.push(format!("per_page={}", encode(p, false)));
            }
            let uri = format!("/v1/jobs?{}", q.join("&"));
            if let Some(req) = request(Method::GET, &uri, &[], vec![]) {
                let r = send(req);
                check_common(&r, &format!("GET {uri}"))?;
                if r.status == StatusCode::OK {
                    let _: JobList = serde_json::from_slice(&r.body)
                        .map_err(|e| TestCaseError::fail(format!("GET {uri}: {e}")))?;
                }
            }
            Ok(())
        },
    );
}
