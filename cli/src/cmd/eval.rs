//! `uplift eval`: the measurements of [`uplift_eval`] on a model, as a table or JSON.

use crate::failure::Failure;
use crate::inputs::{load_constraints, load_model};
use crate::terminal::say;
use anyhow::anyhow;
use clap::Args;
use std::path::PathBuf;
use uplift_eval::{
    continuity, in_gamut_targets, reproduction, robustness, round_trip, Neighbourhood, Uplifter,
};
use uplift_sigmoid::SigmoidTable;
use uplift_spectral::colour::{Colorimeter, Illuminant};
use uplift_spectral::colour::{Gamut, RgbSpace};

/// Options of `uplift eval`.
#[derive(Args)]
pub struct EvalArgs {
    /// Model file; the embedded default when omitted.
    #[arg(long)]
    model: Option<PathBuf>,
    /// Illuminants for constraint reproduction, comma-separated, or `all` (every shipped one).
    #[arg(long, default_value = "all")]
    illuminants: String,
    /// Illuminant of the continuity walk.
    #[arg(long, default_value = "FL11")]
    continuity_illuminant: String,
    /// Illuminant of the robustness figures (queries next to each constraint).
    #[arg(long, default_value = "FL11")]
    robustness_illuminant: String,
    /// Random linear RGB values for the D65 round trip.
    #[arg(long, default_value_t = 5000)]
    samples: usize,
    /// Random lines for the continuity walk (steps of 1/1024).
    #[arg(long, default_value_t = 200)]
    lines: usize,
    /// Seed of the random samples and lines.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Built-in constraint sets to check reproduction of; repeatable.
    #[arg(long)]
    atlas: Vec<String>,
    /// Constraint files to check reproduction of; repeatable.
    #[arg(long, num_args = 1..)]
    constraints: Vec<PathBuf>,
    /// Measure the Jakob–Hanika sigmoid table of this resolution (fitted now) instead of a model.
    #[arg(long, conflicts_with = "model")]
    sigmoid: Option<usize>,
    /// Print JSON instead of a table.
    #[arg(long)]
    json: bool,
}

fn illuminants(list: &str) -> Result<Vec<Illuminant>, Failure> {
    if list.eq_ignore_ascii_case("all") {
        return Ok(Illuminant::all());
    }
    list.split(',')
        .map(|n| Illuminant::by_name(n.trim()).map_err(Failure::input))
        .collect()
}

/// Runs `uplift eval`.
pub fn run(a: EvalArgs) -> Result<(), Failure> {
    let judges: Vec<Colorimeter> = illuminants(&a.illuminants)?
        .iter()
        .map(Colorimeter::new)
        .collect();
    let walk =
        Colorimeter::new(&Illuminant::by_name(&a.continuity_illuminant).map_err(Failure::input)?);
    let near =
        Colorimeter::new(&Illuminant::by_name(&a.robustness_illuminant).map_err(Failure::input)?);
    if a.samples == 0 || a.lines == 0 {
        return Err(Failure::input(anyhow!(
            "--samples and --lines must be positive"
        )));
    }
    // Sigmoid tables are sRGB; a model brings its own gamut.
    let (model, table, space);
    let uplifter: &dyn Uplifter = match a.sigmoid {
        Some(res) if !(2..=256).contains(&res) => {
            return Err(Failure::input(anyhow!(
                "--sigmoid resolution {res} must be within 2..=256"
            )))
        }
        Some(res) => {
            space = RgbSpace::shared(Gamut::Srgb);
            table = SigmoidTable::fit(&space, res);
            &table
        }
        None => {
            model = load_model(a.model.as_deref())?;
            space = RgbSpace::shared(model.space().gamut);
            &model
        }
    };
    let space = &*space;
    let rt = round_trip(uplifter, space, a.samples, a.seed);
    let cont = continuity(uplifter, &walk, a.lines, 1.0 / 1024.0, a.seed + 1);

    let constraints = load_constraints(
        &a.atlas,
        &a.constraints,
        uplift_formats::Extrapolate::default(),
        None,
        false,
    )?
    .constraints;
    let targets = in_gamut_targets(space, &constraints);
    let outside = constraints.len() - targets.len();
    let (repro, robust) = if targets.is_empty() {
        (vec![], None)
    } else {
        (
            reproduction(uplifter, &targets, &judges),
            Some(robustness(uplifter, space, &targets, &near, a.seed + 2)),
        )
    };

    if a.json {
        let v = serde_json::json!({
            "round_trip_d65": rt,
            "continuity": cont,
            "constraints": { "in_gamut": targets.len(), "outside_gamut": outside, "reproduction": repro, "robustness": robust },
        });
        return say(&serde_json::to_string_pretty(&v)?);
    }
    let d = &rt.delta_e2000;
    say(&format!(
        "D65 round trip over {} random linear RGB: CIEDE2000 avg {:.2e}  p99 {:.2e}  max {:.2e}",
        d.count, d.avg, d.p99, d.max
    ))?;
    say(&format!(
        "reflectance range [{:.4}, {:.4}], spectra out of [0, 1]: {}",
        rt.min_reflectance, rt.max_reflectance, rt.out_of_bounds
    ))?;
    let c = &cont.delta_e2000;
    say(&format!(
        "continuity under {} ({} steps of 1/1024 on {} lines): CIEDE2000 max {:.3}  p99.9 {:.3}  p99 {:.3}  (worst near rgb {:.4} {:.4} {:.4})",
        cont.illuminant, c.count, a.lines, c.max, c.p999, c.p99, cont.worst_at[0], cont.worst_at[1], cont.worst_at[2]
    ))?;
    if !repro.is_empty() {
        say(&format!(
            "constraint reproduction: {} in gamut ({} outside left out)",
            targets.len(),
            outside
        ))?;
        say(&format!(
            "{:<10} {:>8} {:>8} {:>8} {:>5} | {:>8} {:>8} | 8-bit {:>7} {:>7} {:>5} | worst",
            "illum", "dE76avg", "p99", "max", ">1", "dE00avg", "max", "dE76avg", "max", ">1"
        ))?;
        let mut worst = ("", 0.0);
        for r in &repro {
            let (e, q) = (&r.delta_e76, &r.delta_e76_8bit);
            say(&format!(
                "{:<10} {:>8.4} {:>8.4} {:>8.4} {:>5} | {:>8.4} {:>8.4} |       {:>7.3} {:>7.3} {:>5} | {}",
                r.illuminant, e.avg, e.p99, e.max, e.above_1, r.delta_e2000.avg, r.delta_e2000.max, q.avg, q.max, q.above_1, r.worst
            ))?;
            if e.max > worst.1 {
                worst = (&r.illuminant, e.max);
            }
        }
        say(&format!(
            "worst illuminant (exact, ΔE76 max): {} {:.4}",
            worst.0, worst.1
        ))?;
    }
    if let Some(r) = &robust {
        say(&format!(
            "robustness under {}: ΔE76 of queries next to each constraint, against its measurement and against its own metameric family at the queried RGB (near max: over queries within half the distance to the nearest other constraint)",
            r.illuminant
        ))?;
        say(&format!(
            "{:<30} | {:>8} {:>8} {:>8} {:>5} | {:>8} {:>8} {:>8} {:>5} | {:>9} | worst against own family",
            "query", "meas avg", "p99", "max", ">1", "own avg", "p99", "max", ">1", "near max"
        ))?;
        let row = |n: &Neighbourhood| {
            let (m, f) = (&n.vs_measured, &n.vs_own_family);
            format!(
                "{:<30} | {:>8.4} {:>8.4} {:>8.4} {:>5} | {:>8.4} {:>8.4} {:>8.4} {:>5} | {:>9.4} | {}",
                n.query, m.avg, m.p99, m.max, m.above_1, f.avg, f.p99, f.max, f.above_1, n.vs_own_family_nearer.max, n.worst
            )
        };
        for (_, n) in &r.offsets {
            say(&row(n))?;
        }
        say(&row(&r.texel_decoded))?;
        say(&row(&r.texel_srgb8))?;
    }
    Ok(())
}
