//! `uplift fit`: fit a model and save it.

use super::{load_constraints, StageBars};
use crate::Failure;
use anyhow::{anyhow, Context};
use clap::Args;
use octree::colour::Gamut;
use octree::fit::FitOptions;
use octree::model::{FitConfig, Model};
use std::path::PathBuf;

/// Options of `uplift fit`.
#[derive(Args)]
pub struct FitArgs {
    /// Where to write the model.
    #[arg(long)]
    out: PathBuf,
    /// Depth of the regular base grid (2^depth cells per axis).
    #[arg(long, default_value_t = 5)]
    depth: u32,
    /// RGB primaries of the cube: srgb, p3 or rec2020.
    #[arg(long, default_value = "srgb")]
    gamut: String,
    /// Vertex fitting threshold: Euclidean distance in linear RGB.
    #[arg(long, default_value_t = 1e-6)]
    threshold: f64,
    /// Built-in constraint sets (munsell, tcs, ces); repeatable.
    #[arg(long)]
    atlas: Vec<String>,
    /// Constraint files (CSV, ART text, CxF3); repeatable.
    #[arg(long, num_args = 1..)]
    constraints: Vec<PathBuf>,
    /// Of true metamers, keep these names (else the first in input order).
    #[arg(long)]
    prefer: Vec<String>,
    /// Largest influence radius of a constraint (linear RGB).
    #[arg(long, default_value_t = 1.0 / 16.0)]
    influence: f64,
    /// Sufficient-coefficient threshold: worst ΔE76 over all shipped illuminants.
    #[arg(long, default_value_t = 0.05)]
    coefficient_threshold: f64,
    /// Largest coefficient count tried before storing exact samples.
    #[arg(long, default_value_t = 31)]
    coefficient_cap: usize,
    /// Write the fit report as JSON here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// No progress bars.
    #[arg(long, short)]
    quiet: bool,
}

/// Runs `uplift fit`.
pub fn run(a: FitArgs) -> Result<(), Failure> {
    let gamut = Gamut::parse(&a.gamut).ok_or_else(|| Failure::input(anyhow!("unknown gamut {:?}: use srgb, p3 or rec2020", a.gamut)))?;
    let (constraints, reports) = load_constraints(&a.atlas, &a.constraints)?;
    let config = FitConfig {
        gamut,
        base_depth: a.depth,
        fit: FitOptions { threshold: a.threshold, ..Default::default() },
        coefficient_threshold: a.coefficient_threshold,
        coefficient_cap: a.coefficient_cap,
        influence: a.influence,
        prefer: a.prefer,
    };
    let bars = StageBars::new();
    let model = if a.quiet {
        Model::fit(&config, &constraints, &|_, _, _| {})
    } else {
        Model::fit(&config, &constraints, &|s, d, t| bars.update(s, d, t))
    };
    bars.finish();
    let mut model = model.map_err(|e| match e {
        octree::ModelError::Config(_) => Failure::input(e),
        other => Failure::from(other),
    })?;
    // Duplicates the readers merged belong in the model's own record.
    for r in &reports {
        for s in &r.skipped {
            if let Some(kept) = s.reason.strip_prefix("identical spectrum to ").and_then(|k| k.strip_suffix("; merged")) {
                model.report_mut().merged.push((s.entry.clone(), kept.to_string()));
            }
        }
    }
    let bytes = model.save(&a.out).with_context(|| format!("cannot write {}", a.out.display()))?;
    let s = model.summary();
    let r = &s.report;
    eprintln!(
        "fitted {} base points ({} above threshold {:.1e}, worst {:.2e}) in {:.2} s; constraints: {} given, {} kept, {} merged, {} rejected, {} metamers, {} 8-bit collisions",
        r.base_vertices, r.base_failures, config.fit.threshold, r.base_worst_distance, r.seconds,
        r.constraints_given, r.constraints_kept, r.merged.len(), r.rejected.len(), r.metamers.len(), r.rounding_collisions.len()
    );
    for m in &r.metamers {
        eprintln!("  true metamers: kept {}, dropped {} (rgb distance {:.2e})", m.kept, m.dropped, m.distance);
    }
    for c in &r.rounding_collisions {
        eprintln!("  8-bit collision at {:?}: {} (honoured: {})", c.rgb8, c.names.join(", "), c.honoured);
    }
    if !a.quiet {
        for rej in &r.rejected {
            eprintln!("  rejected {}: {}", rej.name, rej.reason);
        }
    }
    eprintln!(
        "tree: {} nodes, {} leaves, {} vertices; file {} bytes ({}), {} MB of cached spectra when loaded",
        s.nodes, s.leaves, s.vertices, bytes, a.out.display(), s.bytes.cached_spectra / 1_000_000
    );
    if let Some(path) = &a.report {
        let mut v = serde_json::to_value(&s)?;
        v["file_bytes"] = bytes.into();
        v["readers"] = serde_json::to_value(&reports)?;
        std::fs::write(path, serde_json::to_string_pretty(&v)?).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}
