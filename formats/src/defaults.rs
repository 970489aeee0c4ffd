//! The embedded default model: sRGB, constrained by the measured Munsell matt atlas, fitted on
//! first use into a cache directory and reused afterwards.

use crate::{builtin, merge};
use std::path::{Path, PathBuf};
use uplift_model::model::{FitConfig, Model, ModelError, Progress, FORMAT_VERSION};

/// Why the default model could not be had.
#[derive(Debug, thiserror::Error)]
pub enum DefaultModelError {
    /// The built-in Munsell set could not be read.
    #[error("cannot read the built-in Munsell atlas: {0}")]
    Atlas(String),
    /// Fitting, loading or saving the model failed.
    #[error(transparent)]
    Model(#[from] ModelError),
    /// The cache directory could not be created.
    #[error("cache directory {path}: {source}")]
    Cache {
        /// The directory.
        path: String,
        /// The operating system's reason.
        source: std::io::Error,
    },
}

/// File name of the cached default model (changes with the file format).
pub fn default_model_file_name() -> String {
    format!("default-munsell-srgb-v{FORMAT_VERSION}.uplift")
}

/// Cache directory: `$UPLIFT_CACHE_DIR`, else `$XDG_CACHE_HOME/uplift`, else `~/.cache/uplift`,
/// else a folder in the system temporary directory.
pub fn cache_dir() -> PathBuf {
    if let Some(d) = std::env::var_os("UPLIFT_CACHE_DIR") {
        return PathBuf::from(d);
    }
    if let Some(d) = std::env::var_os("XDG_CACHE_HOME") {
        return PathBuf::from(d).join("uplift");
    }
    if let Some(h) = std::env::var_os("HOME") {
        return PathBuf::from(h).join(".cache").join("uplift");
    }
    std::env::temp_dir().join("uplift-cache")
}

/// Fits the default model (no caching).
pub fn fit_default_model(progress: Progress) -> Result<Model, DefaultModelError> {
    let (chips, report) =
        builtin("munsell").map_err(|e| DefaultModelError::Atlas(e.to_string()))?;
    let (chips, _) = merge(vec![(chips, report)]);
    Ok(Model::fit(&FitConfig::default(), &chips, progress)?)
}

/// Loads the default model from `dir`, fitting and caching it first when absent or unreadable.
/// Returns the model, its path, and whether it was fitted now.
pub fn default_model(
    dir: &Path,
    progress: Progress,
) -> Result<(Model, PathBuf, bool), DefaultModelError> {
    let path = dir.join(default_model_file_name());
    if let Ok(model) = Model::load(&path) {
        return Ok((model, path, false));
    }
    let model = fit_default_model(progress)?;
    std::fs::create_dir_all(dir).map_err(|e| DefaultModelError::Cache {
        path: dir.display().to_string(),
        source: e,
    })?;
    model.save(&path)?;
    Ok((model, path, true))
}
