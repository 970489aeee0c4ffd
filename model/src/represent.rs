//! Storing a measured spectrum: the fewest moment coefficients that reproduce it under every
//! shipped illuminant (thesis 4.1.2, judged under all illuminants rather than FL11 alone), or the
//! exact samples where moments up to the cap cannot.

use crate::moments::{coefficient, reconstruct};
use serde::{Deserialize, Serialize};
use uplift_spectral::colour::{delta_e76, Colorimeter, Illuminant, Lab};
use uplift_spectral::spectrum::{Samples, N_SAMPLES};

/// How a constraint spectrum is stored in a model file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Representation {
    /// Moment coefficients `c_0 … c_m`, reconstructed by bounded MESE.
    Moments(Vec<f64>),
    /// The 81 samples themselves (`f32`: measurements carry ~4 significant digits).
    Samples(Vec<f32>),
}

/// Why stored data does not describe a spectrum.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RepresentationError {
    #[error("moment coefficients have no bounded reconstruction")]
    NotBounded,
    #[error("expected {N_SAMPLES} samples in [0, 1], found {0} values or a value outside")]
    BadSamples(usize),
}

impl Representation {
    /// The spectrum on the standard grid.
    pub fn spectrum(&self) -> Result<Samples, RepresentationError> {
        match self {
            Representation::Moments(c) => {
                reconstruct(c).map_err(|_| RepresentationError::NotBounded)
            }
            Representation::Samples(v) => {
                if v.len() != N_SAMPLES || !v.iter().all(|x| (0.0..=1.0).contains(x)) {
                    return Err(RepresentationError::BadSamples(v.len()));
                }
                Ok(std::array::from_fn(|i| v[i] as f64))
            }
        }
    }

    /// Number of stored numbers.
    pub fn len(&self) -> usize {
        match self {
            Representation::Moments(c) => c.len(),
            Representation::Samples(v) => v.len(),
        }
    }

    /// Always false.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Coefficient count, or `None` for exact samples.
    pub fn coefficient_count(&self) -> Option<usize> {
        match self {
            Representation::Moments(c) => Some(c.len()),
            Representation::Samples(_) => None,
        }
    }
}

/// The chosen representation and how well it reproduces the measurement.
#[derive(Clone, Debug)]
pub struct Represented {
    /// What is stored.
    pub representation: Representation,
    /// The spectrum it reconstructs to.
    pub spectrum: Samples,
    /// Largest ΔE76 between measurement and reconstruction over the judging illuminants.
    pub worst_delta_e: f64,
    /// Illuminant of that largest error.
    pub worst_illuminant: &'static str,
}

/// Colorimeters of every shipped illuminant: the judges of sufficiency.
pub fn judges() -> Vec<Colorimeter> {
    Illuminant::all().iter().map(Colorimeter::new).collect()
}

/// Worst ΔE76 between two spectra over `judges`, with the illuminant.
pub fn worst_delta_e(a: &Samples, b: &Samples, judges: &[Colorimeter]) -> (f64, &'static str) {
    judges
        .iter()
        .map(|j| (delta_e76(j.lab(a), j.lab(b)), j.illuminant))
        .fold((0.0, "D65"), |acc, x| if x.0 > acc.0 { x } else { acc })
}

/// The smallest count from 4 to `cap` whose round trip stays within `threshold` ΔE76 under every
/// judge; exact samples when none does.
pub fn sufficient(s: &Samples, judges: &[Colorimeter], threshold: f64, cap: usize) -> Represented {
    // The measurement's colour under each judge, once; a count is passed over at the first
    // judge it fails (as the worst of all would, NaN included).
    let measured: Vec<Lab> = judges.iter().map(|j| j.lab(s)).collect();
    let within = |rec: &Samples| {
        judges.iter().zip(&measured).all(|(j, m)| {
            let d = delta_e76(*m, j.lab(rec));
            d <= threshold || d.is_nan()
        })
    };
    // Each count's coefficients are the previous count's plus one (`c_j` does not depend on
    // the count), so only the new one is computed.
    let mut c: Vec<f64> = Vec::with_capacity(cap);
    for count in 4..=cap {
        c.extend((c.len()..count).map(|j| coefficient(s, j)));
        let Ok(rec) = reconstruct(&c) else { continue };
        if within(&rec) {
            let (de, ill) = worst_delta_e(s, &rec, judges);
            return Represented {
                representation: Representation::Moments(c),
                spectrum: rec,
                worst_delta_e: de,
                worst_illuminant: ill,
            };
        }
    }
    let exact: Vec<f32> = s.iter().map(|&v| v.clamp(0.0, 1.0) as f32).collect();
    let spectrum = std::array::from_fn(|i| exact[i] as f64);
    let (de, ill) = worst_delta_e(s, &spectrum, judges);
    Represented {
        representation: Representation::Samples(exact),
        spectrum,
        worst_delta_e: de,
        worst_illuminant: ill,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn smooth_spectrum_needs_few_coefficients() {
        // A smooth bump; a linear ramp would not do: mirrored, it has kinks at both ends.
        let s: Samples =
            std::array::from_fn(|i| 0.4 + 0.15 * (std::f64::consts::PI * i as f64 / 80.0).cos());
        let r = sufficient(&s, &judges(), 0.05, 31);
        assert!(
            r.representation.coefficient_count().unwrap() <= 8,
            "{:?}",
            r.representation.len()
        );
        assert!(r.worst_delta_e <= 0.05);
    }

    #[test]
    fn spiky_spectrum_falls_back_to_samples() {
        let s: Samples = std::array::from_fn(|i| if i % 9 == 0 { 0.9 } else { 0.05 });
        let r = sufficient(&s, &judges(), 0.01, 12);
        assert!(matches!(r.representation, Representation::Samples(_)));
        assert!(r.worst_delta_e < 1e-3);
    }

    #[test]
    fn bad_stored_samples_are_an_error() {
        assert!(Representation::Samples(vec![0.5; 80]).spectrum().is_err());
        assert!(Representation::Samples(vec![1.5; 81]).spectrum().is_err());
        assert!(Representation::Moments(vec![0.5, 0.9]).spectrum().is_err());
    }
}
