//! The writer end to end on small synthetic images: what the `exr` crate decodes back, and the
//! bytes themselves (golden hashes).

use std::io::Cursor;
use uplift_exr::{
    read_spectral_exr, write_spectral_exr, ExrCompression, ExrError, ExrSpec, SpectraData,
    SpectraTable, Strip,
};
use uplift_spectral::spectrum::{Resampler, WavelengthGrid, N_SAMPLES};

/// Colours of the test images.
const COLOURS: usize = 37;

/// A smooth, colour-dependent standard-grid spectrum (exact in f16 and f32 arithmetic).
fn spectrum(c: u32, out: &mut [f32; N_SAMPLES]) {
    for (k, v) in out.iter_mut().enumerate() {
        *v = ((c as usize * 7 + k * 3) % 97) as f32 / 97.0;
    }
}

/// A `w × h` image: its colour index and alpha per pixel.
fn image(w: usize, h: usize) -> (Vec<u32>, Vec<f32>) {
    let index = (0..w * h)
        .map(|p| ((p * 2_654_435_761) >> 7) as u32 % COLOURS as u32)
        .collect();
    let alpha = (0..w * h).map(|p| (p % 256) as f32 / 255.0).collect();
    (index, alpha)
}

/// The spectra of every colour on `grid`, stored as `kind` ("f16", "f32" or "none").
fn table(grid: &WavelengthGrid, kind: &str) -> SpectraTable {
    let resampler = Resampler::new(grid);
    let bands = resampler.len();
    let mut all = vec![0f32; COLOURS * bands];
    let mut s = [0f32; N_SAMPLES];
    for (c, row) in all.chunks_exact_mut(bands).enumerate() {
        spectrum(c as u32, &mut s);
        resampler.resample(&s, row);
    }
    let data = match kind {
        "f16" => SpectraData::F16(
            all.iter()
                .map(|&v| half::f16::from_f32(v).to_bits())
                .collect(),
        ),
        "f32" => SpectraData::F32(all),
        _ => SpectraData::OnTheFly,
    };
    SpectraTable { resampler, data }
}

/// One file's options.
#[derive(Clone, Copy)]
struct Case {
    w: usize,
    h: usize,
    half: bool,
    alpha: bool,
    tiled: bool,
    compression: ExrCompression,
    /// Rows per strip (a multiple of the block height).
    strip_rows: usize,
}

impl Case {
    fn new(compression: ExrCompression) -> Case {
        Case {
            w: 67,
            h: 75,
            half: true,
            alpha: false,
            tiled: false,
            compression,
            strip_rows: 32,
        }
    }
}

/// The file's bytes for `case`, spectra from `spectra` on `grid`.
fn write(case: Case, grid: &WavelengthGrid, spectra: &SpectraTable) -> Vec<u8> {
    let (index, alpha) = image(case.w, case.h);
    let rgb: Vec<[f32; 3]> = (0..COLOURS)
        .map(|c| [c as f32 / 36.0, 0.5, 1.0 - c as f32 / 72.0])
        .collect();
    let wavelengths = grid.wavelengths();
    let spec = ExrSpec {
        width: case.w,
        height: case.h,
        rgb: &rgb,
        alpha: case.alpha,
        spectra,
        wavelengths: &wavelengths,
        half: case.half,
        compression: case.compression,
        tiled: case.tiled,
        emissive: false,
        chromaticities: [[0.64, 0.33], [0.3, 0.6], [0.15, 0.06], [0.3127, 0.329]],
        uplift: &spectrum,
    };
    let strips = (0..case.h).step_by(case.strip_rows).map(|y0| {
        let rows = case.strip_rows.min(case.h - y0);
        let pixels = y0 * case.w..(y0 + rows) * case.w;
        Strip {
            y0,
            rows,
            index: &index[pixels.clone()],
            alpha: case.alpha.then(|| &alpha[pixels]),
        }
    });
    let mut out = Cursor::new(vec![]);
    write_spectral_exr(
        &mut out,
        "test.exr".as_ref(),
        &spec,
        strips,
        &|_| {},
        &|| false,
    )
    .expect("written");
    out.into_inner()
}

/// Every channel of every level, as the `exr` crate decodes it: (name, samples).
fn decoded(bytes: &[u8]) -> Vec<(String, exr::prelude::FlatSamples)> {
    use exr::prelude::*;
    let image = read()
        .no_deep_data()
        .all_resolution_levels()
        .all_channels()
        .first_valid_layer()
        .all_attributes()
        .from_buffered(Cursor::new(bytes))
        .expect("a valid OpenEXR");
    let mut out = vec![];
    for c in &image.layer_data.channel_data.list {
        for level in c.sample_data.levels_as_slice() {
            out.push((c.name.to_string(), level.clone()));
        }
    }
    out
}

/// FNV-1a of the bytes.
fn fnv(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

#[test]
fn every_compression_decodes_to_the_uncompressed_samples() {
    let grid = WavelengthGrid::default();
    for (tiled, half, alpha) in [
        (false, true, true),
        (true, true, true),
        (false, false, false),
    ] {
        let spectra = table(&grid, if half { "f16" } else { "f32" });
        let case = |c| Case {
            tiled,
            half,
            alpha,
            strip_rows: 64,
            ..Case::new(c)
        };
        let plain = decoded(&write(case(ExrCompression::None), &grid, &spectra));
        let channels = 3 + alpha as usize + N_SAMPLES;
        // 67 × 75 tiled: levels 67×75, 33×37, 16×18, 8×9, 4×4, 2×2, 1×1.
        assert_eq!(plain.len(), channels * if tiled { 7 } else { 1 });
        for c in [
            ExrCompression::Rle,
            ExrCompression::Zips,
            ExrCompression::Zip,
            ExrCompression::Piz,
        ] {
            assert!(
                decoded(&write(case(c), &grid, &spectra)) == plain,
                "{c:?}, tiled {tiled}"
            );
        }
    }
}

#[test]
fn bands_read_back_as_the_table_holds_them() {
    let grid = WavelengthGrid::new(400.0, 700.0, 10.0).expect("a grid");
    let spectra = table(&grid, "f32");
    let case = Case {
        half: false,
        ..Case::new(ExrCompression::Zip)
    };
    let bytes = write(case, &grid, &spectra);
    let path = std::env::temp_dir().join(format!("uplift-exr-{}.exr", std::process::id()));
    std::fs::write(&path, &bytes).expect("written");
    let read = read_spectral_exr(&path);
    let _ = std::fs::remove_file(&path);
    let (w, h, wl, texels) = read.expect("read back");
    assert_eq!((w, h), (67, 75));
    assert_eq!(wl, grid.wavelengths());
    let SpectraData::F32(all) = &spectra.data else {
        unreachable!()
    };
    let (index, _) = image(67, 75);
    let bands = wl.len();
    for (t, &c) in texels.iter().zip(&index) {
        assert_eq!(t[..], all[c as usize * bands..(c as usize + 1) * bands]);
    }
}

#[test]
fn spectra_computed_per_pixel_write_the_same_bytes() {
    for grid in [
        WavelengthGrid::default(),
        WavelengthGrid::new(400.0, 700.0, 10.0).expect("a grid"),
    ] {
        for (half, tiled) in [(true, false), (false, false), (true, true)] {
            let case = Case {
                half,
                tiled,
                strip_rows: 64,
                ..Case::new(ExrCompression::Zip)
            };
            let stored = table(&grid, "f32");
            let per_pixel = table(&grid, "none");
            assert_eq!(
                write(case, &grid, &stored),
                write(case, &grid, &per_pixel),
                "half {half}, tiled {tiled}"
            );
        }
    }
}

#[test]
fn strip_height_does_not_change_the_bytes() {
    let grid = WavelengthGrid::default();
    let spectra = table(&grid, "f16");
    for (tiled, rows) in [(false, [16, 48]), (true, [64, 128])] {
        let case = |strip_rows| Case {
            tiled,
            alpha: true,
            strip_rows,
            ..Case::new(ExrCompression::Zip)
        };
        assert_eq!(
            write(case(rows[0]), &grid, &spectra),
            write(case(rows[1]), &grid, &spectra),
            "tiled {tiled}"
        );
    }
}

#[test]
fn a_stop_or_missing_rows_cancel_the_write_and_bad_strips_are_refused() {
    let grid = WavelengthGrid::default();
    let spectra = table(&grid, "f16");
    let (index, _) = image(8, 40);
    let wavelengths = grid.wavelengths();
    let spec = ExrSpec {
        width: 8,
        height: 40,
        rgb: &[[0.5; 3]; COLOURS],
        alpha: false,
        spectra: &spectra,
        wavelengths: &wavelengths,
        half: true,
        compression: ExrCompression::Zip,
        tiled: false,
        emissive: false,
        chromaticities: [[0.64, 0.33], [0.3, 0.6], [0.15, 0.06], [0.3127, 0.329]],
        uplift: &spectrum,
    };
    let first = Strip {
        y0: 0,
        rows: 16,
        index: &index[..16 * 8],
        alpha: None,
    };
    let path: &std::path::Path = "test.exr".as_ref();
    let mut out = Cursor::new(vec![]);
    let stopped = write_spectral_exr(&mut out, path, &spec, [first], &|_| {}, &|| true);
    assert!(matches!(stopped, Err(ExrError::Cancelled)), "{stopped:?}");
    let mut out = Cursor::new(vec![]);
    let short = write_spectral_exr(&mut out, path, &spec, [first], &|_| {}, &|| false);
    assert!(matches!(short, Err(ExrError::Cancelled)), "{short:?}");
    // A strip of part blocks, or whose index is not one per pixel, is refused, not a panic.
    for (rows, pixels) in [(15, 15 * 8), (16, 16 * 8 - 1)] {
        let bad = Strip {
            rows,
            index: &index[..pixels],
            ..first
        };
        let mut out = Cursor::new(vec![]);
        let refused = write_spectral_exr(&mut out, path, &spec, [bad], &|_| {}, &|| false);
        assert!(
            matches!(refused, Err(ExrError::Encode { .. })),
            "{refused:?}"
        );
    }
}

/// The bytes written, pinned: a change to any of these hashes changes the files the service
/// writes (layout, channel order, block contents, compression or mip levels).
#[test]
fn bytes_are_unchanged() {
    let grid = WavelengthGrid::default();
    let coarse = WavelengthGrid::new(400.0, 700.0, 10.0).expect("a grid");
    let f16 = table(&grid, "f16");
    let f32 = table(&coarse, "f32");
    let cases = [
        (Case::new(ExrCompression::Zip), &grid, &f16),
        (
            Case {
                alpha: true,
                ..Case::new(ExrCompression::Zips)
            },
            &grid,
            &f16,
        ),
        (
            Case {
                half: false,
                ..Case::new(ExrCompression::None)
            },
            &coarse,
            &f32,
        ),
        (
            Case {
                tiled: true,
                alpha: true,
                strip_rows: 64,
                ..Case::new(ExrCompression::Zip)
            },
            &grid,
            &f16,
        ),
        (
            Case {
                tiled: true,
                half: false,
                strip_rows: 64,
                ..Case::new(ExrCompression::Rle)
            },
            &coarse,
            &f32,
        ),
    ];
    let got: Vec<String> = cases
        .iter()
        .map(|(case, grid, spectra)| {
            let b = write(*case, grid, spectra);
            format!("{} {:016x}", b.len(), fnv(&b))
        })
        .collect();
    let want = [
        "634582 84710af1da6831c5",
        "702729 b51b7294926aadb1",
        "686064 c5485beb597dd270",
        "806885 4536aaaa054e5b26",
        "897475 6f51a72ad7083e65",
    ];
    assert_eq!(got, want);
}
