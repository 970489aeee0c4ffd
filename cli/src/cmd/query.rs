//! `uplift query`: `r g b` lines on standard input → one CSV line of reflectances each.
//!
//! Lines are read in chunks, uplifted in parallel and written in order, so a pipe of any length
//! streams in bounded memory. Blank lines and lines starting with `#` are skipped; anything else
//! that is not three numbers in `[0, 1]` (or `0..=255` for `srgb8`) stops the run with an error
//! naming the line, after the lines before it have been written.

use crate::failure::Failure;
use crate::inputs::load_model;
use anyhow::anyhow;
use clap::Args;
use rayon::prelude::*;
use std::io::{BufRead, BufWriter, Write};
use std::path::PathBuf;
use uplift_model::model::{Model, QueryError, RgbInput};
use uplift_spectral::colour::{Encoding, Gamut};
use uplift_spectral::spectrum::WavelengthGrid;

/// Options of `uplift query`.
#[derive(Args)]
pub struct QueryArgs {
    /// Model file; the embedded default (Munsell-constrained sRGB) when omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    /// How input values are encoded: srgb (the default), linear, or srgb8 (integers 0–255, 8-bit
    /// texels); OCIO colour space names (srgb_texture, lin_rec709, ACEScg, …) when they name the
    /// model's gamut. An emission model takes linear radiance only.
    #[arg(long)]
    encoding: Option<String>,
    /// Output wavelengths as start:end:step (nm, within 380–780).
    #[arg(long, default_value = "380:780:5")]
    wavelengths: String,
    /// Clamp values outside the valid range (with a count on standard error) instead of failing.
    #[arg(long)]
    clamp: bool,
    /// Print the wavelengths as a first CSV line.
    #[arg(long)]
    header: bool,
    /// Append two columns: `modelled` (1/0) and the constraint whose leaf answered (or empty);
    /// for an emission model, the luminance Y and the blend (`vertex:weight;…`).
    #[arg(long)]
    annotate: bool,
}

/// One answered line and what it says about the answer.
struct Answer {
    text: String,
    clamped: bool,
    modelled: bool,
}

#[derive(Clone, Copy)]
enum Input {
    Float(Encoding),
    Srgb8,
}

const CHUNK: usize = 16_384;

/// Runs `uplift query`.
pub fn run(a: QueryArgs) -> Result<(), Failure> {
    let grid = WavelengthGrid::parse(&a.wavelengths).map_err(Failure::input)?;
    if let Some(model) = crate::cmd::emission::load_if_emission(a.model.as_deref())? {
        let encoding = a.encoding.as_deref();
        return crate::cmd::emission::query(&model, encoding, &grid, a.header, a.annotate);
    }
    let encoding = a.encoding.as_deref().unwrap_or("srgb");
    let srgb8 = encoding.eq_ignore_ascii_case("srgb8");
    let bad_encoding = |e: String| Failure::input(anyhow!("{e} (or srgb8 for 8-bit texels)"));
    if !srgb8 && Encoding::parse(encoding).is_none() {
        // Before the model loads: a typo should not wait for a default model's fit.
        return Err(bad_encoding(
            Encoding::parse_for(encoding, Gamut::Srgb)
                .err()
                .unwrap_or_default(),
        ));
    }
    let model = load_model(a.model.as_deref())?;
    let input = if srgb8 {
        Input::Srgb8
    } else {
        Input::Float(
            Encoding::parse_for(encoding, model.data().config.gamut).map_err(bad_encoding)?,
        )
    };
    let stdin = std::io::stdin().lock();
    let mut out = BufWriter::with_capacity(1 << 20, std::io::stdout().lock());
    if a.header {
        let mut names: Vec<String> = grid.wavelengths().iter().map(|l| format!("{l}")).collect();
        if a.annotate {
            names.extend(["modelled".to_string(), "constraint".to_string()]);
        }
        writeln!(out, "{}", names.join(","))?;
    }
    let (mut clamped, mut outside) = (0usize, 0usize);
    let mut lines = stdin.lines().enumerate();
    loop {
        let mut chunk = Vec::with_capacity(CHUNK);
        for (i, line) in lines.by_ref() {
            let line =
                line.map_err(|e| Failure::input(anyhow!("line {}: cannot read: {e}", i + 1)))?;
            chunk.push((i + 1, line));
            if chunk.len() == CHUNK {
                break;
            }
        }
        if chunk.is_empty() {
            break;
        }
        let results: Vec<Result<Option<Answer>, String>> = chunk
            .par_iter()
            .map(|(n, l)| answer(&model, input, &grid, *n, l, a.clamp, a.annotate))
            .collect();
        for r in results {
            match r {
                Ok(Some(ans)) => {
                    clamped += ans.clamped as usize;
                    outside += !ans.modelled as usize;
                    out.write_all(ans.text.as_bytes())?;
                }
                Ok(None) => {}
                Err(msg) => {
                    out.flush()?;
                    return Err(Failure::input(anyhow!(msg)));
                }
            }
        }
    }
    out.flush()?;
    if clamped > 0 {
        eprintln!("uplift: warning: clamped {clamped} line(s) with values outside the valid range");
    }
    if outside > 0 {
        eprintln!("uplift: note: {outside} answer(s) lie outside this scene model's region (answered by a sigmoid fit)");
    }
    Ok(())
}

/// One input line → one CSV line (with newline), `None` for blank and comment lines.
fn answer(
    model: &Model,
    input: Input,
    grid: &WavelengthGrid,
    n: usize,
    line: &str,
    clamp: bool,
    annotate: bool,
) -> Result<Option<Answer>, String> {
    let Some(mut v) = crate::cmd::rgb_line::parse(line).map_err(|m| format!("line {n}: {m}"))?
    else {
        return Ok(None);
    };
    if v.iter().any(|c| c.is_nan()) {
        return Err(format!("line {n}: NaN is not a colour"));
    }
    let mut spectrum = [0f32; 81];
    let mut was_clamped = false;
    let hi = match input {
        Input::Srgb8 => 255.0,
        Input::Float(_) => 1.0,
    };
    for (c, name) in v.iter_mut().zip(["r", "g", "b"]) {
        if !(0.0..=hi).contains(c) {
            if !clamp {
                return Err(format!(
                    "line {n}: {name} = {c} lies outside [0, {hi}] (use --clamp to clamp)"
                ));
            }
            *c = c.clamp(0.0, hi);
            was_clamped = true;
        }
    }
    let rgb = match input {
        Input::Srgb8 => {
            if v.iter().any(|c| c.fract() != 0.0) {
                return Err(format!("line {n}: srgb8 values must be integers 0–255"));
            }
            RgbInput::Srgb8(v.map(|c| c as u8))
        }
        Input::Float(enc) => RgbInput::encoded(v, enc),
    };
    // The checked entry point the service, the texture pipeline and the bindings share.
    let hit = match model.query(rgb) {
        Ok(lookup) => {
            lookup.eval_grid(&mut spectrum);
            lookup.hit
        }
        Err(QueryError::Rgb(e)) => return Err(format!("line {n}: {e}")),
        Err(QueryError::Unmodelled(_)) => {
            return Err(format!("line {n}: {:?} lies outside the region this scene model covers (it was fitted with --outside error)", line.trim()))
        }
    };
    let mut values = Vec::with_capacity(grid.len());
    grid.resample_into(&spectrum, &mut values);
    let mut text = String::with_capacity(values.len() * 11);
    let mut buf = ryu::Buffer::new();
    for (i, x) in values.iter().enumerate() {
        if i > 0 {
            text.push(',');
        }
        text.push_str(buf.format(*x));
    }
    if annotate {
        text.push_str(if hit.modelled { ",1," } else { ",0," });
        if let Some(name) = hit.constraint.and_then(|k| model.constraint_name(k)) {
            text.push_str(&csv_field(name));
        }
    }
    text.push('\n');
    Ok(Some(Answer {
        text,
        clamped: was_clamped,
        modelled: hit.modelled,
    }))
}

/// A CSV field, quoted when it holds a comma, quote or newline.
fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}
