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

/// An order of `points` in which each follows a near neighbour: the greedy chain from the first
/// point, always on to the nearest one not yet visited (`O(n²)` dot products).
pub(crate) fn neighbour_chain(points: &[DVec3]) -> Vec<usize> {
    let mut left: Vec<usize> = (0..points.len()).collect();
    let mut chain = Vec::with_capacity(points.len());
    let mut at = 0;
    while !left.is_empty() {
        let here = points[left[at]];
        chain.push(left.swap_remove(at));
        let mut nearest = f64::INFINITY;
        for (i, &p) in left.iter().enumerate() {
            let d = here.distance_squared(points[p]);
            if d < nearest {
                (at, nearest) = (i, d);
            }
        }
    }
    chain
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chain_visits_every_point_once_in_short_steps() {
        let all: Vec<DVec3> = fibonacci_sphere(200).collect();
        let chain = neighbour_chain(&all);
        let mut seen = chain.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..200).collect::<Vec<_>>());
        let length = |order: &[usize]| -> f64 {
            order
                .windows(2)
                .map(|w| all[w[0]].distance(all[w[1]]))
                .sum()
        };
        // The spiral's own order jumps by the golden angle; the chain walks.
        let spiral: Vec<usize> = (0..200).collect();
        assert!(
            length(&chain) < 0.25 * length(&spiral),
            "{}",
            length(&chain)
        );
    }

    #[test]
    fn directions_are_unit_and_balanced() {
        let all: Vec<DVec3> = fibonacci_sphere(200).collect();
        assert!(all.iter().all(|d| (d.length() - 1.0).abs() < 1e-12));
        let mean = all.iter().copied().sum::<DVec3>() / 200.0;
        assert!(mean.length() < 0.02, "{mean}");
    }
}
