//! Options, cancellation, progress and atomic writes.

use super::*;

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
