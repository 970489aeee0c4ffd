//! Scene models through the command line: fitted from a texture, they answer its texels with the
//! full model's bits and follow their policy outside.

use std::process::Output;
use uplift_tests::{text, uplift_with_input, Scratch};

fn rows(out: &Output) -> Vec<Vec<f32>> {
    text(&out.stdout)
        .lines()
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect()
}

#[test]
fn scene_model_answers_its_texels_like_the_full_model() {
    let dir = Scratch::new("scene");
    let p = |n: &str| dir.0.join(n).to_str().unwrap().to_string();
    // A 64×64 texture of warm browns: a few hundred colours in one corner of the cube.
    let img = image::RgbImage::from_fn(64, 64, |x, y| {
        image::Rgb([
            (110 + x) as u8,
            (60 + y / 2) as u8,
            (30 + (x + y) % 17) as u8,
        ])
    });
    img.save(p("wood.png")).unwrap();
    let scene = "{\"textures\": [\"wood.png\"], \"atlases\": [\"tcs\"]}".to_string();
    std::fs::write(p("scene.json"), scene).unwrap();

    let out = uplift_with_input(
        &[
            "fit",
            "--depth",
            "4",
            "--scene",
            &p("scene.json"),
            "--outside",
            "error",
            "--compare-full",
            "--out",
            &p("scene.uplift"),
            "-q",
        ],
        "",
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("base cells modelled")
            && text(&out.stderr).contains("the full model's, bit for bit"),
        "{}",
        text(&out.stderr)
    );
    let out = uplift_with_input(
        &[
            "fit",
            "--depth",
            "4",
            "--atlas",
            "tcs",
            "--out",
            &p("full.uplift"),
            "-q",
        ],
        "",
    );
    assert!(out.status.success(), "{}", text(&out.stderr));

    let out = uplift_with_input(&["inspect", &p("scene.uplift")], "");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let sc = &v["report"]["scene"];
    assert!(
        sc["modelled_cells"].as_u64().unwrap() * 4 < sc["total_cells"].as_u64().unwrap(),
        "{sc}"
    );
    assert!(
        sc["full_model"]["file_bytes"].as_u64().unwrap() > v["file"]["bytes"].as_u64().unwrap()
    );

    let mut texels: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    texels.sort_unstable();
    texels.dedup();
    let input: String = texels
        .iter()
        .map(|t| format!("{} {} {}\n", t[0], t[1], t[2]))
        .collect();
    let a = uplift_with_input(
        &[
            "query",
            "--model",
            &p("scene.uplift"),
            "--encoding",
            "srgb8",
        ],
        &input,
    );
    let b = uplift_with_input(
        &["query", "--model", &p("full.uplift"), "--encoding", "srgb8"],
        &input,
    );
    assert!(
        a.status.success() && b.status.success(),
        "{}{}",
        text(&a.stderr),
        text(&b.stderr)
    );
    // The values are written shortest-round-trip, so equal text is equal bits.
    assert_eq!(rows(&a).len(), texels.len());
    for (x, y) in text(&a.stdout).lines().zip(text(&b.stdout).lines()) {
        assert_eq!(x, y, "scene and full model differ");
    }
    assert_eq!(sc["full_model"]["colours_differing"].as_u64(), Some(0));

    // Outside the region: an error naming the line under `--outside error`…
    let out = uplift_with_input(
        &[
            "query",
            "--model",
            &p("scene.uplift"),
            "--encoding",
            "srgb8",
        ],
        "120 70 40\n20 200 240\n",
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("line 2") && text(&out.stderr).contains("outside the region"),
        "{}",
        text(&out.stderr)
    );
    // …and a sigmoid answer, marked as not modelled, under `--outside sigmoid`.
    let out = uplift_with_input(
        &[
            "fit",
            "--depth",
            "4",
            "--scene",
            &p("scene.json"),
            "--out",
            &p("scene-sig.uplift"),
            "-q",
        ],
        "",
    );
    assert!(out.status.success());
    let out = uplift_with_input(
        &[
            "query",
            "--model",
            &p("scene-sig.uplift"),
            "--encoding",
            "srgb8",
            "--annotate",
        ],
        "120 70 40\n20 200 240\n",
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let lines: Vec<String> = text(&out.stdout).lines().map(String::from).collect();
    assert_eq!(lines[0].split(',').nth(81), Some("1"));
    assert_eq!(lines[1].split(',').nth(81), Some("0"));
    assert!(text(&out.stderr).contains("1 answer(s) lie outside"));

    // A broken scene file is a clear error.
    std::fs::write(p("bad.json"), "{\"textures\": 3}").unwrap();
    let out = uplift_with_input(
        &["fit", "--scene", &p("bad.json"), "--out", &p("x.uplift")],
        "",
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("not a valid scene file"));
}
