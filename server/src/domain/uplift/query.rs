//! What a query is once read, shared by reading ([`super::input`]), computing
//! ([`super::output`]) and answering: the checked batch, its limits, the answer's format and
//! the errors.

use crate::domain::compute::ComputeError;
use uplift_api::RgbForm;
use uplift_spectral::spectrum::{WavelengthGrid, N_SAMPLES};

/// Output samples no request may exceed whatever the flags say (2^28: 1 GiB of binary rows).
pub const HARD_MAX_SAMPLES: usize = 1 << 28;

/// Limits of one query, from the configuration.
#[derive(Clone, Copy, Debug)]
pub struct UpliftLimits {
    /// Most colours per query; output is capped at this × 81 samples.
    pub max_colours: usize,
}

impl UpliftLimits {
    /// Most output samples (colours × wavelengths) per query: `max_colours × 81`, at most
    /// [`HARD_MAX_SAMPLES`].
    pub fn max_samples(&self) -> usize {
        self.max_colours
            .saturating_mul(N_SAMPLES)
            .min(HARD_MAX_SAMPLES)
    }
}

/// A checked uplift query (colours, their encoding, the output grid), ready to compute.
#[derive(Debug)]
pub struct UpliftBatch {
    /// Colours as given.
    pub rgb: Vec<[f64; 3]>,
    /// How to read them.
    pub encoding: RgbForm,
    /// Output grid.
    pub grid: WavelengthGrid,
}

/// Response format, from `Accept`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// `application/json`.
    Json,
    /// `application/octet-stream`: little-endian f32 rows.
    Binary,
}

impl UpliftBatch {
    /// Output samples of the answer (colours × wavelengths).
    pub fn samples(&self) -> usize {
        self.rgb.len().saturating_mul(self.grid.len())
    }
}

/// Why a query has no answer.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum UpliftError {
    /// The body is not JSON.
    #[error("{0}")]
    MalformedJson(String),
    /// A value is wrong (the message names the element).
    #[error("{0}")]
    Invalid(String),
    /// More colours or samples than the limits allow.
    #[error("{0}")]
    TooManyColours(String),
    /// A colour outside a scene model's region, which answers such colours with an error.
    #[error("{0}")]
    Outside(String),
    /// The caller went away (timeout, disconnect) before the batch finished.
    #[error("the request was abandoned before its batch finished")]
    Abandoned,
    /// The compute pool gave no result.
    #[error(transparent)]
    Compute(#[from] ComputeError),
}
