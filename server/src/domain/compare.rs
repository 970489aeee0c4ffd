//! The compare query: one colour's spectrum by this model, by the sigmoid baseline and, when the
//! colour lies in a constraint's neighbourhood, the constraint's own spectrum; and each under a
//! few lights (CIELAB, display sRGB) with the CIEDE2000 differences between the methods.

use crate::domain::compute::Compute;
use crate::domain::models::ServedModel;
use crate::domain::uplift::{parse_colour, UpliftError, UpliftLimits};
use glam::DVec3;
use std::sync::Arc;
use uplift_api::compare::{
    CompareQuery, CompareResponse, Method, MethodDifference, MethodSpectrum, NearConstraint,
    Swatch, UnderLight, DEFAULT_COMPARE_ILLUMINANTS,
};
use uplift_model::model::{Model, QueryError, RgbInput};
use uplift_spectral::colour::{delta_e2000, srgb_encode, Colorimeter, Illuminant, Lab};
use uplift_spectral::spectrum::{wavelengths, Samples, N_SAMPLES};
use uplift_texture::preview::Relight;

/// Most lights one query may name (the document's pattern says the same: one constant).
pub use uplift_api::compare::MAX_COMPARE_ILLUMINANTS;

/// How far past [0, 1] a display channel may lie before it counts as clipped (rounding noise).
const CLIP_TOLERANCE: f64 = 1e-6;

/// Checks the query, then computes the comparison on the pool.
pub async fn compare(
    compute: &Compute,
    served: Arc<ServedModel>,
    q: CompareQuery,
    limits: &UpliftLimits,
) -> Result<CompareResponse, UpliftError> {
    let lights = parse_illuminants(
        q.illuminants
            .as_deref()
            .unwrap_or(DEFAULT_COMPARE_ILLUMINANTS),
    )?;
    let input = parse_colour(q.rgb, q.encoding, limits)?;
    compute
        .run(move |_| compare_on(&served, input, &lights))
        .await
}

/// `D65,F11` → the lights, each named once (a repeated name counts once), 1 to
/// [`MAX_COMPARE_ILLUMINANTS`] of them.
pub fn parse_illuminants(text: &str) -> Result<Vec<Illuminant>, UpliftError> {
    let mut lights: Vec<Illuminant> = Vec::new();
    for (i, name) in text.split(',').map(str::trim).enumerate() {
        if name.is_empty() {
            return Err(UpliftError::Invalid(format!(
                "illuminants[{i}] is empty; give names separated by commas, e.g. D65,F11"
            )));
        }
        let light = Illuminant::by_name(name)
            .map_err(|e| UpliftError::Invalid(format!("illuminants[{i}]: {e}")))?;
        if !lights.iter().any(|l| l.name == light.name) {
            lights.push(light);
        }
    }
    if lights.len() > MAX_COMPARE_ILLUMINANTS {
        return Err(UpliftError::Invalid(format!(
            "illuminants lists {} lights; at most {MAX_COMPARE_ILLUMINANTS}",
            lights.len()
        )));
    }
    Ok(lights)
}

/// The comparison of `input` under `lights` (runs on the pool: the sigmoid fit iterates).
fn compare_on(
    served: &ServedModel,
    input: RgbInput,
    lights: &[Illuminant],
) -> Result<CompareResponse, UpliftError> {
    let model = &served.model;
    let lookup = model.query(input).map_err(|e| match e {
        QueryError::Unmodelled(u) => UpliftError::Outside(u.to_string()),
        QueryError::Rgb(e) => UpliftError::Invalid(e.to_string()),
    })?;
    let rgb = input
        .linear()
        .map_err(|e| UpliftError::Invalid(e.to_string()))?;
    let mut answer = [0f32; N_SAMPLES];
    lookup.eval_grid(&mut answer);
    let (sigmoid, _) = uplift_sigmoid::fit_sigmoid(model.space(), DVec3::from_array(rgb), [0.0; 3]);
    let mut spectra: Vec<(Method, Samples)> = vec![
        (Method::Model, answer.map(f64::from)),
        (Method::Sigmoid, sigmoid.eval_grid()),
    ];
    let constraint = near_constraint(model, rgb, lookup.hit.constraint);
    if let Some((_, stored)) = &constraint {
        spectra.push((Method::Constraint, *stored));
    }
    Ok(CompareResponse {
        model: served.id.clone(),
        rgb_linear: rgb,
        wavelengths: wavelengths().to_vec(),
        constraint: constraint.map(|(near, _)| near),
        lights: lights.iter().map(|l| under_light(l, &spectra)).collect(),
        spectra: spectra
            .into_iter()
            .map(|(method, s)| MethodSpectrum {
                method,
                spectrum: s.to_vec(),
            })
            .collect(),
    })
}

/// The constraint whose neighbourhood holds `rgb`, with its stored spectrum: the one whose leaf
/// the query fell in (`in_leaf`), else the nearest whose support radius reaches `rgb` by the
/// largest per-channel difference (the metric the field's supports use, from the constraint's
/// RGB rather than its leaf's box). `None` when none does or its spectrum cannot be read back.
fn near_constraint(
    model: &Model,
    rgb: [f64; 3],
    leaf: Option<u32>,
) -> Option<(NearConstraint, Samples)> {
    let distance = |c: &[f64; 3]| (0..3).map(|a| (c[a] - rgb[a]).abs()).fold(0.0, f64::max);
    let constraints = model.constraints();
    let k = match leaf {
        Some(k) => k as usize,
        None => {
            constraints
                .iter()
                .enumerate()
                .filter(|(_, c)| distance(&c.rgb) <= c.radius)
                .min_by(|(_, a), (_, b)| distance(&a.rgb).total_cmp(&distance(&b.rgb)))?
                .0
        }
    };
    let c = constraints.get(k)?;
    let stored = c.representation.spectrum().ok()?;
    let near = NearConstraint {
        index: k as u32,
        name: c.name.clone(),
        rgb_linear: c.rgb,
        distance: distance(&c.rgb),
        radius: c.radius,
        in_leaf: leaf.is_some(),
    };
    Some((near, stored))
}

/// Every method's colour under `light`, and the ΔE2000 of each pair.
fn under_light(light: &Illuminant, spectra: &[(Method, Samples)]) -> UnderLight {
    let judge = Colorimeter::new(light);
    let display = Relight::new(light);
    let labs: Vec<Lab> = spectra.iter().map(|(_, s)| judge.lab(s)).collect();
    let swatches = spectra
        .iter()
        .zip(&labs)
        .map(|((method, s), lab)| {
            let linear = display.linear(&s.map(|v| v as f32));
            Swatch {
                method: *method,
                lab: (*lab).into(),
                srgb: linear.map(|v| srgb_encode(v.clamp(0.0, 1.0))),
                clipped: linear
                    .iter()
                    .any(|&v| !(-CLIP_TOLERANCE..=1.0 + CLIP_TOLERANCE).contains(&v)),
            }
        })
        .collect();
    let mut differences = Vec::new();
    for i in 0..spectra.len() {
        for j in i + 1..spectra.len() {
            differences.push(MethodDifference {
                a: spectra[i].0,
                b: spectra[j].0,
                delta_e2000: delta_e2000(labs[i], labs[j]),
            });
        }
    }
    UnderLight {
        illuminant: light.name.to_string(),
        swatches,
        differences,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn illuminant_lists_are_checked_and_deduplicated() {
        let names =
            |t: &str| parse_illuminants(t).map(|v| v.iter().map(|l| l.name).collect::<Vec<_>>());
        assert_eq!(names("D65, FL11,F11,A").ok(), Some(vec!["D65", "F11", "A"]));
        for bad in ["", "D65,,A", "D65,moon"] {
            let e = parse_illuminants(bad)
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default();
            assert!(e.contains("illuminants["), "{bad}: {e}");
        }
        let nine = "D65,D50,E,A,F1,F2,F3,F4,F5";
        assert!(parse_illuminants(nine).is_err());
    }

    #[test]
    fn a_white_light_shows_the_same_colour_for_every_identical_spectrum() {
        let grey: Samples = [0.5; N_SAMPLES];
        let spectra = [(Method::Model, grey), (Method::Sigmoid, grey)];
        let under = under_light(&Illuminant::d65(), &spectra);
        assert_eq!(under.differences.len(), 1);
        assert!(under.differences[0].delta_e2000 < 1e-9);
        let s = &under.swatches[0];
        // A flat 50 % reflectance under D65 is mid grey on the display: sRGB(0.5) ≈ 0.735.
        for c in s.srgb {
            assert!((c - srgb_encode(0.5)).abs() < 2e-3, "{:?}", s.srgb);
        }
        assert!(!s.clipped);
        assert!((s.lab.a.abs() + s.lab.b.abs()) < 1e-6);
    }
}
