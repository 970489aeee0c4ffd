//! Accuracy against cost for every method, on the Munsell atlas: the sigmoid table, a regular
//! 32³ moment grid with the thesis's rule (one seed per voxel; a second seed in a voxel is dropped),
//! the adaptive octree at
//! several settings, and a scene model. Writes `speed-accuracy.csv` and `.svg` into
//! `target/chart/`, or into the directory given as `--out DIR` (`--out docs` updates the README's).
//!
//! Accuracy: ΔE76 under FL11 between each in-gamut chip and the uplift of its RGB (avg, max), over
//! all chips and over two failure series (the 60 darkest chips; the 60 most crowded), and the D65
//! round trip; robustness: ΔE76 against the chip at RGB offsets from 0 to 1/255 (a fourth panel),
//! and for the chip as an 8-bit texel decoded to float. Cost: single-thread query time per 81-sample spectrum, fit seconds, bytes. The
//! scene model (the four R hue pages) is measured on its scene: those chips, queries at them.
//!
//! `cargo run --release -p uplift-eval --example chart [-- --out docs]` (about two minutes).

use plotters::prelude::*;
use std::io::Write;
use std::time::Instant;
use uplift_eval::{
    in_gamut_targets, random_rgb, reproduction, robustness, round_trip, Target, Uplifter,
    ROBUSTNESS_OFFSETS,
};
use uplift_formats::{builtin, merge};
use uplift_model::model::{FitConfig, Model, OutsidePolicy, Scene};
use uplift_sigmoid::SigmoidTable;
use uplift_spectral::colour::{Colorimeter, Gamut, Illuminant, RgbSpace};

struct Point {
    label: String,
    family: &'static str,
    query_ns: f64,
    fit_s: f64,
    bytes: usize,
    kept: usize,
    all: (f64, f64),
    dark: (f64, f64),
    crowded: (f64, f64),
    d65_max: f64,
    /// FL11 ΔE76 avg / max against the chip at each of `ROBUSTNESS_OFFSETS`.
    robust: Vec<(f64, f64)>,
    /// The same for the chip as an 8-bit texel decoded to float.
    texel: (f64, f64),
}

fn query_ns(u: &dyn Uplifter, over: Option<&[[f64; 3]]>) -> f64 {
    let pts: Vec<[f64; 3]> = match over {
        None => random_rgb(100_000, 3),
        Some(c) => c.iter().cycle().take(100_000).copied().collect(),
    };
    let mut out = [0f32; 81];
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        for p in &pts {
            u.uplift_linear(*p, &mut out);
            std::hint::black_box(&out);
        }
        best = best.min(t.elapsed().as_nanos() as f64 / pts.len() as f64);
    }
    best
}

fn fl11(u: &dyn Uplifter, targets: &[Target], judge: &Colorimeter) -> (f64, f64) {
    let r = &reproduction(u, targets, std::slice::from_ref(judge))[0];
    (r.delta_e76.avg, r.delta_e76.max)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out_dir = match args.as_slice() {
        [] => std::path::PathBuf::from("target/chart"),
        [flag, dir] if flag == "--out" => std::path::PathBuf::from(dir),
        _ => return Err("usage: chart [--out DIR]".into()),
    };
    let (chips, report) = builtin("munsell")?;
    let (chips, _) = merge(vec![(chips, report)]);
    let space = RgbSpace::new(Gamut::Srgb);
    let judge = Colorimeter::new(&Illuminant::by_name("FL11")?);
    let targets = in_gamut_targets(&space, &chips);
    // Failure series: darkest chips, and the most crowded (smallest distance to another chip).
    let mut by_y: Vec<usize> = (0..targets.len()).collect();
    by_y.sort_by(|&a, &b| {
        space
            .light
            .xyz(targets[a].measured)
            .y
            .total_cmp(&space.light.xyz(targets[b].measured).y)
    });
    let nn = |i: usize| {
        targets
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, t)| {
                (0..3)
                    .map(|a| (t.rgb[a] - targets[i].rgb[a]).abs())
                    .fold(0.0, f64::max)
            })
            .fold(f64::INFINITY, f64::min)
    };
    let mut by_nn: Vec<(usize, f64)> = (0..targets.len()).map(|i| (i, nn(i))).collect();
    by_nn.sort_by(|a, b| a.1.total_cmp(&b.1));
    let pick = |idx: &[usize]| {
        idx.iter()
            .map(|&i| Target {
                name: targets[i].name,
                measured: targets[i].measured,
                rgb: targets[i].rgb,
            })
            .collect::<Vec<_>>()
    };
    let dark = pick(&by_y[..60]);
    let crowded = pick(&by_nn[..60].iter().map(|x| x.0).collect::<Vec<_>>());

    let mut points = vec![];
    // A scene model is measured on its scene: its chips, and queries at its colours.
    let reds: Vec<usize> = (0..targets.len())
        .filter(|&i| {
            ["2.5R", "5R", "7.5R", "10R"].iter().any(|h| {
                targets[i].name.starts_with(h) && !targets[i].name[h.len()..].starts_with('P')
            })
        })
        .collect();
    let red_rgb: Vec<[f64; 3]> = reds.iter().map(|&i| targets[i].rgb).collect();
    let red_targets = pick(&reds);
    let red_dark = pick(
        &by_y
            .iter()
            .copied()
            .filter(|i| reds.contains(i))
            .take(20)
            .collect::<Vec<_>>(),
    );
    let red_crowded = pick(
        &by_nn
            .iter()
            .map(|x| x.0)
            .filter(|i| reds.contains(i))
            .take(20)
            .collect::<Vec<_>>(),
    );
    let mut measure = |label: String,
                       family: &'static str,
                       u: &dyn Uplifter,
                       fit_s: f64,
                       bytes: usize,
                       kept: usize| {
        let scene = family == "scene model";
        let (on, on_dark, on_crowded) = if scene {
            (&red_targets, &red_dark, &red_crowded)
        } else {
            (&targets, &dark, &crowded)
        };
        let r = robustness(u, &space, on, &judge, 3);
        let p = Point {
            robust: r
                .offsets
                .iter()
                .map(|(_, n)| (n.vs_measured.avg, n.vs_measured.max))
                .collect(),
            texel: (
                r.texel_decoded.vs_measured.avg,
                r.texel_decoded.vs_measured.max,
            ),
            query_ns: query_ns(u, scene.then_some(&red_rgb[..])),
            all: fl11(u, on, &judge),
            dark: fl11(u, on_dark, &judge),
            crowded: fl11(u, on_crowded, &judge),
            d65_max: round_trip(u, &space, 5000, 1).delta_e2000.max,
            label,
            family,
            fit_s,
            bytes,
            kept,
        };
        eprintln!(
            "{:<28} {:>7.0} ns  FL11 {:.3}/{:.3}  dark {:.3}/{:.3}  crowded {:.3}/{:.3}",
            p.label, p.query_ns, p.all.0, p.all.1, p.dark.0, p.dark.1, p.crowded.0, p.crowded.1
        );
        points.push(p);
    };

    for res in [16, 32, 64] {
        let t = Instant::now();
        let table = SigmoidTable::fit(&space, res);
        let s = t.elapsed().as_secs_f64();
        measure(
            format!("sigmoid {res}³"),
            "sigmoid table",
            &table,
            s,
            table.bytes(),
            0,
        );
    }
    let fit = |config: FitConfig| -> Result<(Model, f64, usize), Box<dyn std::error::Error>> {
        let t = Instant::now();
        let m = Model::fit(&config, &chips, &|_, _, _| {})?;
        let s = t.elapsed().as_secs_f64();
        let b = m.to_bytes()?.len();
        Ok((m, s, b))
    };
    // The thesis's grid: one seed per 32³ voxel, influence one voxel.
    let (m, s, b) = fit(FitConfig {
        max_depth: 5,
        influence: 1.0 / 32.0,
        ..Default::default()
    })?;
    let kept = m.constraints().len();
    // The thesis's cube is indexed by sRGB-encoded values, ours by linear RGB, which crowds the
    // dark chips into few voxels: count the same rule's drops in encoded coordinates too.
    let mut voxels = std::collections::HashSet::new();
    let encoded_drops = targets
        .iter()
        .filter(|t| {
            let v = t
                .rgb
                .map(|c| ((uplift_spectral::colour::srgb_encode(c) * 32.0) as u32).min(31));
            !voxels.insert(v)
        })
        .count();
    eprintln!(
        "grid 32³, one seed per voxel: {} of {} dropped in linear RGB, {encoded_drops} in sRGB-encoded coordinates",
        targets.len() - kept,
        targets.len()
    );
    measure(
        format!("grid 32³ ({} dropped)", targets.len() - kept),
        "regular grid",
        &m,
        s,
        b,
        kept,
    );
    for (label, config) in [
        (
            "octree base 16³",
            FitConfig {
                base_depth: 4,
                ..Default::default()
            },
        ),
        ("octree base 32³ (default)", FitConfig::default()),
        (
            "octree base 64³",
            FitConfig {
                base_depth: 6,
                ..Default::default()
            },
        ),
        (
            "octree influence 1/32",
            FitConfig {
                influence: 1.0 / 32.0,
                ..Default::default()
            },
        ),
        (
            "octree influence 1/8",
            FitConfig {
                influence: 1.0 / 8.0,
                ..Default::default()
            },
        ),
    ] {
        let (m, s, b) = fit(config)?;
        let kept = m.constraints().len();
        measure(label.to_string(), "adaptive octree", &m, s, b, kept);
    }
    // A scene model for the chips of one Munsell page region (the reds): modelled where they are.
    let t = Instant::now();
    let scene = Scene {
        colours: &red_rgb,
        texels8: &[],
        keep_all_constraints: false,
        outside: OutsidePolicy::Sigmoid,
    };
    let m = Model::fit_scene(&FitConfig::default(), &chips, &scene, &|_, _, _| {})?;
    let s = t.elapsed().as_secs_f64();
    let b = m.to_bytes()?.len();
    let kept = m.constraints().len();
    measure(
        format!(
            "scene: R pages ({} colours, {kept} chips kept)",
            red_rgb.len()
        ),
        "scene model",
        &m,
        s,
        b,
        kept,
    );

    std::fs::create_dir_all(&out_dir)?;
    let mut csv = std::fs::File::create(out_dir.join("speed-accuracy.csv"))?;
    let offsets: Vec<String> = ROBUSTNESS_OFFSETS
        .iter()
        .map(|r| format!("offset_{r:.4}_avg,offset_{r:.4}_max"))
        .collect();
    writeln!(csv, "label,family,query_ns,fit_s,bytes,constraints_kept,fl11_avg,fl11_max,dark_avg,dark_max,crowded_avg,crowded_max,d65_roundtrip_max,{},texel_decoded_avg,texel_decoded_max", offsets.join(","))?;
    for p in &points {
        write!(
            csv,
            "{},{},{:.1},{:.3},{},{},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.2e}",
            p.label,
            p.family,
            p.query_ns,
            p.fit_s,
            p.bytes,
            p.kept,
            p.all.0,
            p.all.1,
            p.dark.0,
            p.dark.1,
            p.crowded.0,
            p.crowded.1,
            p.d65_max
        )?;
        for (a, m) in p.robust.iter().chain([&p.texel]) {
            write!(csv, ",{a:.5},{m:.5}")?;
        }
        writeln!(csv)?;
    }

    let colour = |f: &str| match f {
        "sigmoid table" => RGBColor(220, 60, 30),
        "regular grid" => RGBColor(230, 150, 0),
        "adaptive octree" => RGBColor(0, 110, 200),
        _ => RGBColor(30, 150, 60),
    };
    let svg = out_dir.join("speed-accuracy.svg");
    let root = SVGBackend::new(&svg, (2000, 560)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, 4));
    let ylog = (0.0005f64..20.0f64).log_scale();
    {
        let mut c = ChartBuilder::on(&panels[0])
            .caption(
                "FL11 ΔE76 (avg over chips) vs query time",
                ("sans-serif", 18),
            )
            .margin(14)
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d(
                0f64..points.iter().map(|p| p.query_ns).fold(0.0, f64::max) * 1.25,
                ylog.clone(),
            )?;
        c.configure_mesh()
            .x_desc("ns per spectrum (1 thread)")
            .y_desc("ΔE76 avg")
            .draw()?;
        for (i, p) in points.iter().enumerate() {
            let col = colour(p.family);
            c.draw_series([Circle::new(
                (p.query_ns, p.all.0.max(0.0006)),
                6,
                col.filled(),
            )])?;
            c.draw_series([Text::new(
                format!("{}", i + 1),
                (
                    p.query_ns + 8.0,
                    p.all.0.max(0.0006) * (1.25 + 0.12 * (i % 3) as f64),
                ),
                ("sans-serif", 13),
            )])?;
        }
    }
    {
        let mut c = ChartBuilder::on(&panels[1])
            .caption(
                "FL11 ΔE76 (max over chips) vs model bytes",
                ("sans-serif", 18),
            )
            .margin(14)
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d((50_000f64..40_000_000f64).log_scale(), ylog.clone())?;
        c.configure_mesh()
            .x_desc("bytes (file; sigmoid: table)")
            .y_desc("ΔE76 max")
            .draw()?;
        for (i, p) in points.iter().enumerate() {
            let col = colour(p.family);
            c.draw_series([Circle::new(
                (p.bytes as f64, p.all.1.max(0.0006)),
                6,
                col.filled(),
            )])?;
            c.draw_series([Text::new(
                format!("{}", i + 1),
                (
                    p.bytes as f64 * 1.06,
                    p.all.1.max(0.0006) * (1.25 + 0.12 * (i % 3) as f64),
                ),
                ("sans-serif", 13),
            )])?;
        }
    }
    {
        let n = points.len();
        let mut c = ChartBuilder::on(&panels[2])
            .caption("where methods break: FL11 ΔE76 max", ("sans-serif", 18))
            .margin(14)
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d(-0.5f64..(n as f64 - 0.5), ylog)?;
        c.configure_mesh()
            .x_labels(n)
            .x_label_formatter(&|x| format!("{}", (*x as i64) + 1))
            .x_desc("method (numbered as in the table)")
            .y_desc("ΔE76 max")
            .draw()?;
        for (i, p) in points.iter().enumerate() {
            let x = i as f64;
            let col = colour(p.family);
            c.draw_series([Circle::new((x, p.all.1.max(0.0006)), 5, col.filled())])?;
            c.draw_series([TriangleMarker::new(
                (x - 0.15, p.dark.1.max(0.0006)),
                6,
                col.stroke_width(2),
            )])?;
            c.draw_series([Cross::new(
                (x + 0.15, p.crowded.1.max(0.0006)),
                6,
                col.stroke_width(2),
            )])?;
        }
        c.draw_series([Text::new(
            "● all chips   ▲ 60 darkest   ✕ 60 most crowded",
            (-0.3, 0.0012),
            ("sans-serif", 13),
        )])?;
        c.draw_series([Text::new(
            "red: sigmoid  orange: 32³ grid  blue: octree  green: scene",
            (-0.3, 0.0008),
            ("sans-serif", 13),
        )])?;
    }
    {
        let top = ROBUSTNESS_OFFSETS[ROBUSTNESS_OFFSETS.len() - 1] * 255.0;
        let mut c = ChartBuilder::on(&panels[3])
            .caption(
                "robustness: FL11 ΔE76 (avg over chips) vs offset",
                ("sans-serif", 18),
            )
            .margin(14)
            .x_label_area_size(36)
            .y_label_area_size(50)
            .build_cartesian_2d(0f64..top * 1.02, (0.001f64..20.0f64).log_scale())?;
        c.configure_mesh()
            .x_desc("RGB offset from the chip, in 8-bit steps of 1/255 (linear)")
            .y_desc("ΔE76 avg against the chip")
            .draw()?;
        for p in &points {
            let col = colour(p.family);
            let line: Vec<(f64, f64)> = ROBUSTNESS_OFFSETS
                .iter()
                .zip(&p.robust)
                .map(|(r, (avg, _))| (r * 255.0, avg.max(0.0011)))
                .collect();
            c.draw_series(LineSeries::new(line.clone(), col.stroke_width(2)))?;
            c.draw_series(
                line.iter()
                    .map(|&(x, y)| Circle::new((x, y), 3, col.filled())),
            )?;
        }
    }
    root.present()?;
    println!("| # | method | query ns | fit s | bytes | FL11 avg / max | darkest 60 max | crowded 60 max | D65 max | offset 0.001 avg / max | offset 1/255 avg / max | 8-bit decoded avg / max |");
    println!("|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for (i, p) in points.iter().enumerate() {
        println!(
            "| {} | {} | {:.0} | {:.1} | {} | {:.3} / {:.3} | {:.3} | {:.3} | {:.1e} | {:.3} / {:.3} | {:.3} / {:.3} | {:.3} / {:.3} |",
            i + 1,
            p.label,
            p.query_ns,
            p.fit_s,
            p.bytes,
            p.all.0,
            p.all.1,
            p.dark.1,
            p.crowded.1,
            p.d65_max,
            p.robust[2].0,
            p.robust[2].1,
            p.robust[ROBUSTNESS_OFFSETS.len() - 1].0,
            p.robust[ROBUSTNESS_OFFSETS.len() - 1].1,
            p.texel.0,
            p.texel.1
        );
    }
    Ok(())
}
