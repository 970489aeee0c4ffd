//! Speed of the mismatch region (200 directions) and of appearance constraints, on one thread:
//! `cargo run --release -p uplift-appearance --example speed [-- ROUNDS]`. Each RGB's region is
//! timed twice, paired: by the simplex (as served) and by Clarabel alone (the reference), in
//! alternating order so that neither always runs first; then by the simplex in the fewest and
//! the most directions allowed (4 and 2,000): the region's fixed cost (its centre, the smoothest
//! metamer) and the cost of one more direction.

use glam::DVec3;
use std::time::Instant;
use uplift_appearance::{
    smoothest, AppearanceConstraint, Fallback, Region, SupportSolver, Target, MAX_DIRECTIONS,
    MIN_DIRECTIONS,
};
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
    let mut simplex = vec![];
    let mut clarabel = vec![];
    let mut simplex_min = vec![];
    let mut simplex_max = vec![];
    let (mut fallbacks, mut worst) = (0, 0.0f64);
    for k in 0..rounds {
        let rgb: DVec3 = space.rgb(&refl(k));
        let time = |solver| -> Result<(Region, f64), Box<dyn std::error::Error>> {
            let t = Instant::now();
            let r = Region::compute_with(&space, rgb, &f11, 200, solver)?;
            Ok((std::hint::black_box(r), t.elapsed().as_secs_f64() * 1e3))
        };
        let ((ours, a), (theirs, b)) = if k % 2 == 0 {
            let first = time(SupportSolver::Simplex)?;
            (first, time(SupportSolver::Clarabel)?)
        } else {
            let first = time(SupportSolver::Clarabel)?;
            (time(SupportSolver::Simplex)?, first)
        };
        simplex.push(a);
        clarabel.push(b);
        for (directions, times) in [
            (MIN_DIRECTIONS, &mut simplex_min),
            (MAX_DIRECTIONS, &mut simplex_max),
        ] {
            let t = Instant::now();
            std::hint::black_box(Region::compute(&space, rgb, &f11, directions)?);
            times.push(t.elapsed().as_secs_f64() * 1e3);
        }
        fallbacks += ours.fallbacks;
        for (p, q) in ours.boundary.iter().zip(&theirs.boundary) {
            let c = DVec3::from_array(p.direction);
            let h = |xyz| c.dot(DVec3::from_array(xyz));
            worst = worst.max((h(p.xyz) - h(q.xyz)).abs());
        }
    }
    for (name, times) in [
        ("200 directions, simplex", &mut simplex),
        ("200 directions, Clarabel", &mut clarabel),
        ("4 directions, simplex", &mut simplex_min),
        ("2000 directions, simplex", &mut simplex_max),
    ] {
        times.sort_by(f64::total_cmp);
        println!(
            "mismatch region, {name}: median {:.2} ms, min {:.2} ms, max {:.2} ms ({rounds} RGB)",
            times[times.len() / 2],
            times[0],
            times[times.len() - 1]
        );
    }
    println!(
        "simplex vs Clarabel: largest support difference {worst:.1e}, {fallbacks} fallbacks in {} directions",
        200 * rounds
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
