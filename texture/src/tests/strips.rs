//! Strip streaming: a PNG decoded row by row and encoded strip by strip writes the same outputs as
//! the image decoded whole and encoded in one strip.

use super::*;

/// A `w × h` RGBA texture of pseudo-random colours (many distinct, some repeated).
pub(super) fn noisy_rgba(w: u32, h: u32) -> Vec<u8> {
    let mut state = 0x2545_f491_4f6c_dd1du64;
    let mut d = vec![];
    for i in 0..w * h {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        let b = state.to_le_bytes();
        // Every fourth texel repeats a fixed colour.
        if i % 4 == 0 {
            d.extend_from_slice(&[90, 140, 200, b[3]]);
        } else {
            d.extend_from_slice(&b[..4]);
        }
    }
    d
}

/// Decoded pixels of a PNG output (for comparing files whose compressed bytes may differ).
fn png_pixels(path: &std::path::Path) -> Vec<u8> {
    image::open(path).unwrap().into_rgba8().into_raw()
}

#[test]
fn strip_streamed_runs_equal_the_whole_image_run() {
    let (w, h) = (37u32, 70u32);
    let bytes = png(w, h, &noisy_rgba(w, h), image::ExtendedColorType::Rgba8);
    let never = AtomicBool::new(false);
    for compression in [
        ExrCompression::Piz,
        ExrCompression::Zips,
        ExrCompression::Zip,
    ] {
        let whole_dir = Dir::new("whole");
        let whole = TextureOptions {
            compression,
            stream: false,
            strip_rows: Some(h as usize),
            heatmap: Some("FL11".into()),
            heatmap_res: 4,
            ..quick()
        };
        let a = process_bytes(
            model(),
            &bytes,
            "n.png",
            &whole_dir.0,
            &whole,
            &no_progress,
            &never,
        )
        .unwrap();
        for strip_rows in [1, 5, 33] {
            let dir = Dir::new("strips");
            let streamed = TextureOptions {
                stream: true,
                strip_rows: Some(strip_rows),
                ..whole.clone()
            };
            let b = process_bytes(
                model(),
                &bytes,
                "n.png",
                &dir.0,
                &streamed,
                &no_progress,
                &never,
            )
            .unwrap();
            assert_eq!(a.distinct_colours, b.distinct_colours);
            assert_eq!(a.constrained_texels, b.constrained_texels);
            assert_eq!(a.heatmap, b.heatmap);
            assert_eq!(whole_dir.files(), dir.files());
            for name in dir.files() {
                let (x, y) = (whole_dir.0.join(&name), dir.0.join(&name));
                if name.ends_with(".exr") {
                    let same = std::fs::read(&x).unwrap() == std::fs::read(&y).unwrap();
                    assert!(same, "{compression:?}, {strip_rows} rows: {name} differs");
                } else {
                    assert_eq!(png_pixels(&x), png_pixels(&y), "{strip_rows} rows: {name}");
                }
            }
        }
    }
}

/// Runs `opts` on `bytes` with the spectra budget `budget` (`None`: the real one) into a new
/// directory; the directory and its files' bytes by name.
fn outputs(bytes: &[u8], opts: &TextureOptions, budget: Option<usize>) -> Vec<(String, Vec<u8>)> {
    let dir = Dir::new("budget");
    let never = AtomicBool::new(false);
    TEST_BUDGET.with(|b| b.set(budget));
    let r = process_bytes(model(), bytes, "n.png", &dir.0, opts, &no_progress, &never);
    TEST_BUDGET.with(|b| b.set(None));
    r.unwrap();
    dir.files()
        .into_iter()
        .map(|name| {
            let bytes = std::fs::read(dir.0.join(&name)).unwrap();
            (name, bytes)
        })
        .collect()
}

#[test]
fn past_the_budget_the_strip_pipeline_writes_the_whole_image_tables_bytes() {
    // Colours repeat within strips and across them (every fourth texel is one colour).
    let (w, h) = (37u32, 70u32);
    let bytes = png(w, h, &noisy_rgba(w, h), image::ExtendedColorType::Rgba8);
    // Not tiled half files: their mip levels average the table's f16 values when the image's
    // table is kept, unrounded spectra when it is not (as before strip tables), so they differ.
    for (half, tiled, compression) in [
        (true, false, ExrCompression::Zip),
        (false, false, ExrCompression::Piz),
        (true, false, ExrCompression::None),
        (false, true, ExrCompression::Zip),
    ] {
        for strip_rows in [5, 33] {
            let whole = TextureOptions {
                half,
                tiled,
                compression,
                stream: false,
                strip_rows: Some(strip_rows),
                ..quick()
            };
            // The image whole, its spectra in the image's table.
            let reference = outputs(&bytes, &whole, None);
            let streamed = TextureOptions {
                stream: true,
                ..whole.clone()
            };
            // Streamed strips, each strip's spectra in a table of the strip's own.
            let strip_tables = outputs(&bytes, &streamed, Some(0));
            assert_eq!(reference.len(), 4, "the EXR and three previews");
            let names = |o: &[(String, Vec<u8>)]| o.iter().map(|f| f.0.clone()).collect::<Vec<_>>();
            assert_eq!(names(&reference), names(&strip_tables));
            for ((name, a), (_, b)) in reference.iter().zip(&strip_tables) {
                assert!(
                    a == b,
                    "{name} differs: half {half}, tiled {tiled}, {compression:?}, {strip_rows} rows"
                );
            }
        }
    }
}

#[test]
fn streamed_and_whole_decodes_agree_on_png_kinds() {
    // Grey, grey + alpha, 16-bit RGB, palette: the row reader gives the samples `decode` gives.
    let (w, h) = (9u32, 5u32);
    let grey: Vec<u8> = (0..w * h).map(|i| (i * 5) as u8).collect();
    let grey_a: Vec<u8> = (0..w * h)
        .flat_map(|i| [(i * 3) as u8, 255 - i as u8])
        .collect();
    let rgb16: Vec<u8> = (0..w * h * 3)
        .flat_map(|i| ((i * 1499) as u16).to_ne_bytes())
        .collect();
    let cases = [
        png(w, h, &grey, image::ExtendedColorType::L8),
        png(w, h, &grey_a, image::ExtendedColorType::La8),
        png(w, h, &rgb16, image::ExtendedColorType::Rgb16),
    ];
    let never = AtomicBool::new(false);
    for bytes in &cases {
        let d1 = Dir::new("kind-a");
        let d2 = Dir::new("kind-b");
        let whole = TextureOptions {
            stream: false,
            ..quick()
        };
        let streamed = TextureOptions {
            strip_rows: Some(1),
            compression: ExrCompression::Zips,
            ..quick()
        };
        let whole = TextureOptions {
            compression: ExrCompression::Zips,
            ..whole
        };
        let a =
            process_bytes(model(), bytes, "k.png", &d1.0, &whole, &no_progress, &never).unwrap();
        let b = process_bytes(
            model(),
            bytes,
            "k.png",
            &d2.0,
            &streamed,
            &no_progress,
            &never,
        )
        .unwrap();
        assert_eq!(
            (a.bits, a.alpha, a.distinct_colours),
            (b.bits, b.alpha, b.distinct_colours)
        );
        let exr = |d: &Dir| std::fs::read(d.0.join("k.spectral.exr")).unwrap();
        assert!(exr(&d1) == exr(&d2));
    }
}

#[test]
fn a_png_file_streams_alike_and_a_truncated_one_fails_cleanly() {
    let (w, h) = (40u32, 33u32);
    let bytes = png(w, h, &noisy_rgba(w, h), image::ExtendedColorType::Rgba8);
    let dir = Dir::new("file");
    let input = dir.0.join("f.png");
    std::fs::write(&input, &bytes).unwrap();
    let never = AtomicBool::new(false);
    let (a, b) = (dir.0.join("a"), dir.0.join("b"));
    process_texture(model(), &input, &a, &quick(), &no_progress, &never).unwrap();
    process_bytes(model(), &bytes, "f.png", &b, &quick(), &no_progress, &never).unwrap();
    let exr = |d: &std::path::Path| std::fs::read(d.join("f.spectral.exr")).unwrap();
    assert!(exr(&a) == exr(&b));
    for cut in [60, bytes.len() / 2, bytes.len() - 5] {
        std::fs::write(&input, &bytes[..cut]).unwrap();
        let out = dir.0.join(format!("cut{cut}"));
        let e = process_texture(model(), &input, &out, &quick(), &no_progress, &never)
            .expect_err("truncated");
        assert!(e.is_input_error(), "{cut}: {e}");
        let left = std::fs::read_dir(&out).map(|d| d.count()).unwrap_or(0);
        assert_eq!(left, 0, "{cut}: outputs left behind");
    }
}

#[test]
fn tiled_files_do_not_depend_on_the_strip_height() {
    let (w, h) = (50u32, 150u32);
    let bytes = png(w, h, &noisy_rgba(w, h), image::ExtendedColorType::Rgba8);
    let never = AtomicBool::new(false);
    let run = |strip_rows: Option<usize>, stream: bool| {
        let dir = Dir::new("tiled-strips");
        let opts = TextureOptions {
            tiled: true,
            strip_rows,
            stream,
            previews: vec![],
            ..quick()
        };
        process_bytes(
            model(),
            &bytes,
            "m.png",
            &dir.0,
            &opts,
            &no_progress,
            &never,
        )
        .unwrap();
        std::fs::read(dir.0.join("m.spectral.exr")).unwrap()
    };
    let whole = run(Some(h as usize), false);
    assert!(whole == run(Some(1), true));
    assert!(whole == run(Some(130), true));
}
