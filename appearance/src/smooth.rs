//! The spectrum of an appearance constraint: the smoothest reflectance in [0, 1] whose RGB under
//! the model's white is the given RGB and whose colour under each target's light is its target.
//!
//! Smoothest means least roughness `Σ (r_i − 2 r_{i+1} + r_{i+2})²` (squared second differences on
//! the 5 nm grid): a convex quadratic program with linear equalities (3 for the RGB, 3 per
//! target) and box bounds, solved by Clarabel. Why this objective and not closeness to the
//! model's own uplift: see `docs/design.md`, "Appearance constraints".

use crate::nearest::nearest;
use crate::program::{self, Outcome};
use crate::rows::{colour_rows, roughness};
use crate::target::{target_xyz, AppearanceConstraint, AppearanceError, Fallback, Unreachable};
use glam::DVec3;
use serde::{Deserialize, Serialize};
use uplift_spectral::colour::{delta_e2000, Colorimeter, Lab, RgbSpace};
use uplift_spectral::spectrum::N_SAMPLES;

/// The fraction of the way from the nearest colours toward the region's centre that the nearest
/// fallback solves for, so the program keeps an interior.
const INSIDE: f64 = 1e-4;

/// Targets within this CIEDE2000 of the nearest reachable colour count as reached when some
/// other target of the same constraint is not.
const REACHED: f64 = 1e-3;

/// The solved constraint.
#[derive(Clone, Debug)]
pub struct Solved {
    /// The reflectance on the 5 nm grid.
    pub reflectance: [f64; N_SAMPLES],
    /// Per target: what was asked and what the reflectance gives.
    pub targets: Vec<Reached>,
    /// True when the nearest fallback replaced at least one target.
    pub fell_back: bool,
}

/// One target and the colour the solved reflectance takes under its light.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Reached {
    /// The illuminant.
    pub illuminant: String,
    /// The colour asked for.
    pub requested: Lab,
    /// The colour reached.
    pub reached: Lab,
    /// CIEDE2000 between them.
    pub delta_e2000: f64,
    /// True when the target lay outside the mismatch region and the nearest colour was taken.
    pub fell_back: bool,
}

/// Solves `c` in `space`: the smoothest reflectance meeting its RGB and targets, or, for targets
/// out of reach, an [`AppearanceError::Unreachable`] naming the nearest colours (`Fallback::Fail`)
/// or the smoothest reflectance reaching those nearest colours (`Fallback::Nearest`).
pub fn smoothest(
    space: &RgbSpace,
    c: &AppearanceConstraint,
    fallback: Fallback,
) -> Result<Solved, AppearanceError> {
    if !c.rgb.is_finite() {
        return Err(AppearanceError::Rgb(c.rgb));
    }
    let inside = AppearanceConstraint {
        rgb: off_the_faces(c.rgb),
        ..c.clone()
    };
    let c = &inside;
    let lights: Vec<(Colorimeter, DVec3)> = c.targets.iter().map(target_xyz).collect();
    let wanted: Vec<DVec3> = lights.iter().map(|(_, x)| *x).collect();
    match solve_with(space, c, &lights, &wanted)? {
        Some(r) => Ok(report(c, &lights, r, &[])),
        None => {
            // Which targets are out of reach, and the nearest colours.
            let (_, near) = nearest(space, c)?;
            let mut out: Vec<Unreachable> = vec![];
            for (t, n) in c.targets.iter().zip(&near) {
                let de = delta_e2000(t.lab, *n);
                if de > REACHED {
                    out.push(unreachable(c, t.illuminant.name, t.lab, *n, de));
                }
            }
            if out.is_empty() {
                // Jointly out of reach by less than REACHED each: name the farthest.
                if let Some((t, n)) = c.targets.iter().zip(&near).max_by(|a, b| {
                    delta_e2000(a.0.lab, *a.1).total_cmp(&delta_e2000(b.0.lab, *b.1))
                }) {
                    out.push(unreachable(
                        c,
                        t.illuminant.name,
                        t.lab,
                        *n,
                        delta_e2000(t.lab, *n),
                    ));
                }
            }
            if fallback == Fallback::Fail {
                return Err(AppearanceError::Unreachable(out));
            }
            fall_back(space, c, &lights, &near)
        }
    }
}

/// Channels on (or within [`EDGE`] of) the unit cube's faces, moved [`EDGE`] inside: solved
/// exactly at 0, a spectrum's RGB comes back a rounding error below it, and the model would reject
/// the constraint as outside the gamut. Channels outside the cube are left alone (and refused).
fn off_the_faces(rgb: DVec3) -> DVec3 {
    let nudge = |v: f64| {
        if (0.0..EDGE).contains(&v) {
            EDGE
        } else if v > 1.0 - EDGE && v <= 1.0 {
            1.0 - EDGE
        } else {
            v
        }
    };
    DVec3::new(nudge(rgb.x), nudge(rgb.y), nudge(rgb.z))
}

/// How far inside the cube's faces a solved RGB is kept (linear RGB).
const EDGE: f64 = 1e-9;

/// The smoothest reflectance reaching colours a hair inside the nearest ones (on the region's
/// boundary the feasible set is a single face, which interior-point solvers handle badly).
fn fall_back(
    space: &RgbSpace,
    c: &AppearanceConstraint,
    lights: &[(Colorimeter, DVec3)],
    near: &[Lab],
) -> Result<Solved, AppearanceError> {
    let free = AppearanceConstraint {
        targets: vec![],
        ..c.clone()
    };
    let centre = solve_with(space, &free, &[], &[])?.ok_or(AppearanceError::RgbUnreachable {
        name: c.name.clone(),
        rgb: c.rgb,
    })?;
    let inside: Vec<DVec3> = lights
        .iter()
        .zip(near)
        .map(|((light, _), n)| {
            let x = n.to_xyz(light.white());
            x + INSIDE * (light.xyz(&centre) - x)
        })
        .collect();
    let r = match solve_with(space, c, lights, &inside)? {
        Some(r) => r,
        None => nearest(space, c)?.0.try_into().unwrap_or(centre),
    };
    let moved: Vec<bool> = c
        .targets
        .iter()
        .zip(near)
        .map(|(t, n)| delta_e2000(t.lab, *n) > REACHED)
        .collect();
    Ok(report(c, lights, r, &moved))
}

/// The smoothest reflectance with `c`'s RGB and the XYZ `xyz[k]` under light `k`, or `None`
/// when there is none; an RGB no reflectance has is an error.
fn solve_with(
    space: &RgbSpace,
    c: &AppearanceConstraint,
    lights: &[(Colorimeter, DVec3)],
    xyz: &[DVec3],
) -> Result<Option<[f64; N_SAMPLES]>, AppearanceError> {
    let mut eq = colour_rows(&space.rgb_weights, c.rgb).to_vec();
    for ((light, _), x) in lights.iter().zip(xyz) {
        eq.extend(colour_rows(light.weights(), *x));
    }
    match program::solve(Some(&roughness()), &[0.0; N_SAMPLES], &eq) {
        Outcome::Solved(r) => Ok(Some(to_array(&r))),
        Outcome::Infeasible if lights.is_empty() => Err(AppearanceError::RgbUnreachable {
            name: c.name.clone(),
            rgb: c.rgb,
        }),
        Outcome::Infeasible => {
            // Is it the RGB itself?
            solve_with(space, c, &[], &[])?;
            Ok(None)
        }
        Outcome::Failed(detail) => Err(AppearanceError::Solver {
            name: c.name.clone(),
            detail,
        }),
    }
}

/// The smoothest non-negative spectrum `s` (least roughness, as above) with
/// `weights[c] · s = value[c]` for the three rows and every sample at most `upper`: the smooth
/// spectra of the emission models, which are unbounded but for `upper`. `None` when no such
/// spectrum exists; `Err` with the solver's words when it fails.
pub fn smoothest_nonnegative(
    weights: &[[f64; N_SAMPLES]; 3],
    value: DVec3,
    upper: f64,
) -> Result<Option<[f64; N_SAMPLES]>, String> {
    if !(upper.is_finite() && upper > 0.0 && value.is_finite()) {
        return Err(format!("bad target {value} or bound {upper}"));
    }
    // The program's box is [0, 1]: solve for s / upper, whose weights are `upper` times larger.
    let scaled: [[f64; N_SAMPLES]; 3] = weights.map(|row| row.map(|w| w * upper));
    match program::solve(
        Some(&roughness()),
        &[0.0; N_SAMPLES],
        &colour_rows(&scaled, value),
    ) {
        Outcome::Solved(r) => Ok(Some(std::array::from_fn(|i| {
            r.get(i).copied().unwrap_or(0.0) * upper
        }))),
        Outcome::Infeasible => Ok(None),
        Outcome::Failed(detail) => Err(detail),
    }
}

fn to_array(r: &[f64]) -> [f64; N_SAMPLES] {
    std::array::from_fn(|i| r.get(i).copied().unwrap_or(0.0))
}

fn unreachable(
    c: &AppearanceConstraint,
    illuminant: &str,
    requested: Lab,
    nearest: Lab,
    delta_e2000: f64,
) -> Unreachable {
    Unreachable {
        constraint: c.name.clone(),
        illuminant: illuminant.to_string(),
        requested,
        nearest,
        delta_e2000,
    }
}

fn report(
    c: &AppearanceConstraint,
    lights: &[(Colorimeter, DVec3)],
    reflectance: [f64; N_SAMPLES],
    moved: &[bool],
) -> Solved {
    let targets: Vec<Reached> = c
        .targets
        .iter()
        .zip(lights)
        .enumerate()
        .map(|(k, (t, (light, _)))| {
            let reached = light.lab(&reflectance);
            Reached {
                illuminant: t.illuminant.name.to_string(),
                requested: t.lab,
                reached,
                delta_e2000: delta_e2000(t.lab, reached),
                fell_back: moved.get(k).copied().unwrap_or(false),
            }
        })
        .collect();
    Solved {
        reflectance,
        fell_back: targets.iter().any(|t| t.fell_back),
        targets,
    }
}
