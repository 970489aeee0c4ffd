//! The figures of docs/emission.md: the model's vertices, how exactly lamps come back, the
//! chromaticity round trip, non-negativity and continuity over the domain.
//!
//! `cargo run --release -p uplift-emission --example emission_figures [gamut]`

use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use std::collections::BTreeMap;
use uplift_emission::base::{daylight, planck};
use uplift_emission::{builtin_lamps, EmissionModel};
use uplift_spectral::colour::Gamut;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let gamut = match std::env::args().nth(1) {
        Some(g) => Gamut::parse(&g).ok_or("unknown gamut")?,
        None => Gamut::Srgb,
    };
    let model = EmissionModel::fit(gamut, &builtin_lamps())?;
    let space = model.space();
    let mut kinds = BTreeMap::new();
    for v in model.vertices() {
        *kinds.entry(v.kind.name()).or_insert(0) += 1;
    }
    println!(
        "gamut {}: {} vertices {kinds:?}, {} triangles, file {} bytes",
        gamut.name(),
        model.vertices().len(),
        model.triangles().len(),
        model.to_bytes().len()
    );
    // Lamps: the answer at the lamp's own RGB against the measurement, relative to its peak.
    let (mut worst, mut out_of_gamut) = (0.0f64, vec![]);
    for lamp in builtin_lamps() {
        let rgb = space.rgb(&lamp.spd).to_array();
        match model.spectrum(rgb) {
            Ok(s) => {
                let peak = lamp.spd.iter().cloned().fold(0.0, f64::max);
                let d = s
                    .iter()
                    .zip(&lamp.spd)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                worst = worst.max(d / peak);
            }
            Err(_) => out_of_gamut.push(lamp.name),
        }
    }
    println!("lamps: worst max|answer − measurement| / peak = {worst:.2e}; not in the gamut: {out_of_gamut:?}");
    // The loci: blackbody and daylight spectra between the locus vertices, against the model.
    let mut loci = vec![];
    for t in [1500.0, 2200.0, 3300.0, 4400.0, 7777.0, 9500.0, 15000.0] {
        for (name, spd) in [("planck", Some(planck(t))), ("daylight", daylight(t))] {
            let Some(spd) = spd else { continue };
            if let Ok(s) = model.spectrum(space.rgb(&spd).to_array()) {
                let peak = spd.iter().cloned().fold(0.0, f64::max);
                let d = s
                    .iter()
                    .zip(&spd)
                    .map(|(a, b)| (a - b).abs())
                    .fold(0.0, f64::max);
                loci.push(format!("{name} {t} K {:.1e}", d / peak));
            }
        }
    }
    println!("loci, max|answer − spectrum| / peak: {}", loci.join(", "));
    // Round trip and non-negativity over 100,000 random RGB, sizes up to 1e6.
    let mut rng = Pcg64::seed_from_u64(33);
    let (mut xy_err, mut rgb_err, mut min, mut outside) = (0.0f64, 0.0f64, f64::MAX, 0);
    for _ in 0..100_000 {
        let size = 10f64.powf(rng.random_range(-6.0..6.0));
        let rgb: [f64; 3] = std::array::from_fn(|_| rng.random::<f64>() * size);
        let Ok(s) = model.spectrum(rgb) else {
            outside += 1;
            continue;
        };
        let back = space.rgb(&s);
        let (a, b) = (
            space.xy(back).ok_or("black")?,
            space.xy(rgb.into()).ok_or("black")?,
        );
        xy_err = xy_err.max((a[0] - b[0]).abs()).max((a[1] - b[1]).abs());
        let m = rgb.iter().cloned().fold(0.0, f64::max);
        rgb_err = rgb_err.max(
            (0..3)
                .map(|c| (back[c] - rgb[c]).abs() / m)
                .fold(0.0, f64::max),
        );
        min = min.min(s.iter().cloned().fold(f64::MAX, f64::min) / size);
    }
    println!("100,000 random RGB: max xy error {xy_err:.2e}, max RGB error / max channel {rgb_err:.2e}, least sample / size {min:.2e}, outside the domain {outside}");
    // Continuity: spectra of unit RGB sum at points h apart, relative to their peak, over h.
    for h in [1e-3, 1e-5, 1e-7] {
        let mut worst = 0.0f64;
        for _ in 0..100_000 {
            let (r, g) = (rng.random::<f64>(), rng.random::<f64>());
            let (r, g) = if r + g > 1.0 {
                (1.0 - r, 1.0 - g)
            } else {
                (r, g)
            };
            let a = [r, g, 1.0 - r - g];
            let t = rng.random_range(0.0..std::f64::consts::TAU);
            let q = [r + h * t.cos(), g + h * t.sin()];
            let b = [q[0], q[1], 1.0 - q[0] - q[1]];
            let (Ok(sa), Ok(sb)) = (model.spectrum(a), model.spectrum(b)) else {
                continue;
            };
            let peak = sa.iter().cloned().fold(0.0, f64::max);
            let d = sa
                .iter()
                .zip(&sb)
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            worst = worst.max(d / peak);
        }
        println!(
            "continuity: h = {h:.0e}: max |S(p) − S(q)| / peak = {worst:.2e} (ratio to h {:.1})",
            worst / h
        );
    }
    Ok(())
}
