//! A measured constraint (name, source, reflectance) and when two spectra count as the same.
//! Reading them from files and built-in sets is the `formats` crate's work.

use uplift_spectral::spectrum::Samples;

/// Two spectra whose 81 samples all agree within this are identical (merged, not metamers).
pub const IDENTICAL_TOLERANCE: f64 = 1e-9;

/// One measured reflectance on the standard grid, in `[0, 1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct Constraint {
    /// Name as given by the source (CSV first column, ART `Entry ID`, CxF `Object` `Name`, chip key).
    pub name: String,
    /// Where it came from: the file path or `builtin:<set>`.
    pub source: String,
    /// Reflectance on 380–780 nm at 5 nm.
    pub reflectance: Samples,
}

/// True when every sample of `a` and `b` agrees within [`IDENTICAL_TOLERANCE`].
pub fn same_spectrum(a: &[f64], b: &[f64]) -> bool {
    a.len() == b.len()
        && a.iter()
            .zip(b)
            .all(|(x, y)| (x - y).abs() <= IDENTICAL_TOLERANCE)
}
