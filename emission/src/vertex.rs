//! A vertex of the model: a spectrum normalised to RGB sum 1, at its own chromaticity.

use crate::space::{chroma_of, Chroma, EmissionSpace};
use uplift_spectral::spectrum::N_SAMPLES;

/// Where a vertex's spectrum comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Kind {
    /// A measured lamp: an exact constraint.
    Lamp,
    /// On the ring around a lamp: the base field there, which bounds the lamp's reach.
    Ring,
    /// A blackbody on the Planckian locus.
    Planck,
    /// CIE daylight on the daylight locus.
    Daylight,
    /// The smoothest non-negative spectrum of a lattice point.
    Smooth,
}

impl Kind {
    /// All kinds, in the order of their file codes.
    pub const ALL: [Kind; 5] = [
        Kind::Lamp,
        Kind::Ring,
        Kind::Planck,
        Kind::Daylight,
        Kind::Smooth,
    ];

    /// Lower-case name, for reports.
    pub fn name(self) -> &'static str {
        match self {
            Kind::Lamp => "lamp",
            Kind::Ring => "ring",
            Kind::Planck => "planck",
            Kind::Daylight => "daylight",
            Kind::Smooth => "smooth",
        }
    }
}

/// A spectrum with `R + G + B = 1` in the model's space, at its chromaticity `at`.
#[derive(Clone, Debug, PartialEq)]
pub struct Vertex {
    /// Its origin.
    pub kind: Kind,
    /// Its name (`F11`, `planck-2856K`, `smooth-3-4`, `ring-F11-5`).
    pub name: String,
    /// Its chromaticity `(r, g)`, computed from the spectrum.
    pub at: Chroma,
    /// The spectrum, scaled to RGB sum 1.
    pub spectrum: [f64; N_SAMPLES],
}

impl Vertex {
    /// `spd` scaled to RGB sum 1, at its chromaticity; `None` when its RGB sum is not positive.
    pub fn of(
        space: &EmissionSpace,
        kind: Kind,
        name: &str,
        spd: &[f64; N_SAMPLES],
    ) -> Option<Vertex> {
        let (at, sum) = chroma_of(space.rgb(spd))?;
        Some(Vertex {
            kind,
            name: name.to_string(),
            at,
            spectrum: spd.map(|v| v / sum),
        })
    }
}
