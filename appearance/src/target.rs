//! What an artist asks for: an RGB, and the colour it must take under other lights.

use glam::DVec3;
use serde::{Deserialize, Serialize};
use uplift_spectral::colour::{Colorimeter, Illuminant, Lab};

/// The colour a constraint must take under one illuminant: CIELAB (CIE 1931 2°) relative to that
/// illuminant's own white (Y = 100 scale of L*, no chromatic adaptation).
#[derive(Clone, Debug)]
pub struct Target {
    /// The light.
    pub illuminant: Illuminant,
    /// The colour under it.
    pub lab: Lab,
}

impl Target {
    /// The target under `illuminant` (any name the project ships: `F11`, `LED-B3`, `A`, …).
    pub fn new(illuminant: &str, lab: Lab) -> Result<Target, AppearanceError> {
        let illuminant = Illuminant::by_name(illuminant)
            .map_err(|e| AppearanceError::Illuminant(e.to_string()))?;
        check_lab(lab)?;
        Ok(Target { illuminant, lab })
    }
}

/// An appearance constraint: linear RGB in the model's space (its colour under the model's
/// white), plus one or more targets under other lights.
#[derive(Clone, Debug)]
pub struct AppearanceConstraint {
    /// Name, as in the file.
    pub name: String,
    /// Linear RGB in the model's space.
    pub rgb: DVec3,
    /// Colours under other lights.
    pub targets: Vec<Target>,
}

/// What to do with a target no reflectance with the constraint's RGB can reach.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Fallback {
    /// Refuse it, naming the nearest reachable colour (the default).
    #[default]
    Fail,
    /// Take the nearest reachable colour instead, and say so in the report.
    Nearest,
}

impl Fallback {
    /// `fail` or `nearest`.
    pub fn parse(text: &str) -> Option<Fallback> {
        match text.trim().to_ascii_lowercase().as_str() {
            "fail" => Some(Fallback::Fail),
            "nearest" => Some(Fallback::Nearest),
            _ => None,
        }
    }
}

/// A target no reflectance in [0, 1] with the constraint's RGB reaches.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Unreachable {
    /// The constraint.
    pub constraint: String,
    /// The illuminant of the target.
    pub illuminant: String,
    /// The colour asked for.
    pub requested: Lab,
    /// The nearest colour that can be reached (jointly with the constraint's other targets).
    pub nearest: Lab,
    /// CIEDE2000 between the two.
    pub delta_e2000: f64,
}

/// Why an appearance constraint or a mismatch region could not be had.
#[derive(Debug, thiserror::Error)]
pub enum AppearanceError {
    /// An illuminant the project does not ship.
    #[error("{0}")]
    Illuminant(String),
    /// A CIELAB value out of range or not a number.
    #[error("{0}")]
    Lab(String),
    /// An RGB that is not finite.
    #[error("RGB {0} is not finite")]
    Rgb(DVec3),
    /// An RGB no reflectance in [0, 1] has under the model's white.
    #[error("{name}: no reflectance in [0, 1] has RGB {rgb} (outside the object-colour solid)")]
    RgbUnreachable {
        /// The constraint (or `query`).
        name: String,
        /// The RGB.
        rgb: DVec3,
    },
    /// Targets outside the mismatch region, refused (the default fallback).
    #[error("{}", describe(.0))]
    Unreachable(Vec<Unreachable>),
    /// A direction count out of range.
    #[error("directions must be between {min} and {max}, not {given}")]
    Directions {
        /// Lowest accepted.
        min: usize,
        /// Highest accepted.
        max: usize,
        /// Asked for.
        given: usize,
    },
    /// The solver stopped without an answer.
    #[error("{name}: the convex solver failed: {detail}")]
    Solver {
        /// The constraint (or `query`).
        name: String,
        /// Its status.
        detail: String,
    },
}

fn describe(all: &[Unreachable]) -> String {
    let lines: Vec<String> = all
        .iter()
        .map(|u| {
            format!(
                "{}: under {} the target L*a*b* ({:.2}, {:.2}, {:.2}) is outside the colours its RGB \
                 can take; nearest reachable ({:.2}, {:.2}, {:.2}), ΔE2000 {:.3}",
                u.constraint,
                u.illuminant,
                u.requested.l,
                u.requested.a,
                u.requested.b,
                u.nearest.l,
                u.nearest.a,
                u.nearest.b,
                u.delta_e2000
            )
        })
        .collect();
    lines.join("; ")
}

/// CIELAB must be finite, with L* in [0, 100].
pub fn check_lab(lab: Lab) -> Result<Lab, AppearanceError> {
    if !(lab.l.is_finite() && lab.a.is_finite() && lab.b.is_finite()) {
        return Err(AppearanceError::Lab(format!(
            "L*a*b* ({}, {}, {}) is not finite",
            lab.l, lab.a, lab.b
        )));
    }
    if !(0.0..=100.0).contains(&lab.l) {
        return Err(AppearanceError::Lab(format!(
            "L* {} is outside [0, 100]",
            lab.l
        )));
    }
    Ok(lab)
}

/// XYZ (white at Y = 1) of a target under its own illuminant, with that illuminant's colorimeter.
pub(crate) fn target_xyz(target: &Target) -> (Colorimeter, DVec3) {
    let c = Colorimeter::new(&target.illuminant);
    let xyz = target.lab.to_xyz(c.white());
    (c, xyz)
}
