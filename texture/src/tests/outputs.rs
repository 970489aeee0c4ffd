//! What is written: the spectral EXR, previews, alpha, the memory budget.

use super::*;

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
    let names = decode::channel_names(header);
    assert!(names.contains(&"T.550,000000nm".to_string()), "{names:?}");
    assert!(names.contains(&"T.380,000000nm".to_string()));
    assert!(names.contains(&"T.780,000000nm".to_string()));
    assert!(!names.iter().any(|n| n.starts_with("M00.")), "{names:?}");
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
        assert!((uplift_spectral::spectrum::sample_at(&s, l) - spectra[0][k]).abs() < 1e-6);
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
fn spectra_beyond_the_memory_budget_are_computed_per_strip_alike() {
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
    assert_eq!(outs[0], outs[1], "table and per-strip paths agree exactly");
    for (a, b) in outs[0].iter().flatten().zip(outs[2].iter().flatten()) {
        assert!((a - b).abs() < 1e-3);
    }
}

#[test]
fn tiled_exr_has_mip_levels_of_box_averaged_spectra() {
    let (w, h) = (70u32, 37u32);
    let mut d = vec![];
    for y in 0..h {
        for x in 0..w {
            d.extend_from_slice(&[(x * 3) as u8, (y * 6) as u8, ((x + y) * 2) as u8]);
        }
    }
    let bytes = png(w, h, &d, image::ExtendedColorType::Rgb8);
    let never = AtomicBool::new(false);
    let (flat, tiled) = (Dir::new("flat"), Dir::new("tiled"));
    let opts = TextureOptions {
        previews: vec![],
        ..quick()
    };
    let tiled_opts = TextureOptions {
        tiled: true,
        strip_rows: Some(1),
        ..opts.clone()
    };
    process_bytes(
        model(),
        &bytes,
        "t.png",
        &flat.0,
        &opts,
        &no_progress,
        &never,
    )
    .unwrap();
    process_bytes(
        model(),
        &bytes,
        "t.png",
        &tiled.0,
        &tiled_opts,
        &no_progress,
        &never,
    )
    .unwrap();
    let path = tiled.0.join("t.spectral.exr");
    // Full resolution: the same spectra as the scan-line file.
    let a = read_spectral_exr(&flat.0.join("t.spectral.exr")).unwrap();
    let b = read_spectral_exr(&path).unwrap();
    assert_eq!(a, b);

    use exr::prelude::*;
    let levels: Vec<FlatSamples> = decoded_levels(&path)
        .into_iter()
        .filter(|(name, _)| name == "T.550,000000nm")
        .map(|(_, level)| level)
        .collect();
    // 70×37 → 35×18 → 17×9 → 8×4 → 4×2 → 2×1 → 1×1.
    assert_eq!(levels.len(), 7);
    let at = |l: &FlatSamples, i: usize| match l {
        FlatSamples::F16(v) => v[i].to_f32(),
        _ => panic!("half samples"),
    };
    let k = a.2.iter().position(|&l| l == 550.0).unwrap();
    let s0 = |x: usize, y: usize| a.3[y * w as usize + x][k];
    let lw1 = 35usize;
    for (x, y) in [(0usize, 0usize), (10, 7), (34, 17)] {
        let mean = (s0(2 * x, 2 * y)
            + s0(2 * x + 1, 2 * y)
            + s0(2 * x, 2 * y + 1)
            + s0(2 * x + 1, 2 * y + 1))
            / 4.0;
        let got = at(&levels[1], y * lw1 + x);
        assert!((got - mean).abs() < 1e-3, "({x}, {y}): {got} vs {mean}");
    }
    // The last level is the mean of the second-to-last level's two pixels.
    let last = at(&levels[6], 0);
    let prev = (at(&levels[5], 0) + at(&levels[5], 1)) / 2.0;
    assert!((last - prev).abs() < 2e-3, "{last} vs {prev}");
}

/// Every channel of every level of an EXR, decoded by the `exr` crate: (name, samples) per level.
fn decoded_levels(path: &std::path::Path) -> Vec<(String, exr::prelude::FlatSamples)> {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .all_resolution_levels()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_file(path)
        .unwrap();
    let mut out = vec![];
    for c in &image.layer_data.channel_data.list {
        for level in c.sample_data.levels_as_slice() {
            out.push((c.name.to_string(), level.clone()));
        }
    }
    out
}

#[test]
fn fast_zip_chunks_decode_to_the_uncompressed_samples() {
    // Odd sizes (a last block of fewer lines, partial tiles), alpha, half and float.
    let (w, h) = (67u32, 75u32);
    let bytes = png(
        w,
        h,
        &super::strips::noisy_rgba(w, h),
        image::ExtendedColorType::Rgba8,
    );
    let never = AtomicBool::new(false);
    for (tiled, half) in [(false, true), (true, true), (false, false)] {
        let run = |compression: ExrCompression| {
            let dir = Dir::new("fast-zip");
            let opts = TextureOptions {
                compression,
                tiled,
                half,
                previews: vec![],
                ..quick()
            };
            process_bytes(
                model(),
                &bytes,
                "z.png",
                &dir.0,
                &opts,
                &no_progress,
                &never,
            )
            .unwrap();
            let path = dir.0.join("z.spectral.exr");
            (
                decoded_levels(&path),
                std::fs::metadata(&path).unwrap().len(),
            )
        };
        let (plain, plain_len) = run(ExrCompression::None);
        assert_eq!(plain.len(), if tiled { 85 * 7 } else { 85 });
        for c in [ExrCompression::Zip, ExrCompression::Zips] {
            let (zipped, len) = run(c);
            assert!(zipped == plain, "{c:?}, tiled {tiled}, half {half}");
            // Blocks that do not get smaller are stored (the float bands of random colours in
            // one-line blocks).
            assert!(
                len < plain_len || (!half && len == plain_len),
                "{c:?}: {len}, {plain_len}"
            );
        }
    }
}
