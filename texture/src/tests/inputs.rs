//! Decoding and distinct colours: every input format, damaged and odd files.

use super::*;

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
    let r = run(&bytes, "d.png", &dir).unwrap();
    assert_eq!((r.bits, r.distinct_colours), (16, 3));
    let (_, _, _, spectra) = read_spectral_exr(&dir.0.join("d.spectral.exr")).unwrap();
    let mut s = [0f32; N_SAMPLES];
    model().uplift(
        [30000.0f64, 20000.0, 10000.0].map(|x| uplift_spectral::colour::srgb_decode(x / 65535.0)),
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
    let noise = super::noise_bytes(0x1234_5678, 4096);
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
    let bytes = png(1, 1, &[10, 200, 30], image::ExtendedColorType::Rgb8);
    let r = run(&bytes, "one.png", &dir).unwrap();
    assert_eq!((r.pixels, r.distinct_colours), (1, 1));
    let grey = png(3, 1, &[0, 128, 255], image::ExtendedColorType::L8);
    let r = run(&grey, "grey.png", &dir).unwrap();
    assert_eq!(r.distinct_colours, 3);
}

#[test]
fn tiff_and_jpeg_inputs() {
    use image::ImageEncoder;
    let dir = Dir::new("formats");
    let (w, h, d) = test_rgb8();
    let mut tiff = std::io::Cursor::new(vec![]);
    image::codecs::tiff::TiffEncoder::new(&mut tiff)
        .write_image(&d, w, h, image::ExtendedColorType::Rgb8)
        .unwrap();
    let r = run(tiff.get_ref(), "t.tif", &dir).unwrap();
    assert_eq!(
        (r.format, r.bits, r.distinct_colours),
        (InputFormat::Tiff, 8, 32)
    );
    let mut jpeg = vec![];
    image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
        .write_image(&d, w, h, image::ExtendedColorType::Rgb8)
        .unwrap();
    let r = run(&jpeg, "j.jpg", &dir).unwrap();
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
