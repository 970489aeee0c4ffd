//! `uplift inspect`: a model's parameters, counts and sizes as JSON.

use crate::failure::Failure;
use crate::terminal::say;
use anyhow::Context;
use std::path::Path;
use uplift_model::model::Model;

/// `uplift inspect MODEL`: the summary as JSON.
pub fn run(path: &Path) -> Result<(), Failure> {
    let bytes = std::fs::metadata(path)
        .with_context(|| format!("cannot read {}", path.display()))?
        .len();
    let model = Model::load(path)
        .with_context(|| format!("cannot load model {}", path.display()))
        .map_err(Failure::input)?;
    let mut v = serde_json::to_value(model.summary())?;
    v["file"] = serde_json::json!({
        "path": path.display().to_string(),
        "bytes": bytes,
        // Whether the file holds what loading builds (`uplift fit --with-cache`), and so
        // whether loading read it (the vertex cache in place from the mapped file).
        "tables_from_file": model.cache_from_file(),
        "cache_mapped": model.cache_mapped(),
    });
    say(&serde_json::to_string_pretty(&v)?)
}
