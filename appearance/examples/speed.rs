//! Speed of the mismatch region (200 directions) and of appearance constraints, on one thread:
//! `cargo run --release -p uplift-appearance --example speed [-- ROUNDS]`.

use glam::DVec3;
use std::time::Instant;
use uplift_appearance::{smoothest, AppearanceConstraint, Fallback, Region, Target};
use uplift_spectral::colour::{Colorimeter, Gamut, Illuminant, RgbSpace};
use uplift_spectral::spectrum::N_SAMPLES;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let rounds: usize = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20);
    let space = RgbSpace::new(Gamut::Srgb);
    let f11 = Illuminant::by_name("F11")?;
    let c11 = Colorimeter::new(&f11);
    // Deterministic smooth reflectances: a ramp with a bump whose place and height vary.
    let refl = |k: usize| -> [f64; N_SAMPLES] {
        let centre = (k * 37 % 80) as f64;
        let h = 0.2 + 0.5 * ((k * 13 % 10) as f64 / 10.0);
        std::array::from_fn(|i| 0.1 + h * (-((i as f64 - centre) / 12.0).powi(2)).exp())
    };
    let mut times = vec![];
    for k in 0..rounds {
        let rgb: DVec3 = space.rgb(&refl(k));
        let t = Instant::now();
        let r = Region::compute(&space, rgb, &f11, 200)?;
        times.push(t.elapsed().as_secs_f64() * 1e3);
        std::hint::black_box(r);
    }
    times.sort_by(f64::total_cmp);
    println!(
        "mismatch region, 200 directions: median {:.1} ms, min {:.1} ms, max {:.1} ms ({rounds} RGB)",
        times[times.len() / 2],
        times[0],
        times[times.len() - 1]
    );
    let n = 1000;
    let t = Instant::now();
    for k in 0..n {
        let r = refl(k);
        let c = AppearanceConstraint {
            name: format!("c{k}"),
            rgb: space.rgb(&r),
            targets: vec![Target::new("F11", c11.lab(&r))?],
        };
        std::hint::black_box(smoothest(&space, &c, Fallback::Fail)?);
    }
    println!(
        "appearance constraints (1 target): {:.2} ms each, {n} in {:.2} s",
        t.elapsed().as_secs_f64() * 1e3 / n as f64,
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
