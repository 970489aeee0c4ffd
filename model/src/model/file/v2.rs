//! Version 2 of the model file: the payload is bincode 2 (standard configuration) of the fit's
//! structs as they were then. They are frozen here, private, so the live types can change.

use super::super::config::{FitConfig, OutsidePolicy};
use super::super::loaded::ModelData;
use super::super::report::{
    FitReport, FullModelFigures, Metamer, Rejection, RoundingCollision, SceneReport,
};
use super::super::types::{ModelError, StoredConstraint};
use crate::base_grid::FitOptions;
use crate::represent::Representation;
use serde::Deserialize;
use std::collections::BTreeMap;
use uplift_spectral::colour::Gamut;

#[derive(Deserialize)]
struct ConfigV2 {
    gamut: Gamut,
    base_depth: u32,
    fit: FitOptionsV2,
    coefficient_threshold: f64,
    coefficient_cap: usize,
    influence: f64,
    prefer: Vec<String>,
    max_depth: u32,
}

#[derive(Deserialize)]
struct FitOptionsV2 {
    threshold: f64,
    max_iters: u64,
}

#[derive(Deserialize)]
enum RepresentationV2 {
    Moments(Vec<f64>),
    Samples(Vec<f32>),
}

#[derive(Deserialize)]
struct ConstraintV2 {
    name: String,
    source: String,
    representation: RepresentationV2,
    rgb: [f64; 3],
    depth: u8,
    radius: f64,
}

/// A version-2 scene report: colours, modelled cells, total cells, fitted vertices, constraints
/// touched, and the full model's seconds, file bytes, nodes and cached bytes.
type SceneV2 = (
    usize,
    usize,
    usize,
    usize,
    usize,
    Option<(f64, usize, usize, usize)>,
);

/// The report of version 2, field for field (bincode lays out a struct as the tuple of its fields).
#[derive(Deserialize)]
struct ReportV2 {
    base_vertices: usize,
    base_failures: usize,
    base_worst_distance: f64,
    base_rounds: u32,
    constraints_given: usize,
    constraints_kept: usize,
    rejected: Vec<(String, String)>,
    metamers: Vec<(String, String, f64)>,
    merged: Vec<(String, String)>,
    scene: Option<SceneV2>,
    rounding_collisions: Vec<([u8; 3], Vec<String>, String)>,
    coefficient_histogram: BTreeMap<usize, usize>,
    worst_representation: Option<(String, f64, String)>,
    base_seconds: f64,
    seconds: f64,
}

#[derive(Deserialize)]
struct DataV2 {
    config: ConfigV2,
    #[serde(with = "sparse")]
    base_coeffs: Vec<[f64; 3]>,
    #[serde(with = "sparse")]
    base_distance: Vec<f32>,
    shape: Vec<u8>,
    constraints: Vec<ConstraintV2>,
    modelled_cells: Option<Vec<u32>>,
    outside: OutsidePolicy,
    report: ReportV2,
}

/// Decodes a version-2 payload.
pub(super) fn decode(payload: &[u8]) -> Result<ModelData, ModelError> {
    let config = bincode::config::standard().with_limit::<{ 1 << 30 }>();
    let (d, used): (DataV2, usize) = bincode::serde::decode_from_slice(payload, config)
        .map_err(|e| ModelError::Inconsistent(format!("payload does not decode: {e}")))?;
    if used != payload.len() {
        return Err(ModelError::Inconsistent(
            "payload has trailing bytes".into(),
        ));
    }
    let r = d.report;
    let report = FitReport {
        base_vertices: r.base_vertices,
        base_failures: r.base_failures,
        base_worst_distance: r.base_worst_distance,
        // Not recorded by version 2 files.
        appearance: vec![],
        sources: vec![],
        base_unreachable: 0,
        base_unreachable_worst: 0.0,
        base_rounds: r.base_rounds,
        constraints_given: r.constraints_given,
        constraints_kept: r.constraints_kept,
        rejected: r
            .rejected
            .into_iter()
            .map(|(name, reason)| Rejection { name, reason })
            .collect(),
        metamers: r
            .metamers
            .into_iter()
            .map(|(kept, dropped, distance)| Metamer {
                kept,
                dropped,
                distance,
            })
            .collect(),
        merged: r.merged,
        scene: r.scene.map(|s| SceneReport {
            colours: s.0,
            modelled_cells: s.1,
            total_cells: s.2,
            fitted_vertices: s.3,
            constraints_touched: s.4,
            full_model: s.5.map(|f| FullModelFigures {
                seconds: f.0,
                file_bytes: f.1,
                nodes: f.2,
                cached_bytes: f.3,
                colours_differing: 0,
            }),
        }),
        rounding_collisions: r
            .rounding_collisions
            .into_iter()
            .map(|(rgb8, names, honoured)| RoundingCollision {
                rgb8,
                names,
                honoured,
            })
            .collect(),
        coefficient_histogram: r.coefficient_histogram,
        worst_representation: r.worst_representation,
        base_seconds: r.base_seconds,
        seconds: r.seconds,
    };
    Ok(ModelData {
        config: FitConfig {
            gamut: d.config.gamut,
            base_depth: d.config.base_depth,
            fit: FitOptions {
                threshold: d.config.fit.threshold,
                max_iters: d.config.fit.max_iters,
            },
            coefficient_threshold: d.config.coefficient_threshold,
            coefficient_cap: d.config.coefficient_cap,
            influence: d.config.influence,
            prefer: d.config.prefer,
            max_depth: d.config.max_depth,
            field: super::super::config::FieldKind::Cached,
        },
        base_coeffs: d.base_coeffs,
        base_distance: d.base_distance,
        shape: d.shape,
        constraints: d
            .constraints
            .into_iter()
            .map(|c| StoredConstraint {
                name: c.name,
                source: c.source,
                representation: match c.representation {
                    RepresentationV2::Moments(m) => Representation::Moments(m),
                    RepresentationV2::Samples(s) => Representation::Samples(s),
                },
                rgb: c.rgb,
                depth: c.depth,
                radius: c.radius,
            })
            .collect(),
        modelled_cells: d.modelled_cells,
        outside: d.outside,
        report,
    })
}

/// A per-vertex array whose unfitted entries are NaN (scene models), stored as a bitmask of the
/// fitted ones plus their values.
mod sparse {
    use serde::{Deserialize, Deserializer};

    /// A value that may be "not fitted".
    pub trait Entry: Copy + for<'de> Deserialize<'de> {
        /// The "not fitted" value.
        const NONE: Self;
    }
    impl Entry for [f64; 3] {
        const NONE: Self = [f64::NAN; 3];
    }
    impl Entry for f32 {
        const NONE: Self = f32::NAN;
    }

    #[derive(Deserialize)]
    struct Packed<T> {
        len: u64,
        fitted: Vec<u64>,
        values: Vec<T>,
    }

    pub fn deserialize<'de, T: Entry, D: Deserializer<'de>>(d: D) -> Result<Vec<T>, D::Error> {
        let p = Packed::<T>::deserialize(d)?;
        let len = usize::try_from(p.len).map_err(serde::de::Error::custom)?;
        if len > 1 << 28 || p.fitted.len() != len.div_ceil(64) {
            return Err(serde::de::Error::custom("sparse array: bad length"));
        }
        let mut out = vec![T::NONE; len];
        let mut values = p.values.into_iter();
        for (i, slot) in out.iter_mut().enumerate() {
            if p.fitted[i / 64] >> (i % 64) & 1 == 1 {
                *slot = values
                    .next()
                    .ok_or_else(|| serde::de::Error::custom("sparse array: too few values"))?;
            }
        }
        if values.next().is_some() {
            return Err(serde::de::Error::custom("sparse array: too many values"));
        }
        Ok(out)
    }
}
