use super::*;
use crate::pipeline::{write_output, TEST_BUDGET};
use octree::colour::Encoding;
use octree::model::FitConfig;
use octree::spectrum::{WavelengthGrid, N_SAMPLES};
use std::io::Write;
use std::path::PathBuf;
use std::sync::atomic::AtomicUsize;
use std::sync::OnceLock;

/// A small unconstrained model (depth 3), fitted once for all tests.
fn model() -> &'static Model {
    static M: OnceLock<Model> = OnceLock::new();
    M.get_or_init(|| {
        let config = FitConfig {
            base_depth: 3,
            ..Default::default()
        };
        Model::fit(&config, &[], &|_, _, _| {}).expect("fit")
    })
}

struct Dir(PathBuf);

impl Dir {
    fn new(name: &str) -> Dir {
        static N: AtomicUsize = AtomicUsize::new(0);
        let d = std::env::temp_dir().join(format!(
            "octree-texture-{name}-{}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::Relaxed)
        ));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        Dir(d)
    }
    fn files(&self) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(&self.0)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }
}

impl Drop for Dir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn png(w: u32, h: u32, data: &[u8], colour: image::ExtendedColorType) -> Vec<u8> {
    use image::ImageEncoder;
    let mut out = vec![];
    image::codecs::png::PngEncoder::new(&mut out)
        .write_image(data, w, h, colour)
        .unwrap();
    out
}

/// A 16 × 8 RGB texture with repeated colours: 4 distinct per row pattern, 32 in all.
fn test_rgb8() -> (u32, u32, Vec<u8>) {
    let (w, h) = (16u32, 8u32);
    let mut d = vec![];
    for y in 0..h {
        for x in 0..w {
            let k = (x / 4) as u8;
            d.extend_from_slice(&[30 + 50 * k, (20 * y) as u8 + 40, 200 - 40 * k]);
        }
    }
    (w, h, d)
}

fn no_progress(_: &str, _: f64) {}

fn quick() -> TextureOptions {
    TextureOptions {
        durable: false,
        ..Default::default()
    }
}

#[test]
fn dedupe_counts_and_indexes_8bit() {
    let (_, _, d) = test_rgb8();
    let never = AtomicBool::new(false);
    let p = distinct::distinct(&Interleaved::U8(d.clone()), &|_| {}, &never).unwrap();
    assert_eq!(p.colours.len(), 32);
    let Colours::U8(c) = &p.colours else {
        panic!("8-bit palette expected")
    };
    assert!(c.windows(2).all(|w| w[0] < w[1]), "sorted and unique");
    for (i, px) in d.chunks_exact(3).enumerate() {
        assert_eq!(&c[p.index[i] as usize][..], px);
    }
}

#[test]
fn dedupe_counts_16bit_and_float_by_exact_value() {
    let never = AtomicBool::new(false);
    let v16: Vec<u16> = [[1, 2, 3], [1, 2, 3], [1, 2, 4], [65535, 0, 0], [1, 2, 3]].concat();
    let p = distinct::distinct(&Interleaved::U16(v16), &|_| {}, &never).unwrap();
    assert_eq!(
        p.colours,
        Colours::U16(vec![[1, 2, 3], [1, 2, 4], [65535, 0, 0]])
    );
    assert_eq!(p.index, vec![0, 0, 1, 2, 0]);
    let f: Vec<f32> = [[0.5, 0.25, 0.0], [0.5, 0.25, 1e-9], [0.5, 0.25, 0.0]].concat();
    let p = distinct::distinct(&Interleaved::F32(f), &|_| {}, &never).unwrap();
    assert_eq!(p.colours.len(), 2);
    assert_eq!(p.index, vec![0, 1, 0]);
}

#[test]
fn dedupe_is_cancellable() {
    let yes = AtomicBool::new(true);
    assert!(distinct::distinct(&Interleaved::U8(vec![0; 300]), &|_| {}, &yes).is_err());
}

#[test]
fn spectral_exr_has_layout_channels_and_the_model_spectra() {
    let dir = Dir::new("exr");
    let (w, h, d) = test_rgb8();
    let input = dir.0.join("tex.png");
    std::fs::write(&input, png(w, h, &d, image::ExtendedColorType::Rgb8)).unwrap();
    let out = dir.0.join("out");
    let never = AtomicBool::new(false);
    let r = process_texture(model(), &input, &out, &quick(), &no_progress, &never).unwrap();
    assert_eq!(
        (r.width, r.height, r.pixels, r.distinct_colours),
        (16, 8, 128, 32)
    );
    assert_eq!(r.outputs.len(), 4);
    assert_eq!(r.encoding, Encoding::Srgb);
    let exr = out.join("tex.spectral.exr");
    assert!(r.outputs.contains(&exr));

    let meta = exr::meta::MetaData::read_from_file(&exr, false).unwrap();
    let header = &meta.headers[0];
    let names: Vec<String> = header
        .channels
        .list
        .iter()
        .map(|c| c.name.to_string())
        .collect();
    assert!(names.contains(&"M00.550,000000nm".to_string()), "{names:?}");
    assert!(names.contains(&"M00.380,000000nm".to_string()));
    assert!(names.contains(&"M00.780,000000nm".to_string()));
    for c in ["R", "G", "B"] {
        assert!(names.contains(&c.to_string()));
    }
    assert!(!names.contains(&"A".to_string()));
    assert_eq!(names.len(), 81 + 3);
    let version = header
        .own_attributes
        .other
        .get(&exr::prelude::Text::from("spectralLayoutVersion"));
    assert!(matches!(version, Some(exr::prelude::AttributeValue::Text(t)) if t == "1.0"));
    assert!(header
        .channels
        .list
        .iter()
        .all(|c| c.sample_type == exr::prelude::SampleType::F16));

    let (rw, rh, wl, spectra) = read_spectral_exr(&exr).unwrap();
    assert_eq!((rw, rh), (16, 8));
    assert_eq!(wl.len(), 81);
    assert_eq!(wl[34], 550.0);
    let mut s = [0f32; N_SAMPLES];
    for p in [0usize, 5, 17, 127] {
        let q = [d[3 * p], d[3 * p + 1], d[3 * p + 2]];
        model().uplift_srgb8(q, &mut s);
        let err = s
            .iter()
            .zip(&spectra[p])
            .map(|(a, b)| (a - b).abs())
            .fold(0f32, f32::max);
        assert!(err < 1e-3, "texel {p}: {err}");
    }
    // No temporary files left behind.
    assert!(std::fs::read_dir(&out).unwrap().all(|e| !e
        .unwrap()
        .file_name()
        .to_string_lossy()
        .starts_with('.')));
}

#[test]
fn float_bands_and_other_grids() {
    let dir = Dir::new("grid");
    let (w, h, d) = test_rgb8();
    let bytes = png(w, h, &d, image::ExtendedColorType::Rgb8);
    let opts = TextureOptions {
        half: false,
        wavelengths: WavelengthGrid::parse("400:700:10").unwrap(),
        previews: vec![],
        ..quick()
    };
    let never = AtomicBool::new(false);
    let r = process_bytes(
        model(),
        &bytes,
        "g.png",
        &dir.0,
        &opts,
        &no_progress,
        &never,
    )
    .unwrap();
    assert_eq!(r.outputs, vec![dir.0.join("g.spectral.exr")]);
    let (_, _, wl, spectra) = read_spectral_exr(&r.outputs[0]).unwrap();
    assert_eq!(wl.len(), 31);
    assert_eq!((wl[0], wl[30]), (400.0, 700.0));
    let mut s = [0f32; N_SAMPLES];
    model().uplift_srgb8([d[0], d[1], d[2]], &mut s);
    for (k, &l) in wl.iter().enumerate() {
        assert!((octree::spectrum::sample_at(&s, l) - spectra[0][k]).abs() < 1e-6);
    }
}

#[test]
fn d65_preview_reproduces_the_input_and_others_differ() {
    let dir = Dir::new("preview");
    // Moderate colours a valid reflectance can reach exactly, plus grey ramp ends.
    let (w, h) = (8u32, 4u32);
    let mut d = vec![];
    for i in 0..w * h {
        let i = i as u8;
        d.extend_from_slice(&[20 + 7 * i, 200 - 5 * i, 60 + 3 * (i % 11)]);
    }
    d[..3].copy_from_slice(&[0, 0, 0]);
    d[3..6].copy_from_slice(&[255, 255, 255]);
    let bytes = png(w, h, &d, image::ExtendedColorType::Rgb8);
    let never = AtomicBool::new(false);
    let opts = TextureOptions {
        spectral_exr: false,
        ..quick()
    };
    let r = process_bytes(
        model(),
        &bytes,
        "p.png",
        &dir.0,
        &opts,
        &no_progress,
        &never,
    )
    .unwrap();
    assert_eq!(dir.files(), vec!["p.A.png", "p.D65.png", "p.F11.png"]);
    assert_eq!(r.outputs.len(), 3);
    let d65 = image::open(dir.0.join("p.D65.png")).unwrap().to_rgb8();
    assert_eq!(d65.dimensions(), (w, h));
    let worst = d65
        .as_raw()
        .iter()
        .zip(&d)
        .map(|(a, b)| (*a as i32 - *b as i32).abs())
        .max()
        .unwrap();
    assert!(worst <= 1, "D65 preview off by {worst}");
    let a = image::open(dir.0.join("p.A.png")).unwrap().to_rgb8();
    // White stays white under every light (adapted); coloured texels shift somewhat.
    assert_eq!(&a.as_raw()[3..6], &[255, 255, 255]);
    assert_ne!(a.as_raw(), d65.as_raw());
}

#[test]
fn alpha_passes_through_to_every_output() {
    let dir = Dir::new("alpha");
    let (w, h) = (4u32, 3u32);
    let mut d = vec![];
    for i in 0..w * h {
        d.extend_from_slice(&[100, 50 + 10 * i as u8, 30, (i * 20) as u8]);
    }
    let bytes = png(w, h, &d, image::ExtendedColorType::Rgba8);
    let never = AtomicBool::new(false);
    let opts = TextureOptions {
        heatmap: Some("FL11".into()),
        heatmap_res: 6,
        ..quick()
    };
    let r = process_bytes(
        model(),
        &bytes,
        "a.png",
        &dir.0,
        &opts,
        &no_progress,
        &never,
    )
    .unwrap();
    assert!(r.alpha);
    assert_eq!(r.outputs.len(), 5);
    for o in &r.outputs[1..] {
        let img = image::open(o).unwrap().to_rgba8();
        let alpha: Vec<u8> = img.pixels().map(|p| p.0[3]).collect();
        let want: Vec<u8> = d.chunks(4).map(|p| p[3]).collect();
        assert_eq!(alpha, want, "{}", o.display());
    }
    let img = exr::prelude::read_first_flat_layer_from_file(&r.outputs[0]).unwrap();
    let a = img
        .layer_data
        .channel_data
        .list
        .iter()
        .find(|c| c.name.to_string() == "A")
        .expect("A channel");
    for (i, p) in d.chunks(4).enumerate() {
        let v = a.sample_data.value_by_flat_index(i).to_f32();
        assert!((v - p[3] as f32 / 255.0).abs() < 1e-3);
    }
    let hm = r.heatmap.expect("heat map report");
    assert_eq!(hm.illuminant, "F11");
    assert!(hm.mean >= 0.0 && hm.max >= hm.mean && hm.max.is_finite());
    assert!(r
        .outputs
        .iter()
        .any(|o| o.ends_with("a.delta-e2000-F11.png")));
}

#[test]
fn sixteen_bit_and_exr_inputs() {
    let dir = Dir::new("deep");
    let never = AtomicBool::new(false);
    // 16-bit RGB PNG: two colours that differ below 8-bit precision stay distinct.
    let v: Vec<u16> = [
        [30000u16, 20000, 10000],
        [30001, 20000, 10000],
        [30000, 20000, 10000],
        [0, 65535, 0],
    ]
    .concat();
    let bytes16: Vec<u8> = v.iter().flat_map(|x| x.to_ne_bytes()).collect();
    let bytes = png(2, 2, &bytes16, image::ExtendedColorType::Rgb16);
    let img = decode(&bytes, "d.png").unwrap();
    assert!(matches!(img.rgb, Interleaved::U16(_)));
    let r = process_bytes(
        model(),
        &bytes,
        "d.png",
        &dir.0,
        &quick(),
        &no_progress,
        &never,
    )
    .unwrap();
    assert_eq!((r.bits, r.distinct_colours), (16, 3));
    let (_, _, _, spectra) = read_spectral_exr(&dir.0.join("d.spectral.exr")).unwrap();
    let mut s = [0f32; N_SAMPLES];
    model().uplift(
        [30000.0f64, 20000.0, 10000.0].map(|x| octree::colour::srgb_decode(x / 65535.0)),
        &mut s,
    );
    assert!(s.iter().zip(&spectra[0]).all(|(a, b)| (a - b).abs() < 1e-3));

    // OpenEXR RGBA float input: linear, out-of-range values clamped and counted.
    let path = dir.0.join("e.exr");
    exr::prelude::write_rgba_file(&path, 3, 2, |x, y| {
        let v = (x + 3 * y) as f32 / 6.0;
        (
            v,
            0.5f32,
            if x == 2 && y == 1 { 1.5 } else { 0.25 },
            0.75f32,
        )
    })
    .unwrap();
    let out = dir.0.join("eo");
    let r = process_texture(model(), &path, &out, &quick(), &no_progress, &never).unwrap();
    assert_eq!(
        (r.format, r.encoding, r.bits),
        (InputFormat::Exr, Encoding::Linear, 32)
    );
    assert_eq!(
        (r.width, r.height, r.distinct_colours, r.clamped_texels),
        (3, 2, 6, 1)
    );
    assert!(r.alpha);
    let (_, _, _, spectra) = read_spectral_exr(&out.join("e.spectral.exr")).unwrap();
    model().uplift([1.0 / 6.0, 0.5, 0.25], &mut s);
    assert!(s.iter().zip(&spectra[1]).all(|(a, b)| (a - b).abs() < 1e-3));
    let prev = image::open(out.join("e.D65.png")).unwrap().to_rgba8();
    assert_eq!(prev.get_pixel(1, 0).0[3], 191);
    assert_eq!(prev.get_pixel(1, 0).0[2], preview::encode8(0.25));
}

/// A PNG (signature, IHDR with a valid CRC, empty IDAT, IEND) claiming `w × h` with no data.
fn png_header(w: u32, h: u32) -> Vec<u8> {
    let mut ihdr = b"IHDR".to_vec();
    ihdr.extend_from_slice(&w.to_be_bytes());
    ihdr.extend_from_slice(&h.to_be_bytes());
    ihdr.extend_from_slice(&[8, 2, 0, 0, 0]);
    let crc = crc32fast::hash(&ihdr);
    let mut v = b"\x89PNG\r\n\x1a\n".to_vec();
    v.extend_from_slice(&13u32.to_be_bytes());
    v.extend_from_slice(&ihdr);
    v.extend_from_slice(&crc.to_be_bytes());
    for chunk in [&b"IDAT"[..], b"IEND"] {
        v.extend_from_slice(&0u32.to_be_bytes());
        v.extend_from_slice(chunk);
        v.extend_from_slice(&crc32fast::hash(chunk).to_be_bytes());
    }
    v
}

#[test]
fn junk_gives_clear_errors_not_panics() {
    let dir = Dir::new("junk");
    let never = AtomicBool::new(false);
    let run = |bytes: &[u8], name: &str| {
        process_bytes(model(), bytes, name, &dir.0, &quick(), &no_progress, &never)
    };
    // Random bytes.
    let mut rng = 0x1234_5678_u64;
    let noise: Vec<u8> = (0..4096)
        .map(|_| {
            rng ^= rng << 13;
            rng ^= rng >> 7;
            rng ^= rng << 17;
            rng as u8
        })
        .collect();
    assert!(matches!(
        run(&noise, "noise.png"),
        Err(TextureError::Unsupported { .. })
    ));
    assert!(matches!(
        run(&[], "empty.png"),
        Err(TextureError::Decode { .. })
    ));
    // Truncated PNG.
    let (w, h, d) = test_rgb8();
    let good = png(w, h, &d, image::ExtendedColorType::Rgb8);
    for cut in [8, 20, 33, 40, good.len() / 2, good.len() - 5] {
        let e = run(&good[..cut], "cut.png").expect_err("truncated");
        assert!(e.is_input_error(), "{cut}: {e}");
    }
    // Huge dimensions in the header: refused before decoding anything.
    let e = run(&png_header(100_000, 100_000), "huge.png").expect_err("huge");
    assert!(matches!(e, TextureError::TooLarge { .. }), "{e}");
    assert!(e.to_string().contains("10000000000 pixels"), "{e}");
    // The same for an OpenEXR header (the pixel data never written).
    let mut exr_bytes = std::io::Cursor::new(vec![]);
    let header = exr::meta::header::Header::new(
        exr::prelude::Text::from("big"),
        (100_000, 100_000),
        [
            exr::prelude::ChannelDescription::named("B", exr::prelude::SampleType::F16),
            exr::prelude::ChannelDescription::named("G", exr::prelude::SampleType::F16),
            exr::prelude::ChannelDescription::named("R", exr::prelude::SampleType::F16),
        ]
        .into_iter()
        .collect(),
    );
    let _ = exr::block::write(
        &mut exr_bytes,
        [header].into_iter().collect(),
        false,
        |_, _| Err(exr::error::Error::Aborted),
    );
    let e = run(exr_bytes.get_ref(), "huge.exr").expect_err("huge exr");
    assert!(matches!(e, TextureError::TooLarge { .. }), "{e}");
    // Zero-size image.
    assert!(run(&png_header(0, 10), "zero.png")
        .expect_err("zero")
        .is_input_error());
    // Junk after the signatures of the other formats.
    for (magic, name) in [
        (&[0x76u8, 0x2f, 0x31, 0x01][..], "x.exr"),
        (&[0xff, 0xd8, 0xff, 0xe0][..], "x.jpg"),
        (b"II*\0", "x.tif"),
    ] {
        let mut b = magic.to_vec();
        b.extend_from_slice(&noise[..200]);
        let e = run(&b, name).expect_err(name);
        assert!(e.is_input_error(), "{name}: {e}");
    }
    // A spectral EXR reader on a non-EXR file.
    let p = dir.0.join("not.exr");
    std::fs::write(&p, &noise).unwrap();
    assert!(read_spectral_exr(&p).is_err());
    // Nothing was written.
    assert_eq!(dir.files(), vec!["not.exr"]);
}

#[test]
fn one_pixel_and_grey_inputs() {
    let dir = Dir::new("tiny");
    let never = AtomicBool::new(false);
    let bytes = png(1, 1, &[10, 200, 30], image::ExtendedColorType::Rgb8);
    let r = process_bytes(
        model(),
        &bytes,
        "one.png",
        &dir.0,
        &quick(),
        &no_progress,
        &never,
    )
    .unwrap();
    assert_eq!((r.pixels, r.distinct_colours), (1, 1));
    let grey = png(3, 1, &[0, 128, 255], image::ExtendedColorType::L8);
    let r = process_bytes(
        model(),
        &grey,
        "grey.png",
        &dir.0,
        &quick(),
        &no_progress,
        &never,
    )
    .unwrap();
    assert_eq!(r.distinct_colours, 3);
}

#[test]
fn options_are_checked_first() {
    let dir = Dir::new("opts");
    let never = AtomicBool::new(false);
    let (w, h, d) = test_rgb8();
    let bytes = png(w, h, &d, image::ExtendedColorType::Rgb8);
    let bad = [
        TextureOptions {
            previews: vec!["D99".into()],
            ..quick()
        },
        TextureOptions {
            heatmap: Some("nope".into()),
            ..quick()
        },
        TextureOptions {
            heatmap: Some("A".into()),
            heatmap_res: 500,
            ..quick()
        },
        TextureOptions {
            spectral_exr: false,
            previews: vec![],
            ..quick()
        },
        TextureOptions {
            wavelengths: WavelengthGrid {
                start: 300.0,
                end: 780.0,
                step: 5.0,
            },
            ..quick()
        },
        TextureOptions {
            max_pixels: 0,
            ..quick()
        },
    ];
    for o in &bad {
        let e = process_bytes(model(), &bytes, "o.png", &dir.0, o, &no_progress, &never)
            .expect_err("bad option");
        assert!(matches!(e, TextureError::BadOption(_)), "{e}");
    }
    let small = TextureOptions {
        max_pixels: 100,
        ..quick()
    };
    let e = process_bytes(
        model(),
        &bytes,
        "o.png",
        &dir.0,
        &small,
        &no_progress,
        &never,
    )
    .expect_err("limit");
    assert!(matches!(e, TextureError::TooLarge { .. }));
    assert!(dir.files().is_empty());
}

#[test]
fn cancel_leaves_no_output_and_progress_is_monotone() {
    let dir = Dir::new("cancel");
    let (w, h, d) = test_rgb8();
    let bytes = png(w, h, &d, image::ExtendedColorType::Rgb8);
    let cancel = AtomicBool::new(false);
    let seen = std::sync::Mutex::new(vec![]);
    let stop_at_encode = |stage: &str, f: f64| {
        seen.lock().unwrap().push((stage.to_string(), f));
        if stage == "encode" {
            cancel.store(true, Ordering::Relaxed);
        }
    };
    let e = process_bytes(
        model(),
        &bytes,
        "c.png",
        &dir.0,
        &quick(),
        &stop_at_encode,
        &cancel,
    )
    .expect_err("cancel");
    assert!(matches!(e, TextureError::Cancelled));
    assert!(dir.files().is_empty(), "{:?}", dir.files());
    let seen = seen.into_inner().unwrap();
    assert!(seen.windows(2).all(|w| w[1].1 >= w[0].1), "{seen:?}");

    let all = std::sync::Mutex::new(vec![]);
    let never = AtomicBool::new(false);
    process_bytes(
        model(),
        &bytes,
        "c.png",
        &dir.0,
        &quick(),
        &|s: &str, f| all.lock().unwrap().push((s.to_string(), f)),
        &never,
    )
    .unwrap();
    let all = all.into_inner().unwrap();
    assert!(all.windows(2).all(|w| w[1].1 >= w[0].1));
    assert_eq!(all.last().map(|l| l.1), Some(1.0));
    for stage in ["decode", "distinct", "uplift", "encode"] {
        assert!(all.iter().any(|(s, _)| s == stage), "{stage}");
    }
}

#[test]
fn atomic_write_removes_the_temporary_on_error() {
    let dir = Dir::new("atomic");
    let dest = dir.0.join("x.png");
    let e = write_output(&dest, false, |_| {
        Err(TextureError::BadOption("boom".into()))
    });
    assert!(e.is_err());
    assert!(dir.files().is_empty());
    write_output(&dest, true, |mut f| {
        f.write_all(b"ok").unwrap();
        Ok(f)
    })
    .unwrap();
    assert_eq!(std::fs::read(&dest).unwrap(), b"ok");
    assert_eq!(dir.files(), vec!["x.png"]);
}

#[test]
fn spectra_beyond_the_memory_budget_are_computed_per_pixel_alike() {
    let dir = Dir::new("budget");
    let (w, h, d) = test_rgb8();
    let bytes = png(w, h, &d, image::ExtendedColorType::Rgb8);
    let never = AtomicBool::new(false);
    let mut outs = vec![];
    for (budget, half) in [(None, true), (Some(0), true), (Some(0), false)] {
        TEST_BUDGET.with(|b| b.set(budget));
        let opts = TextureOptions {
            half,
            previews: vec![],
            ..quick()
        };
        let name = format!("b{}{}.png", budget.is_some() as u8, half as u8);
        let r = process_bytes(model(), &bytes, &name, &dir.0, &opts, &no_progress, &never).unwrap();
        outs.push(read_spectral_exr(&r.outputs[0]).unwrap().3);
    }
    TEST_BUDGET.with(|b| b.set(None));
    assert_eq!(outs[0], outs[1], "table and per-pixel paths agree exactly");
    for (a, b) in outs[0].iter().flatten().zip(outs[2].iter().flatten()) {
        assert!((a - b).abs() < 1e-3);
    }
}

#[test]
fn tiff_and_jpeg_inputs() {
    use image::ImageEncoder;
    let dir = Dir::new("formats");
    let never = AtomicBool::new(false);
    let (w, h, d) = test_rgb8();
    let mut tiff = std::io::Cursor::new(vec![]);
    image::codecs::tiff::TiffEncoder::new(&mut tiff)
        .write_image(&d, w, h, image::ExtendedColorType::Rgb8)
        .unwrap();
    let r = process_bytes(
        model(),
        tiff.get_ref(),
        "t.tif",
        &dir.0,
        &quick(),
        &no_progress,
        &never,
    )
    .unwrap();
    assert_eq!(
        (r.format, r.bits, r.distinct_colours),
        (InputFormat::Tiff, 8, 32)
    );
    let mut jpeg = vec![];
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
        .write_image(&d, w, h, image::ExtendedColorType::Rgb8)
        .unwrap();
    let r = process_bytes(
        model(),
        &jpeg,
        "j.jpg",
        &dir.0,
        &quick(),
        &no_progress,
        &never,
    )
    .unwrap();
    assert_eq!(
        (r.format, r.encoding, r.width, r.height),
        (InputFormat::Jpeg, Encoding::Srgb, w, h)
    );
    assert!(dir.0.join("j.spectral.exr").exists() && dir.0.join("t.F11.png").exists());
}

#[test]
fn damaged_files_never_panic() {
    let dir = Dir::new("fuzz");
    let never = AtomicBool::new(false);
    let (w, h, d) = test_rgb8();
    let png8 = png(w, h, &d, image::ExtendedColorType::Rgb8);
    let exr_path = dir.0.join("src.exr");
    exr::prelude::write_rgba_file(&exr_path, 5, 3, |x, y| {
        (x as f32 / 5.0, y as f32 / 3.0, 0.5f32, 1.0f32)
    })
    .unwrap();
    let exr8 = std::fs::read(&exr_path).unwrap();
    let out = dir.0.join("out");
    let opts = TextureOptions {
        previews: vec!["D65".into()],
        ..quick()
    };
    let mut rng = 0x2545_f491_4f6c_dd1d_u64;
    let mut next = move || {
        rng ^= rng << 13;
        rng ^= rng >> 7;
        rng ^= rng << 17;
        rng
    };
    for (name, good) in [("f.png", &png8), ("f.exr", &exr8)] {
        for _ in 0..150 {
            let mut b = good.clone();
            for _ in 0..(1 + next() % 4) {
                let i = (next() as usize) % b.len();
                b[i] = next() as u8;
            }
            if next() % 4 == 0 {
                b.truncate((next() as usize) % b.len());
            }
            let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                process_bytes(model(), &b, name, &out, &opts, &no_progress, &never)
            }));
            assert!(r.is_ok(), "{name}: panicked on damaged input");
        }
    }
}
