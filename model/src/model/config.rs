//! Settings of a fit, and what a fit is asked for: the whole cube or a scene.

use super::types::ModelError;
use crate::base_grid::FitOptions;
use crate::lattice::MAX_DEPTH;
use serde::{Deserialize, Serialize};
use uplift_spectral::colour::Gamut;

/// Settings of a fit, stored in the model.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FitConfig {
    /// Primaries of the RGB cube.
    pub gamut: Gamut,
    /// Depth of the regular base grid (`2^depth` cells per axis).
    pub base_depth: u32,
    /// Vertex fitting threshold and iteration cap.
    pub fit: FitOptions,
    /// Sufficient-coefficient threshold: worst ΔE76 over all shipped illuminants.
    pub coefficient_threshold: f64,
    /// Largest coefficient count tried before storing exact samples.
    pub coefficient_cap: usize,
    /// Support radius of a constraint, linear RGB (L∞ from its leaf): its family holds fully to
    /// half of it and fades into the base by it, shared with overlapping neighbours.
    pub influence: f64,
    /// Names preferred when true metamers collide (else the first in input order is kept).
    pub prefer: Vec<String>,
    /// Deepest constraint leaf. Below [`MAX_DEPTH`] the tree cannot always separate constraints:
    /// with `max_depth == base_depth` it is the thesis's regular grid, and a constraint whose
    /// cell would share a corner with an earlier one's is dropped and reported. For comparisons.
    #[serde(default = "default_max_depth")]
    pub max_depth: u32,
    /// How the constraint field is held: cached on a graded tree, or evaluated at the query.
    #[serde(default)]
    pub field: FieldKind,
}

/// How a model holds its constraint field.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FieldKind {
    /// Chosen by the fit: [`FieldKind::Direct`] for a full model of more than
    /// [`FieldKind::DIRECT_ABOVE`] constraints, else [`FieldKind::Cached`]. A fitted model
    /// stores the choice.
    #[default]
    Auto,
    /// Sampled on the vertices of a tree graded around each constraint and interpolated: the
    /// fastest queries, about 57 kB of cached spectra per constraint.
    Cached,
    /// The families evaluated at the query over the base grid (`model::direct`): a few kB per
    /// constraint, for libraries of many thousands of swatches. Full models only.
    Direct,
}

impl FieldKind {
    /// Above this many constraints `Auto` takes the direct field (the cache would pass 200 MB).
    pub const DIRECT_ABOVE: usize = 4_000;

    /// The field a fit with `constraints` kept takes (`scene`: a scene model, always cached).
    pub fn resolve(self, constraints: usize, scene: bool) -> FieldKind {
        match self {
            FieldKind::Auto if !scene && constraints > Self::DIRECT_ABOVE => FieldKind::Direct,
            FieldKind::Auto => FieldKind::Cached,
            k => k,
        }
    }

    /// The names [`FieldKind::parse`] takes, for messages.
    pub const NAMES: &'static str = "auto, cached or direct";

    /// The kind named `name` (as on the command line), if any.
    pub fn parse(name: &str) -> Option<FieldKind> {
        [FieldKind::Auto, FieldKind::Cached, FieldKind::Direct]
            .into_iter()
            .find(|k| k.name() == name)
    }

    /// The name used on the command line and in summaries.
    pub fn name(self) -> &'static str {
        match self {
            FieldKind::Auto => "auto",
            FieldKind::Cached => "cached",
            FieldKind::Direct => "direct",
        }
    }
}

fn default_max_depth() -> u32 {
    MAX_DEPTH
}

impl Default for FitConfig {
    fn default() -> Self {
        FitConfig {
            gamut: Gamut::Srgb,
            base_depth: 5,
            fit: FitOptions::default(),
            coefficient_threshold: 0.05,
            coefficient_cap: 31,
            influence: 1.0 / 16.0,
            prefer: vec![],
            max_depth: MAX_DEPTH,
            field: FieldKind::Auto,
        }
    }
}

impl FitConfig {
    /// Checks the settings a fit cannot run with.
    pub fn validate(&self) -> Result<(), ModelError> {
        let bad = |m: String| Err(ModelError::Config(m));
        if !(1..=8).contains(&self.base_depth) {
            return bad(format!(
                "base depth {} must be within 1..=8",
                self.base_depth
            ));
        }
        if !(self.fit.threshold > 0.0 && self.fit.threshold.is_finite()) {
            return bad(format!("threshold {} must be positive", self.fit.threshold));
        }
        if !(self.influence > 0.0 && self.influence <= 0.5) {
            return bad(format!("influence {} must be in (0, 0.5]", self.influence));
        }
        if !(4..=64).contains(&self.coefficient_cap) {
            return bad(format!(
                "coefficient cap {} must be within 4..=64",
                self.coefficient_cap
            ));
        }
        Ok(())
    }
}

/// What a scene model answers for colours outside the region it models.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OutsidePolicy {
    /// A sigmoid (Jakob & Hanika) fitted to the colour on the spot: right RGB, slower query.
    #[default]
    Sigmoid,
    /// No spectrum: the checked queries fail with [`Unmodelled`](super::Unmodelled), the spectrum is all zeros.
    Error,
}

/// A scene to fit for: the colours it uses (linear RGB of the model's gamut).
pub struct Scene<'a> {
    /// Distinct colours of the scene's textures.
    pub colours: &'a [[f64; 3]],
    /// 8-bit sRGB texels among them (they snap to constraint families).
    pub texels8: &'a [[u8; 3]],
    /// Keep every given constraint instead of those the colours touch.
    pub keep_all_constraints: bool,
    /// Answer outside the modelled region.
    pub outside: OutsidePolicy,
}

/// Stage names passed to progress callbacks.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// Fitting the base grid.
    Base,
    /// Representing and placing constraints.
    Constraints,
    /// Building the tree and its vertex spectra.
    Tree,
}

/// Progress callback: stage, done, total.
pub type Progress<'a> = &'a (dyn Fn(Stage, usize, usize) + Sync);
