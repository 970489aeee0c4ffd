//! The CIE 1931 2° standard observer on the 5 nm grid.

use crate::spectrum::N_SAMPLES;
use colorimetry::observer::Observer;
use std::sync::LazyLock;

/// Colour matching functions of the CIE 1931 2° observer on the 5 nm grid: `[x̄, ȳ, z̄]` per sample.
pub static CIE1931: LazyLock<[[f64; 3]; N_SAMPLES]> = LazyLock::new(|| {
    std::array::from_fn(|i| {
        let nm = 380 + 5 * i;
        Observer::Cie1931
            .xyz_at_wavelength(nm)
            .map(|xyz| xyz.to_array())
            .unwrap_or([0.0; 3])
    })
});
