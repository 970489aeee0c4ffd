//! The model's plain types: a stored constraint, the errors, a query's hit. A leaf module.

use crate::lattice::SCALE;
use crate::represent::Representation;
use serde::{Deserialize, Serialize};

/// First bytes of every model file.
pub const MAGIC: [u8; 8] = *b"UPLIFTOC";
/// Version of the layout written; `Model::from_bytes` also reads version 2.
pub const FORMAT_VERSION: u32 = 3;

/// Constraints whose RGBs lie closer than this (linear RGB, per channel) are true metamers here.
pub const METAMER_DISTANCE: f64 = 4.0 / SCALE as f64;

/// A constraint as stored.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct StoredConstraint {
    /// Name (unique in the model).
    pub name: String,
    /// Where it came from (file or built-in set).
    pub source: String,
    /// Its spectrum.
    pub representation: Representation,
    /// Linear RGB of the measurement: where it is placed and comes back exactly.
    pub rgb: [f64; 3],
    /// Depth of its leaf.
    pub depth: u8,
    /// Influence radius `R_k`.
    pub radius: f64,
}

/// Failures of fitting, loading or saving a model.
#[derive(Debug, thiserror::Error)]
pub enum ModelError {
    #[error("{path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("not an uplift model file (magic bytes differ)")]
    NotAModel,
    #[error("model format version {found}; this build reads version {FORMAT_VERSION}")]
    Version { found: u32 },
    #[error("model file truncated: {0}")]
    Truncated(String),
    #[error("model file corrupted: checksum mismatch")]
    Checksum,
    #[error("model file inconsistent: {0}")]
    Inconsistent(String),
    #[error("invalid fit settings: {0}")]
    Config(String),
}

/// Which constraint's leaf a query fell into, if any.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Hit {
    /// Index of the constraint (see [`Model::constraint_name`](super::loaded::Model::constraint_name)).
    pub constraint: Option<u32>,
    /// False when the colour lies outside a scene model's modelled region (the answer then
    /// follows the model's [`OutsidePolicy`](super::config::OutsidePolicy)).
    pub modelled: bool,
}

/// A colour outside a scene model's modelled region, under [`OutsidePolicy::Error`](super::config::OutsidePolicy::Error).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("rgb {0:?} lies outside the region this scene model covers")]
pub struct Unmodelled(pub [f64; 3]);
