//! The appearance reader: both layouts, grouping by name, and every kind of bad input named by
//! file, line and field.

use crate::appearance::{read_appearance_csv, read_appearance_json};
use crate::report::ConstraintError;
use uplift_spectral::colour::Gamut;

const GOOD: &str = "\
# a sofa that stays grey under the shop's tubes
name,r,g,b,illuminant,L,a,b
sofa,0.21,0.20,0.19,FL11,52.0,0.0,0.0
sofa,0.21,0.20,0.19,LED-B3,52.3,0.5,-0.4
red,0.5,0.05,0.04,A,45,50,30
";

#[test]
fn rows_of_one_name_form_one_constraint() {
    let specs = read_appearance_csv(GOOD, "a.csv").unwrap();
    assert_eq!(specs.len(), 2);
    assert_eq!(specs[0].name, "sofa");
    assert_eq!(specs[0].line, 3);
    assert_eq!(specs[0].targets.len(), 2);
    assert_eq!(specs[0].targets[0].illuminant.name, "F11");
    assert_eq!(specs[0].targets[1].lab.b, -0.4);
    assert_eq!(specs[1].targets[0].lab.a, 50.0);
    let c = specs[0].resolve(Gamut::Srgb).unwrap();
    assert_eq!(c.rgb.to_array(), [0.21, 0.20, 0.19]);
}

#[test]
fn the_encoding_column_makes_rgb_linear() {
    let text = "name,r,g,b,illuminant,L,a,b,encoding\nx,255,128,0,F11,60,20,60,srgb8\ny,1,0.5,0,F11,60,20,60,srgb\n";
    let specs = read_appearance_csv(text, "e.csv").unwrap();
    let x = specs[0].resolve(Gamut::Srgb).unwrap().rgb;
    let y = specs[1].resolve(Gamut::Srgb).unwrap().rgb;
    assert!(
        (x.x - 1.0).abs() < 1e-12 && (x.y - 0.2158605).abs() < 1e-6 && x.z == 0.0,
        "{x}"
    );
    assert!((y.y - 0.2140411).abs() < 1e-6, "{y}");
}

#[test]
fn json_reads_alike() {
    let text = r#"[{"name": "sofa", "rgb": [0.21, 0.2, 0.19],
        "targets": [{"illuminant": "F11", "lab": [52, 0, 0]}, {"illuminant": "A", "lab": [53, 2, 3]}]}]"#;
    let specs = read_appearance_json(text, "a.json").unwrap();
    assert_eq!(specs.len(), 1);
    assert_eq!(specs[0].targets.len(), 2);
}

fn csv_error(body: &str) -> String {
    let text = format!("name,r,g,b,illuminant,L,a,b\nok,0.2,0.2,0.2,F11,50,0,0\n{body}\n");
    match read_appearance_csv(&text, "bad.csv") {
        Err(e @ ConstraintError::Malformed { line: 3, .. }) => e.to_string(),
        other => panic!("{body}: {other:?}"),
    }
}

#[test]
fn bad_rows_are_named_by_file_line_and_field() {
    for (row, field, also) in [
        ("x,0.2,zero,0.2,F11,50,0,0", "field g", "\"zero\""),
        ("x,0.2,0.2,0.2,F99,50,0,0", "field illuminant", "F99"),
        ("x,0.2,0.2,0.2,F11,120,0,0", "field L", "120"),
        ("x,0.2,0.2,0.2,F11,50,NaN,0", "field a", "NaN"),
        ("x,0.2,0.2,0.2,F11,50,0", "field b*", "\"\""),
        ("ok,0.3,0.2,0.2,A,50,0,0", "fields r,g,b", "line 2"),
        ("ok,0.2,0.2,0.2,FL11,51,0,0", "field illuminant", "already"),
        (",0.2,0.2,0.2,F11,50,0,0", "field name", "empty"),
        ("x,0.2,0.2,0.2,F11,50,0,0,extra", "fields", "header has 8"),
    ] {
        let e = csv_error(row);
        assert!(e.starts_with("bad.csv, line 3:"), "{row}: {e}");
        assert!(e.contains(field) && e.contains(also), "{row}: {e}");
    }
}

#[test]
fn bad_headers_and_files_are_refused() {
    let e = read_appearance_csv("name,r,g,b,light,L,a\nx,1,1,1,F11,5,0\n", "h.csv").unwrap_err();
    assert!(e.to_string().contains("BStar"), "{e}");
    let e = read_appearance_csv("name,r,g,b,illuminant,L,a,b,hue\n", "h.csv").unwrap_err();
    assert!(e.to_string().contains("\"hue\""), "{e}");
    assert!(read_appearance_csv("# nothing\n", "h.csv").is_err());
    assert!(read_appearance_csv("name,r,g,b,illuminant,L,a,b\n", "h.csv").is_err());
    let e = read_appearance_json(
        r#"[{"name": "x", "rgb": [1, 1, 1], "targets": []}]"#,
        "j.json",
    )
    .unwrap_err();
    assert!(
        e.to_string()
            .starts_with("j.json, entry 1: x: field targets"),
        "{e}"
    );
    let e = read_appearance_json(
        r#"[{"name": "x", "rgb": [1, 1, 1], "targets": [{"illuminant": "Q", "lab": [1, 1, 1]}]}]"#,
        "j.json",
    )
    .unwrap_err();
    assert!(e.to_string().contains("\"Q\""), "{e}");
    assert!(read_appearance_json("{", "j.json").is_err());
    // An encoding in other primaries is refused when the gamut is known.
    let specs = read_appearance_csv(
        "name,r,g,b,illuminant,L,a,b,encoding\nx,1,1,1,F11,50,0,0,lin_p3d65\n",
        "p.csv",
    )
    .unwrap();
    let e = specs[0].resolve(Gamut::Srgb).unwrap_err().to_string();
    assert!(
        e.contains("field encoding") && e.contains("p.csv, line 2"),
        "{e}"
    );
}
