//! CSV reader.

use super::*;
use crate::*;
use uplift_spectral::spectrum::N_SAMPLES;

#[test]
fn csv_reads_a_standard_grid() {
    let text = format!(
        "{}\n{}\n{}\n",
        header(),
        row("ramp", ramp),
        row("grey", |_| 0.5)
    );
    let (c, r) = read_csv(&text, "t.csv").unwrap();
    assert_eq!(c.len(), 2);
    assert_eq!(r.read, 2);
    assert!(r.skipped.is_empty() && r.notes.is_empty(), "{r:?}");
    assert_eq!(c[0].name, "ramp");
    assert_eq!(c[0].source, "t.csv");
    assert!((c[0].reflectance[40] - ramp(40)).abs() < 1e-12);
    assert_eq!(c[1].reflectance, [0.5; N_SAMPLES]);
}

#[test]
fn csv_detects_percent() {
    let text = format!("{}\n{}\n", header(), row("p", |i| 100.0 * ramp(i)));
    let (c, r) = read_csv(&text, "p.csv").unwrap();
    assert!((c[0].reflectance[10] - ramp(10)).abs() < 1e-12);
    assert!(r.notes.iter().any(|n| n.contains("percent")), "{r:?}");
}

#[test]
fn csv_resamples_an_irregular_grid() {
    // 370, 390, 400, 403, …: irregular, wider than 380–780.
    let lambdas = [
        370.0, 390.0, 400.0, 403.0, 500.0, 600.0, 650.0, 700.0, 790.0,
    ];
    let mut text = String::from("sample");
    for l in lambdas {
        text.push_str(&format!(",{l} nm"));
    }
    text.push_str("\nlinear");
    for l in lambdas {
        text.push_str(&format!(",{}", (l - 300.0) / 1000.0));
    }
    let (c, r) = read_csv(&text, "irr.csv").unwrap();
    for (i, l) in wavelengths().iter().enumerate() {
        assert!((c[0].reflectance[i] - (l - 300.0) / 1000.0).abs() < 1e-12);
    }
    assert!(r.notes.iter().any(|n| n.contains("irregular")), "{r:?}");
}

#[test]
fn csv_extends_400_700_unless_told_not_to() {
    let text = "name,400,500,600,700\na,0.1,0.2,0.3,0.4\n";
    match crate::csv::read_csv_with(
        text,
        "short.csv",
        crate::Reading {
            extrapolate: crate::Extrapolate::None,
            ..Default::default()
        },
    ) {
        Err(e @ ConstraintError::GridRange { .. }) => assert_eq!(
            e.to_string(),
            "short.csv: the wavelength grid 400-700 nm does not cover 380-780 nm"
        ),
        other => panic!("{other:?}"),
    }
    let (c, r) = read_csv(text, "short.csv").unwrap();
    assert_eq!(c[0].reflectance[0], 0.1);
    assert_eq!(c[0].reflectance[80], 0.4);
    assert!(
        r.notes.iter().any(|n| n.contains("extended 1 entry")),
        "{r:?}"
    );
    let shorter = "name,420,500,600,700\na,0.1,0.2,0.3,0.4\n";
    match read_csv(shorter, "shorter.csv") {
        Err(e @ ConstraintError::ShortGrid { .. }) => {
            assert!(
                e.to_string()
                    .contains("420-700 nm does not cover 400-700 nm"),
                "{e}"
            )
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn csv_skips_nan_negative_too_bright_and_wrong_count() {
    let text = [
        header(),
        row("good", ramp),
        row("nan", |i| if i == 34 { f64::NAN } else { 0.5 }),
        row("neg", |i| if i == 2 { -0.2 } else { 0.5 }),
        row("bright", |i| if i == 80 { 1.3 } else { 0.5 }),
        row("slightly", |i| {
            if i == 0 {
                -0.01
            } else if i == 1 {
                1.015
            } else {
                0.5
            }
        }),
        "short,0.1,0.2".to_string(),
        row("text", |_| 0.5).replacen("0.5", "abc", 1),
        row("empty", |_| 0.5).replacen(",0.5", ",", 1),
        format!(",{}", row("x", |_| 0.5).split_once(',').unwrap().1),
    ]
    .join("\n");
    let (c, r) = read_csv(&text, "bad.csv").unwrap();
    let names: Vec<&str> = c.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["good", "slightly"]);
    assert_skipped(&r, "nan", &["non-finite", "550 nm"]);
    assert_skipped(&r, "neg", &["-0.2", "390 nm"]);
    assert_skipped(&r, "bright", &["1.3", "780 nm"]);
    assert_skipped(&r, "short", &["wrong sample count"]);
    assert_skipped(&r, "text", &["non-numeric", "380 nm"]);
    assert_skipped(&r, "empty", &["empty value at 380 nm"]);
    assert_skipped(&r, "line 10", &["empty name"]);
    assert_eq!(r.read, 2);
    assert_eq!(r.skipped.len(), 7);
    assert_eq!(c[1].reflectance[0], 0.0);
    assert_eq!(c[1].reflectance[1], 1.0);
    assert!(
        r.notes.iter().any(|n| n.contains("clamped 2 values")),
        "{r:?}"
    );
}

#[test]
fn csv_skips_duplicate_names_and_handles_quotes_semicolons() {
    let text = format!("{}\n{}\n{}\n", header(), row("a", ramp), row("a", |_| 0.3));
    let (c, r) = read_csv(&text, "d.csv").unwrap();
    assert_eq!(c.len(), 1);
    assert_eq!(
        r.skipped[0].reason,
        "duplicate name, first at line 2 (line 3)"
    );

    let semi = format!(
        "{}\n{}\n",
        header().replace(',', ";"),
        row("\"Pantone; 100 C\"", |_| 0.25)
            .replace(',', ";")
            .replace("0.25", "0,25")
    );
    let (c, _) = read_csv(&semi, "s.csv").unwrap();
    assert_eq!(c[0].name, "Pantone; 100 C");
    assert_eq!(c[0].reflectance[5], 0.25);
}

#[test]
fn csv_whole_file_errors() {
    assert!(matches!(
        read_csv("", "e"),
        Err(ConstraintError::Empty { .. })
    ));
    assert!(matches!(
        read_csv(" \n# only a comment\n", "e"),
        Err(ConstraintError::Empty { .. })
    ));
    assert!(matches!(
        read_csv("a,0.1,0.2\n", "e"),
        Err(ConstraintError::NoHeader { .. })
    ));
    assert!(matches!(
        read_csv("name,380,abc,780\n", "e"),
        Err(ConstraintError::NoHeader { .. })
    ));
    assert!(matches!(
        read_csv("name\n", "e"),
        Err(ConstraintError::NoHeader { .. })
    ));
    match read_csv("nm,chip1,chip2\n380,0.1,0.2\n385,0.1,0.2\n", "t") {
        Err(e @ ConstraintError::NoHeader { .. }) => {
            assert!(e.to_string().contains("transposed"), "{e}")
        }
        other => panic!("{other:?}"),
    }
    match read_csv("name,380,600,500,780\n", "e") {
        Err(ConstraintError::Malformed { line: 1, .. }) => {}
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        read_csv(&header(), "e"),
        Err(ConstraintError::NoEntries { .. })
    ));
    let all_bad = format!("{}\n{}\n", header(), row("n", |_| f64::INFINITY));
    match read_csv(&all_bad, "e") {
        Err(e @ ConstraintError::NoEntries { skipped: 1, .. }) => {
            assert!(e.to_string().contains("non-finite"))
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn emission_files_are_read_relative_to_each_peak() {
    let text = "name,380,580,780\nlamp,10,250,50\ndim,0.5,1,0.25\n";
    let how = crate::Reading {
        quantity: crate::Quantity::Emission,
        ..Default::default()
    };
    let (c, r) = crate::csv::read_csv_with(text, "lamps.csv", how).unwrap();
    assert_eq!(c.len(), 2);
    assert!(
        (c[0].reflectance[40] - 1.0).abs() < 1e-12 && (c[0].reflectance[0] - 0.04).abs() < 1e-12
    );
    assert!((c[1].reflectance[80] - 0.25).abs() < 1e-12);
    assert!(
        r.notes
            .iter()
            .any(|n| n.contains("relative to its own peak")),
        "{r:?}"
    );
    // As reflectances the same file is percent, and 250 % is out of range.
    let (c, _) = read_csv(text, "lamps.csv").unwrap();
    assert_eq!(c.len(), 1);
}
