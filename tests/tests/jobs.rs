//! Batch texture jobs through the real `uplift-server`: submit, poll, download, errors, cancel,
//! paging, and durability across `kill -9`.
//!
//! The harness's tiny model (depth 3, four CIE test colours) is served with `--jobs --model`
//! (jobs are opt-in); textures are PNGs generated here with the `image` crate.

use serde_json::Value;
use std::path::Path;
use std::time::{Duration, Instant};
use uplift_spectral::spectrum::N_SAMPLES;
use uplift_tests::http::{request, Resp};
use uplift_tests::server::Server;
use uplift_tests::{tiny_model, Scratch};

/// Starts the server on the tiny model with `--jobs --data-dir data` and `extra` flags, its
/// standard error in `log_dir/stderr-N.log` (kept across restarts); waits until it is ready.
fn start_jobs(data: &Path, log_dir: &Path, extra: &[&str]) -> Server {
    static N: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let n = N.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let model = tiny_model().path.to_str().expect("utf-8 path");
    let data = data.to_str().expect("utf-8 path");
    let mut args = vec!["--jobs", "--model", model, "--data-dir", data];
    args.extend_from_slice(extra);
    let s = Server::start_logging(&args, &[], &log_dir.join(format!("stderr-{n}.log")));
    s.wait_ready(Duration::from_secs(20));
    s
}

/// `POST path` with `body` as an upload.
fn upload(s: &Server, path: &str, body: &[u8]) -> Resp {
    request(
        s.addr,
        "POST",
        path,
        &[("Content-Type", "application/octet-stream")],
        Some(body),
    )
}

/// The job routes as the tests use them.
trait JobRoutes {
    /// Submits `body` with the query `q`; asserts 202 and returns the job id.
    fn submit(&self, q: &str, body: &[u8]) -> String;
    /// `GET /v1/jobs/{id}`, asserted 200.
    fn status(&self, id: &str) -> Value;
    /// Polls until the job is finished; returns its last status.
    fn wait(&self, id: &str, limit: Duration) -> Value;
}

impl JobRoutes for Server {
    fn submit(&self, q: &str, body: &[u8]) -> String {
        let r = upload(self, &format!("/v1/jobs?{q}"), body);
        assert_eq!(r.status, 202, "{}", r.text());
        let v = r.json();
        let id = v["id"].as_str().expect("id").to_string();
        assert_eq!(v["state"], "queued");
        assert_eq!(v["url"], format!("/v1/jobs/{id}"));
        assert_eq!(
            r.header("location"),
            Some(format!("/v1/jobs/{id}").as_str())
        );
        id
    }

    fn status(&self, id: &str) -> Value {
        let r = self.get(&format!("/v1/jobs/{id}"));
        assert_eq!(r.status, 200, "{}", r.text());
        r.json()
    }

    fn wait(&self, id: &str, limit: Duration) -> Value {
        let start = Instant::now();
        loop {
            let v = self.status(id);
            let p = v["progress"].as_f64().expect("progress");
            assert!((0.0..=1.0).contains(&p), "{v}");
            if matches!(v["state"].as_str(), Some("done" | "failed" | "cancelled")) {
                return v;
            }
            assert!(
                start.elapsed() < limit,
                "job {id} not finished after {limit:?}: {v}\n{}",
                self.log()
            );
            std::thread::sleep(Duration::from_millis(50));
        }
    }
}

/// A `w`×`h` 8-bit RGB PNG: a smooth gradient (few colours) or pseudo-random noise (many).
fn png(w: u32, h: u32, noise: bool) -> Vec<u8> {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        if noise {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let v = state.to_le_bytes();
            image::Rgb([v[0], v[1], v[2]])
        } else {
            image::Rgb([(x * 255 / w.max(1)) as u8, (y * 255 / h.max(1)) as u8, 128])
        }
    });
    let mut out = std::io::Cursor::new(Vec::new());
    img.write_to(&mut out, image::ImageFormat::Png)
        .expect("encode png");
    out.into_inner()
}

fn artifact_names(v: &Value) -> Vec<String> {
    v["artifacts"]
        .as_array()
        .expect("artifacts")
        .iter()
        .map(|a| a["name"].as_str().expect("name").to_string())
        .collect()
}

#[test]
fn a_job_runs_to_done_and_serves_its_artifacts() {
    let dir = Scratch::new("jobs-done");
    let s = start_jobs(&dir.0.join("data"), &dir.0, &[]);
    let input = png(48, 32, false);
    let id = s.submit(
        "model=tiny&name=grad.png&outputs=exr,previews,heatmap&previews=D65,FL11,A&heatmap=FL11&half=false",
        &input,
    );
    let v = s.wait(&id, Duration::from_secs(120));
    assert_eq!(v["state"], "done", "{v}\n{}", s.log());
    assert_eq!(v["progress"], 1.0);
    assert_eq!(v["attempts"], 1);
    // The studio's textures are private to the server's user.
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let data = dir.0.join("data");
        let mode = |p: &Path| std::fs::metadata(p).expect("stat").permissions().mode() & 0o777;
        for d in ["", "uploads", "work", "artifacts"] {
            assert_eq!(mode(&data.join(d)), 0o700, "{d}");
        }
        assert_eq!(mode(&data.join("artifacts").join(&id)), 0o700);
        assert_eq!(mode(&data.join("jobs.sqlite")), 0o600);
    }
    assert_eq!(v["report"]["width"], 48);
    assert_eq!(v["report"]["height"], 32);
    assert!(v["timings"]["stages"]["uplift_s"].as_f64().is_some(), "{v}");
    assert!(v["timings"]["finished_ms"].as_i64() >= v["timings"]["started_ms"].as_i64());
    let names = artifact_names(&v);
    assert_eq!(names.len(), 5, "{names:?}");
    assert_eq!(names[0], "grad.spectral.exr");
    assert!(
        names.iter().any(|n| n.starts_with("grad.delta-e2000-")),
        "{names:?}"
    );

    // The spectral EXR: its texels are the library's answers.
    let r = s.get(&format!("/v1/jobs/{id}/artifacts/grad.spectral.exr"));
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("image/x-exr"));
    assert_eq!(
        v["artifacts"][0]["bytes"].as_u64(),
        Some(r.body.len() as u64)
    );
    let exr = dir.0.join("back.exr");
    std::fs::write(&exr, &r.body).expect("write exr");
    let (w, h, lambdas, spectra) = uplift_texture::read_spectral_exr(&exr).expect("read exr");
    assert_eq!((w, h, lambdas.len()), (48, 32, N_SAMPLES));
    let decoded = image::load_from_memory(&input).expect("png").to_rgb8();
    for (x, y) in [(0u32, 0u32), (47, 31), (20, 10)] {
        let p = decoded.get_pixel(x, y).0;
        let mut want = [0f32; N_SAMPLES];
        tiny_model().model.uplift_srgb8(p, &mut want);
        let got = &spectra[(y * w + x) as usize];
        for (g, e) in got.iter().zip(want.iter()) {
            assert!((g - e).abs() < 1e-5, "texel ({x},{y}) {p:?}: {g} vs {e}");
        }
    }

    // A preview is a PNG of the texture's size.
    let preview = names
        .iter()
        .find(|n| n.ends_with(".D65.png"))
        .expect("D65 preview");
    let r = s.get(&format!("/v1/jobs/{id}/artifacts/{preview}"));
    assert_eq!(r.status, 200);
    assert_eq!(r.header("content-type"), Some("image/png"));
    let img = image::load_from_memory(&r.body).expect("preview decodes");
    assert_eq!((img.width(), img.height()), (48, 32));

    // Errors: names outside the list, unknown jobs, finished jobs, bad parameters.
    s.get(&format!("/v1/jobs/{id}/artifacts/..%2Fjobs.sqlite"))
        .problem(404, "unknown-artifact");
    let r = s.get(&format!("/v1/jobs/{id}/artifacts/nope.png"));
    r.problem(404, "unknown-artifact");
    assert_eq!(r.json()["title"], "No such artifact");
    s.get("/v1/jobs/jdeadbeef").problem(404, "unknown-job");
    s.delete("/v1/jobs/jdeadbeef").problem(404, "unknown-job");
    let post = |q: &str, b: &[u8]| upload(&s, &format!("/v1/jobs?{q}"), b);
    post("outputs=jpeg", &input).problem(422, "invalid-value");
    post("previews=NOPE", &input).problem(422, "invalid-value");
    post("wavelengths=1:2", &input).problem(422, "invalid-value");
    // Once crashed the pipeline ("chunk size must be non-zero").
    post("wavelengths=380:780:1e-20", &input).problem(422, "invalid-value");
    post("half=maybe", &input).problem(400, "malformed-query");
    post("colour=red", &input).problem(400, "malformed-query");
    post("model=missing", &input).problem(404, "unknown-model");
    post("", b"").problem(422, "invalid-value");
    s.get("/v1/jobs?per_page=0").problem(422, "invalid-value");

    // The routes are in the OpenAPI document.
    let doc = s.get("/openapi.json").json();
    for p in [
        "/v1/jobs",
        "/v1/jobs/{id}",
        "/v1/jobs/{id}/artifacts/{name}",
    ] {
        assert!(doc["paths"][p].is_object(), "{p} missing");
    }
}

#[test]
fn a_running_job_reports_its_stage_and_time_left() {
    let dir = Scratch::new("jobs-progress");
    let s = start_jobs(&dir.0.join("data"), &dir.0, &[]);
    let id = s.submit(
        "model=tiny&name=noise.png&outputs=exr,previews",
        &png(384, 384, true),
    );
    let start = Instant::now();
    let (mut seen, mut last, mut stages) = (0, 0.0, vec![]);
    let done = loop {
        let v = s.status(&id);
        let p = v["progress"].as_f64().expect("progress");
        assert!(p >= last, "progress went back from {last}: {v}");
        last = p;
        match v["state"].as_str() {
            Some("running") if !v["stage"].is_null() => {
                seen += 1;
                let stage = v["stage"].as_str().expect("stage").to_string();
                assert!(
                    ["decode", "distinct", "uplift", "encode"].contains(&stage.as_str()),
                    "{v}"
                );
                let f = v["stage_fraction"].as_f64().expect("stage_fraction");
                assert!((0.0..=1.0).contains(&f), "{v}");
                if let Some(eta) = v["eta_s"].as_f64() {
                    assert!(eta.is_finite() && eta >= 0.0, "{v}");
                }
                if stages.last() != Some(&stage) {
                    stages.push(stage);
                }
            }
            Some("done" | "failed" | "cancelled") => break v,
            _ => {}
        }
        assert!(start.elapsed() < Duration::from_secs(240), "{v}");
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(done["state"], "done", "{done}\n{}", s.log());
    assert!(done["stage"].is_null() && done["eta_s"].is_null(), "{done}");
    eprintln!("{seen} running polls, stages {stages:?}");
    assert!(
        seen > 0,
        "the job finished before a poll saw it run; the test needs a bigger texture"
    );
    // Stages come in pipeline order.
    let order = |s: &String| {
        ["decode", "distinct", "uplift", "encode"]
            .iter()
            .position(|n| n == s)
    };
    assert!(
        stages.windows(2).all(|w| order(&w[0]) < order(&w[1])),
        "{stages:?}"
    );
}

#[test]
fn a_job_writes_what_the_local_pipeline_writes_with_the_same_options() {
    let dir = Scratch::new("jobs-options");
    let s = start_jobs(&dir.0.join("data"), &dir.0, &[]);
    let input = png(80, 48, true);
    let id = s.submit(
        "model=tiny&name=tex.png&outputs=exr&tiled=true&compression=zips&wavelengths=400:700:10",
        &input,
    );
    let v = s.wait(&id, Duration::from_secs(120));
    assert_eq!(v["state"], "done", "{v}\n{}", s.log());
    let remote = s
        .get(&format!("/v1/jobs/{id}/artifacts/tex.spectral.exr"))
        .body;

    let model = uplift_model::Model::load(&uplift_tests::tiny_model().path).expect("model");
    let opts = uplift_texture::TextureOptions {
        tiled: true,
        compression: uplift_texture::ExrCompression::Zips,
        wavelengths: uplift_spectral::spectrum::WavelengthGrid::parse("400:700:10").expect("grid"),
        previews: vec![],
        ..Default::default()
    };
    let out = dir.0.join("local");
    let never = std::sync::atomic::AtomicBool::new(false);
    uplift_texture::process_bytes(
        &model,
        &input,
        "tex.png",
        &out,
        &opts,
        &|_: &str, _: f64| {},
        &never,
    )
    .expect("local pipeline");
    let local = std::fs::read(out.join("tex.spectral.exr")).expect("local exr");
    assert!(
        remote == local,
        "the job's EXR differs from the local pipeline's"
    );
    // And it is what was asked for: tiled, with mip levels, ZIPS, 31 bands.
    let meta = exr::meta::MetaData::read_from_buffered(std::io::Cursor::new(&remote), false)
        .expect("exr header");
    let h = &meta.headers[0];
    assert!(h.blocks.has_tiles(), "scan lines, not tiles");
    assert_eq!(h.compression, exr::compression::Compression::ZIP1);
    let bands = h
        .channels
        .list
        .iter()
        .filter(|c| c.name.to_string().starts_with("T."))
        .count();
    assert_eq!(bands, 31);
    // An unknown compression is refused at submission.
    let r = upload(
        &s,
        "/v1/jobs?model=tiny&name=t.png&compression=lzma",
        &input,
    );
    assert_eq!(r.status, 422, "{}", r.text());
    assert!(r.text().contains("compression"), "{}", r.text());
}

#[test]
fn junk_and_oversized_uploads_fail_cleanly() {
    let dir = Scratch::new("jobs-junk");
    let s = start_jobs(
        &dir.0.join("data"),
        &dir.0,
        &["--max-upload-bytes", "100000", "--max-job-pixels", "4096"],
    );
    let id = s.submit("model=tiny&name=junk.png", b"this is not an image at all");
    let v = s.wait(&id, Duration::from_secs(30));
    assert_eq!(v["state"], "failed", "{v}");
    let err = v["error"].as_str().expect("error message");
    assert!(err.contains("junk.png"), "{err}");
    assert!(artifact_names(&v).is_empty());
    s.get(&format!("/v1/jobs/{id}/artifacts/junk.spectral.exr"))
        .problem(409, "job-state");

    // Too many pixels: the job fails before decoding.
    let id = s.submit("model=tiny&name=big.png", &png(128, 128, false));
    let v = s.wait(&id, Duration::from_secs(30));
    assert_eq!(v["state"], "failed", "{v}");
    assert!(
        v["error"].as_str().unwrap_or("").contains("too large"),
        "{v}"
    );

    // A header declaring more pixels than its data can hold (an interlaced 16-bit RGBA PNG with
    // 4 bytes of data): refused before the decoder allocates the image, saying why.
    let bomb = {
        let mut out = b"\x89PNG\r\n\x1a\n".to_vec();
        let mut ihdr = 64u32.to_be_bytes().to_vec();
        ihdr.extend_from_slice(&64u32.to_be_bytes());
        ihdr.extend_from_slice(&[16, 6, 0, 0, 1]);
        for (kind, data) in [
            (b"IHDR", ihdr),
            (b"IDAT", vec![0x78, 0x9c, 0x03, 0x00]),
            (b"IEND", vec![]),
        ] {
            out.extend_from_slice(&(data.len() as u32).to_be_bytes());
            let mut crc = crc32fast::Hasher::new();
            crc.update(kind);
            crc.update(&data);
            out.extend_from_slice(kind);
            out.extend_from_slice(&data);
            out.extend_from_slice(&crc.finalize().to_be_bytes());
        }
        out
    };
    let id = s.submit("model=tiny&name=bomb.png", &bomb);
    let v = s.wait(&id, Duration::from_secs(30));
    assert_eq!(v["state"], "failed", "{v}");
    let err = v["error"].as_str().unwrap_or("");
    assert!(err.contains("bomb.png") && err.contains("DEFLATE"), "{v}");

    // Larger than --max-upload-bytes: 413 at once.
    let big = vec![7u8; 200_000];
    let r = upload(&s, "/v1/jobs?model=tiny", &big);
    let d = r.problem(413, "body-too-large");
    assert!(d.contains("--max-upload-bytes"), "{d}");

    // The server keeps serving.
    assert_eq!(s.get("/healthz").status, 200);
    let id = s.submit(
        "model=tiny&name=ok.png&outputs=previews&previews=D65",
        &png(8, 8, false),
    );
    assert_eq!(s.wait(&id, Duration::from_secs(60))["state"], "done");
}

#[test]
fn queued_jobs_cancel_and_pages_list_them() {
    let dir = Scratch::new("jobs-cancel");
    let s = start_jobs(&dir.0.join("data"), &dir.0, &["--max-concurrent-jobs", "1"]);
    let big = s.submit(
        "model=tiny&name=noise.png&outputs=exr,previews",
        &png(384, 384, true),
    );
    let small = s.submit("model=tiny&name=small.png", &png(8, 8, false));
    let third = s.submit(
        "model=tiny&name=third.png&outputs=previews&previews=A",
        &png(8, 8, false),
    );
    let v = s.status(&small);
    assert_eq!(v["state"], "queued", "{v}");
    let r = s.delete(&format!("/v1/jobs/{small}"));
    assert_eq!(r.status, 200, "{}", r.text());
    assert_eq!(r.json()["state"], "cancelled");

    // Paging, newest first.
    let p1 = s.get("/v1/jobs?page=1&per_page=2").json();
    assert_eq!(p1["total"], 3);
    let ids: Vec<&str> = p1["jobs"]
        .as_array()
        .expect("jobs")
        .iter()
        .filter_map(|j| j["id"].as_str())
        .collect();
    assert_eq!(ids, [third.as_str(), small.as_str()]);
    let p2 = s.get("/v1/jobs?page=2&per_page=2").json();
    assert_eq!(p2["jobs"].as_array().map(|a| a.len()), Some(1));
    assert_eq!(p2["jobs"][0]["id"], big.as_str());
    let p3 = s.get("/v1/jobs?page=3&per_page=2").json();
    assert_eq!(p3["jobs"].as_array().map(|a| a.len()), Some(0));
    // The last page the document allows (int64): its offset once wrapped to the first page.
    let far = s
        .get("/v1/jobs?page=9223372036854775807&per_page=100")
        .json();
    assert_eq!(far["jobs"].as_array().map(|a| a.len()), Some(0), "{far}");
    // Past it, as the document says: a value error, not a page.
    let past = s.get("/v1/jobs?page=18446744073709551615&per_page=100");
    assert_eq!(past.status, 422, "{}", past.text());
    assert!(past.text().contains("largest page"), "{}", past.text());

    let vb = s.wait(&big, Duration::from_secs(240));
    assert_eq!(vb["state"], "done", "{vb}");
    let vt = s.wait(&third, Duration::from_secs(60));
    assert_eq!(vt["state"], "done", "{vt}");
    assert_eq!(s.status(&small)["state"], "cancelled");
    // A second DELETE removes the cancelled job; a third finds nothing.
    let r = s.delete(&format!("/v1/jobs/{small}"));
    assert_eq!(r.status, 204, "{}", r.text());
    assert!(r.body.is_empty());
    s.get(&format!("/v1/jobs/{small}"))
        .problem(404, "unknown-job");
    s.delete(&format!("/v1/jobs/{small}"))
        .problem(404, "unknown-job");

    // Cancelling a running job.
    let running = s.submit(
        "model=tiny&name=noise2.png&outputs=exr",
        &png(384, 384, true),
    );
    let start = Instant::now();
    while s.status(&running)["state"] != "running" {
        assert!(start.elapsed() < Duration::from_secs(30));
        std::thread::sleep(Duration::from_millis(10));
    }
    let r = s.delete(&format!("/v1/jobs/{running}"));
    if r.status == 200 {
        let v = s.wait(&running, Duration::from_secs(60));
        assert_eq!(v["state"], "cancelled", "{v}");
        assert!(artifact_names(&v).is_empty());
    } else {
        // It finished first, and was removed.
        assert_eq!(r.status, 204, "{}", r.text());
    }
}

#[test]
fn jobs_survive_kill_9() {
    let dir = Scratch::new("jobs-crash");
    let data = dir.0.join("data");
    let mut s = start_jobs(&data, &dir.0, &["--max-concurrent-jobs", "1"]);
    let first = s.submit("model=tiny&name=first.png", &png(16, 16, false));
    let v = s.wait(&first, Duration::from_secs(60));
    assert_eq!(v["state"], "done", "{v}");
    let exr_before = s
        .get(&format!("/v1/jobs/{first}/artifacts/first.spectral.exr"))
        .body;
    assert!(!exr_before.is_empty());

    let big = s.submit(
        "model=tiny&name=noise.png&outputs=exr,previews",
        &png(320, 320, true),
    );
    let queued = s.submit("model=tiny&name=later.png", &png(16, 16, false));
    let start = Instant::now();
    while s.status(&big)["state"] == "queued" && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let big_at_kill = s.status(&big)["state"].clone();
    let queued_at_kill = s.status(&queued)["state"].clone();
    s.kill9();
    eprintln!("at kill -9: big {big_at_kill}, second {queued_at_kill}");
    assert!(
        big_at_kill != "done" || queued_at_kill != "done",
        "both jobs finished before the kill; the test needs a bigger texture"
    );

    let s = start_jobs(&data, &dir.0, &["--max-concurrent-jobs", "1"]);
    let vb = s.wait(&big, Duration::from_secs(240));
    assert_eq!(vb["state"], "done", "{vb}\n{}", s.log());
    assert!(vb["attempts"].as_i64() >= Some(1));
    if big_at_kill == "running" {
        assert_eq!(vb["attempts"], 2, "{vb}");
    }
    assert!(s.log().contains("resuming jobs"), "{}", s.log());
    let vq = s.wait(&queued, Duration::from_secs(60));
    assert_eq!(vq["state"], "done", "{vq}");
    assert_eq!(artifact_names(&vb).len(), 4);

    // Earlier artifacts are intact.
    let v = s.status(&first);
    assert_eq!(v["state"], "done");
    let exr_after = s
        .get(&format!("/v1/jobs/{first}/artifacts/first.spectral.exr"))
        .body;
    assert_eq!(exr_before, exr_after);
    let list = s.get("/v1/jobs?per_page=10").json();
    assert_eq!(list["total"], 3);
}

#[test]
fn sigterm_interrupts_a_running_job_which_reruns_on_restart() {
    let dir = Scratch::new("jobs-term");
    let data = dir.0.join("data");
    let mut s = start_jobs(&data, &dir.0, &[]);
    let big = s.submit(
        "model=tiny&name=noise.png&outputs=exr,previews",
        &png(384, 384, true),
    );
    let start = Instant::now();
    while s.status(&big)["state"] == "queued" && start.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(5));
    }
    let at_term = s.status(&big)["state"].clone();
    s.signal("-TERM");
    let t = Instant::now();
    let status = s.wait_exit(Duration::from_secs(60));
    assert!(status.success(), "{status:?}\n{}", s.log());
    assert!(
        t.elapsed() < Duration::from_secs(20),
        "shutdown took {:?}",
        t.elapsed()
    );
    drop(s);
    let s = start_jobs(&data, &dir.0, &[]);
    let v = s.wait(&big, Duration::from_secs(240));
    let logs: Vec<String> = std::fs::read_dir(&dir.0)
        .map(|d| {
            d.flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with("stderr"))
                .map(|e| std::fs::read_to_string(e.path()).unwrap_or_default())
                .collect()
        })
        .unwrap_or_default();
    assert_eq!(
        v["state"],
        "done",
        "{v}\nat SIGTERM: {at_term}\n{}",
        logs.join("\n---\n")
    );
    if at_term == "running" {
        assert!(v["attempts"].as_i64() >= Some(1), "{v}");
    }
}

#[test]
fn the_job_api_is_off_without_jobs() {
    // A query replica: no --jobs, so no job store, and /v1/jobs says how to turn it on.
    let s = Server::tiny(&[]);
    let r = upload(&s, "/v1/jobs?model=tiny", &png(4, 4, false));
    let detail = r.problem(404, "not-found");
    assert!(detail.contains("--jobs"), "{detail}");
    let detail = s.get("/v1/jobs/0123").problem(404, "not-found");
    assert!(detail.contains("job API is off"), "{detail}");
    // Not served, so not documented either.
    let doc = s.get("/openapi.json").json();
    assert!(doc["paths"].get("/v1/jobs").is_none(), "{}", doc["paths"]);
    assert!(!s.log().contains("jobs enabled"), "{}", s.log());
}

/// Every entry under `dir` (recursively) with its permission bits.
#[cfg(unix)]
fn modes(dir: &Path) -> Vec<(String, u32)> {
    use std::os::unix::fs::PermissionsExt;
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).expect("read dir").flatten() {
            let m = e.metadata().expect("stat");
            if m.is_dir() {
                stack.push(e.path());
            }
            let name = e
                .path()
                .strip_prefix(dir)
                .expect("under")
                .display()
                .to_string();
            out.push((name, m.permissions().mode() & 0o777));
        }
    }
    out.sort();
    out
}

#[cfg(unix)]
#[test]
fn the_data_directory_is_private_from_creation_and_a_foreign_one_is_refused() {
    use std::os::unix::fs::PermissionsExt;
    let scratch = Scratch::new("jobs-private");
    // A new directory: made private, and everything in it created private (the store's
    // journal, uploads, artifacts), not chmodded after.
    let data = scratch.0.join("data");
    let s = start_jobs(&data, &scratch.0, &[]);
    let id = s.submit("model=tiny&name=t.png", &png(16, 16, true));
    let v = s.wait(&id, Duration::from_secs(60));
    assert_eq!(v["state"], "done", "{v}");
    let mode = |p: &Path| std::fs::metadata(p).expect("stat").permissions().mode() & 0o777;
    assert_eq!(mode(&data), 0o700);
    let all = modes(&data);
    assert!(all.iter().any(|(n, _)| n.ends_with(".exr")), "{all:?}");
    assert!(all.iter().any(|(n, _)| n == "jobs.sqlite-wal"), "{all:?}");
    for (name, m) in &all {
        let dir = data.join(name).is_dir();
        assert_eq!(*m, if dir { 0o700 } else { 0o600 }, "{name}: {m:o}");
    }
    drop(s);
    // Restarted on its own directory: taken again.
    let s = start_jobs(&data, &scratch.0, &[]);
    drop(s);

    // A directory holding someone else's files: refused, named, and left as it was.
    let theirs = scratch.0.join("theirs");
    std::fs::create_dir(&theirs).expect("mkdir");
    std::fs::write(theirs.join("notes.txt"), b"mine").expect("write");
    std::fs::set_permissions(&theirs, std::fs::Permissions::from_mode(0o755)).expect("chmod");
    let model = tiny_model().path.to_str().expect("utf-8").to_string();
    let out = std::process::Command::new(uplift_tests::binary("uplift-server"))
        .args([
            "--listen",
            "127.0.0.1:0",
            "--jobs",
            "--model",
            &model,
            "--data-dir",
        ])
        .arg(&theirs)
        .output()
        .expect("run");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0), "{err}");
    assert!(
        err.contains("notes.txt") && err.contains("not this server's"),
        "{err}"
    );
    assert_eq!(mode(&theirs), 0o755, "the refused directory keeps its mode");
    assert_eq!(
        std::fs::read_dir(&theirs).expect("read").count(),
        1,
        "nothing written into it"
    );

    // An empty existing directory (a freshly formatted volume, with its lost+found) is taken.
    let empty = scratch.0.join("empty");
    std::fs::create_dir_all(empty.join("lost+found")).expect("mkdir");
    let s = start_jobs(&empty, &scratch.0, &[]);
    assert!(empty.join(".uplift-data-dir").is_file());
    drop(s);
}
