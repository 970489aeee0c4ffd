//! Colorimetry checked against independent reference vectors (colour-science 0.4.7) in
//! `tests/data/` (see its README.md for provenance): ΔE76 / CIEDE2000 pairs, and XYZ, CIELAB and
//! linear sRGB of every 10th Munsell matt chip under D65, A, FL2 and FL11.
//!
//! Both implementations sum on the 5 nm grid with the CIE 1931 2° observer, so they should agree
//! to the rounding of the reference files; the tolerances below are set from measured deviations
//! (run with `--nocapture` to see them) with a margin, and say which grid the sums use.

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use uplift_formats::builtin;
use uplift_spectral::colour::{
    delta_e2000, delta_e76, Colorimeter, Gamut, Illuminant, Lab, RgbSpace,
};

/// `octree/tests/data/`, in the repository.
fn reference_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data")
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
/// The file prints the Lab inputs to 6 decimals (±5e-7) but computed the differences from the
/// unrounded values, so agreement to 1e-6 is not guaranteed by arithmetic alone: with each
/// component of `p - q` off by up to 1e-6, ΔE76 (1-Lipschitz in `p - q`) can move by
/// √3·1e-6 ≈ 1.73e-6, plus 5e-9 for the 8 printed decimals. That bound is the ΔE76 tolerance.
/// CIEDE2000 has gradients of order 1 too (its weights S_L, S_C, S_H are ≥ 1) but the hue terms
/// can amplify near neutral; its tolerance, 3e-6, is set from the measured maximum with margin.
#[test]
fn delta_e_matches_reference() {
    const TOL_76: f64 = 1.7321e-6 + 5e-9;
    const TOL_2000: f64 = 3e-6;
    let t = Table::read("delta_e.csv");
    let cols: Vec<usize> = ["L1", "a1", "b1", "L2", "a2", "b2", "dE76", "dE2000"]
        .iter()
        .map(|c| t.column(c))
        .collect();
    let (mut max76, mut max00, mut over_1e6) = (0.0f64, 0.0f64, 0usize);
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
        let (e76, e00, e00_swapped) = (delta_e76(p, q), delta_e2000(p, q), delta_e2000(q, p));
        let d76 = (e76 - v[6]).abs();
        let d00 = (e00 - v[7]).abs().max((e00_swapped - v[7]).abs());
        assert!(
            d76 <= TOL_76,
            "line {line}: ΔE76 {e76} vs reference {} ({p:?}, {q:?})",
            v[6]
        );
        assert!(
            d00 <= TOL_2000,
            "line {line}: ΔE2000 {e00} (swapped {e00_swapped}) vs reference {} ({p:?}, {q:?})",
            v[7]
        );
        over_1e6 += usize::from(d76 > 1e-6 || d00 > 1e-6);
        max76 = max76.max(d76);
        max00 = max00.max(d00);
    }
    println!(
        "delta_e.csv: {} pairs; max |ΔE76 - ref| = {max76:.3e}, max |ΔE2000 - ref| = {max00:.3e}; \
         {over_1e6} pair(s) beyond 1e-6",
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

/// XYZ on the 0–100 scale: the file prints 6 decimals (±5e-7); measured max deviation 1.06e-6
/// (D65, A), from that rounding plus the float32 storage of the crate's Munsell data.
const TOL_XYZ: f64 = 5e-6;
/// CIELAB L*, a*, b*: measured max deviation 1.37e-6 (D65, A); same origin as for XYZ.
const TOL_LAB: f64 = 5e-6;
/// Linear sRGB under D65: the reference uses the IEC 61966-2-1 matrix, we build ours on the
/// spectral D65 white (the README's white under the IEC matrix is 0.99989, 1.00011, 0.99980, so
/// values move by up to ~2e-4); measured max deviation 1.55e-4.
const TOL_RGB: f64 = 5e-4;

/// Compares the chips of `munsell_colorimetry.csv` (found by name in `builtin("munsell")`)
/// under `illuminants`, and linear sRGB when asked; prints the largest deviations. Sums are on
/// the 5 nm grid on both sides.
fn check_munsell(illuminants: &[&str], with_rgb: bool, tol_xyz: f64, tol_lab: f64) {
    let t = Table::read("munsell_colorimetry.csv");
    let (chips, _) = builtin("munsell").expect("built-in Munsell set");
    let by_name: HashMap<&str, &[f64]> = chips
        .iter()
        .map(|c| (c.name.as_str(), &c.reflectance[..]))
        .collect();
    let name_col = t.column("name");
    let meters: Vec<Colorimeter> = illuminants
        .iter()
        .map(|n| Colorimeter::new(&Illuminant::by_name(n).expect("illuminant")))
        .collect();
    let srgb = RgbSpace::new(Gamut::Srgb);
    let mut worst: BTreeMap<String, Worst> = BTreeMap::new();
    let mut failures = Vec::new();
    let mut check = |line: usize, name: &str, col: &str, ours: f64, row: &[String], tol: f64| {
        let reference = num(&row[t.column(col)], col, line);
        if (ours - reference).abs() > tol {
            failures.push(format!(
                "line {line} ({name}): {col} = {ours} vs reference {reference} (tolerance {tol})"
            ));
        }
        worst
            .entry(col.to_string())
            .or_default()
            .see(ours, reference, name);
    };
    for (line, row) in &t.rows {
        let name = row[name_col].as_str();
        let rho = by_name
            .get(name)
            .unwrap_or_else(|| panic!("line {line}: chip {name:?} not in builtin(\"munsell\")"));
        for (ill, meter) in illuminants.iter().zip(&meters) {
            let xyz = meter.xyz(rho) * 100.0;
            let lab = meter.lab(rho);
            for (q, v) in ["X", "Y", "Z"].iter().zip(xyz.to_array()) {
                check(*line, name, &format!("{ill}_{q}"), v, row, tol_xyz);
            }
            for (q, v) in ["L", "a", "b"].iter().zip([lab.l, lab.a, lab.b]) {
                check(*line, name, &format!("{ill}_{q}"), v, row, tol_lab);
            }
        }
        if with_rgb {
            for (c, v) in ["R", "G", "B"].iter().zip(srgb.rgb(rho).to_array()) {
                check(
                    *line,
                    name,
                    &format!("D65_linear_sRGB_{c}"),
                    v,
                    row,
                    TOL_RGB,
                );
            }
        }
    }
    println!(
        "munsell_colorimetry.csv: {} chips, {illuminants:?}; max deviations (5 nm sums on both sides):",
        t.rows.len()
    );
    for (k, w) in &worst {
        println!(
            "  {k:<20} abs {:.3e}  rel {:.3e}  (at {})",
            w.abs, w.rel, w.at
        );
    }
    assert!(
        failures.is_empty(),
        "{} value(s) out of tolerance; first ones:\n{}",
        failures.len(),
        failures
            .iter()
            .take(10)
            .cloned()
            .collect::<Vec<_>>()
            .join("\n")
    );
}

/// XYZ, CIELAB under D65 and A, and linear sRGB, of every Munsell chip in the reference file.
#[test]
fn munsell_colorimetry_d65_a_and_srgb_match_reference() {
    check_munsell(&["D65", "A"], true, TOL_XYZ, TOL_LAB);
}

/// The same under the fluorescent illuminants FL2 (CIE F2) and FL11 (CIE F11).
///
/// The `colorimetry` crate ships the F lamps at 1 nm with each mercury line as a 1 nm spike;
/// `colour::Illuminant` brings them to 5 nm with a triangular 5 nm bandpass, which reproduces
/// CIE's 5 nm tables at the lines but not to the last digit elsewhere. Measured against the
/// reference (5 nm CIE tables): XYZ within 0.06 and Lab within 0.053 on the 0–100 scale, so the
/// tolerances are 0.08 and 0.07 — well below the 0.5 ΔE figures we report under FL11.
#[test]
fn munsell_colorimetry_fl2_fl11_match_reference() {
    check_munsell(&["FL2", "FL11"], false, 0.08, 0.07);
}
