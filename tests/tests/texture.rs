//! `uplift texture` end to end through the real binary: a generated PNG with a small fitted model,
//! the spectral EXR read back and compared texel by texel with `uplift query` (the figure:
//! the spectrum at a texel equals the answer for that texel's RGB), previews, junk inputs,
//! 16-bit PNG and OpenEXR inputs.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use uplift_model::model::{to_srgb8, Model};
use uplift_tests::{binary, tcs_model, text, uplift, Scratch};
use uplift_texture::read_spectral_exr;

/// `uplift query` answers for `lines` (one `r g b` per line) in `encoding`, plus `extra` options.
fn query(encoding: &str, extra: &[&str], lines: &str) -> Vec<Vec<f32>> {
    let mut child = Command::new(binary("uplift"))
        .args([
            "query",
            "--model",
            tcs_model().to_str().unwrap(),
            "--encoding",
            encoding,
        ])
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn uplift query");
    child
        .stdin
        .take()
        .expect("stdin")
        .write_all(lines.as_bytes())
        .expect("write stdin");
    let out = child.wait_with_output().expect("wait");
    assert!(out.status.success(), "query: {}", text(&out.stderr));
    text(&out.stdout)
        .lines()
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect()
}

fn write_png(path: &Path, w: u32, h: u32, data: &[u8], colour: image::ExtendedColorType) {
    use image::ImageEncoder;
    let f = std::io::BufWriter::new(std::fs::File::create(path).expect("create png"));
    image::codecs::png::PngEncoder::new(f)
        .write_image(data, w, h, colour)
        .expect("encode png");
}

fn texture(input: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "texture",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--model",
        tcs_model().to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    uplift(&args)
}

fn max_diff(a: &[f32], b: &[f32]) -> f32 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f32::max)
}

#[test]
fn exr_spectra_equal_query_answers_and_previews_exist() {
    let dir = Scratch::new("texture-png");
    // Colours of the model's constraints (at their 8-bit sRGB, so they snap to their families),
    // then a pattern of repeated colours.
    let m = Model::load(tcs_model()).expect("load model");
    let mut texels: Vec<[u8; 3]> = m
        .constraints()
        .iter()
        .map(|c| to_srgb8(glam::DVec3::from_array(c.rgb)))
        .collect();
    assert!(!texels.is_empty());
    let (w, h) = (24u32, 16u32);
    for i in texels.len() as u32..w * h {
        let (x, y) = (i % w, i / w);
        texels.push([(x / 3 * 30) as u8, (y * 15) as u8, 255 - (x / 3 * 30) as u8]);
    }
    let data: Vec<u8> = texels.concat();
    let input = dir.0.join("board.png");
    write_png(&input, w, h, &data, image::ExtendedColorType::Rgb8);
    let out = dir.0.join("out");
    let run = texture(
        &input,
        &out,
        &["--json", "--heatmap", "FL11", "--heatmap-res", "8"],
    );
    assert!(run.status.success(), "{}", text(&run.stderr));
    let reports: serde_json::Value = serde_json::from_slice(&run.stdout).expect("JSON report");
    let r = &reports[0];
    assert_eq!(r["width"], 24);
    assert_eq!(r["height"], 16);
    assert!(r["distinct_colours"].as_u64().unwrap() < 384);
    assert!(r["constrained_texels"].as_u64().unwrap() >= m.constraints().len() as u64);
    for k in ["decode_s", "distinct_s", "uplift_s", "encode_s"] {
        assert!(r["timings"][k].as_f64().unwrap() >= 0.0, "{k}");
    }
    assert!(r["heatmap"]["max"].as_f64().unwrap() >= r["heatmap"]["mean"].as_f64().unwrap());
    assert_eq!(r["heatmap"]["scale_max"], 5.0);

    for name in [
        "board.spectral.exr",
        "board.D65.png",
        "board.F11.png",
        "board.A.png",
        "board.delta-e2000-F11.png",
    ] {
        assert!(out.join(name).exists(), "{name} missing");
    }
    for name in ["board.D65.png", "board.F11.png", "board.A.png"] {
        let img = image::open(out.join(name)).expect("preview");
        assert_eq!((img.width(), img.height()), (w, h), "{name}");
    }

    let (ew, eh, wl, spectra) =
        read_spectral_exr(&out.join("board.spectral.exr")).expect("read spectral EXR");
    assert_eq!((ew, eh), (w, h));
    assert_eq!(wl.len(), 81);
    assert_eq!((wl[0], wl[80]), (380.0, 780.0));
    // Every constraint texel and a sample of the rest, against `uplift query --encoding srgb8`.
    let picks: Vec<usize> = (0..m.constraints().len())
        .chain((0..(w * h) as usize).step_by(37))
        .collect();
    let lines: String = picks
        .iter()
        .map(|&p| format!("{} {} {}\n", texels[p][0], texels[p][1], texels[p][2]))
        .collect();
    let answers = query("srgb8", &[], &lines);
    for (&p, a) in picks.iter().zip(&answers) {
        let d = max_diff(&spectra[p], a);
        assert!(
            d < 1e-3,
            "texel {p} {:?}: EXR differs from query by {d}",
            texels[p]
        );
    }
}

#[test]
fn junk_and_truncated_inputs_exit_2_with_a_clear_message() {
    let dir = Scratch::new("texture-junk");
    let junk = dir.0.join("junk.png");
    std::fs::write(
        &junk,
        b"this is not an image at all, just some text pretending",
    )
    .unwrap();
    let out = texture(&junk, &dir.0.join("o"), &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(
        err.contains("junk.png") && err.contains("not a png file"),
        "{err}"
    );

    let good = dir.0.join("good.png");
    write_png(&good, 8, 8, &[90u8; 192], image::ExtendedColorType::Rgb8);
    let bytes = std::fs::read(&good).unwrap();
    let cut = dir.0.join("cut.png");
    std::fs::write(&cut, &bytes[..bytes.len() - 20]).unwrap();
    let out = texture(&cut, &dir.0.join("o"), &[]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("cannot decode"),
        "{}",
        text(&out.stderr)
    );

    // Too many pixels for the limit: refused from the header.
    let out = texture(&good, &dir.0.join("o"), &["--max-pixels", "10"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("exceeds the limit of 10 pixels"),
        "{}",
        text(&out.stderr)
    );
    // Bad options are refused before any work.
    let out = texture(&good, &dir.0.join("o"), &["--preview", "D65,XYZ"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("unknown illuminant"),
        "{}",
        text(&out.stderr)
    );
    // Several inputs: the good one is still processed, the run fails.
    let out = uplift(&[
        "texture",
        good.to_str().unwrap(),
        junk.to_str().unwrap(),
        "--out",
        dir.0.join("o").to_str().unwrap(),
        "--model",
        tcs_model().to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("1 of 2 textures failed"),
        "{}",
        text(&out.stderr)
    );
    assert!(dir.0.join("o").join("good.spectral.exr").exists());
    assert!(
        text(&out.stdout).contains("good.png: 8×8"),
        "{}",
        text(&out.stdout)
    );
}

#[test]
fn sixteen_bit_png_matches_query_in_srgb() {
    let dir = Scratch::new("texture-16");
    let px: [[u16; 3]; 4] = [
        [1000, 30000, 65535],
        [1001, 30000, 65535],
        [50000, 20000, 10000],
        [0, 0, 0],
    ];
    let raw: Vec<u8> = px.iter().flatten().flat_map(|v| v.to_ne_bytes()).collect();
    let input = dir.0.join("deep.png");
    write_png(&input, 2, 2, &raw, image::ExtendedColorType::Rgb16);
    let out = dir.0.join("out");
    let run = texture(&input, &out, &["--json", "--preview", "none"]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let r: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(r[0]["bits"], 16);
    assert_eq!(r[0]["distinct_colours"], 4);
    assert_eq!(r[0]["outputs"].as_array().unwrap().len(), 1);
    let (_, _, _, spectra) = read_spectral_exr(&out.join("deep.spectral.exr")).unwrap();
    let lines: String = px
        .iter()
        .map(|p| {
            format!(
                "{} {} {}\n",
                p[0] as f64 / 65535.0,
                p[1] as f64 / 65535.0,
                p[2] as f64 / 65535.0
            )
        })
        .collect();
    for (s, a) in spectra.iter().zip(query("srgb", &[], &lines)) {
        assert!(max_diff(s, &a) < 1e-3);
    }
}

#[test]
fn exr_input_is_linear_and_keeps_alpha() {
    let dir = Scratch::new("texture-exr");
    let input = dir.0.join("lin.exr");
    let colour = |x: usize, y: usize| ((x as f32 + 1.0) / 5.0, 0.3f32, (y as f32 + 1.0) / 4.0);
    exr::prelude::write_rgba_file(&input, 4, 3, |x, y| {
        let (r, g, b) = colour(x, y);
        (r, g, b, 0.5f32)
    })
    .expect("write exr");
    let out = dir.0.join("out");
    let run = texture(
        &input,
        &out,
        &["--json", "--float", "--wavelengths", "400:700:20"],
    );
    assert!(run.status.success(), "{}", text(&run.stderr));
    let r: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(r[0]["format"], "exr");
    assert_eq!(r[0]["encoding"], "linear");
    assert_eq!(r[0]["alpha"], true);
    let preview = image::open(out.join("lin.D65.png")).unwrap().to_rgba8();
    assert_eq!(preview.dimensions(), (4, 3));
    assert!(preview.pixels().all(|p| p.0[3] == 128));
    let (_, _, wl, spectra) = read_spectral_exr(&out.join("lin.spectral.exr")).unwrap();
    assert_eq!(wl.len(), 16);
    let lines: String = (0..12)
        .map(|p| {
            let (r, g, b) = colour(p % 4, p / 4);
            format!("{r} {g} {b}\n")
        })
        .collect();
    let answers = query("linear", &["--wavelengths", "400:700:20"], &lines);
    assert_eq!(answers.len(), 12);
    for (s, a) in spectra.iter().zip(&answers) {
        assert!(max_diff(s, a) < 1e-5, "float EXR bands equal the query");
    }
}
