//! The `uplift` command line as users script it: fit, query (streaming, errors), inspect, eval,
//! damaged model files and bad constraint files.

use std::io::{BufRead, BufReader, Write};
use std::process::{Command, Stdio};
use uplift_tests::{binary, tcs_model, text, uplift, uplift_with_input, Scratch};

#[test]
fn fit_reports_and_inspect_describes_the_tcs_model() {
    let dir = Scratch::new("fit");
    let path = dir.0.join("m.uplift");
    let report = dir.0.join("report.json");
    let out = uplift(&[
        "fit",
        "--out",
        path.to_str().unwrap(),
        "--depth",
        "2",
        "--atlas",
        "tcs",
        "--report",
        report.to_str().unwrap(),
        "--quiet",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let err = text(&out.stderr);
    assert!(err.contains("fitted 125 base points"), "{err}");
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(rep["report"]["constraints_given"], 14);
    assert!(rep["file_bytes"].as_u64().unwrap() > 1000);

    let out = uplift(&["inspect", path.to_str().unwrap()]);
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["base_cells"], 4);
    let kept = v["constraints"].as_u64().unwrap();
    let rejected = v["report"]["rejected"].as_array().unwrap().len() as u64;
    assert_eq!(kept + rejected, 14, "every test colour is kept or reported");
    assert!(v["leaves"].as_u64().unwrap() >= 64);
    assert!(v["bytes"]["cached_spectra"].as_u64().unwrap() > 0);
}

/// `--with-cache` stores what loading builds: a bigger file, which inspect reports read from
/// the file (mapped), and whose queries answer byte for byte as the compact file's.
#[test]
fn fit_with_cache_stores_the_tables_and_answers_alike() {
    let dir = Scratch::new("fit-with-cache");
    let mut answers = Vec::new();
    for (name, extra) in [("compact", None), ("cached", Some("--with-cache"))] {
        let path = dir.0.join(format!("{name}.uplift"));
        let p = path.to_str().unwrap();
        let mut args = vec![
            "fit", "--out", p, "--depth", "2", "--atlas", "tcs", "--quiet",
        ];
        args.extend(extra);
        let out = uplift(&args);
        assert!(out.status.success(), "{}", text(&out.stderr));
        let out = uplift(&["inspect", p]);
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        let from_file = extra.is_some();
        assert_eq!(v["file"]["tables_from_file"], from_file, "{name}");
        assert_eq!(v["file"]["cache_mapped"], from_file, "{name}");
        let bytes = v["file"]["bytes"].as_u64().unwrap();
        let out = uplift_with_input(
            &["query", "--model", p, "--encoding", "linear"],
            "0.2 0.4 0.6\n1 1 1\n0.01 0.5 0.02\n",
        );
        assert!(out.status.success(), "{}", text(&out.stderr));
        answers.push((bytes, out.stdout));
    }
    assert!(
        answers[1].0 > answers[0].0 + 100_000,
        "{} / {}",
        answers[0].0,
        answers[1].0
    );
    assert_eq!(answers[0].1, answers[1].1);
}

/// `--field direct` holds the field as the families evaluated at each query: the fit says so,
/// inspect shows it, and each test colour's exact RGB comes back annotated with its name; an
/// unknown field is refused with the choices.
#[test]
fn fit_field_direct_is_stored_and_queried() {
    let dir = Scratch::new("fit-direct");
    let path = dir.0.join("d.uplift");
    let p = path.to_str().unwrap();
    let out = uplift(&[
        "fit", "--out", p, "--depth", "3", "--atlas", "tcs", "--field", "direct", "--quiet",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("direct field"),
        "{}",
        text(&out.stderr)
    );
    let out = uplift(&["inspect", p]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["config"]["field"], "direct");
    assert_eq!(v["leaves"], 512, "the base grid alone");
    let out = uplift_with_input(
        &["query", "--model", p, "--encoding", "linear", "--annotate"],
        "0.2 0.4 0.6\n1 1 1\n",
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let lines: Vec<String> = text(&out.stdout).lines().map(String::from).collect();
    assert_eq!(lines.len(), 2);
    assert!(
        lines.iter().all(|l| l.split(',').count() == 83),
        "{lines:?}"
    );

    let out = uplift(&[
        "fit", "--out", p, "--atlas", "tcs", "--field", "sparse", "--quiet",
    ]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("use auto, cached or direct"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn query_answers_each_line_in_order() {
    let m = tcs_model().to_str().unwrap();
    let out = uplift_with_input(
        &["query", "--model", m, "--encoding", "linear"],
        "0.2 0.4 0.6\n\n# grey next\n0.5,0.5,0.5\n1 1 1\n0 0 0\n",
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let lines: Vec<Vec<f32>> = text(&out.stdout)
        .lines()
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(lines.len(), 4);
    assert!(lines
        .iter()
        .all(|l| l.len() == 81 && l.iter().all(|v| (0.0..=1.0).contains(v))));
    assert!(
        lines[1].iter().all(|v| (v - 0.5).abs() < 1e-3),
        "grey uplifts to a flat spectrum"
    );
    assert!(lines[2].iter().all(|v| (v - 1.0).abs() < 1e-6));
    assert!(lines[3].iter().all(|v| v.abs() < 1e-6));

    let out = uplift_with_input(
        &[
            "query",
            "--model",
            m,
            "--wavelengths",
            "400:700:10",
            "--header",
        ],
        "0.2 0.4 0.6\n",
    );
    let t = text(&out.stdout);
    let mut it = t.lines();
    assert_eq!(it.next().unwrap().split(',').count(), 31);
    assert_eq!(it.next().unwrap().split(',').count(), 31);
}

#[test]
fn query_names_the_bad_line() {
    let m = tcs_model().to_str().unwrap();
    for (input, needle) in [
        ("0.1 0.2 0.3\n0.2 0.4\n", "line 2: expected 3 values"),
        ("0.2 nan 0.3\n", "line 1: NaN"),
        (
            "0.1 0.1 0.1\n0.1 0.1 0.1\n1.2 0 0\n",
            "line 3: r = 1.2 lies outside",
        ),
        ("0.1 x 0.3\n", "line 1: \"x\" is not a number"),
        ("-0.5 0 0\n", "line 1: r = -0.5"),
    ] {
        let out = uplift_with_input(&["query", "--model", m], input);
        assert_eq!(out.status.code(), Some(2), "{input:?}");
        let err = text(&out.stderr);
        assert!(err.contains(needle), "{input:?}: {err}");
        // Lines before the bad one were answered.
        let good = input
            .lines()
            .take_while(|l| !l.contains(needle.split(':').next().unwrap()))
            .count();
        assert!(text(&out.stdout).lines().count() <= good);
    }
    let out = uplift_with_input(
        &["query", "--model", m, "--clamp"],
        "1.2 0 0\n0.5 0.5 0.5\n",
    );
    assert!(out.status.success());
    assert_eq!(text(&out.stdout).lines().count(), 2);
    assert!(text(&out.stderr).contains("clamped 1 line"));
    let out = uplift_with_input(
        &["query", "--model", m, "--encoding", "srgb8"],
        "255 0 0\n12 200 7\n",
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = uplift_with_input(&["query", "--model", m, "--encoding", "srgb8"], "2.5 0 0\n");
    assert_eq!(out.status.code(), Some(2));
    let out = uplift_with_input(&["query", "--model", m, "--encoding", "cmyk"], "");
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("unknown encoding \"cmyk\""));
    // OCIO colour space names: the model's own primaries are an encoding, others an error.
    let linear = uplift_with_input(
        &["query", "--model", m, "--encoding", "linear"],
        "0.2 0.3 0.4
",
    );
    let ocio = uplift_with_input(
        &["query", "--model", m, "--encoding", "lin_rec709"],
        "0.2 0.3 0.4
",
    );
    assert!(ocio.status.success(), "{}", text(&ocio.stderr));
    assert_eq!(text(&ocio.stdout), text(&linear.stdout));
    let out = uplift_with_input(
        &["query", "--model", m, "--encoding", "ACEScg"],
        "0.2 0.3 0.4
",
    );
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("acescg primaries"),
        "{}",
        text(&out.stderr)
    );
    let out = uplift_with_input(&["query", "--model", m, "--wavelengths", "300:800:5"], "");
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn query_streams_a_long_pipe() {
    let m = tcs_model().to_str().unwrap();
    let n = 200_000usize;
    let mut child = Command::new(binary("uplift"))
        .args(["query", "--model", m])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let writer = std::thread::spawn(move || {
        let mut w = std::io::BufWriter::new(&mut stdin);
        for i in 0..n {
            let v = (i % 1000) as f64 / 999.0;
            writeln!(w, "{v} {} {}", 1.0 - v, (v * 7.0).fract()).unwrap();
        }
    });
    let reader = BufReader::new(child.stdout.take().unwrap());
    let mut count = 0;
    for line in reader.lines() {
        let line = line.unwrap();
        if count == 0 {
            assert_eq!(line.split(',').count(), 81);
        }
        count += 1;
    }
    writer.join().unwrap();
    assert!(child.wait().unwrap().success());
    assert_eq!(count, n);
}

#[test]
fn damaged_model_files_are_clear_errors() {
    let dir = Scratch::new("damage");
    let bytes = std::fs::read(tcs_model()).unwrap();
    let cases: Vec<(&str, Vec<u8>, &str)> = vec![
        ("truncated", bytes[..bytes.len() / 3].to_vec(), "truncated"),
        (
            "flipped",
            {
                let mut b = bytes.clone();
                let i = b.len() - 100;
                b[i] ^= 1;
                b
            },
            "checksum",
        ),
        (
            "foreign",
            b"{\"not\": \"a model\"}".to_vec(),
            "not an uplift model file",
        ),
        ("empty", vec![], "not an uplift model file"),
    ];
    for (name, data, needle) in cases {
        let p = dir.0.join(name);
        std::fs::write(&p, data).unwrap();
        let out = uplift(&["inspect", p.to_str().unwrap()]);
        assert_eq!(out.status.code(), Some(2), "{name}");
        assert!(
            text(&out.stderr).contains(needle),
            "{name}: {}",
            text(&out.stderr)
        );
        let out = uplift_with_input(&["query", "--model", p.to_str().unwrap()], "0.1 0.2 0.3\n");
        assert_eq!(out.status.code(), Some(2), "{name}");
    }
    let out = uplift(&["inspect", dir.0.join("missing").to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
}

#[test]
fn bad_constraint_files_are_reported_or_refused() {
    let dir = Scratch::new("constraints");
    let header: Vec<String> = (0..81).map(|i| (380 + 5 * i).to_string()).collect();
    let row = |name: &str, f: &dyn Fn(usize) -> String| -> String {
        let v: Vec<String> = (0..81).map(f).collect();
        format!("{name},{}", v.join(","))
    };
    let csv = [
        format!("name,{}", header.join(",")),
        row("good", &|i| format!("{:.4}", 0.2 + 0.5 * i as f64 / 80.0)),
        row("has-nan", &|i| {
            if i == 40 {
                "nan".into()
            } else {
                "0.3".into()
            }
        }),
        row("negative", &|i| {
            if i == 3 {
                "-0.4".into()
            } else {
                "0.3".into()
            }
        }),
        row("too-bright", &|i| {
            if i == 60 {
                "1.3".into()
            } else {
                "0.3".into()
            }
        }),
    ]
    .join("\n");
    let file = dir.0.join("set.csv");
    std::fs::write(&file, csv).unwrap();
    let out_model = dir.0.join("m.uplift");
    // Fits the set, with `--quiet` or without; returns standard error.
    let fit_set = |quiet: bool| {
        let mut args = vec![
            "fit",
            "--out",
            out_model.to_str().unwrap(),
            "--depth",
            "2",
            "--constraints",
            file.to_str().unwrap(),
        ];
        if quiet {
            args.push("--quiet");
        }
        let out = uplift(&args);
        assert!(out.status.success(), "{}", text(&out.stderr));
        text(&out.stderr)
    };
    let err = fit_set(false);
    for name in ["has-nan", "negative", "too-bright"] {
        assert!(
            err.contains(&format!("skipped {name}")),
            "{name} not reported: {err}"
        );
    }
    // --quiet keeps the counts and drops the line per entry.
    let err = fit_set(true);
    assert!(err.contains("skipped 3"), "{err}");
    assert!(!err.contains("skipped has-nan"), "{err}");
    let out = uplift(&["inspect", out_model.to_str().unwrap()]);
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["constraints"], 1);

    for (name, content) in [
        ("empty.csv", ""),
        ("header-only.csv", "name,380,385\n"),
        ("garbage.csv", "\u{0}\u{1}binary"),
    ] {
        let p = dir.0.join(name);
        std::fs::write(&p, content).unwrap();
        let out = uplift(&[
            "fit",
            "--out",
            dir.0.join("x.uplift").to_str().unwrap(),
            "--depth",
            "2",
            "--constraints",
            p.to_str().unwrap(),
            "--quiet",
        ]);
        assert_eq!(out.status.code(), Some(2), "{name}: {}", text(&out.stderr));
        assert!(!text(&out.stderr).is_empty());
        assert!(
            !dir.0.join("x.uplift").exists(),
            "{name}: no model written on error"
        );
    }
    let out = uplift(&[
        "fit",
        "--out",
        dir.0.join("y.uplift").to_str().unwrap(),
        "--atlas",
        "pantone",
    ]);
    assert_eq!(out.status.code(), Some(2));
    let out = uplift(&[
        "fit",
        "--out",
        dir.0.join("y.uplift").to_str().unwrap(),
        "--gamut",
        "cmyk",
    ]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn eval_measures_round_trip_continuity_and_reproduction() {
    let m = tcs_model().to_str().unwrap();
    let out = uplift(&[
        "eval",
        "--model",
        m,
        "--atlas",
        "tcs",
        "--samples",
        "500",
        "--lines",
        "20",
        "--illuminants",
        "D65,FL11,FL2,A",
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v["round_trip_d65"]["delta_e2000"]["max"].as_f64().unwrap() < 0.1);
    assert_eq!(v["round_trip_d65"]["out_of_bounds"], 0);
    assert!(v["continuity"]["delta_e2000"]["count"].as_u64().unwrap() > 1000);
    let repro = v["constraints"]["reproduction"].as_array().unwrap();
    assert_eq!(repro.len(), 4);
    let fl11 = repro.iter().find(|r| r["illuminant"] == "F11").unwrap();
    assert!(fl11["delta_e76"]["max"].as_f64().unwrap() < 0.5, "{fl11}");
    let out = uplift(&["eval", "--model", m, "--illuminants", "F13"]);
    assert_eq!(out.status.code(), Some(2));
}

/// An i1Profiler-shaped ColorChecker (380–730 nm, `.txt`) fits by default: the fit names per
/// file what was kept, rejected and extended and the worst FL11 ΔE76, and records it; with
/// `--extrapolate none` the short range is refused as before.
#[test]
fn fit_reads_instrument_files_and_says_how_they_hold() {
    let dir = Scratch::new("fit-instrument");
    let scans = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../formats/tests/data/instruments/colorchecker-i1profiler.txt"
    );
    let (path, report) = (dir.0.join("cc.uplift"), dir.0.join("cc.json"));
    let args = |extra: &[&'static str]| -> Vec<String> {
        let mut a: Vec<String> = ["fit", "--depth", "2", "--constraints", scans, "--out"]
            .iter()
            .map(|s| s.to_string())
            .collect();
        a.push(path.display().to_string());
        a.extend(extra.iter().map(|s| s.to_string()));
        a
    };
    let run = |a: Vec<String>| uplift(&a.iter().map(String::as_str).collect::<Vec<_>>());
    let mut ok = args(&["--report"]);
    ok.push(report.display().to_string());
    let out = run(ok);
    let err = text(&out.stderr);
    assert!(out.status.success(), "{err}");
    assert!(
        err.contains("colorchecker-i1profiler.txt: 24 entries: 23 kept, 0 merged, 1 rejected"),
        "{err}"
    );
    assert!(err.contains("24 extended from 380-730 nm"), "{err}");
    assert!(
        err.contains("rejected cyan: outside the srgb gamut"),
        "{err}"
    );
    let rep: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let source = &rep["report"]["sources"][0];
    assert_eq!(source["kept"], 23);
    assert_eq!(source["measured_nm"], serde_json::json!([380.0, 730.0]));
    let worst = source["worst_fl11"][1].as_f64().unwrap();
    assert!(worst > 0.0 && worst < 0.1, "{worst}");
    let out = run(args(&["--extrapolate", "none"]));
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("the wavelength grid 380-730 nm does not cover 380-780 nm"),
        "{}",
        text(&out.stderr)
    );
}
