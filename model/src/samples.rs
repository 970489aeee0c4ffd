//! Fixed-seed sample sets for tests, examples and benchmarks: random colours of the cube, a
//! renderer's hero wavelengths, and a synthetic studio-sized swatch library.

use crate::constraints::Constraint;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use uplift_spectral::spectrum::wavelength;

/// Random points of the unit cube from a fixed seed.
pub fn random_rgb(count: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut rng = Pcg64::seed_from_u64(seed);
    (0..count)
        .map(|_| [rng.random(), rng.random(), rng.random()])
        .collect()
}

/// Hero wavelengths as a spectral renderer samples them, from a fixed seed: for each of `count`
/// path samples a random first wavelength in 380–780 nm and three more a quarter of the range
/// (100 nm) apart, wrapping (the queries of the `fetch+eval` benchmark).
pub fn hero_wavelengths(count: usize, seed: u64) -> Vec<[f32; 4]> {
    random_rgb(count, seed)
        .into_iter()
        .map(|r| {
            let l0 = 380.0 + 400.0 * r[0] as f32;
            std::array::from_fn(|k| 380.0 + (l0 - 380.0 + 100.0 * k as f32) % 400.0)
        })
        .collect()
}

/// A studio-sized swatch library for tests and benchmarks: `count` smooth reflectances, each a
/// constant in `[0.03, 0.3]` plus 1 to 3 Gaussians (centre 380–780 nm, σ 20–120 nm, amplitude
/// −0.2 to 0.7), clipped to `[0.01, 0.97]`; named `synthetic-<i>`, the same for the same seed.
pub fn synthetic_library(count: usize, seed: u64) -> Vec<Constraint> {
    let mut rng = Pcg64::seed_from_u64(seed);
    (0..count)
        .map(|i| {
            let floor = rng.random_range(0.03..=0.3);
            let bumps: Vec<(f64, f64, f64)> = (0..rng.random_range(1..=3))
                .map(|_| {
                    (
                        rng.random_range(380.0..=780.0),
                        rng.random_range(20.0..=120.0),
                        rng.random_range(-0.2..=0.7),
                    )
                })
                .collect();
            let reflectance = std::array::from_fn(|k| {
                let l = wavelength(k);
                let v: f64 = floor
                    + bumps
                        .iter()
                        .map(|&(c, w, a)| a * (-0.5 * ((l - c) / w).powi(2)).exp())
                        .sum::<f64>();
                v.clamp(0.01, 0.97)
            });
            Constraint {
                name: format!("synthetic-{i}"),
                source: format!("synthetic library (seed {seed})"),
                reflectance,
            }
        })
        .collect()
}
