//! CGATS.17 files as i1Profiler and ArgyllCMS write them (the hand-written files of
//! `formats/tests/data/instruments/`, see its README), range extension, and broken files.

use crate::instrument::read_cgats_with;
use crate::*;
use std::path::{Path, PathBuf};
use uplift_spectral::spectrum::wavelengths;

/// The ColorChecker at 380–780 nm / 5 nm the instrument files were written from.
fn chart() -> Vec<Constraint> {
    let text = include_str!("../../../integrations/mitsuba/data/colorchecker24.csv");
    read_csv(text, "colorchecker24.csv").unwrap().0
}

fn data(file: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/instruments")
        .join(file)
}

/// Every entry equals the chart's patch at the file's own 10 nm wavelengths inside `first`–`last`
/// nm, and repeats the nearest of them outside.
fn assert_chart_at_10_nm(got: &[Constraint], first: f64, last: f64) {
    let want = chart();
    assert_eq!(got.len(), want.len());
    for (g, w) in got.iter().zip(&want) {
        for (i, &l) in wavelengths().iter().enumerate() {
            let nearest = l.clamp(first, last);
            if nearest % 10.0 != 0.0 {
                continue;
            }
            let k = ((nearest - 380.0) / 5.0) as usize;
            let (a, b) = (g.reflectance[i], w.reflectance[k]);
            assert!((a - b).abs() < 1e-9, "{} at {l} nm: {a} vs {b}", g.name);
        }
    }
}

#[test]
fn i1profiler_export_reads_by_content_and_extends_380_730() {
    let (c, r) = read_path(&data("colorchecker-i1profiler.txt")).unwrap();
    let names: Vec<String> = chart().into_iter().map(|c| c.name).collect();
    assert_eq!(
        c.iter().map(|c| &c.name).collect::<Vec<_>>(),
        names.iter().collect::<Vec<_>>()
    );
    assert_chart_at_10_nm(&c, 380.0, 730.0);
    let e = r.extended.unwrap();
    assert_eq!((e.entries, e.first_nm, e.last_nm), (24, 380.0, 730.0));
    assert!(
        r.notes.iter().any(|n| n.contains("extended 24 entries")),
        "{r:?}"
    );
    assert!(r.skipped.is_empty(), "{r:?}");
}

#[test]
fn a_400_700_percent_file_is_extended_or_refused() {
    let path = data("colorchecker-400-700.txt");
    let (c, r) = read_path(&path).unwrap();
    assert_chart_at_10_nm(&c, 400.0, 700.0);
    assert!(r.notes.iter().any(|n| n.contains("percent")), "{r:?}");
    assert_eq!(r.extended.map(|e| e.entries), Some(24));
    let e = read_path_with(&path, Extrapolate::None).unwrap_err();
    assert_eq!(
        e.to_string(),
        format!(
            "{}: the wavelength grid 400-700 nm does not cover 380-780 nm",
            path.display()
        )
    );
}

#[test]
fn argyll_ti3_uses_its_spectral_keywords_and_norm() {
    let (c, r) = read_path(&data("colorchecker-argyll.ti3")).unwrap();
    assert_eq!(c[0].name, "1");
    assert_chart_at_10_nm(&c, 380.0, 730.0);
    assert!(
        r.notes.iter().any(|n| n.contains("SPECTRAL_NORM 100")),
        "{r:?}"
    );
    assert!(r.notes.iter().any(|n| n.contains("`CTI3` table")), "{r:?}");
}

#[test]
fn argyll_sp_at_3_3_nm_is_resampled_onto_the_grid() {
    let (c, r) = read_path(&data("green-3nm.sp")).unwrap();
    assert_eq!(c.len(), 1);
    assert_eq!(c[0].name, "green-3nm");
    assert_eq!(r.extended, None);
    // Linear in, linear out: within the 5 nm data's own curvature of the original.
    let green = &chart()[13];
    let worst = c[0]
        .reflectance
        .iter()
        .zip(&green.reflectance)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(worst > 0.0 && worst < 0.005, "{worst}");
}

#[test]
fn cgats_content_wins_over_a_csv_extension() {
    let dir = std::env::temp_dir().join(format!("uplift-cgats-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("scans.csv");
    std::fs::copy(data("colorchecker-argyll.ti3"), &p).unwrap();
    assert_eq!(read_path(&p).unwrap().0.len(), 24);
    std::fs::remove_dir_all(&dir).ok();
}

/// A small CGATS file: fields `SAMPLE_NAME` and `SPECTRAL_NM_<λ>` for `lambdas`, the given rows.
fn cgats(lambdas: &[u32], rows: &[&str]) -> String {
    let mut fields = vec!["SAMPLE_NAME".to_string()];
    fields.extend(lambdas.iter().map(|l| format!("SPECTRAL_NM_{l}")));
    format!(
        "CGATS.17\nNUMBER_OF_FIELDS {}\nBEGIN_DATA_FORMAT\n{}\nEND_DATA_FORMAT\nNUMBER_OF_SETS {}\nBEGIN_DATA\n{}\nEND_DATA\n",
        fields.len(),
        fields.join(" "),
        rows.len(),
        rows.join("\n")
    )
}

fn error(text: &str) -> String {
    read_cgats(text, "scan.txt").unwrap_err().to_string()
}

#[test]
fn broken_cgats_files_name_file_line_and_field() {
    let grid: Vec<u32> = (38..=78).map(|l| l * 10).collect();
    let row = |name: &str, v: &str| {
        let mut r = format!("\"{name}\"");
        for _ in &grid {
            r.push(' ');
            r.push_str(v);
        }
        r
    };
    let good = cgats(&grid, &[&row("a", "0.5")]);
    assert_eq!(read_cgats(&good, "scan.txt").unwrap().0.len(), 1);
    // No END_DATA: the BEGIN_DATA line is named.
    let open = good.replace("END_DATA\n", "");
    assert_eq!(
        error(&open),
        "scan.txt, line 7: BEGIN_DATA has no END_DATA (the file ends at line 8)"
    );
    // NUMBER_OF_FIELDS disagreeing with the format.
    let count = good.replace("NUMBER_OF_FIELDS 42", "NUMBER_OF_FIELDS 43");
    assert!(
        error(&count).starts_with("scan.txt, line 2: NUMBER_OF_FIELDS 43, but BEGIN_DATA_FORMAT"),
        "{}",
        error(&count)
    );
    // A data line short of a value.
    let short = cgats(&grid, &[&row("a", "0.5").replacen(" 0.5", "", 1)]);
    assert_eq!(
        error(&short),
        "scan.txt, line 8: 41 values for the 42 fields of BEGIN_DATA_FORMAT (line 3)"
    );
    // A non-numeric value, named by field.
    let bad = cgats(
        &grid,
        &[
            &row("a", "0.5"),
            &row("b", "0.5").replacen("0.5", "n/a", 18),
        ],
    );
    assert_eq!(
        error(&bad).split(" is not").next().unwrap(),
        "scan.txt, line 9: field SPECTRAL_NM_380 (380 nm): \"n/a\""
    );
    // A missing spectral field in a regular grid, named.
    let gap: Vec<u32> = grid.iter().copied().filter(|&l| l != 550).collect();
    let missing = cgats(&gap, &[&format!("a{}", " 0.5".repeat(gap.len()))]);
    assert!(
        error(&missing)
            .starts_with("scan.txt, line 3: missing spectral field SPECTRAL_NM_550 (550 nm"),
        "{}",
        error(&missing)
    );
    // A missing field against SPECTRAL_BANDS.
    let banded = format!(
        "SPECTRAL_START_NM 380\nSPECTRAL_END_NM 780\nSPECTRAL_BANDS 41\n{}",
        missing.replacen("CGATS.17\n", "", 1)
    );
    assert!(
        error(&banded)
            .contains("line 5: missing spectral field SPECTRAL_NM_550 (550 nm: SPECTRAL_BANDS 41"),
        "{}",
        error(&banded)
    );
    // No spectral field at all.
    assert!(error("CGATS.17\nBEGIN_DATA_FORMAT\nSAMPLE_ID LAB_L\nEND_DATA_FORMAT\nBEGIN_DATA\n1 50\nEND_DATA\n")
        .starts_with("scan.txt, line 2: no spectral field"));
}

#[test]
fn extension_policy_reaches_every_reader() {
    let short: Vec<u32> = (40..=70).map(|l| l * 10).collect();
    let text = cgats(&short, &[&format!("a{}", " 0.5".repeat(short.len()))]);
    let (c, r) = read_cgats(&text, "s.txt").unwrap();
    assert!(c[0].reflectance.iter().all(|&v| v == 0.5));
    assert_eq!(
        r.extended.map(|e| (e.first_nm, e.last_nm)),
        Some((400.0, 700.0))
    );
    assert!(matches!(
        read_cgats_with(
            &text,
            "s.txt",
            crate::Reading {
                extrapolate: Extrapolate::None,
                ..Default::default()
            }
        ),
        Err(ConstraintError::GridRange { .. })
    ));
    let shorter: Vec<u32> = (42..=70).map(|l| l * 10).collect();
    let text = cgats(&shorter, &[&format!("a{}", " 0.5".repeat(shorter.len()))]);
    assert!(matches!(
        read_cgats(&text, "s.txt"),
        Err(ConstraintError::ShortGrid { .. })
    ));
    // ART and CxF entries of 400–700 nm are extended too.
    let art = super::art_entry_text("x", "1", &[0.25; 61]).replace("380.0 nm", "400.0 nm");
    let (c, r) = read_art(&art, "x.art").unwrap();
    assert!(c[0].reflectance.iter().all(|&v| v == 0.25));
    assert_eq!(r.extended.map(|e| e.entries), Some(1));
}
