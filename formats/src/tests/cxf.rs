//! CxF3 reader.

use super::*;
use crate::*;
use uplift_spectral::spectrum::N_SAMPLES;

#[test]
fn cxf_reads_reflectance_spectra() {
    let ten: Vec<f64> = (0..41).map(|i| 0.1 + 0.02 * i as f64).collect();
    let objects = [
        cxf_object("PANTONE 100 C &amp; co", r#"ColorSpecification="CS_M0""#, &ten),
        cxf_object("five", r#"ColorSpecification="CS_5""#, &[0.3; N_SAMPLES]),
        cxf_object("own", r#"ColorSpecification="CS_5" StartWL="380" Increment="10""#, &ten),
        cxf_object("default", r#"StartWL="380""#, &ten),
        r#"<cc:Object Name="lab only" Id="x"><cc:ColorValues><cc:ColorCIELab><cc:L>1</cc:L></cc:ColorCIELab></cc:ColorValues></cc:Object>"#.to_string(),
    ]
    .concat();
    let (c, r) = read_cxf(&cxf_doc(&objects), "lib.cxf").unwrap();
    let names: Vec<&str> = c.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        names,
        ["PANTONE 100 C & co", "five", "own", "default"],
        "{r:?}"
    );
    assert!((c[0].reflectance[1] - 0.11).abs() < 1e-12);
    assert_eq!(c[1].reflectance, [0.3; N_SAMPLES]);
    assert_eq!(c[2].reflectance, c[0].reflectance);
    assert_eq!(c[3].reflectance, c[0].reflectance);
    assert!(r.notes.iter().any(|n| n.contains("assumed 10 nm")), "{r:?}");
    assert_eq!(r.skipped.len(), 1);
    assert!(
        r.skipped[0].reason.contains("only other colour values"),
        "{r:?}"
    );
}

#[test]
fn cxf_percent_bad_values_and_several_spectra() {
    let pct: Vec<f64> = vec![45.0; 41];
    let mut nan: Vec<f64> = vec![40.0; 41];
    nan[20] = f64::NAN;
    let mut bright = vec![40.0; 41];
    bright[3] = 150.0;
    let two = r#"<cc:Object Name="two" Id="2"><cc:ColorValues>
          <cc:ReflectanceSpectrum ColorSpecification="CS_M0">__V__</cc:ReflectanceSpectrum>
          <cc:ReflectanceSpectrum ColorSpecification="CS_5">__W__</cc:ReflectanceSpectrum>
        </cc:ColorValues></cc:Object>"#
        .replace("__V__", &vec!["20"; 41].join(" "))
        .replace("__W__", &vec!["30"; 81].join("\n"));
    let objects = [
        cxf_object("pct", r#"ColorSpecification="CS_M0""#, &pct),
        cxf_object("nan", r#"ColorSpecification="CS_M0""#, &nan),
        cxf_object("bright", r#"ColorSpecification="CS_M0""#, &bright),
        cxf_object("short", r#"ColorSpecification="CS_M0""#, &pct[..31]),
        cxf_object("pct", r#"ColorSpecification="CS_M0""#, &pct),
        cxf_object("nostart", r#"ColorSpecification="nope""#, &pct),
        cxf_object("word", r#"ColorSpecification="CS_M0""#, &pct).replace(">45 ", ">x "),
        two,
    ]
    .concat();
    let (c, r) = read_cxf(&cxf_doc(&objects), "p.cxf").unwrap();
    let names: Vec<&str> = c.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["pct", "two [CS_M0]", "two [CS_5]"], "{r:?}");
    assert_eq!(c[0].reflectance, [0.45; N_SAMPLES]);
    assert!(r.notes.iter().any(|n| n.contains("percent")), "{r:?}");
    assert_skipped(&r, "nan", &["non-finite", "580 nm"]);
    assert_skipped(&r, "bright", &["150", "410 nm"]);
    assert_skipped(&r, "short", &["wrong sample count", "380-680"]);
    assert!(reason(&r, "pct").starts_with("duplicate name"), "{r:?}");
    assert_skipped(&r, "nostart", &["StartWL"]);
    assert_skipped(&r, "word", &["non-numeric", "380 nm"]);
}

#[test]
fn cxf_whole_file_errors() {
    assert!(matches!(
        read_cxf("  ", "x"),
        Err(ConstraintError::Empty { .. })
    ));
    assert!(matches!(
        read_cxf("<CxF><Resources></CxF>", "x"),
        Err(ConstraintError::Malformed { .. })
    ));
    match read_cxf("<CxF>\n<Resources>\n<Object Name='a'>\n", "x") {
        Err(ConstraintError::Malformed { detail, .. }) => {
            assert!(detail.contains("end of file"), "{detail}")
        }
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        read_cxf("<CxF><Resources/></CxF>", "x"),
        Err(ConstraintError::NoEntries { .. })
    ));
    assert!(matches!(
        read_cxf("not xml at all", "x"),
        Err(ConstraintError::NoEntries { .. })
    ));
    assert!(matches!(
        read_cxf("<CxF><Object Name='a' Name='b'/></CxF>", "x"),
        Err(ConstraintError::Malformed { .. })
    ));
    match read_cxf("<CxF>\n<Object Name='a'/>\n</CxF>", "x") {
        Err(e @ ConstraintError::NoEntries { skipped: 1, .. }) => {
            assert!(e.to_string().contains("no ReflectanceSpectrum"))
        }
        other => panic!("{other:?}"),
    }
}
