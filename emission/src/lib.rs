//! Emission models: the spectrum of an RGB light or an HDR radiance, constrained by measured
//! lamp spectra.
//!
//! Emission is unbounded, so the model works on chromaticity and scales by size: an RGB
//! `(R, G, B)` of the model's space is the point `(r, g) = (R, G) / (R + G + B)` of the
//! chromaticity plane and the scale `R + G + B` (at one chromaticity, proportional to
//! luminance). Over the plane lie vertices, each a non-negative spectrum scaled to RGB sum 1 at
//! its own chromaticity:
//!
//! - lamps: the measured spectra ([`Lamp`], [`builtin_lamps`]), exact constraints;
//! - rings: [`RING_POINTS`] points at [`RING_RADIUS`] around each lamp carrying the base field
//!   there, so a lamp decides the colours near it and none farther away;
//! - the base field: blackbodies along the Planckian locus, CIE daylight along the daylight
//!   locus, and the smoothest non-negative spectra on a lattice over the rest of the gamut
//!   triangle (not within [`base::LOCUS_BAND`] of the loci).
//!
//! A query takes the Delaunay triangle holding `(r, g)` and mixes its three spectra with the
//! point's barycentric weights. Because every vertex has RGB sum 1, the mix has RGB sum 1 and
//! chromaticity exactly `Σ wₖ (rₖ, gₖ) = (r, g)`: its RGB is the query's once scaled, with no
//! correction step; it is non-negative (a convex mix of non-negative spectra); at a lamp's
//! chromaticity it is that lamp; and it is continuous over the plane (piecewise linear).
//!
//! - `space`: RGB of an emission; `lamp`: the constraints; `base`: the base field's vertices;
//! - `vertex`: one vertex; `mesh`: triangulation and point location; `model`: fit and query;
//! - `file`: the versioned, checksummed file; `error`: what goes wrong.

pub mod base;
mod error;
pub mod file;
mod lamp;
mod mesh;
mod model;
mod space;
mod vertex;

pub use error::EmissionError;
pub use lamp::{builtin_lamps, lamps_named, Lamp};
pub use model::{Blend, EmissionModel, MIN_SEPARATION, RING_POINTS, RING_RADIUS};
pub use space::{chroma_of, Chroma, EmissionSpace};
pub use vertex::{Kind, Vertex};
