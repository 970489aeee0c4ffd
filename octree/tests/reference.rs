//! Colorimetry checked against independent reference vectors (colour-science 0.4.7) in
//! `shared/data/reference/` (see its README.md): ΔE76 / CIEDE2000 pairs, and XYZ, CIELAB and
//! linear sRGB of every 10th Munsell matt chip under D65, A, FL2 and FL11.
//!
//! Both implementations sum on the 5 nm grid with the CIE 1931 2° observer, so they should agree
//! to the rounding of the reference files; the tolerances below are set from measured deviations
//! (run with `--nocapture` to see them) with a margin, and say which grid the sums use.

use octree::colour::{delta_e2000, delta_e76, Colorimeter, Gamut, Illuminant, Lab, RgbSpace};
use octree::constraints::builtin;
use std::collections::HashMap;
use std::path::PathBuf;

/// `shared/data/reference/`, beside the repository.
fn reference_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../shared/data/reference");
    assert!(
        dir.is_dir(),
        "reference vectors not found: expected the directory {} (shared/data/reference beside the \
         repository checkout); these tests need it",
        dir.display()
    );
    dir
}

/// A CSV table: header names and rows of cells, with the 1-based line of each row.
struct Table {
    header: Vec<String>,
    rows: Vec<(usize, Vec<String>)>,
}

impl Table {
    fn read(name: &str) -> Table {
        let path = reference_dir().join(name);
        let text = std::fs::read_to_string(&path)
            .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
        let mut lines = text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty());
        let (_, header) = lines.next().unwrap_or_else(|| panic!("{name} is empty"));
        let header: Vec<String> = header.split(',').map(|s| s.trim().to_string()).collect();
        let rows: Vec<(usize, Vec<String>)> = lines
            .map(|(i, l)| (i + 1, l.split(',').map(|s| s.trim().to_string()).collect()))
            .collect();
        for (line, row) in &rows {
            assert_eq!(
                row.len(),
                header.len(),
                "{name} line {line}: wrong column count"
            );
        }
        assert!(!rows.is_empty(), "{name} has no rows");
        Table { header, rows }
    }

    fn column(&self, name: &str) -> usize {
        self.header
            .iter()
            .position(|h| h == name)
            .unwrap_or_else(|| panic!("column {name} missing; header {:?}", self.header))
    }
}

fn num(cell: &str, what: &str, line: usize) -> f64 {
    cell.parse()
        .unwrap_or_else(|_| panic!("line {line}: {what} is {cell:?}, not a number"))
}

/// ΔE76 and CIEDE2000 of every pair in `delta_e.csv`.
///
/// Tolerance 1e-6 for both (the file prints differences to 8 decimals, i.e. ±5e-9, and the Lab
/// inputs to 6; ΔE76 is then exact arithmetic, and CIEDE2000 is Sharma et al.'s formula in both
/// implementations, including the hue-wrap cases either side of the a*/b* axes).
#[test]
fn delta_e_matches_reference() {
    const TOL: f64 = 1e-6;
    let t = Table::read("delta_e.csv");
    let cols: Vec<usize> = ["L1", "a1", "b1", "L2", "a2", "b2", "dE76", "dE2000"]
        .iter()
        .map(|c| t.column(c))
        .collect();
    let (mut max76, mut max00) = (0.0f64, 0.0f64);
    for (line, row) in &t.rows {
        let v: Vec<f64> = cols
            .iter()
            .map(|&c| num(&row[c], &t.header[c], *line))
            .collect();
        let p = Lab {
            l: v[0],
            a: v[1],
            b: v[2],
        };
        let q = Lab {
            l: v[3],
            a: v[4],
            b: v[5],
        };
        let d76 = (delta_e76(p, q) - v[6]).abs();
        let d00 = (delta_e2000(p, q) - v[7]).abs();
        // CIEDE2000 is symmetric; check the swapped pair too.
        let d00_swapped = (delta_e2000(q, p) - v[7]).abs();
        assert!(
            d76 <= TOL,
            "line {line}: ΔE76 {} vs reference {} ({p:?}, {q:?})",
            delta_e76(p, q),
            v[6]
        );
        assert!(
            d00 <= TOL,
            "line {line}: ΔE2000 {} vs reference {} ({p:?}, {q:?})",
            delta_e2000(p, q),
            v[7]
        );
        assert!(
            d00_swapped <= TOL,
            "line {line}: ΔE2000 of the swapped pair is off by {d00_swapped}"
        );
        max76 = max76.max(d76);
        max00 = max00.max(d00.max(d00_swapped));
    }
    println!(
        "delta_e.csv: {} pairs; max |ΔE76 - ref| = {max76:.3e}, max |ΔE2000 - ref| = {max00:.3e}",
        t.rows.len()
    );
}

/// Largest deviations seen for one quantity.
#[derive(Default)]
struct Worst {
    abs: f64,
    rel: f64,
    at: String,
}

impl Worst {
    fn see(&mut self, ours: f64, reference: f64, at: &str) {
        let abs = (ours - reference).abs();
        let rel = abs / reference.abs().max(1e-12);
        if abs > self.abs {
            self.abs = abs;
            self.at = at.to_string();
        }
        self.rel = self.rel.max(rel);
    }
}

/// XYZ (×100), CIELAB and linear sRGB of the Munsell chips in `munsell_colorimetry.csv`, with
/// the chips from `builtin("munsell")` and sums on the 5 nm grid (both sides).
///
/// Tolerances, from the deviations measured when this test was written (printed with
/// `--nocapture`):
/// - XYZ: 2e-5 absolute on the 0–100 scale (the file prints 6 decimals, ±5e-7; the measured
///   deviation is a few 1e-6, from the float32 storage of the Munsell data and of the crate's CMFs);
/// - CIELAB: 5e-5 in L*, a*, b* (same origin, amplified by the cube root near black);
/// - linear sRGB: 1e-3 absolute, because the reference uses the IEC 61966-2-1 matrix and we use
///   one built on the spectral D65 white (white moves by 0.99989, 1.00011, 0.99980).
#[test]
fn munsell_colorimetry_matches_reference() {
    const TOL_XYZ: f64 = 2e-5;
    const TOL_LAB: f64 = 5e-5;
    const TOL_RGB: f64 = 1e-3;
    let t = Table::read("munsell_colorimetry.csv");
    let (chips, _) = builtin("munsell").expect("built-in Munsell set");
    let by_name: HashMap<&str, &[f64]> = chips
        .iter()
        .map(|c| (c.name.as_str(), &c.reflectance[..]))
        .collect();
    let name_col = t.column("name");
    let illuminants = ["D65", "A", "FL2", "FL11"];
    let meters: Vec<Colorimeter> = illuminants
        .iter()
        .map(|n| Colorimeter::new(&Illuminant::by_name(n).expect("illuminant")))
        .collect();
    let srgb = RgbSpace::new(Gamut::Srgb);
    let quantities = ["X", "Y", "Z", "L", "a", "b"];
    let mut worst: HashMap<String, Worst> = HashMap::new();
    for (line, row) in &t.rows {
        let name = row[name_col].as_str();
        let rho = by_name
            .get(name)
            .unwrap_or_else(|| panic!("line {line}: chip {name:?} not in builtin(\"munsell\")"));
        for (ill, meter) in illuminants.iter().zip(&meters) {
            let xyz = meter.xyz(rho) * 100.0;
            let lab = meter.lab(rho);
            let ours = [xyz.x, xyz.y, xyz.z, lab.l, lab.a, lab.b];
            for (q, v) in quantities.iter().zip(ours) {
                let col = format!("{ill}_{q}");
                let reference = num(&row[t.column(&col)], &col, *line);
                let tol = if ["X", "Y", "Z"].contains(q) {
                    TOL_XYZ
                } else {
                    TOL_LAB
                };
                assert!(
                    std::env::var("MEASURE").is_ok() || (v - reference).abs() <= tol,
                    "line {line} ({name}): {col} = {v} vs reference {reference} (tolerance {tol})"
                );
                let kind = if ["X", "Y", "Z"].contains(q) {
                    "XYZ"
                } else {
                    "Lab"
                };
                worst
                    .entry(format!("{ill} {kind}"))
                    .or_default()
                    .see(v, reference, name);
                worst
                    .entry(format!("{ill}_{q}"))
                    .or_default()
                    .see(v, reference, name);
            }
        }
        let rgb = srgb.rgb(rho);
        for (c, v) in ["R", "G", "B"].iter().zip(rgb.to_array()) {
            let col = format!("D65_linear_sRGB_{c}");
            let reference = num(&row[t.column(&col)], &col, *line);
            assert!(
                std::env::var("MEASURE").is_ok() || (v - reference).abs() <= TOL_RGB,
                "line {line} ({name}): {col} = {v} vs reference {reference} (tolerance {TOL_RGB})"
            );
            worst
                .entry("linear sRGB".to_string())
                .or_default()
                .see(v, reference, name);
            worst
                .entry(format!("sRGB_{c}"))
                .or_default()
                .see(v, reference, name);
        }
    }
    let mut keys: Vec<&String> = worst.keys().collect();
    keys.sort();
    println!(
        "munsell_colorimetry.csv: {} chips; max deviations (5 nm sums on both sides):",
        t.rows.len()
    );
    for k in keys {
        let w = &worst[k];
        println!(
            "  {k:<14} abs {:.3e}  rel {:.3e}  (at {})",
            w.abs, w.rel, w.at
        );
    }
}

#[test]
fn tmp_print_spd() {
    use colorimetry::illuminant::CieIlluminant;
    let t = Table::read("munsell_colorimetry.csv");
    let (chips, _) = builtin("munsell").unwrap();
    let by_name: HashMap<&str, &[f64]> = chips.iter().map(|c| (c.name.as_str(), &c.reflectance[..])).collect();
    for (n, cie) in [("FL2", CieIlluminant::F2), ("FL11", CieIlluminant::F11), ("D65", CieIlluminant::D65)] {
        let one: &colorimetry::spectrum::Spectrum = cie.illuminant().as_ref();
        let a = one.as_array();
        let get = |k: i64| -> f64 { if k < 0 || k > 400 { 0.0 } else { a[k as usize] } };
        let cands: Vec<(&str, Box<dyn Fn(i64) -> f64>)> = vec![
            ("point", Box::new(|c| get(c))),
            ("box5", Box::new(|c| (-2..=2).map(|k| get(c + k)).sum::<f64>() / 5.0)),
            ("tri5", Box::new(|c| (-4..=4).map(|k| (1.0 - (k as f64).abs() / 5.0) * get(c + k)).sum::<f64>() / 5.0)),
            ("trap", Box::new(|c| (get(c-3)*0.125 + get(c-2)*0.875 + get(c-1)+get(c)+get(c+1) + get(c+2)*0.875+get(c+3)*0.125)/5.0)),
        ];
        for (cn, f) in cands {
            let spd: [f64; 81] = std::array::from_fn(|i| f(5 * i as i64));
            let ill = Illuminant { name: "x", spd };
            let m = Colorimeter::new(&ill);
            let mut worst = 0.0f64;
            for (_, row) in &t.rows {
                let rho = by_name[row[0].as_str()];
                let xyz = m.xyz(rho) * 100.0;
                for (k, v) in xyz.to_array().iter().enumerate() {
                    let r: f64 = row[t.column(&format!("{n}_{}", ["X","Y","Z"][k]))].parse().unwrap();
                    worst = worst.max((v - r).abs());
                }
            }
            println!("{n} {cn}: max |dXYZ| {worst:.4e}  spd[4..6]={:?} spd[11]={} spd[33]={}", &spd[4..7], spd[11], spd[33]);
        }
    }
}
