//! `uplift query`: `r g b` lines on standard input → one CSV line of reflectances each.
//!
//! Lines are read in chunks, uplifted in parallel and written in order, so a pipe of any length
//! streams in bounded memory. Blank lines and lines starting with `#` are skipped; anything else
//! that is not three numbers in `[0, 1]` (or `0..=255` for `srgb8`) stops the run with an error
//! naming the line, after the lines before it have been written.

use super::load_model;
use crate::Failure;
use anyhow::anyhow;
use clap::Args;
use octree::colour::{check_rgb, Encoding};
use octree::model::Model;
use octree::spectrum::WavelengthGrid;
use rayon::prelude::*;
use std::io::{BufRead, BufWriter, Write};
use std::path::PathBuf;

/// Options of `uplift query`.
#[derive(Args)]
pub struct QueryArgs {
    /// Model file; the embedded default (Munsell-constrained sRGB) when omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    /// How input values are encoded: srgb, linear, or srgb8 (integers 0–255, 8-bit texels).
    #[arg(long, default_value = "srgb")]
    encoding: String,
    /// Output wavelengths as start:end:step (nm, within 380–780).
    #[arg(long, default_value = "380:780:5")]
    wavelengths: String,
    /// Clamp values outside the valid range (with a count on standard error) instead of failing.
    #[arg(long)]
    clamp: bool,
    /// Print the wavelengths as a first CSV line.
    #[arg(long)]
    header: bool,
}

#[derive(Clone, Copy)]
enum Input {
    Float(Encoding),
    Srgb8,
}

const CHUNK: usize = 16_384;

/// Runs `uplift query`.
pub fn run(a: QueryArgs) -> Result<(), Failure> {
    let input = match a.encoding.to_ascii_lowercase().as_str() {
        "srgb8" => Input::Srgb8,
        other => Input::Float(
            Encoding::parse(other).ok_or_else(|| Failure::input(anyhow!("unknown encoding {other:?}: use srgb, linear or srgb8")))?,
        ),
    };
    let grid = WavelengthGrid::parse(&a.wavelengths).map_err(Failure::input)?;
    let model = load_model(a.model.as_deref())?;
    let stdin = std::io::stdin().lock();
    let mut out = BufWriter::with_capacity(1 << 20, std::io::stdout().lock());
    if a.header {
        let w: Vec<String> = grid.wavelengths().iter().map(|l| format!("{l}")).collect();
        writeln!(out, "{}", w.join(","))?;
    }
    let mut clamped = 0usize;
    let mut lines = stdin.lines().enumerate();
    loop {
        let mut chunk = Vec::with_capacity(CHUNK);
        for (i, line) in lines.by_ref() {
            let line = line.map_err(|e| Failure::input(anyhow!("line {}: cannot read: {e}", i + 1)))?;
            chunk.push((i + 1, line));
            if chunk.len() == CHUNK {
                break;
            }
        }
        if chunk.is_empty() {
            break;
        }
        let results: Vec<Result<Option<(String, bool)>, String>> =
            chunk.par_iter().map(|(n, l)| answer(&model, input, &grid, *n, l, a.clamp)).collect();
        for r in results {
            match r {
                Ok(Some((text, was_clamped))) => {
                    clamped += was_clamped as usize;
                    out.write_all(text.as_bytes())?;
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
    Ok(())
}

/// One input line → one CSV line (with newline), `None` for blank and comment lines.
fn answer(model: &Model, input: Input, grid: &WavelengthGrid, n: usize, line: &str, clamp: bool) -> Result<Option<(String, bool)>, String> {
    let t = line.trim();
    if t.is_empty() || t.starts_with('#') {
        return Ok(None);
    }
    let fields: Vec<&str> = t.split(|c: char| c.is_whitespace() || c == ',').filter(|s| !s.is_empty()).collect();
    if fields.len() != 3 {
        return Err(format!("line {n}: expected 3 values `r g b`, found {}: {t:?}", fields.len()));
    }
    let mut v = [0f64; 3];
    for (slot, f) in v.iter_mut().zip(&fields) {
        *slot = f.parse::<f64>().map_err(|_| format!("line {n}: {f:?} is not a number"))?;
        if slot.is_nan() {
            return Err(format!("line {n}: NaN is not a colour"));
        }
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
                return Err(format!("line {n}: {name} = {c} lies outside [0, {hi}] (use --clamp to clamp)"));
            }
            *c = c.clamp(0.0, hi);
            was_clamped = true;
        }
    }
    match input {
        Input::Srgb8 => {
            if v.iter().any(|c| c.fract() != 0.0) {
                return Err(format!("line {n}: srgb8 values must be integers 0–255"));
            }
            model.uplift_srgb8(v.map(|c| c as u8), &mut spectrum);
        }
        Input::Float(enc) => {
            let lin = check_rgb(v.map(|c| enc.to_linear(c))).map_err(|e| format!("line {n}: {e}"))?;
            model.uplift(lin, &mut spectrum);
        }
    }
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
    text.push('\n');
    Ok(Some((text, was_clamped)))
}
