//! ART reader.

use super::*;
use crate::*;
use uplift_spectral::spectrum::N_SAMPLES;

#[test]
fn art_reads_figure_3_1_entries() {
    let orange: Vec<f64> = (0..N_SAMPLES).map(|i| 6.143748 + 0.7 * i as f64).collect();
    let text = art_entry_text("orange", "100.0", &orange)
        + &art_entry_text("half", "1.0", &[0.5; N_SAMPLES]);
    let (c, r) = read_art(&text, "macbeth.txt").unwrap();
    assert_eq!(r.read, 2, "{r:?}");
    assert!(r.skipped.is_empty());
    assert_eq!(c[0].name, "orange");
    assert!((c[0].reflectance[0] - 0.06143748).abs() < 1e-12);
    assert!((c[0].reflectance[80] - (6.143748 + 56.0) / 100.0).abs() < 1e-9);
    assert_eq!(c[1].reflectance, [0.5; N_SAMPLES]);
}

#[test]
fn art_resamples_other_grids_and_checks_counts() {
    // 10 nm from 380: 41 samples.
    let vals: Vec<f64> = (0..41).map(|i| 20.0 + i as f64).collect();
    let ten =
        art_entry_text("ten", "100", &vals).replace("Increment : 5.0 nm", "Increment : 10 nm");
    // 81 values declared at 10 nm would run to 1180 nm: fine (covers); 30 at 5 nm: too short.
    let short = art_entry_text("short", "100", &[50.0; 30]);
    let counted = art_entry_text("counted", "100", &[50.0; N_SAMPLES])
        .replace("Type : regular", "Type : regular\nNumber of samples : 80");
    let (c, r) = read_art(&(ten + &short + &counted), "g.art").unwrap();
    assert_eq!(c.len(), 1);
    assert!(
        (c[0].reflectance[1] - 0.205).abs() < 1e-12,
        "{}",
        c[0].reflectance[1]
    );
    assert_skipped(&r, "short", &["wrong sample count"]);
    assert_skipped(&r, "counted", &["Number of samples"]);
}

#[test]
fn art_skips_bad_entries() {
    let mut nan = vec![10.0; N_SAMPLES];
    nan[4] = f64::NAN;
    let mut neg = vec![10.0; N_SAMPLES];
    neg[1] = -5.0;
    let mut bright = vec![10.0; N_SAMPLES];
    bright[80] = 110.0;
    let text = [
        art_entry_text("ok", "100", &[40.0; N_SAMPLES]),
        art_entry_text("nan", "100", &nan),
        art_entry_text("neg", "100", &neg),
        art_entry_text("bright", "100", &bright),
        art_entry_text("ok", "100", &[30.0; N_SAMPLES]),
        art_entry_text("dots", "100", &[30.0; 5]).replace("30.000000}", "30.000000, ...}"),
        art_entry_text("emit", "100", &[30.0; N_SAMPLES])
            .replace("reflectance spectrum", "emission spectrum"),
        art_entry_text("nomax", "0", &[30.0; N_SAMPLES]),
        art_entry_text("nostart", "100", &[30.0; N_SAMPLES]).replace("Start : 380.0 nm\n", ""),
        art_entry_text("nodata", "100", &[30.0; N_SAMPLES]).replace(['{', '}'], ""),
    ]
    .concat();
    let (c, r) = read_art(&text, "bad.txt").unwrap();
    assert_eq!(c.len(), 1, "{r:?}");
    assert_eq!(c[0].reflectance, [0.4; N_SAMPLES]);
    assert_skipped(&r, "nan", &["non-finite", "400 nm"]);
    assert_skipped(&r, "neg", &["-0.05", "385 nm"]);
    assert_skipped(&r, "bright", &["110", "780 nm"]);
    assert!(
        reason(&r, "ok").starts_with("duplicate name, first at line 1"),
        "{r:?}"
    );
    assert!(
        reason(&r, "dots").contains("non-numeric") && reason(&r, "dots").contains("\"...\""),
        "{r:?}"
    );
    assert_skipped(&r, "emit", &["not a reflectance"]);
    assert_skipped(&r, "nomax", &["Maximum sample value"]);
    assert_skipped(&r, "nostart", &["Start"]);
    assert_skipped(&r, "nodata", &["no sample data"]);
    assert_eq!(r.skipped.len(), 9);
}

#[test]
fn art_whole_file_errors() {
    assert!(matches!(
        read_art("\n\n", "a"),
        Err(ConstraintError::Empty { .. })
    ));
    assert!(matches!(
        read_art("just some text\n", "a"),
        Err(ConstraintError::NoEntries { .. })
    ));
    let unclosed = art_entry_text("a", "100", &[1.0; N_SAMPLES]).replace('}', "");
    match read_art(&unclosed, "a") {
        Err(ConstraintError::Malformed { line, detail, .. }) => {
            assert_eq!(line, 19);
            assert!(detail.contains("not closed"));
        }
        other => panic!("{other:?}"),
    }
    let twice = unclosed.clone() + &art_entry_text("b", "100", &[1.0; N_SAMPLES]);
    assert!(matches!(
        read_art(&twice, "a"),
        Err(ConstraintError::Malformed { line: 19, .. })
    ));
    assert!(matches!(
        read_art("{1,2}\nEntry ID : x\n", "a"),
        Err(ConstraintError::Malformed { line: 1, .. })
    ));
    assert!(matches!(
        read_art("Entry ID : x\n1,2}\n", "a"),
        Err(ConstraintError::Malformed { line: 2, .. })
    ));
}
