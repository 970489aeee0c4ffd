//! Art-directed appearance constraints through the command line: fitted into a model they come
//! back exactly, out-of-reach targets fail the fit naming them (or fall back when asked), bad
//! files are named by line and field, and `uplift mismatch` returns a boundary its reflectances
//! reproduce.

use uplift_model::model::{Model, RgbInput};
use uplift_spectral::colour::{delta_e2000, Colorimeter, Illuminant, Lab};
use uplift_spectral::spectrum::N_SAMPLES;
use uplift_tests::{tcs_model, text, uplift, Scratch};

/// A smooth reflectance: a broad bump of height `h` at sample `c` on a floor.
fn bump(c: f64, h: f64, floor: f64) -> [f64; N_SAMPLES] {
    std::array::from_fn(|i| floor + h * (-((i as f64 - c) / 18.0).powi(2)).exp())
}

/// 20 constraints: each an sRGB smooth reflectance's linear sRGB, with targets under F11 (and A for
/// every third) moved 1.5 a* and −1 b* from that reflectance's own colour there (inside its
/// region, which is tens of units wide).
/// What each appearance constraint asks: its RGB, and per light its target.
type Wanted = Vec<([f64; 3], Vec<(&'static str, Lab)>)>;

fn appearance_csv() -> (String, Wanted) {
    let space = uplift_spectral::colour::RgbSpace::new(uplift_spectral::colour::Gamut::Srgb);
    let mut csv = String::from("name,r,g,b,illuminant,L,a,b\n");
    let mut all = vec![];
    for k in 0..20 {
        let r = bump(
            4.0 * k as f64,
            0.3 + 0.02 * k as f64,
            0.08 + 0.01 * (k % 5) as f64,
        );
        let rgb = space.rgb(&r).to_array();
        let lights: &[&'static str] = if k % 3 == 0 { &["F11", "A"] } else { &["F11"] };
        let mut targets = vec![];
        for &l in lights {
            let lab = Colorimeter::new(&Illuminant::by_name(l).unwrap()).lab(&r);
            let want = Lab {
                l: lab.l,
                a: lab.a + 1.5,
                b: lab.b - 1.0,
            };
            csv.push_str(&format!(
                "art{k},{},{},{},{l},{},{},{}\n",
                rgb[0], rgb[1], rgb[2], want.l, want.a, want.b
            ));
            targets.push((l, want));
        }
        all.push((rgb, targets));
    }
    (csv, all)
}

#[test]
fn appearance_constraints_come_back_exactly_from_the_model() {
    let dir = Scratch::new("appearance-fit");
    let (csv, wanted) = appearance_csv();
    let file = dir.0.join("art.csv");
    std::fs::write(&file, csv).unwrap();
    let model_path = dir.0.join("m.uplift");
    let out = uplift(&[
        "fit",
        "--out",
        model_path.to_str().unwrap(),
        "--depth",
        "3",
        "--atlas",
        "tcs",
        "--appearance",
        file.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("20 appearance constraints with 27 targets"));
    let model = Model::load(&model_path).unwrap();
    let space = model.space();
    let mut worst = (0.0f64, 0.0f64);
    for (k, (rgb, targets)) in wanted.iter().enumerate() {
        let mut s = [0f32; N_SAMPLES];
        model
            .query(RgbInput::Linear(*rgb))
            .unwrap()
            .eval_grid(&mut s);
        let got = space.rgb_f32(&s);
        let de = delta_e2000(
            space.lab_of_rgb(got),
            space.lab_of_rgb(glam::DVec3::from_array(*rgb)),
        );
        worst.0 = worst.0.max(de);
        assert!(de < 1e-3, "art{k}: RGB ΔE2000 {de}");
        for (l, want) in targets {
            let lab = Colorimeter::new(&Illuminant::by_name(l).unwrap()).lab_f32(&s);
            let de = delta_e2000(lab, *want);
            worst.1 = worst.1.max(de);
            assert!(
                de < 0.05,
                "art{k} under {l}: ΔE2000 {de} ({lab:?} vs {want:?})"
            );
        }
    }
    eprintln!(
        "worst RGB ΔE2000 {:.2e}, worst target ΔE2000 {:.2e}",
        worst.0, worst.1
    );
    // The file says which constraints came from appearance targets, and what they asked.
    let from_art = model
        .constraints()
        .iter()
        .filter(|c| c.source.starts_with("appearance:"))
        .count();
    assert_eq!(from_art, 20);
    let report = &model.data().report.appearance;
    assert_eq!(report.len(), 20);
    assert!(report
        .iter()
        .all(|r| r.targets.iter().all(|t| !t.fell_back)));
}

#[test]
fn out_of_reach_targets_fail_the_fit_or_fall_back_when_asked() {
    let dir = Scratch::new("appearance-far");
    let file = dir.0.join("far.csv");
    // A dark red cannot turn bright green under F11.
    std::fs::write(
        &file,
        "name,r,g,b,illuminant,L,a,b\nbrick,0.3,0.05,0.03,F11,60,-110,40\n",
    )
    .unwrap();
    let model_path = dir.0.join("m.uplift");
    let args = |extra: &[&'static str]| {
        let mut v = vec![
            "fit".to_string(),
            "--out".into(),
            model_path.display().to_string(),
            "--depth".into(),
            "2".into(),
            "--appearance".into(),
            file.display().to_string(),
            "--quiet".into(),
        ];
        v.extend(extra.iter().map(|s| s.to_string()));
        v
    };
    let a = args(&[]);
    let out = uplift(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    for needle in [
        "far.csv, line 2",
        "brick",
        "F11",
        "(60.00, -110.00, 40.00)",
        "nearest reachable",
        "ΔE2000",
    ] {
        assert!(err.contains(needle), "{needle:?} missing: {err}");
    }
    assert!(!model_path.exists(), "a failed fit writes no model");
    let mut a = args(&["--appearance-fallback", "nearest"]);
    a.retain(|s| s != "--quiet"); // the notes name the fallback
    let out = uplift(&a.iter().map(String::as_str).collect::<Vec<_>>());
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("replaced by the nearest reachable colour"));
    let model = Model::load(&model_path).unwrap();
    let rec = &model.data().report.appearance[0];
    assert!(
        rec.targets[0].fell_back && rec.targets[0].delta_e2000 > 1.0,
        "{rec:?}"
    );
}

#[test]
fn bad_appearance_files_are_named_by_line_and_field() {
    let dir = Scratch::new("appearance-bad");
    let model_path = dir.0.join("m.uplift");
    for (body, needles) in [
        (
            "x,0.2,0.2,0.2,F99,50,0,0",
            &["bad.csv, line 3", "field illuminant", "F99"][..],
        ),
        (
            "x,0.2,0.2,0.2,F11,101,0,0",
            &["bad.csv, line 3", "field L", "101"][..],
        ),
        (
            "ok,0.3,0.2,0.2,A,50,0,0",
            &["bad.csv, line 3", "fields r,g,b", "line 2"][..],
        ),
    ] {
        let file = dir.0.join("bad.csv");
        std::fs::write(
            &file,
            format!("name,r,g,b,illuminant,L,a,b\nok,0.2,0.2,0.2,F11,50,0,0\n{body}\n"),
        )
        .unwrap();
        let out = uplift(&[
            "fit",
            "--out",
            model_path.to_str().unwrap(),
            "--depth",
            "2",
            "--appearance",
            file.to_str().unwrap(),
            "--quiet",
        ]);
        assert_eq!(out.status.code(), Some(2));
        let err = text(&out.stderr);
        for n in needles {
            assert!(err.contains(n), "{n:?} missing: {err}");
        }
    }
}

#[test]
fn mismatch_returns_a_boundary_its_reflectances_reproduce() {
    let model = tcs_model().to_str().unwrap();
    let out = uplift(&[
        "mismatch",
        "--model",
        model,
        "--rgb",
        "0.2",
        "0.4",
        "0.6",
        "--encoding",
        "linear",
        "--under",
        "FL11",
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let space = uplift_spectral::colour::RgbSpace::new(uplift_spectral::colour::Gamut::Srgb);
    let f11 = Colorimeter::new(&Illuminant::by_name("F11").unwrap());
    let boundary = v["boundary"].as_array().unwrap();
    assert_eq!(boundary.len(), 200);
    for p in boundary {
        let r: Vec<f64> = p["reflectance"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!(r.iter().all(|x| (0.0..=1.0).contains(x)));
        let rgb = space.rgb(&r);
        assert!(
            (rgb - glam::DVec3::new(0.2, 0.4, 0.6)).abs().max_element() < 1e-4,
            "{rgb}"
        );
        let xyz = f11.xyz(&r);
        let stated: Vec<f64> = p["xyz"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert!((xyz.x - stated[0]).abs() < 1e-9 && (xyz.y - stated[1]).abs() < 1e-9);
    }
    // The notes' figure: under FL11 this RGB reaches L* from about 28 to 91.
    let l = &v["extent"]["l"];
    let (lo, hi) = (l[0].as_f64().unwrap(), l[1].as_f64().unwrap());
    assert!(
        (lo - 28.0).abs() < 2.0 && (hi - 91.0).abs() < 2.0,
        "L* {lo}..{hi}"
    );
    assert_eq!(v["answer"]["inside"], true);
    assert_eq!(v["sigmoid"]["inside"], true);
    // Bad input: a clear error, exit code 2.
    for bad in [
        &["--under", "F99"][..],
        &["--under", "F11", "--directions", "2"][..],
        &["--under", "F11", "--encoding", "srgb8"][..],
    ] {
        let mut args = vec!["mismatch", "--model", model, "--rgb", "0.2", "0.4", "0.6"];
        args.extend_from_slice(bad);
        let out = uplift(&args);
        assert_eq!(out.status.code(), Some(2), "{bad:?}: {}", text(&out.stderr));
    }
}
