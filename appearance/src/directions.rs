//! Directions spread evenly over the sphere.

use glam::DVec3;

/// `n` unit vectors on the Fibonacci (golden-angle) spiral: point `k` at height
/// `z = 1 − (2k + 1)/n` and longitude `k · π (3 − √5)`, so each covers an equal area.
pub(crate) fn fibonacci_sphere(n: usize) -> impl Iterator<Item = DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    (0..n).map(move |k| {
        let z = 1.0 - (2 * k + 1) as f64 / n as f64;
        let rho = (1.0 - z * z).max(0.0).sqrt();
        let phi = k as f64 * golden;
        DVec3::new(rho * phi.cos(), rho * phi.sin(), z)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_are_unit_and_balanced() {
        let all: Vec<DVec3> = fibonacci_sphere(200).collect();
        assert!(all.iter().all(|d| (d.length() - 1.0).abs() < 1e-12));
        let mean = all.iter().copied().sum::<DVec3>() / 200.0;
        assert!(mean.length() < 0.02, "{mean}");
    }
}
