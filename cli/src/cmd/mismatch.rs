//! `uplift mismatch`: how far a colour can move under another light. Prints the metamer mismatch
//! region of an RGB (its extent, and where this model's and the sigmoid baseline's answers lie in
//! it), or the whole boundary as JSON; `--plot` draws it.

use crate::failure::Failure;
use crate::inputs::load_model;
use crate::plot::plot_mismatch;
use crate::terminal::say;
use anyhow::anyhow;
use clap::Args;
use std::path::PathBuf;
use uplift_appearance::DEFAULT_DIRECTIONS;
use uplift_model::model::{MismatchError, RgbInput};
use uplift_spectral::colour::{Encoding, Illuminant, RgbForm};

/// Options of `uplift mismatch`.
#[derive(Args)]
pub struct MismatchArgs {
    /// Model file; the embedded default (Munsell-constrained sRGB) when omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    /// The colour: three numbers.
    #[arg(long, num_args = 3, value_names = ["R", "G", "B"], allow_negative_numbers = true)]
    rgb: Vec<f64>,
    /// How the numbers are encoded: srgb, linear, or srgb8 (0–255).
    #[arg(long, default_value = "srgb")]
    encoding: String,
    /// The second light (F11, LED-B3, A, … any illuminant the project ships).
    #[arg(long)]
    under: String,
    /// Directions to sample the boundary in.
    #[arg(long, default_value_t = DEFAULT_DIRECTIONS)]
    directions: usize,
    /// Print the whole report as JSON (boundary with reflectances, answers, extent).
    #[arg(long)]
    json: bool,
    /// Draw the region's a*b* projection and L* range, the two answers marked, as SVG here.
    #[arg(long)]
    plot: Option<PathBuf>,
}

/// Runs `uplift mismatch`.
pub fn run(a: MismatchArgs) -> Result<(), Failure> {
    let light = Illuminant::by_name(&a.under).map_err(Failure::input)?;
    let rgb: [f64; 3] = a
        .rgb
        .as_slice()
        .try_into()
        .map_err(|_| Failure::input(anyhow!("--rgb takes three numbers")))?;
    let srgb8 = a.encoding.eq_ignore_ascii_case("srgb8");
    if !srgb8 && Encoding::parse(&a.encoding).is_none() {
        return Err(Failure::input(anyhow!(
            "unknown encoding {:?}: use srgb, linear or srgb8",
            a.encoding
        )));
    }
    let model = load_model(a.model.as_deref())?;
    let form = if srgb8 {
        RgbForm::Srgb8
    } else {
        RgbForm::Fractions(
            Encoding::parse_for(&a.encoding, model.data().config.gamut)
                .map_err(|e| Failure::input(anyhow!(e)))?,
        )
    };
    let input = RgbInput::from_form(rgb, form).map_err(Failure::input)?;
    let report = model
        .mismatch(input, &light, a.directions)
        .map_err(|e| match e {
            MismatchError::Query(_) | MismatchError::Region(_) => Failure::input(e),
        })?;
    if let Some(path) = &a.plot {
        plot_mismatch(&report, path).map_err(|e| anyhow!("cannot draw {}: {e}", path.display()))?;
    }
    if a.json {
        return say(&serde_json::to_string_pretty(&report)?);
    }
    let e = report.extent;
    let line = |name: &str, p: &uplift_model::model::Placed| {
        format!(
            "{name:<8} L*a*b* ({:6.2}, {:6.2}, {:6.2})  {}",
            p.lab.l,
            p.lab.a,
            p.lab.b,
            if p.inside {
                format!("inside (depth {:.2e})", p.margin)
            } else {
                format!("OUTSIDE by {:.2e}", -p.margin)
            }
        )
    };
    say(&format!(
        "mismatch region of linear RGB ({:.4}, {:.4}, {:.4}) under {}, {} directions:\n\
         L* {:.2} to {:.2}, a* {:.2} to {:.2}, b* {:.2} to {:.2}\n{}\n{}",
        report.rgb_linear[0],
        report.rgb_linear[1],
        report.rgb_linear[2],
        report.illuminant,
        report.directions,
        e.l[0],
        e.l[1],
        e.a[0],
        e.a[1],
        e.b[0],
        e.b[1],
        line("model", &report.answer),
        line("sigmoid", &report.sigmoid),
    ))
}
