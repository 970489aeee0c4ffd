//! What the commands load: a model file or the embedded default, and constraint sets.

use crate::failure::Failure;
use crate::terminal::StageBars;
use anyhow::Context;
use std::path::{Path, PathBuf};
use uplift_appearance::Fallback;
use uplift_durable::cache::{cache_dir, load_or_make};
use uplift_formats::defaults::{default_model_file_name, fit_default_model, save_default_model};
use uplift_formats::{
    builtin, merge, read_appearance_set, read_path_with, Constraint, Extrapolate, ReadReport,
};
use uplift_model::model::{AppearanceRecord, Model};
use uplift_spectral::colour::{Gamut, RgbSpace};

/// Loads `path`, or the embedded default model (fitted and cached on first use) when `None`.
pub fn load_model(path: Option<&Path>) -> Result<Model, Failure> {
    match path {
        Some(p) => Model::load(p)
            .with_context(|| format!("cannot load model {}", p.display()))
            .map_err(Failure::input),
        None => {
            let bar = StageBars::new();
            let (model, path, fitted) = load_or_make(
                &cache_dir(),
                &default_model_file_name(),
                |p| Model::load(p).ok(),
                || fit_default_model(&|s, d, t| bar.update(s, d, t)),
                save_default_model,
            )?;
            bar.finish();
            if fitted {
                eprintln!("uplift: fitted the default model into {}", path.display());
            }
            Ok(model)
        }
    }
}

/// Reads built-in atlases, constraint files (extending short ranges as `extrapolate` says) and
/// appearance files (solving each appearance constraint), merges them, and prints each reader's
/// report (read, skipped and why) on standard error: never silently.
pub fn load_constraints(
    atlases: &[String],
    files: &[PathBuf],
    extrapolate: Extrapolate,
    appearance: Option<&Appearance>,
    quiet: bool,
) -> Result<Loaded, Failure> {
    let mut sets = vec![];
    for a in atlases {
        sets.push(builtin(a).map_err(Failure::input)?);
    }
    for f in files {
        sets.push(read_path_with(f, extrapolate).map_err(Failure::input)?);
    }
    let mut records = vec![];
    if let Some(app) = appearance {
        let space = RgbSpace::shared(app.gamut);
        for f in &app.files {
            let (set, r) = read_appearance_set(f, &space, app.fallback).map_err(Failure::input)?;
            sets.push(set);
            records.extend(r);
        }
    }
    let (all, reports) = merge(sets);
    // One summary line per source always (it counts what was skipped); the lines naming each
    // skipped entry only without --quiet.
    for r in &reports {
        eprintln!("{}", r.summary());
        if quiet {
            continue;
        }
        for s in &r.skipped {
            eprintln!("  skipped {}: {}", s.entry, s.reason);
        }
        for n in &r.notes {
            eprintln!("  note: {n}");
        }
    }
    Ok(Loaded {
        constraints: all,
        reports,
        appearance: records,
    })
}

/// Appearance files to read, and how to solve them.
pub struct Appearance {
    /// The files (CSV or JSON).
    pub files: Vec<PathBuf>,
    /// The model's gamut (their RGB is linear in it).
    pub gamut: Gamut,
    /// What to do with targets out of reach.
    pub fallback: Fallback,
}

/// The constraints read, merged, with each source's report and the appearance records.
pub struct Loaded {
    /// Every constraint, merged.
    pub constraints: Vec<Constraint>,
    /// One report per source.
    pub reports: Vec<ReadReport>,
    /// What each appearance constraint asked and got.
    pub appearance: Vec<AppearanceRecord>,
}
