//! The embedded default model: sRGB, constrained by the measured Munsell matt atlas. This is the
//! data (the fit from the built-in atlas, and the file name that identifies it); where it is
//! cached and when it is refitted is the CLI's and the service's (`uplift_durable::cache`).

use crate::{builtin, merge};
use std::path::Path;
use uplift_model::model::{FileForm, FitConfig, Model, ModelError, Progress, FORMAT_VERSION};

/// Why the default model could not be had.
#[derive(Debug, thiserror::Error)]
pub enum DefaultModelError {
    /// The built-in Munsell set could not be read.
    #[error("cannot read the built-in Munsell atlas: {0}")]
    Atlas(String),
    /// Fitting, loading or saving the model failed.
    #[error(transparent)]
    Model(#[from] ModelError),
}

/// File name of the default model, as caches keep it: names the data, its file format
/// version and its form (with the vertex cache: [`save_default_model`]), so a new format is a
/// new file.
pub fn default_model_file_name() -> String {
    format!("default-munsell-srgb-v{FORMAT_VERSION}-cache.uplift")
}

/// Stores the default model in the cache at `path` with its vertex cache, so each later start
/// copies the cache instead of building it ([`FileForm::WithCache`]).
pub fn save_default_model(model: &Model, path: &Path) -> Result<(), DefaultModelError> {
    model.save_as(path, FileForm::WithCache)?;
    Ok(())
}

/// Fits the default model from the built-in Munsell atlas.
pub fn fit_default_model(progress: Progress) -> Result<Model, DefaultModelError> {
    let (chips, report) =
        builtin("munsell").map_err(|e| DefaultModelError::Atlas(e.to_string()))?;
    let (chips, _) = merge(vec![(chips, report)]);
    Ok(Model::fit(&FitConfig::default(), &chips, progress)?)
}
