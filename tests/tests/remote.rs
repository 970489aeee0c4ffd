//! `uplift remote …` against the real `uplift-server`: models, query, texture submit, status,
//! wait, download, and the error paths (unknown job, bad parameters, no server).

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};
use std::time::{Duration, Instant};
use uplift_tests::server::Server;
use uplift_tests::{binary, tiny_model, Scratch};

/// The server on `model` with the job API on (`--jobs --data-dir data`), logging to `log`.
fn start(model: &Path, data: &Path, log: &Path) -> Server {
    let model = model.to_str().expect("utf-8 path");
    let data = data.to_str().expect("utf-8 path");
    Server::start_logging(&["--jobs", "--model", model, "--data-dir", data], &[], log)
}

fn uplift(url: &str, args: &[&str]) -> Output {
    let mut cmd = Command::new(binary("uplift"));
    for (k, _) in std::env::vars() {
        if k.starts_with("UPLIFT_") {
            cmd.env_remove(k);
        }
    }
    cmd.env("UPLIFT_URL", url)
        .arg("remote")
        .arg("--quiet")
        .args(args);
    cmd.output().expect("run uplift")
}

fn ok(o: &Output) -> String {
    assert!(
        o.status.success(),
        "exit {:?}\nstdout: {}\nstderr: {}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn png(path: &Path, w: u32, h: u32) {
    let img = image::RgbImage::from_fn(w, h, |x, y| {
        image::Rgb([(x * 255 / w) as u8, (y * 255 / h) as u8, 90])
    });
    img.save(path).expect("save png");
}

#[test]
fn the_cli_drives_the_service() {
    let dir = Scratch::new("remote");
    let model = &tiny_model().path;
    let s = start(model, &dir.0.join("data"), &dir.0.join("server.log"));
    let url = s.url();

    // Models (the client retries 503 while the server loads).
    let start_t = Instant::now();
    let models: Value = loop {
        let o = uplift(&url, &["models"]);
        if o.status.success() {
            break serde_json::from_slice(&o.stdout).expect("models JSON");
        }
        assert!(
            start_t.elapsed() < Duration::from_secs(20),
            "{}",
            String::from_utf8_lossy(&o.stderr)
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(models["models"][0]["id"], "tiny");

    // Query: CSV with one spectrum per colour.
    let csv = ok(&uplift(
        &url,
        &[
            "query", "--model", "tiny", "0.2", "0.4", "0.6", "1", "0.5", "0",
        ],
    ));
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 3, "{csv}");
    assert!(lines[0].starts_with("r,g,b,constraint,380"), "{}", lines[0]);
    assert_eq!(lines[1].split(',').count(), 4 + 81);

    // Submit, status, wait, download.
    let tex = dir.0.join("wood.png");
    png(&tex, 24, 16);
    let id = ok(&uplift(
        &url,
        &[
            "texture",
            "submit",
            tex.to_str().expect("utf-8"),
            "--model",
            "tiny",
            "--previews",
            "D65,A",
        ],
    ))
    .trim()
    .to_string();
    assert!(id.starts_with('j'), "{id}");
    let st: Value =
        serde_json::from_str(&ok(&uplift(&url, &["texture", "status", &id]))).expect("status JSON");
    assert_eq!(st["id"], id.as_str());
    let out = dir.0.join("out");
    let done: Value = serde_json::from_str(&ok(&uplift(
        &url,
        &[
            "texture",
            "wait",
            &id,
            "--out",
            out.to_str().expect("utf-8"),
        ],
    )))
    .expect("JSON");
    assert_eq!(done["state"], "done", "{done}");
    for f in ["wood.spectral.exr", "wood.D65.png", "wood.A.png"] {
        let p = out.join(f);
        assert!(
            p.metadata().map(|m| m.len() > 0).unwrap_or(false),
            "{} missing",
            p.display()
        );
    }
    let (w, h, _, _) =
        uplift_texture::read_spectral_exr(&out.join("wood.spectral.exr")).expect("exr");
    assert_eq!((w, h), (24, 16));
    let one = dir.0.join("one");
    ok(&uplift(
        &url,
        &[
            "texture",
            "download",
            &id,
            "wood.A.png",
            "--out",
            one.to_str().expect("utf-8"),
        ],
    ));
    assert!(one.join("wood.A.png").exists());
    assert!(!one.join("wood.D65.png").exists());
    // Downloads run at once and leave only the artifacts (no temporary files).
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .expect("list")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(names, ["wood.A.png", "wood.D65.png", "wood.spectral.exr"]);
    // A name the job lacks is refused before anything is downloaded.
    let none = dir.0.join("none");
    let o = uplift(
        &url,
        &[
            "texture",
            "download",
            &id,
            "wood.D65.png",
            "wood.F11.png",
            "--out",
            none.to_str().expect("utf-8"),
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("has no artifact \"wood.F11.png\""),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(!none.exists(), "nothing is written for a refused download");

    // Submit --wait in one go.
    let out2 = dir.0.join("out2");
    let v: Value = serde_json::from_str(&ok(&uplift(
        &url,
        &[
            "texture",
            "submit",
            tex.to_str().expect("utf-8"),
            "--model",
            "tiny",
            "--outputs",
            "previews",
            "--previews",
            "FL11",
            "--wait",
            "--out",
            out2.to_str().expect("utf-8"),
        ],
    )))
    .expect("JSON");
    assert_eq!(v["state"], "done");
    assert_eq!(std::fs::read_dir(&out2).map(|d| d.count()).unwrap_or(0), 1);

    // Errors: the problem's detail, exit code 2 for client errors, 1 for a failed job.
    let o = uplift(&url, &["texture", "status", "jnope"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("unknown-job"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = uplift(
        &url,
        &[
            "texture",
            "submit",
            tex.to_str().expect("utf-8"),
            "--outputs",
            "jpeg",
        ],
    );
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("jpeg"));
    let junk = dir.0.join("junk.png");
    std::fs::write(&junk, b"not a png").expect("write");
    let o = uplift(
        &url,
        &[
            "texture",
            "submit",
            junk.to_str().expect("utf-8"),
            "--model",
            "tiny",
            "--wait",
        ],
    );
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("failed"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );

    // No server: connection errors are retried, then reported.
    drop(s);
    let o = uplift("http://127.0.0.1:9", &["models"]);
    assert_eq!(o.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&o.stderr).contains("cannot reach"),
        "{}",
        String::from_utf8_lossy(&o.stderr)
    );
}
