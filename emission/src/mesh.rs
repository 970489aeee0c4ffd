//! The Delaunay triangulation of the model's vertices in the chromaticity plane, with a bucket
//! grid for point location and barycentric weights in `f64`.

use crate::space::Chroma;
use spade::{DelaunayTriangulation, HasPosition, Point2, Triangulation};

/// Cells per side of the point-location grid.
const CELLS: usize = 48;
/// How far outside the hull (in barycentric weight) a point is still taken, clamped onto it:
/// rounding in the vertices' own chromaticities, not a real miss.
const SNAP: f64 = 1e-7;

/// A vertex as spade sees it: its position and its index in the model.
struct Site {
    at: Point2<f64>,
    id: u32,
}

impl HasPosition for Site {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.at
    }
}

/// Triangles over the vertices and a grid of the triangles overlapping each cell.
#[derive(Clone, Debug)]
pub(crate) struct Mesh {
    points: Vec<Chroma>,
    triangles: Vec<[u32; 3]>,
    lo: Chroma,
    cell: Chroma,
    buckets: Vec<Vec<u32>>,
}

impl Mesh {
    /// Triangulates `points` (distinct, finite). Fewer than three points, or all on one line,
    /// give a mesh without triangles, which locates nothing.
    pub(crate) fn new(points: &[Chroma]) -> Mesh {
        let mut dt: DelaunayTriangulation<Site> = DelaunayTriangulation::new();
        for (id, p) in points.iter().enumerate() {
            // Points are checked finite and distinct by the caller; a refusal leaves it out.
            let _ = dt.insert(Site {
                at: Point2::new(p[0], p[1]),
                id: id as u32,
            });
        }
        let triangles: Vec<[u32; 3]> = dt
            .inner_faces()
            .map(|f| f.vertices().map(|v| v.data().id))
            .filter(|t| area2(points, t).abs() > 1e-18)
            .collect();
        let (mut lo, mut hi) = ([f64::MAX; 2], [f64::MIN; 2]);
        for p in points {
            for k in 0..2 {
                lo[k] = lo[k].min(p[k]);
                hi[k] = hi[k].max(p[k]);
            }
        }
        let cell = [0, 1].map(|k| ((hi[k] - lo[k]) / CELLS as f64).max(1e-12));
        let mut buckets = vec![vec![]; CELLS * CELLS];
        for (t, tri) in triangles.iter().enumerate() {
            let ps = tri.map(|v| points[v as usize]);
            let range = |k: usize| {
                let min = ps.iter().map(|p| p[k]).fold(f64::MAX, f64::min);
                let max = ps.iter().map(|p| p[k]).fold(f64::MIN, f64::max);
                let a = ((min - lo[k]) / cell[k]).floor().max(0.0) as usize;
                let b = (((max - lo[k]) / cell[k]).floor() as usize).min(CELLS - 1);
                a..=b
            };
            for i in range(0) {
                for j in range(1) {
                    buckets[i * CELLS + j].push(t as u32);
                }
            }
        }
        Mesh {
            points: points.to_vec(),
            triangles,
            lo,
            cell,
            buckets,
        }
    }

    /// The triangle holding `p` and its barycentric weights (≥ 0, summing to 1), or `None`
    /// outside the hull.
    pub(crate) fn locate(&self, p: Chroma) -> Option<([u32; 3], [f64; 3])> {
        if !(p[0].is_finite() && p[1].is_finite()) {
            return None;
        }
        let bucket = |k: usize| {
            let x = ((p[k] - self.lo[k]) / self.cell[k]).floor();
            (0.0..CELLS as f64).contains(&x).then_some(x as usize)
        };
        let mut best: Option<(usize, [f64; 3], f64)> = None;
        let consider = |best: &mut Option<(usize, [f64; 3], f64)>, t: usize| {
            let w = self.weights(t, p);
            let worst = w[0].min(w[1]).min(w[2]);
            if best.as_ref().is_none_or(|b| worst > b.2) {
                *best = Some((t, w, worst));
            }
        };
        if let (Some(i), Some(j)) = (bucket(0), bucket(1)) {
            for &t in &self.buckets[i * CELLS + j] {
                consider(&mut best, t as usize);
            }
        }
        if best.as_ref().is_none_or(|b| b.2 < 0.0) {
            // Near or beyond the hull: the nearest triangle by its worst weight.
            for t in 0..self.triangles.len() {
                consider(&mut best, t);
            }
        }
        let (t, w, worst) = best?;
        if worst < -SNAP {
            return None;
        }
        if worst >= 0.0 {
            return Some((self.triangles[t], w));
        }
        let w = w.map(|v| v.max(0.0));
        let sum = w[0] + w[1] + w[2];
        Some((self.triangles[t], w.map(|v| v / sum)))
    }

    /// Barycentric weights of `p` in triangle `t`.
    fn weights(&self, t: usize, p: Chroma) -> [f64; 3] {
        let [a, b, c] = self.triangles[t].map(|v| self.points[v as usize]);
        let d = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
        let wb = ((p[0] - a[0]) * (c[1] - a[1]) - (p[1] - a[1]) * (c[0] - a[0])) / d;
        let wc = ((b[0] - a[0]) * (p[1] - a[1]) - (b[1] - a[1]) * (p[0] - a[0])) / d;
        [1.0 - wb - wc, wb, wc]
    }

    /// Number of triangles.
    pub(crate) fn len(&self) -> usize {
        self.triangles.len()
    }

    /// The triangles, as vertex indices.
    pub(crate) fn triangles(&self) -> &[[u32; 3]] {
        &self.triangles
    }
}

/// Twice the signed area of triangle `t`.
fn area2(points: &[Chroma], t: &[u32; 3]) -> f64 {
    let [a, b, c] = t.map(|v| points[v as usize]);
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locates_inside_and_refuses_outside() {
        let m = Mesh::new(&[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.3, 0.3]]);
        assert_eq!(m.len(), 3);
        let (t, w) = m.locate([0.2, 0.1]).unwrap();
        let at = [0, 1].map(|k| {
            (0..3)
                .map(|i| w[i] * [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.3, 0.3]][t[i] as usize][k])
                .sum::<f64>()
        });
        assert!(
            (at[0] - 0.2).abs() < 1e-15 && (at[1] - 0.1).abs() < 1e-15,
            "{at:?}"
        );
        assert!(w.iter().all(|v| *v >= 0.0));
        assert!(m.locate([0.6, 0.6]).is_none());
        assert!(m.locate([-1e-9, 0.5]).is_some(), "snapped onto the hull");
        assert!(m.locate([f64::NAN, 0.5]).is_none());
    }
}
