//! What reading instrument ranges costs: the 24 ColorChecker patches (380–780 nm at 5 nm, the
//! truth) sampled as instruments give them, read back through `read_csv` (linear interpolation,
//! nearest-value extension), and compared with the truth: worst ΔE76 over the patches under D65
//! and FL11. For comparison, the 10 nm case through a Catmull-Rom cubic instead of linear.
//!
//! `cargo run -p uplift-formats --example instrument_ranges`

use uplift_formats::{read_csv, Constraint};
use uplift_spectral::colour::{delta_e76, Colorimeter, Illuminant};
use uplift_spectral::spectrum::{wavelengths, Samples};

/// The truth at `l` nm: linear between its 5 nm samples.
fn at(truth: &Samples, l: f64) -> f64 {
    let x = ((l - 380.0) / 5.0).clamp(0.0, 80.0);
    let j = (x.floor() as usize).min(79);
    let t = x - j as f64;
    truth[j] * (1.0 - t) + truth[j + 1] * t
}

/// Catmull-Rom through 10 nm samples `v` starting at 380 nm, at `l`.
fn cubic_10nm(v: &[f64], l: f64) -> f64 {
    let x = (l - 380.0) / 10.0;
    let j = (x.floor() as usize).min(v.len() - 2);
    let t = x - j as f64;
    let p = |k: isize| v[(j as isize + k).clamp(0, v.len() as isize - 1) as usize];
    let (p0, p1, p2, p3) = (p(-1), p(0), p(1), p(2));
    0.5 * (2.0 * p1
        + (p2 - p0) * t
        + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t * t
        + (3.0 * p1 - p0 - 3.0 * p2 + p3) * t * t * t)
}

/// Worst ΔE76 between `got` and `truth` under D65 and FL11, with the patch.
fn worst(got: &[Samples], truth: &[Constraint]) -> [(f64, String); 2] {
    [
        Illuminant::d65(),
        Illuminant::by_name("FL11").expect("FL11"),
    ]
    .map(|i| {
        let c = Colorimeter::new(&i);
        got.iter()
            .zip(truth)
            .map(|(g, t)| (delta_e76(c.lab(g), c.lab(&t.reflectance)), t.name.clone()))
            .fold((0.0, String::new()), |a, b| if b.0 > a.0 { b } else { a })
    })
}

/// The chart sampled at `grid`, read back by `read_csv`.
fn through_reader(truth: &[Constraint], grid: &[f64]) -> Vec<Samples> {
    let mut text = String::from("name");
    for l in grid {
        text.push_str(&format!(",{l}"));
    }
    for t in truth {
        text.push_str(&format!("\n{}", t.name.replace(',', " ")));
        for &l in grid {
            text.push_str(&format!(",{}", at(&t.reflectance, l)));
        }
    }
    let (read, _) = read_csv(&text, "sampled.csv").expect("the sampled chart reads");
    read.into_iter().map(|c| c.reflectance).collect()
}

fn main() {
    let csv = include_str!("../../integrations/mitsuba/data/colorchecker24.csv");
    let (truth, _) = read_csv(csv, "colorchecker24.csv").expect("the chart");
    let grid = |a: f64, b: f64, step: f64| -> Vec<f64> {
        let n = ((b - a) / step).round() as usize + 1;
        (0..n).map(|i| a + step * i as f64).collect()
    };
    let cases: Vec<(&str, Vec<Samples>)> = vec![
        (
            "380-780 nm at 10 nm, linear",
            through_reader(&truth, &grid(380.0, 780.0, 10.0)),
        ),
        ("380-780 nm at 10 nm, Catmull-Rom cubic", {
            truth
                .iter()
                .map(|t| {
                    let v: Vec<f64> = grid(380.0, 780.0, 10.0)
                        .iter()
                        .map(|&l| at(&t.reflectance, l))
                        .collect();
                    let mut s = [0.0; 81];
                    for (o, &l) in s.iter_mut().zip(wavelengths().iter()) {
                        *o = cubic_10nm(&v, l);
                    }
                    s
                })
                .collect()
        }),
        (
            "380-730 nm at 10 nm (i1Pro), extended",
            through_reader(&truth, &grid(380.0, 730.0, 10.0)),
        ),
        (
            "400-700 nm at 10 nm, extended",
            through_reader(&truth, &grid(400.0, 700.0, 10.0)),
        ),
        (
            "380-780 nm at 400/121 = 3.31 nm, linear",
            through_reader(&truth, &grid(380.0, 780.0, 400.0 / 121.0)),
        ),
    ];
    println!("| data | worst ΔE76 under D65 | worst ΔE76 under FL11 |");
    println!("|---|---:|---:|");
    for (name, got) in &cases {
        let [d65, fl11] = worst(got, &truth);
        println!(
            "| {name} | {:.3} ({}) | {:.3} ({}) |",
            d65.0, d65.1, fl11.0, fl11.1
        );
    }
}
