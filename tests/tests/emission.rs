//! Emission models through the `uplift` binary: `fit --emission`, `query` and `texture` on an
//! HDR OpenEXR (emissive `S0.` bands), and their refusals.

use std::path::Path;
use uplift_emission::{builtin_lamps, EmissionSpace};
use uplift_spectral::colour::Gamut;
use uplift_spectral::spectrum::N_SAMPLES;
use uplift_tests::{text, uplift, uplift_with_input, Scratch};

fn fit(dir: &Path, extra: &[&str]) -> String {
    let path = dir.join("lights.uplift").display().to_string();
    let mut args = vec!["fit", "--emission", "--out", &path];
    args.extend_from_slice(extra);
    let run = uplift(&args);
    assert!(run.status.success(), "{}", text(&run.stderr));
    assert!(text(&run.stderr).contains("lamps"), "{}", text(&run.stderr));
    path
}

fn numbers(line: &str) -> Vec<f64> {
    line.split(',')
        .map(|v| v.parse().expect("number"))
        .collect()
}

#[test]
fn query_gives_each_lamp_back_and_keeps_hdr_rgb() {
    let dir = Scratch::new("emission-query");
    let model = fit(&dir.0, &[]);
    let space = EmissionSpace::new(Gamut::Srgb);
    let lamps = builtin_lamps();
    let f11 = lamps.iter().find(|l| l.name == "F11").expect("F11");
    let led = lamps.iter().find(|l| l.name == "LED-B3").expect("LED-B3");
    let (a, b) = (space.rgb(&f11.spd) * 1e3, space.rgb(&led.spd));
    let input = format!(
        "{} {} {}\n# comment\n\n{} {} {}\n1e6 2e5 5e5\n",
        a.x, a.y, a.z, b.x, b.y, b.z
    );
    let run = uplift_with_input(&["query", "--model", &model], &input);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let out = text(&run.stdout);
    let lines: Vec<&str> = out.lines().collect();
    assert_eq!(lines.len(), 3);
    for (line, want, scale) in [(lines[0], &f11.spd, 1e3), (lines[1], &led.spd, 1.0)] {
        let got = numbers(line);
        assert_eq!(got.len(), N_SAMPLES);
        let peak = want.iter().cloned().fold(0.0, f64::max) * scale;
        for (g, w) in got.iter().zip(want.iter()) {
            assert!((g - w * scale).abs() <= 1e-3 * peak, "{g} vs {}", w * scale);
        }
    }
    let hdr: [f64; N_SAMPLES] = numbers(lines[2]).try_into().expect("81 samples");
    let back = space.rgb(&hdr);
    for (c, want) in [1e6, 2e5, 5e5].iter().enumerate() {
        assert!((back[c] - want).abs() < 1e-6 * 1e6, "{back}");
    }
    assert!(hdr.iter().all(|v| *v >= 0.0));
    // Annotated, on another grid: luminance and the blend's vertices.
    let run = uplift_with_input(
        &[
            "query",
            "--model",
            &model,
            "--annotate",
            "--header",
            "--wavelengths",
            "400:700:100",
        ],
        "1 1 1\n",
    );
    let out = text(&run.stdout);
    assert!(
        out.starts_with("400,500,600,700,luminance,blend\n"),
        "{out}"
    );
    assert!(out.contains(",D65:1.000000"), "{out}");
}

#[test]
fn query_refuses_what_is_no_radiance() {
    let dir = Scratch::new("emission-refuse");
    let model = fit(&dir.0, &["--lamps", "F11,LED-B3"]);
    for (line, word) in [
        ("0 0 0", "zero"),
        ("-1 0.5 0.5", "negative"),
        ("nan 1 1", "NaN"),
        ("inf 1 1", "infinite"),
        ("1 2", "expected 3 values"),
    ] {
        let run = uplift_with_input(&["query", "--model", &model], &format!("{line}\n"));
        assert_eq!(run.status.code(), Some(2), "{line}");
        let e = text(&run.stderr);
        assert!(e.contains("line 1") && e.contains(word), "{line}: {e}");
    }
    let run = uplift_with_input(
        &["query", "--model", &model, "--encoding", "srgb"],
        "1 1 1\n",
    );
    assert_eq!(run.status.code(), Some(2));
    assert!(text(&run.stderr).contains("linear radiance"));
}

#[test]
fn an_emission_file_constrains_the_model() {
    let dir = Scratch::new("emission-file");
    // A made-up sodium-like lamp in absolute units (peaks of thousands): read relative to its peak.
    let mut csv = String::from("name");
    for i in 0..N_SAMPLES {
        csv.push_str(&format!(",{}", 380 + 5 * i));
    }
    let spd: Vec<f64> = (0..N_SAMPLES)
        .map(|i| {
            let l = 380.0 + 5.0 * i as f64;
            50.0 + 4000.0 * (-((l - 590.0) / 8.0).powi(2)).exp()
                + 300.0 * (-((l - 470.0) / 30.0).powi(2)).exp()
        })
        .collect();
    csv.push_str("\nsodium");
    for v in &spd {
        csv.push_str(&format!(",{v}"));
    }
    csv.push('\n');
    let file = dir.0.join("lamp.csv");
    std::fs::write(&file, csv).expect("write csv");
    let model = fit(
        &dir.0,
        &[
            "--lamps",
            "none",
            "--constraints",
            &file.display().to_string(),
        ],
    );
    let space = EmissionSpace::new(Gamut::Srgb);
    let samples: [f64; N_SAMPLES] = spd.clone().try_into().expect("81");
    let rgb = space.rgb(&samples);
    let run = uplift_with_input(
        &["query", "--model", &model],
        &format!("{} {} {}\n", rgb.x, rgb.y, rgb.z),
    );
    assert!(run.status.success(), "{}", text(&run.stderr));
    let got = numbers(text(&run.stdout).trim());
    for (g, w) in got.iter().zip(&spd) {
        assert!((g - w).abs() <= 1e-9 * 4050.0, "{g} vs {w}");
    }
    let run = uplift(&["fit", "--emission", "--atlas", "munsell", "--out", &model]);
    assert_eq!(run.status.code(), Some(2));
    assert!(text(&run.stderr).contains("--atlas is for reflectance models"));
}

fn write_exr(path: &Path, w: usize, h: usize, px: impl Fn(usize, usize) -> (f32, f32, f32) + Sync) {
    exr::prelude::write_rgb_file(path, w, h, px).expect("write exr");
}

#[test]
fn an_hdr_environment_map_becomes_emissive_spectral_exr() {
    let dir = Scratch::new("emission-texture");
    let model = fit(&dir.0, &[]);
    let space = EmissionSpace::new(Gamut::Srgb);
    let f11 = builtin_lamps()
        .into_iter()
        .find(|l| l.name == "F11")
        .expect("F11");
    let lamp = space.rgb(&f11.spd) * 50.0;
    let (w, h) = (7usize, 5usize);
    let colour = move |x: usize, y: usize| -> (f32, f32, f32) {
        match (x, y) {
            (0, 0) => (0.0, 0.0, 0.0),
            (1, 0) => (lamp.x as f32, lamp.y as f32, lamp.z as f32),
            (2, 0) => (1e6, 1e6, 1e6),
            (3, 0) => (1e6, 3e4, 10.0),
            _ => (
                (x as f32 + 0.5) * 3.0,
                (y as f32 + 0.2) * 0.7,
                0.05 * (x * y) as f32,
            ),
        }
    };
    let input = dir.0.join("sky.exr");
    write_exr(&input, w, h, colour);
    let out = dir.0.join("out");
    let run = uplift(&[
        "texture",
        &input.display().to_string(),
        "--out",
        &out.display().to_string(),
        "--model",
        &model,
        "--json",
    ]);
    assert!(run.status.success(), "{}", text(&run.stderr));
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).expect("json");
    assert_eq!(report[0]["report"]["black_pixels"], 1);
    assert_eq!(report[0]["report"]["lamp_pixels"], 1);
    let exr_path = out.join("sky.spectral.exr");
    // The layout: emissive bands and units, no reflective ones.
    let meta = exr::meta::MetaData::read_from_file(&exr_path, false).expect("meta");
    let header = &meta.headers[0];
    let names: Vec<String> = header
        .channels
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    assert_eq!(
        names.iter().filter(|n| n.starts_with("S0.")).count(),
        N_SAMPLES
    );
    assert!(names.iter().all(|n| !n.starts_with("T.")), "{names:?}");
    assert!(names.contains(&"S0.550,000000nm".to_string()));
    let units = header
        .own_attributes
        .other
        .iter()
        .find(|(k, _)| k.to_string().as_str() == "emissiveUnits");
    assert!(
        units.is_some_and(|(_, v)| format!("{v:?}").contains("W.m^-2.sr^-1")),
        "{:?}",
        header.own_attributes.other
    );
    let (tw, th, wl, spectra) = uplift_exr::read_spectral_exr(&exr_path).expect("read back");
    assert_eq!((tw as usize, th as usize, wl.len()), (w, h, N_SAMPLES));
    assert!(spectra[0].iter().all(|v| *v == 0.0), "black stays black");
    let peak = f11.spd.iter().cloned().fold(0.0, f64::max) * 50.0;
    for (g, want) in spectra[1].iter().zip(&f11.spd) {
        assert!(
            (f64::from(*g) - want * 50.0).abs() <= 1e-3 * peak,
            "F11 pixel"
        );
    }
    for (p, s) in spectra.iter().enumerate().skip(1) {
        let (r, g, b) = colour(p % w, p / w);
        let samples: [f64; N_SAMPLES] = std::array::from_fn(|i| f64::from(s[i]));
        assert!(
            samples.iter().all(|v| v.is_finite() && *v >= 0.0),
            "pixel {p}"
        );
        let back = space.rgb(&samples);
        let m = r.max(g).max(b) as f64;
        for (c, want) in [r, g, b].iter().enumerate() {
            assert!(
                (back[c] - f64::from(*want)).abs() <= 1e-5 * m,
                "pixel {p}: {back} vs {r} {g} {b}"
            );
        }
    }
    // Half floats top at 65,504: an emission texture is float, and asking for half is refused.
    let half = uplift(&[
        "texture",
        &input.display().to_string(),
        "--out",
        &dir.0.join("half").display().to_string(),
        "--model",
        &model,
        "--pixel-type",
        "half",
    ]);
    assert!(!half.status.success(), "--pixel-type half was accepted");
    assert!(
        text(&half.stderr).contains("--pixel-type other than float does not apply"),
        "{}",
        text(&half.stderr)
    );
    assert!(!dir.0.join("half").join("sky.spectral.exr").exists());
}

#[test]
fn a_map_with_bad_radiance_is_refused_naming_the_pixel() {
    let dir = Scratch::new("emission-texture-bad");
    let model = fit(&dir.0, &["--lamps", "A"]);
    for (value, word) in [
        (f32::NAN, "NaN"),
        (-0.5, "negative"),
        (f32::INFINITY, "infinite"),
    ] {
        let input = dir.0.join("bad.exr");
        write_exr(&input, 4, 3, move |x, y| {
            if (x, y) == (2, 1) {
                (value, 1.0, 1.0)
            } else {
                (1.0, 1.0, 1.0)
            }
        });
        let out = dir.0.join("out");
        let run = uplift(&[
            "texture",
            &input.display().to_string(),
            "--out",
            &out.display().to_string(),
            "--model",
            &model,
        ]);
        assert_eq!(run.status.code(), Some(2), "{}", text(&run.stderr));
        let e = text(&run.stderr);
        assert!(e.contains("pixel (2, 1)") && e.contains(word), "{e}");
        assert!(!out.join("bad.spectral.exr").exists());
    }
    let png = dir.0.join("x.png");
    std::fs::write(&png, uplift_tests::test_png(2, 2, 1)).expect("png");
    let run = uplift(&[
        "texture",
        &png.display().to_string(),
        "--out",
        &dir.0.display().to_string(),
        "--model",
        &model,
    ]);
    assert_eq!(run.status.code(), Some(2));
    assert!(
        text(&run.stderr).contains("HDR OpenEXR"),
        "{}",
        text(&run.stderr)
    );
}
