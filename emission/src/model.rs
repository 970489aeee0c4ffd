//! The emission model: vertices over the chromaticity plane, their triangulation, and the
//! query (RGB → emission spectrum) and fit (lamps → model).

use crate::base::{distance, lattice, loci};
use crate::error::EmissionError;
use crate::lamp::Lamp;
use crate::mesh::Mesh;
use crate::space::{chroma_of, EmissionSpace};
use crate::vertex::{Kind, Vertex};
use glam::DVec3;
use uplift_spectral::colour::Gamut;
use uplift_spectral::spectrum::N_SAMPLES;

/// Radius (in rg) of the ring around each lamp: the lamp's spectrum blends into the base field
/// within it and has no say beyond it.
pub const RING_RADIUS: f64 = 0.01;
/// Points on each lamp's ring.
pub const RING_POINTS: usize = 8;
/// Lamps nearer than this (rg) to each other conflict: only one spectrum can be exact there.
pub const MIN_SEPARATION: f64 = 1e-4;

/// An emission model: RGB radiance → emission spectrum (see the crate documentation).
#[derive(Clone, Debug)]
pub struct EmissionModel {
    space: EmissionSpace,
    vertices: Vec<Vertex>,
    mesh: Mesh,
}

/// How a query's spectrum is made: up to three vertices, their weights, and the scale.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Blend {
    /// Vertex indices ([`EmissionModel::vertices`]).
    pub vertices: [u32; 3],
    /// Barycentric weights, ≥ 0, summing to 1.
    pub weights: [f64; 3],
    /// The RGB sum `R + G + B` the unit-sum blend is scaled by.
    pub scale: f64,
}

impl EmissionModel {
    /// Fits a model in `gamut` constrained by `lamps` (see the crate documentation for the
    /// construction). Lamps nearer each other than [`MIN_SEPARATION`] are refused.
    pub fn fit(gamut: Gamut, lamps: &[Lamp]) -> Result<EmissionModel, EmissionError> {
        let space = EmissionSpace::new(gamut);
        let mut exact: Vec<Vertex> = vec![];
        for lamp in lamps {
            let lamp = Lamp::new(&lamp.name, &lamp.source, lamp.spd)?;
            let v = Vertex::of(&space, Kind::Lamp, &lamp.name, &lamp.spd).ok_or_else(|| {
                EmissionError::Lamp {
                    name: lamp.name.clone(),
                    why: format!("its RGB in {} sums to 0 or less", gamut.name()),
                }
            })?;
            if let Some(o) = exact.iter().find(|o| distance(o.at, v.at) < MIN_SEPARATION) {
                return Err(EmissionError::Conflict {
                    a: o.name.clone(),
                    b: v.name,
                    distance: distance(o.at, v.at),
                    min: MIN_SEPARATION,
                });
            }
            exact.push(v);
        }
        let locus = loci(&space);
        let mut base = lattice(&space, &locus)?;
        base.extend(locus);
        let base_model = EmissionModel::assemble(space.clone(), base.clone())?;
        let near_lamp = |p: [f64; 2]| exact.iter().any(|l| distance(l.at, p) < RING_RADIUS);
        let mut vertices: Vec<Vertex> = base
            .into_iter()
            .filter(|v| (v.kind == Kind::Smooth && on_edge(v)) || !near_lamp(v.at))
            .collect();
        for lamp in &exact {
            for k in 0..RING_POINTS {
                let a = std::f64::consts::TAU * k as f64 / RING_POINTS as f64;
                let p = [
                    lamp.at[0] + RING_RADIUS * a.cos(),
                    lamp.at[1] + RING_RADIUS * a.sin(),
                ];
                if exact
                    .iter()
                    .any(|l| distance(l.at, p) < RING_RADIUS * (1.0 - 1e-9))
                {
                    continue;
                }
                let Some((tri, w)) = base_model.mesh.locate(p) else {
                    continue;
                };
                vertices.push(Vertex {
                    kind: Kind::Ring,
                    name: format!("ring-{}-{k}", lamp.name),
                    at: p,
                    spectrum: base_model.mix(tri, w, 1.0),
                });
            }
        }
        vertices.extend(exact);
        EmissionModel::assemble(space, vertices)
    }

    /// A model of given vertices (from a fit or a file): checks them and triangulates.
    pub(crate) fn assemble(
        space: EmissionSpace,
        vertices: Vec<Vertex>,
    ) -> Result<EmissionModel, EmissionError> {
        for (i, v) in vertices.iter().enumerate() {
            if !(v.at[0].is_finite() && v.at[1].is_finite()) {
                return Err(EmissionError::Inconsistent(format!(
                    "vertex {i} is not finite"
                )));
            }
            if v.spectrum.iter().any(|s| !(s.is_finite() && *s >= 0.0)) {
                return Err(EmissionError::Inconsistent(format!(
                    "vertex {i} ({}) has a negative or non-finite sample",
                    v.name
                )));
            }
        }
        let mesh = Mesh::new(&vertices.iter().map(|v| v.at).collect::<Vec<_>>());
        if mesh.len() == 0 {
            return Err(EmissionError::Inconsistent(
                "the vertices span no triangle".into(),
            ));
        }
        Ok(EmissionModel {
            space,
            vertices,
            mesh,
        })
    }

    /// The emission spectrum of linear RGB radiance `rgb` in the model's space: its RGB equals
    /// `rgb` (to rounding), it is ≥ 0, and it is the lamp's own spectrum (scaled) at a lamp's
    /// chromaticity.
    pub fn spectrum(&self, rgb: [f64; 3]) -> Result<[f64; N_SAMPLES], EmissionError> {
        Ok(self.spectrum_of(&self.blend(rgb)?))
    }

    /// The spectrum a [`Blend`] of this model stands for.
    pub fn spectrum_of(&self, b: &Blend) -> [f64; N_SAMPLES] {
        self.mix(b.vertices, b.weights, b.scale)
    }

    /// Which vertices make the spectrum of `rgb`, and by how much; refuses what is no radiance.
    pub fn blend(&self, rgb: [f64; 3]) -> Result<Blend, EmissionError> {
        let why = if rgb.iter().any(|v| v.is_nan()) {
            Some("NaN")
        } else if rgb.iter().any(|v| v.is_infinite()) {
            Some("infinite")
        } else if rgb.iter().any(|v| *v < 0.0) {
            Some("negative")
        } else if rgb.iter().all(|v| *v == 0.0) {
            Some("zero (black has no chromaticity)")
        } else {
            None
        };
        if let Some(why) = why {
            return Err(EmissionError::Radiance { rgb, why });
        }
        let (chroma, scale) = chroma_of(DVec3::from_array(rgb)).ok_or(EmissionError::Radiance {
            rgb,
            why: "too large to sum (overflow)",
        })?;
        let (vertices, weights) = self.mesh.locate(chroma).ok_or(EmissionError::Outside {
            rgb,
            chroma,
            gamut: self.space.gamut.name(),
        })?;
        Ok(Blend {
            vertices,
            weights,
            scale,
        })
    }

    /// `scale · Σ wₖ Sₖ` over the triangle's vertices.
    fn mix(&self, tri: [u32; 3], w: [f64; 3], scale: f64) -> [f64; N_SAMPLES] {
        let s = tri.map(|v| &self.vertices[v as usize].spectrum);
        std::array::from_fn(|i| scale * (w[0] * s[0][i] + w[1] * s[1][i] + w[2] * s[2][i]))
    }

    /// The model's space.
    pub fn space(&self) -> &EmissionSpace {
        &self.space
    }

    /// The primaries it is fitted in.
    pub fn gamut(&self) -> Gamut {
        self.space.gamut
    }

    /// Every vertex: lamps, rings, loci and smooth lattice points.
    pub fn vertices(&self) -> &[Vertex] {
        &self.vertices
    }

    /// The lamps it is constrained by.
    pub fn lamps(&self) -> impl Iterator<Item = &Vertex> {
        self.vertices.iter().filter(|v| v.kind == Kind::Lamp)
    }

    /// The triangles over the vertices.
    pub fn triangles(&self) -> &[[u32; 3]] {
        self.mesh.triangles()
    }
}

/// True for a lattice vertex on the gamut triangle's edges (kept whatever lamp is near, so the
/// domain keeps the whole triangle).
fn on_edge(v: &Vertex) -> bool {
    let tol = 1e-6;
    let b = 1.0 - v.at[0] - v.at[1];
    v.at[0] < tol || v.at[1] < tol || b < tol
}
