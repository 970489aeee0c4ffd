//! Files by path, built-in sets, merging, garbage.

use super::*;
use crate::*;
use uplift_spectral::spectrum::N_SAMPLES;

use crate::path::{decode_text, sniff};

#[test]
fn read_path_picks_readers_and_reports_io_errors() {
    let dir = std::env::temp_dir().join(format!("octree-constraints-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let csv = format!("{}\n{}\n", header(), row("a", ramp));
    let art = art_entry_text("b", "100", &[50.0; N_SAMPLES]);
    let cxf = cxf_doc(&cxf_object(
        "c",
        r#"ColorSpecification="CS_5""#,
        &[0.2; N_SAMPLES],
    ));
    let cases = [
        ("a.csv", csv.clone(), "a"),
        ("a.txt", csv.clone(), "a"),
        ("b.txt", art.clone(), "b"),
        ("b.art", art.clone(), "b"),
        ("c.cxf", cxf.clone(), "c"),
        ("c.xml", cxf.clone(), "c"),
        ("sniffed.dat", cxf, "c"),
        ("sniffed2", art, "b"),
        ("sniffed3.spectra", csv.clone(), "a"),
    ];
    for (file, content, name) in cases {
        let p = dir.join(file);
        std::fs::write(&p, content).unwrap();
        let (c, r) = read_path(&p).unwrap();
        assert_eq!(c[0].name, name, "{file}");
        assert_eq!(r.source, p.display().to_string());
    }
    let bom = dir.join("bom.csv");
    std::fs::write(&bom, format!("\u{feff}{csv}")).unwrap();
    assert_eq!(read_path(&bom).unwrap().0.len(), 1);
    let unknown = dir.join("x.bin");
    std::fs::write(&unknown, "hello").unwrap();
    assert!(matches!(
        read_path(&unknown),
        Err(ConstraintError::UnknownFormat { .. })
    ));
    let missing = dir.join("missing.csv");
    match read_path(&missing) {
        Err(e @ ConstraintError::Io { .. }) => assert!(e.to_string().contains("missing.csv")),
        other => panic!("{other:?}"),
    }
    let empty = dir.join("empty.csv");
    std::fs::write(&empty, "").unwrap();
    assert!(matches!(
        read_path(&empty),
        Err(ConstraintError::Empty { .. })
    ));
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn builtins_have_the_expected_sizes() {
    let (m, r) = builtin("munsell").unwrap();
    assert_eq!(m.len(), 1269);
    assert_eq!(r.read, 1269);
    assert!(r.skipped.is_empty(), "{r:?}");
    assert_eq!(m[0].name, "2.5R9/2");
    assert_eq!(r.source, "builtin:munsell");
    let (t, _) = builtin("TCS").unwrap();
    assert_eq!(t.len(), 14);
    assert_eq!(t[0].name, "TCS01");
    assert_eq!(t[13].name, "TCS14");
    let (c, _) = builtin("ces").unwrap();
    assert_eq!(c.len(), 99);
    assert_eq!(c[98].name, "CES99");
    for set in [&m, &t, &c] {
        for k in set.iter() {
            assert!(
                k.reflectance.iter().all(|v| (0.0..=1.0).contains(v)),
                "{}",
                k.name
            );
        }
    }
    assert!(matches!(
        builtin("pantone"),
        Err(ConstraintError::UnknownBuiltin { .. })
    ));
    assert_eq!(BUILTIN_SETS.len(), 3);
}

#[test]
fn merge_folds_the_identical_munsell_pair() {
    let (m, _) = merge(vec![builtin("munsell").unwrap()]);
    assert_eq!(m.len(), 1268);
    let (_, reports) = merge(vec![builtin("munsell").unwrap()]);
    let r = &reports[0];
    assert_eq!(r.read, 1268);
    assert_eq!(r.skipped.len(), 1, "{r:?}");
    assert_eq!(r.skipped[0].entry, "10RP7/4");
    assert_eq!(r.skipped[0].reason, "identical spectrum to 10RP7/2; merged");
    assert!(r.notes.iter().any(|n| n.contains("merged")), "{r:?}");
}

#[test]
fn merge_skips_duplicate_names_across_sources() {
    let a = read_csv(
        &format!("{}\n{}\n{}\n", header(), row("x", ramp), row("y", |_| 0.2)),
        "a.csv",
    )
    .unwrap();
    let b = read_csv(
        &format!(
            "{}\n{}\n{}\n{}\n",
            header(),
            row("x", |_| 0.7),
            row("z", |_| 0.2 + 1e-10),
            row("w", |_| 0.9)
        ),
        "b.csv",
    )
    .unwrap();
    let (all, reports) = merge(vec![a, b]);
    let names: Vec<&str> = all.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["x", "y", "w"]);
    assert_eq!(reports[0].read, 2);
    assert_eq!(reports[1].read, 1);
    assert_eq!(
        reports[1].skipped[0].reason,
        "duplicate name, first from a.csv"
    );
    assert_eq!(
        reports[1].skipped[1].reason,
        "identical spectrum to y; merged"
    );
    assert_eq!(all[2].source, "b.csv");
}

#[test]
fn nothing_panics_on_garbage() {
    let inputs = [
        "\u{0}\u{1}\u{2}",
        "name,380,780\n\"unterminated,0.1,0.2\n",
        "name,380,780\na,1e400,0.1\n",
        "name,380,780\na,-1e-400,0.1\n",
        "name,,,\n",
        "Entry ID : a\nStart : 380\nIncrement : 1e-300\n{1,2,3}\n",
        "Entry ID : a\nStart : 1e308\nIncrement : 1e308\n{1,2,3}\n",
        "Entry ID : a\nStart : 380\nIncrement : 5\n{,}\n",
        "Entry ID : a\nStart : 380\nIncrement : 5\n{}{}\n",
        "Entry ID :\n{1}\n",
        "<",
        "<?xml?><CxF><Object><ReflectanceSpectrum StartWL='380' Increment='0'>1 2</ReflectanceSpectrum></Object></CxF>",
        "<CxF><Object Name='a'><ReflectanceSpectrum StartWL='NaN'>&#x31; &lt; &bogus;</ReflectanceSpectrum></Object></CxF>",
        "<CxF><Object Name='é'><ReflectanceSpectrum StartWL='380' Increment='400'>0.5 0.5</ReflectanceSpectrum></Object></CxF>",
    ];
    for text in inputs {
        let _ = read_csv(text, "g");
        let _ = read_art(text, "g");
        let _ = read_cxf(text, "g");
        let _ = sniff(text);
    }
    // A two-sample CxF spectrum spanning 380-780 nm is a valid (coarse) entry.
    let (c, _) = read_cxf(inputs[13], "g").unwrap();
    assert_eq!(c[0].reflectance, [0.5; N_SAMPLES]);
    let _ = decode_text(&[0xFF, 0xFE, 0x41]);
    let _ = decode_text(&[0xC3]);
}
