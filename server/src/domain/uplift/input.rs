//! Reading an uplift query: a JSON body or a query string into an [`UpliftBatch`], with every
//! value checked once, here, and errors that name the element (`rgb[3][1] = 1.2 lies outside
//! [0, 1]`).

use super::query::{UpliftBatch, UpliftError, UpliftLimits};
use serde::de::DeserializeOwned;
use uplift_api::{RgbForm, UpliftQuery, UpliftRequest, Wavelengths};
use uplift_model::model::RgbInput;
use uplift_spectral::spectrum::WavelengthGrid;

/// Decodes a JSON body: a value of the wrong shape is [`UpliftError::Invalid`], text that is no
/// JSON [`UpliftError::MalformedJson`].
pub fn json_body<T: DeserializeOwned>(body: &[u8]) -> Result<T, UpliftError> {
    serde_json::from_slice(body).map_err(|e| match e.classify() {
        serde_json::error::Category::Data => UpliftError::Invalid(e.to_string()),
        _ => UpliftError::MalformedJson(e.to_string()),
    })
}

/// The output grid a body asks for (the standard one when it names none).
pub fn body_grid(w: Option<Wavelengths>) -> Result<WavelengthGrid, UpliftError> {
    match w {
        None => Ok(WavelengthGrid::default()),
        Some(w) => WavelengthGrid::new(w.start, w.end, w.step)
            .map_err(|e| UpliftError::Invalid(format!("wavelengths: {e}"))),
    }
}

/// The output grid a query string asks for as `start:end:step` (the standard one when absent).
pub fn query_grid(w: Option<&str>) -> Result<WavelengthGrid, UpliftError> {
    match w {
        None => Ok(WavelengthGrid::default()),
        Some(w) => {
            WavelengthGrid::parse(w).map_err(|e| UpliftError::Invalid(format!("wavelengths: {e}")))
        }
    }
}

/// A query string's `r,g,b`: three numbers (not yet checked against an encoding or as radiance).
pub fn query_triple(rgb: &str) -> Result<[f64; 3], UpliftError> {
    let parts: Vec<&str> = rgb.split(',').collect();
    if parts.len() != 3 {
        return Err(UpliftError::Invalid(format!(
            "rgb must be 3 comma-separated numbers r,g,b; got {} value{} in {:?}",
            parts.len(),
            if parts.len() == 1 { "" } else { "s" },
            shorten(rgb)
        )));
    }
    let mut v = [0.0; 3];
    for (i, p) in parts.iter().enumerate() {
        v[i] = p.trim().parse::<f64>().map_err(|_| {
            UpliftError::Invalid(format!("rgb[{i}] = {:?} is not a number", shorten(p)))
        })?;
    }
    Ok(v)
}

/// Parses a JSON body into a checked job.
pub fn parse_body(body: &[u8], limits: &UpliftLimits) -> Result<UpliftBatch, UpliftError> {
    let req: UpliftRequest = json_body(body)?;
    let batch = UpliftBatch {
        rgb: req.rgb,
        encoding: req.encoding,
        grid: body_grid(req.wavelengths)?,
    };
    check(&batch, limits, true)?;
    Ok(batch)
}

/// Builds a checked single-colour job from the query string's fields.
pub fn parse_query(q: UpliftQuery, limits: &UpliftLimits) -> Result<UpliftBatch, UpliftError> {
    let rgb = query_triple(&q.rgb)?;
    let grid = query_grid(q.wavelengths.as_deref())?;
    let batch = UpliftBatch {
        rgb: vec![rgb],
        encoding: q.encoding.unwrap_or_default(),
        grid,
    };
    check(&batch, limits, false)?;
    Ok(batch)
}

/// One colour of a query string (`rgb` and its `encoding`), checked, as a model input: what the
/// single-colour routes beside `uplift` (mismatch, compare) take.
pub fn parse_colour(
    rgb: String,
    encoding: Option<RgbForm>,
    limits: &UpliftLimits,
) -> Result<RgbInput, UpliftError> {
    let batch = parse_query(
        UpliftQuery {
            rgb,
            encoding,
            wavelengths: None,
        },
        limits,
    )?;
    RgbInput::from_form(batch.rgb[0], batch.encoding)
        .map_err(|e| UpliftError::Invalid(e.to_string()))
}

fn shorten(s: &str) -> String {
    if s.chars().count() <= 40 {
        s.to_string()
    } else {
        s.chars().take(40).chain("…".chars()).collect()
    }
}

/// Refuses `n` values (named `what`: "colours", "radiances") or `n × wavelengths` samples past
/// the limits.
pub fn check_size(
    n: usize,
    wavelengths: usize,
    limits: &UpliftLimits,
    what: &str,
) -> Result<(), UpliftError> {
    if n > limits.max_colours {
        return Err(UpliftError::TooManyColours(format!(
            "rgb has {n} {what}; at most {} are allowed per request (--max-colours)",
            limits.max_colours
        )));
    }
    let samples = n.saturating_mul(wavelengths);
    if samples > limits.max_samples() {
        return Err(UpliftError::TooManyColours(format!(
            "{n} {what} × {wavelengths} wavelengths = {samples} samples; at most {} are allowed per request (--max-colours × 81)",
            limits.max_samples()
        )));
    }
    Ok(())
}

/// Checks sizes and every value; `in_body` selects `rgb[i][j]` (body) or `rgb[j]` (query) naming.
pub fn check(batch: &UpliftBatch, limits: &UpliftLimits, in_body: bool) -> Result<(), UpliftError> {
    check_size(batch.rgb.len(), batch.grid.len(), limits, "colours")?;
    let name = |i: usize, j: usize| {
        if in_body {
            format!("rgb[{i}][{j}]")
        } else {
            format!("rgb[{j}]")
        }
    };
    for (i, c) in batch.rgb.iter().enumerate() {
        for (j, &v) in c.iter().enumerate() {
            if batch.encoding.admits(v) {
                continue;
            }
            let what = if !v.is_finite() {
                "is not a finite number".to_string()
            } else if batch.encoding == RgbForm::Srgb8 {
                "is not an integer in 0..=255 (encoding srgb8)".to_string()
            } else {
                "lies outside [0, 1]".to_string()
            };
            return Err(UpliftError::Invalid(format!("{} = {v} {what}", name(i, j))));
        }
    }
    Ok(())
}
