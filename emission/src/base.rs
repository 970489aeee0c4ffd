//! The base field's vertices, where no lamp is: blackbody spectra along the Planckian locus,
//! CIE daylight along the daylight locus, and the smoothest non-negative spectra on a lattice
//! over the rest of the gamut triangle.

use crate::error::EmissionError;
use crate::space::{chroma_of, Chroma, EmissionSpace};
use crate::vertex::{Kind, Vertex};
use glam::DVec3;
use uplift_appearance::smoothest_nonnegative;
use uplift_spectral::spectrum::N_SAMPLES;

/// Planckian locus: every 10 mired from 1,000 K to 25,000 K.
pub const PLANCK_MIRED: (f64, f64, f64) = (40.0, 1000.0, 10.0);
/// Daylight locus (the CIE D series by CCT, 4,000–25,000 K): every 10 mired.
pub const DAYLIGHT_MIRED: (f64, f64, f64) = (40.0, 250.0, 10.0);
/// Lattice of smooth spectra: steps of 1/10 in r and g over the gamut triangle.
pub const LATTICE: usize = 10;
/// Interior lattice points nearer than this (rg) to a locus vertex are left out, so the loci's
/// spectra, not smooth ones, decide the colours near them.
pub const LOCUS_BAND: f64 = 0.04;
/// The smooth spectra's ceiling, in multiples of the flat spectrum of the same RGB sum.
const CEILING: f64 = 200.0;

/// Blackbody (Planck's law, as the `colorimetry` crate computes it) at `cct` K on the 5 nm grid.
pub fn planck(cct: f64) -> [f64; N_SAMPLES] {
    every_fifth(
        colorimetry::illuminant::Illuminant::planckian(cct)
            .as_ref()
            .as_array(),
    )
}

/// CIE daylight (D series) at `cct` K on the 5 nm grid, or `None` outside 4,000–25,000 K.
pub fn daylight(cct: f64) -> Option<[f64; N_SAMPLES]> {
    let d = colorimetry::illuminant::Illuminant::d_illuminant(cct).ok()?;
    Some(every_fifth(d.as_ref().as_array()))
}

fn every_fifth(one_nm: &[f64]) -> [f64; N_SAMPLES] {
    std::array::from_fn(|i| one_nm.get(5 * i).copied().unwrap_or(0.0))
}

/// Mired values from `lo` to `hi` in steps of `step`, as CCTs.
fn ccts((lo, hi, step): (f64, f64, f64)) -> impl Iterator<Item = f64> {
    let n = ((hi - lo) / step).round() as usize;
    (0..=n).map(move |k| 1e6 / (lo + step * k as f64))
}

/// The loci's vertices: blackbody and daylight spectra, each at its own chromaticity.
pub fn loci(space: &EmissionSpace) -> Vec<Vertex> {
    let mut out = vec![];
    for t in ccts(PLANCK_MIRED) {
        out.extend(Vertex::of(
            space,
            Kind::Planck,
            &format!("planck-{t:.0}K"),
            &planck(t),
        ));
    }
    for t in ccts(DAYLIGHT_MIRED) {
        if let Some(d) = daylight(t) {
            out.extend(Vertex::of(
                space,
                Kind::Daylight,
                &format!("daylight-{t:.0}K"),
                &d,
            ));
        }
    }
    out
}

/// The lattice's smooth vertices: every lattice point on the triangle's edges, and the interior
/// ones farther than [`LOCUS_BAND`] from every locus vertex. A point no non-negative spectrum
/// reaches (a wide gamut's corner beyond the spectral locus) is moved towards the white until
/// one does.
pub fn lattice(space: &EmissionSpace, loci: &[Vertex]) -> Result<Vec<Vertex>, EmissionError> {
    let flat = 1.0 / space.rgb(&[1.0; N_SAMPLES]).element_sum();
    let white = chroma_of(space.rgb(&[1.0; N_SAMPLES])).map_or([1.0 / 3.0; 2], |c| c.0);
    let mut out = vec![];
    for i in 0..=LATTICE {
        for j in 0..=LATTICE - i {
            let p = [i as f64, j as f64].map(|v| v / LATTICE as f64);
            let edge = i == 0 || j == 0 || i + j == LATTICE;
            if !edge && loci.iter().any(|v| distance(v.at, p) < LOCUS_BAND) {
                continue;
            }
            let mut failure = None;
            for t in [0.0, 0.02, 0.05, 0.1, 0.2, 0.35, 0.5] {
                let q = [0, 1].map(|k| p[k] + t * (white[k] - p[k]));
                let rgb = DVec3::new(q[0], q[1], 1.0 - q[0] - q[1]);
                // Next to the spectral locus the program is all but infeasible and the solver
                // may stop without an answer: that too moves the point inwards.
                match smoothest_nonnegative(&space.weights, rgb, CEILING * flat) {
                    Ok(Some(s)) => {
                        out.extend(Vertex::of(
                            space,
                            Kind::Smooth,
                            &format!("smooth-{i}-{j}"),
                            &s,
                        ));
                        failure = None;
                        break;
                    }
                    Ok(None) => {}
                    Err(detail) => failure = Some(EmissionError::Solver { at: q, detail }),
                }
            }
            if let Some(e) = failure {
                return Err(e);
            }
        }
    }
    Ok(out)
}

/// Euclidean distance in the chromaticity plane.
pub fn distance(a: Chroma, b: Chroma) -> f64 {
    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt()
}
