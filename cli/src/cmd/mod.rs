//! The subcommands, and what they share: loading models and constraint sets, progress bars.

pub mod eval;
pub mod fit;
pub mod query;
pub mod remote;
pub mod texture;

use crate::Failure;
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use uplift_durable::cache::{cache_dir, load_or_make};
use uplift_formats::defaults::{default_model_file_name, fit_default_model};
use uplift_formats::{builtin, merge, read_path, Constraint, ReadReport};
use uplift_model::model::{Model, Stage};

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
                |m, p| Ok(m.save(p).map(drop)?),
            )?;
            bar.finish();
            if fitted {
                eprintln!("uplift: fitted the default model into {}", path.display());
            }
            Ok(model)
        }
    }
}

/// Reads built-in atlases and constraint files, merges them, and prints each reader's report
/// (read, skipped and why) on standard error: never silently.
pub fn load_constraints(
    atlases: &[String],
    files: &[PathBuf],
    quiet: bool,
) -> Result<(Vec<Constraint>, Vec<ReadReport>), Failure> {
    let mut sets = vec![];
    for a in atlases {
        sets.push(builtin(a).map_err(Failure::input)?);
    }
    for f in files {
        sets.push(read_path(f).map_err(Failure::input)?);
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
    Ok((all, reports))
}

/// `uplift inspect MODEL`: the summary as JSON.
pub fn inspect(path: &Path) -> Result<(), Failure> {
    let bytes = std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let model = Model::from_bytes(&bytes)
        .with_context(|| format!("cannot load model {}", path.display()))
        .map_err(Failure::input)?;
    let mut v = serde_json::to_value(model.summary())?;
    v["file"] = serde_json::json!({ "path": path.display().to_string(), "bytes": bytes.len() });
    say(&serde_json::to_string_pretty(&v)?)
}

/// Writes a line to standard output, reporting (rather than panicking on) a closed pipe.
pub fn say(text: &str) -> Result<(), Failure> {
    use std::io::Write;
    writeln!(std::io::stdout().lock(), "{text}")?;
    Ok(())
}

/// One progress bar per fitting stage, on standard error.
pub struct StageBars {
    current: Mutex<Option<(Stage, ProgressBar)>>,
}

impl StageBars {
    /// No bar until the first update.
    pub fn new() -> StageBars {
        StageBars {
            current: Mutex::new(None),
        }
    }

    /// Moves the bar of `stage` to `done` of `total`, starting a new bar when the stage changes.
    pub fn update(&self, stage: Stage, done: usize, total: usize) {
        let Ok(mut cur) = self.current.lock() else {
            return;
        };
        if cur.as_ref().map(|c| c.0) != Some(stage) {
            if let Some((_, b)) = cur.take() {
                b.finish();
            }
            let label = match stage {
                Stage::Base => "base grid   ",
                Stage::Constraints => "constraints ",
                Stage::Tree => "tree        ",
            };
            let bar = ProgressBar::new(total as u64);
            let style = ProgressStyle::with_template(
                "{prefix} [{bar:40}] {pos}/{len} {elapsed_precise} eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> ");
            bar.set_style(style);
            bar.set_prefix(label);
            *cur = Some((stage, bar));
        }
        if let Some((_, b)) = cur.as_ref() {
            b.set_length(total as u64);
            b.set_position(done as u64);
        }
    }

    /// Finishes the last bar.
    pub fn finish(&self) {
        if let Ok(mut cur) = self.current.lock() {
            if let Some((_, b)) = cur.take() {
                b.finish();
            }
        }
    }
}
