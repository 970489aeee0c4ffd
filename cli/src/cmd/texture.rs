//! `uplift texture IN… --out DIR`: the local texture pipeline of [`uplift_texture`] (the one the
//! service's jobs run), one texture after another, with a progress bar each.
//!
//! Per texture it writes `<stem>.spectral.exr` (the Fichet–Pacanowski–Wilkie spectral layout),
//! `<stem>.<ILLUMINANT>.png` previews and, with `--heatmap`, `<stem>.delta-e2000-<ILLUMINANT>.png`,
//! and prints a summary line (or, with `--json`, a JSON array of reports). A texture that fails
//! does not stop the others; the exit code is then 2 when the failure was the input's (junk,
//! unsupported, too large) and 1 otherwise.

use crate::failure::Failure;
use crate::inputs::load_model;
use crate::terminal::say;
use anyhow::anyhow;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use uplift_model::model::Model;
use uplift_spectral::colour::Encoding;
use uplift_spectral::spectrum::WavelengthGrid;
use uplift_texture::{
    estimate, process_texture, ExrCompression, TextureError, TextureOptions, TextureReport,
    DEFAULT_MAX_PIXELS,
};

/// Options of `uplift texture`.
#[derive(Args)]
pub struct TextureArgs {
    /// Input textures: PNG (8/16-bit), TIFF, JPEG, OpenEXR (R, G, B, optional A).
    #[arg(required = true, num_args = 1..)]
    inputs: Vec<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Model file; the embedded default (Munsell-constrained sRGB) when omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Input encoding, srgb or linear; by default by format (PNG/TIFF/JPEG sRGB, EXR linear).
    #[arg(long)]
    encoding: Option<String>,
    /// Bands of the spectral EXR as start:end:step (nm, within 380–780).
    #[arg(long, default_value = "380:780:5")]
    wavelengths: String,
    /// Sample type of the EXR's channels: half (16-bit float, the default for reflectance) or
    /// float (32-bit; always for an emission model).
    #[arg(long)]
    pixel_type: Option<String>,
    /// The same as `--pixel-type float`.
    #[arg(long)]
    float: bool,
    /// Preview illuminants, comma-separated (FL11 and F11 both accepted), or `none`.
    #[arg(long, default_value = "D65,FL11,A")]
    preview: String,
    /// Also write a CIEDE2000 heat map against the sigmoid uplift under this illuminant.
    #[arg(long)]
    heatmap: Option<String>,
    /// Resolution of the sigmoid table fitted for the heat map (2–64; 64 takes ~10 s).
    #[arg(long, default_value_t = uplift_texture::DEFAULT_HEATMAP_RES)]
    heatmap_res: usize,
    /// Compression of the spectral EXR: zip, piz, zips, rle or none (all lossless; PIZ files
    /// are about 3% smaller, ZIP is faster to write).
    #[arg(long, default_value = "zip")]
    compression: String,
    /// Write the spectral EXR as 64 × 64 tiles with mip levels (2 × 2 box averages of the
    /// spectra), for renderers that want them.
    #[arg(long)]
    tiled: bool,
    /// Do not write the spectral EXR (previews and heat map only).
    #[arg(long)]
    no_exr: bool,
    /// Largest texture accepted, in pixels (checked on the header, before decoding).
    #[arg(long, default_value_t = DEFAULT_MAX_PIXELS)]
    max_pixels: u64,
    /// Skip the fsync of each output before it is renamed into place (faster, less durable).
    #[arg(long)]
    no_sync: bool,
    /// Rows per strip of the encode pass (rounded up to whole EXR blocks); by default about
    /// 96 MB of EXR samples. Outputs do not depend on it.
    #[arg(long)]
    strip_rows: Option<usize>,
    /// Print each output's estimated size and the estimated time (measured on a few sampled
    /// strips), and write nothing.
    #[arg(long)]
    dry_run: bool,
    /// Print a JSON array of reports instead of summary lines.
    #[arg(long)]
    json: bool,
}

fn options(a: &TextureArgs) -> Result<TextureOptions, Failure> {
    let encoding = match &a.encoding {
        None => None,
        Some(e) => Some(Encoding::parse(e).ok_or_else(|| {
            Failure::input(anyhow!(
                "unknown encoding {e:?}: use srgb or linear (or an OCIO colour space name such as srgb_texture or lin_rec709)"
            ))
        })?),
    };
    let wavelengths = WavelengthGrid::parse(&a.wavelengths).map_err(Failure::input)?;
    let compression = ExrCompression::parse(&a.compression).ok_or_else(|| {
        Failure::input(anyhow!(
            "unknown compression {:?}: use piz, zip, zips, rle or none",
            a.compression
        ))
    })?;
    let half = match a
        .pixel_type
        .as_deref()
        .unwrap_or("half")
        .to_ascii_lowercase()
        .as_str()
    {
        _ if a.float => false,
        "half" | "f16" => true,
        "float" | "f32" => false,
        other => {
            return Err(Failure::input(anyhow!(
                "unknown pixel type {other:?}: use half or float"
            )))
        }
    };
    let previews = if a.preview.trim().is_empty() || a.preview.eq_ignore_ascii_case("none") {
        vec![]
    } else {
        a.preview.split(',').map(|s| s.trim().to_string()).collect()
    };
    let opts = TextureOptions {
        encoding,
        wavelengths,
        half,
        compression,
        tiled: a.tiled,
        previews,
        heatmap: a.heatmap.clone(),
        heatmap_res: a.heatmap_res,
        spectral_exr: !a.no_exr,
        max_pixels: a.max_pixels,
        durable: !a.no_sync,
        strip_rows: a.strip_rows,
        ..TextureOptions::default()
    };
    opts.validate().map_err(Failure::input)?;
    Ok(opts)
}

fn summary(r: &TextureReport) -> String {
    let t = &r.timings;
    let mut line = format!(
        "{}: {}×{} ({} px, {}-bit {}{}), {} distinct colours, {} constrained texels",
        r.input,
        r.width,
        r.height,
        r.pixels,
        r.bits,
        r.format.name(),
        if r.alpha { " +alpha" } else { "" },
        r.distinct_colours,
        r.constrained_texels,
    );
    if r.clamped_texels > 0 {
        line += &format!(", {} clamped texels", r.clamped_texels);
    }
    if let Some(h) = &r.heatmap {
        line += &format!(
            ", ΔE2000 vs sigmoid under {}: mean {:.3}, max {:.3}",
            h.illuminant, h.mean, h.max
        );
    }
    line += &format!(
        "; decode {:.2} s, distinct {:.2} s, uplift {:.2} s, encode {:.2} s → ",
        t.decode_s, t.distinct_s, t.uplift_s, t.encode_s
    );
    let outs: Vec<String> = r.outputs.iter().map(|o| o.display().to_string()).collect();
    line + &outs.join(", ")
}

/// Megabytes with one decimal.
fn mb(bytes: u64) -> String {
    format!("{:.1} MB", bytes as f64 / 1e6)
}

/// `--dry-run`: the estimate of each texture, nothing written.
fn dry_run(a: &TextureArgs, opts: &TextureOptions, model: &Model) -> Result<(), Failure> {
    let never = AtomicBool::new(false);
    let mut all = vec![];
    for input in &a.inputs {
        let name = input.display().to_string();
        let bytes = std::fs::read(input).map_err(|e| Failure::input(anyhow!("{name}: {e}")))?;
        let e = estimate(model, &bytes, &name, opts, &never)
            .map_err(|e| failure(&e, anyhow!("{e}")))?;
        if !a.json {
            let outs: Vec<String> = e
                .outputs
                .iter()
                .map(|(n, b)| format!("{} ≈ {}", a.out.join(n).display(), mb(*b)))
                .collect();
            say(&format!(
                "{name}: {}×{}, would write {} in about {:.1} s (measured on {} sampled rows): {}",
                e.width,
                e.height,
                mb(e.total_bytes()),
                e.seconds,
                e.sampled_rows,
                outs.join(", ")
            ))?;
        }
        all.push(e);
    }
    if a.json {
        say(&serde_json::to_string_pretty(&all)?)?;
    }
    Ok(())
}

/// Runs `uplift texture`.
pub fn run(a: TextureArgs) -> Result<(), Failure> {
    if let Some(model) = crate::cmd::emission::load_if_emission(a.model.as_deref())? {
        return emission(&a, &model);
    }
    let opts = options(&a)?;
    let model = load_model(a.model.as_deref())?;
    if let Some(e) = &a.encoding {
        // An OCIO name must name the model's primaries (`lin_p3d65` texels are not sRGB's).
        Encoding::parse_for(e, model.data().config.gamut)
            .map_err(|why| Failure::input(anyhow!(why)))?;
    }
    if a.dry_run {
        return dry_run(&a, &opts, &model);
    }
    let never = AtomicBool::new(false);
    let mut reports = vec![];
    let mut first_error: Option<TextureError> = None;
    let mut failed = 0usize;
    let style =
        ProgressStyle::with_template("{prefix} [{bar:40}] {percent:>3}% {msg} {elapsed_precise}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
    for input in &a.inputs {
        let bar = ProgressBar::new(1000);
        bar.set_style(style.clone());
        bar.set_prefix(
            input
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
        );
        let progress = |stage: &str, f: f64| {
            bar.set_message(stage.to_string());
            bar.set_position((f.clamp(0.0, 1.0) * 1000.0) as u64);
        };
        let result = process_texture(&model, input, &a.out, &opts, &progress, &never);
        bar.finish_and_clear();
        match result {
            Ok(r) => {
                if !a.json {
                    say(&summary(&r))?;
                }
                reports.push(r);
            }
            Err(e) => {
                if a.inputs.len() > 1 {
                    eprintln!("uplift: error: {e}");
                }
                failed += 1;
                first_error.get_or_insert(e);
            }
        }
    }
    if a.json {
        say(&serde_json::to_string_pretty(&reports)?)?;
    }
    match first_error {
        None => Ok(()),
        Some(e) if a.inputs.len() == 1 => {
            let message = anyhow!("{e}");
            Err(failure(&e, message))
        }
        Some(e) => Err(failure(
            &e,
            anyhow!("{failed} of {} textures failed", a.inputs.len()),
        )),
    }
}

/// Exit code 2 when the (first) failure was the input's or the options', 1 otherwise.
fn failure(e: &TextureError, message: anyhow::Error) -> Failure {
    if e.is_input_error() {
        Failure::input(message)
    } else {
        Failure::from(message)
    }
}

/// `uplift texture` with an emission model: HDR OpenEXR radiance → emissive spectral EXR only;
/// the reflectance-only outputs are refused when asked for, and samples are always float
/// (radiance exceeds what half floats hold).
fn emission(a: &TextureArgs, model: &uplift_emission::EmissionModel) -> Result<(), Failure> {
    let refused = [
        (a.heatmap.is_some(), "--heatmap"),
        (a.tiled, "--tiled"),
        (a.no_exr, "--no-exr"),
        (a.dry_run, "--dry-run"),
        (
            a.encoding
                .as_deref()
                .is_some_and(|e| Encoding::parse(e) != Some(Encoding::Linear)),
            "--encoding other than linear",
        ),
        (
            a.pixel_type
                .as_deref()
                .is_some_and(|p| !matches!(p.to_ascii_lowercase().as_str(), "float" | "f32")),
            "--pixel-type other than float",
        ),
    ];
    if let Some((_, flag)) = refused.iter().find(|(given, _)| *given) {
        return Err(Failure::input(anyhow!(
            "{flag} does not apply to an emission model (it writes one float spectral EXR per HDR input)"
        )));
    }
    let opts = crate::cmd::emission::texture_options(
        &a.wavelengths,
        &a.compression,
        a.max_pixels,
        a.no_sync,
    )?;
    crate::cmd::emission::texture(model, &a.inputs, &a.out, &opts, a.json)
}
