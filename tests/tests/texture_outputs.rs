//! `uplift texture` output choices through the real binary: `--dry-run` writes nothing and
//! estimates sizes, `--wavelengths` writes only those bands, `--pixel-type float`, `--tiled` mip
//! levels, and `--strip-rows` does not change the spectral EXR.

use std::path::Path;
use uplift_tests::{tcs_model, text, uplift, Scratch};

/// A 96 × 80 RGB texture of many colours.
fn write_texture(path: &Path) {
    use image::ImageEncoder;
    let (w, h) = (96u32, 80u32);
    let mut d = vec![];
    for y in 0..h {
        for x in 0..w {
            d.extend_from_slice(&[(x * 2) as u8, (y * 3) as u8, ((x * y) % 251) as u8]);
        }
    }
    let f = std::io::BufWriter::new(std::fs::File::create(path).expect("create png"));
    image::codecs::png::PngEncoder::new(f)
        .write_image(&d, w, h, image::ExtendedColorType::Rgb8)
        .expect("encode png");
}

fn texture(input: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "texture",
        input.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--model",
        tcs_model().to_str().unwrap(),
        "--no-sync",
    ];
    args.extend_from_slice(extra);
    let o = uplift(&args);
    assert!(o.status.success(), "{extra:?}: {}", text(&o.stderr));
    o
}

fn header(path: &Path) -> exr::meta::header::Header {
    let meta = exr::meta::MetaData::read_from_file(path, false).expect("exr header");
    meta.headers[0].clone()
}

#[test]
fn output_choices_change_what_is_written() {
    let dir = Scratch::new("texture-choices");
    let input = dir.0.join("t.png");
    write_texture(&input);

    // --dry-run: an estimate per output, nothing written.
    let out = dir.0.join("dry");
    let o = texture(&input, &out, &["--dry-run", "--json"]);
    let est: serde_json::Value = serde_json::from_str(&text(&o.stdout)).expect("json");
    let outputs = est[0]["outputs"].as_array().expect("outputs");
    assert_eq!(outputs.len(), 4, "{est}");
    assert_eq!(outputs[0][0], "t.spectral.exr");
    assert!(outputs[0][1].as_u64().unwrap_or(0) > 10_000, "{est}");
    assert!(est[0]["seconds"].as_f64().unwrap_or(-1.0) >= 0.0);
    assert!(!out.exists() || std::fs::read_dir(&out).unwrap().next().is_none());

    // The default: 81 half-float bands, scan lines.
    let full = dir.0.join("full");
    texture(&input, &full, &[]);
    let full_exr = full.join("t.spectral.exr");
    let h = header(&full_exr);
    assert_eq!(h.channels.list.len(), 84);
    assert!(matches!(h.blocks, exr::meta::BlockDescription::ScanLines));

    // Strips of 32 rows: the same file, byte for byte.
    let strips = dir.0.join("strips");
    texture(&input, &strips, &["--strip-rows", "32"]);
    assert!(
        std::fs::read(&full_exr).unwrap() == std::fs::read(strips.join("t.spectral.exr")).unwrap()
    );

    // Fewer bands, a smaller file; the same spectra there.
    let few = dir.0.join("few");
    texture(
        &input,
        &few,
        &["--wavelengths", "400:700:10", "--preview", "none"],
    );
    let few_exr = few.join("t.spectral.exr");
    assert_eq!(header(&few_exr).channels.list.len(), 31 + 3);
    let size = |p: &Path| std::fs::metadata(p).unwrap().len();
    assert!(size(&few_exr) * 2 < size(&full_exr));
    let a = uplift_texture::read_spectral_exr(&full_exr).unwrap();
    let b = uplift_texture::read_spectral_exr(&few_exr).unwrap();
    let k = |l: f64| a.2.iter().position(|&x| x == l).unwrap();
    for (sa, sb) in a.3.iter().zip(&b.3).step_by(97) {
        assert_eq!(sa[k(400.0)], sb[0]);
        assert_eq!(sa[k(550.0)], sb[15]);
    }

    // 32-bit floats.
    let float = dir.0.join("float");
    texture(
        &input,
        &float,
        &["--pixel-type", "float", "--preview", "none"],
    );
    let hf = header(&float.join("t.spectral.exr"));
    assert!(hf
        .channels
        .list
        .iter()
        .all(|c| c.sample_type == exr::meta::attribute::SampleType::F32));

    // Tiles with mip levels.
    let tiled = dir.0.join("tiled");
    texture(&input, &tiled, &["--tiled", "--preview", "none"]);
    let ht = header(&tiled.join("t.spectral.exr"));
    match ht.blocks {
        exr::meta::BlockDescription::Tiles(t) => {
            assert_eq!(t.level_mode, exr::meta::attribute::LevelMode::MipMap)
        }
        _ => panic!("not tiled"),
    }
    assert_eq!(
        uplift_texture::read_spectral_exr(&tiled.join("t.spectral.exr")).unwrap(),
        a
    );

    // A bad pixel type is the user's error.
    let o = uplift(&[
        "texture",
        input.to_str().unwrap(),
        "--out",
        dir.0.join("bad").to_str().unwrap(),
        "--pixel-type",
        "double",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", text(&o.stderr));
    assert!(text(&o.stderr).contains("pixel type"));
}
