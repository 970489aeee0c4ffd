//! Why a texture could not be processed ([`TextureError`]), and the cancel check every stage
//! makes.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use uplift_exr::ExrError;

/// Why a texture could not be processed.
#[derive(Debug, thiserror::Error)]
pub enum TextureError {
    /// The bytes are not a readable image (truncated, corrupt, empty).
    #[error("{name}: cannot decode: {message}")]
    Decode {
        /// Input name.
        name: String,
        /// What went wrong.
        message: String,
    },
    /// A format, or a feature of a format, this pipeline does not read.
    #[error("{name}: unsupported: {message}")]
    Unsupported {
        /// Input name.
        name: String,
        /// What is not supported.
        message: String,
    },
    /// Larger than the pixel limit.
    #[error("{name}: too large: {message}")]
    TooLarge {
        /// Input name.
        name: String,
        /// Size and limit.
        message: String,
    },
    /// Reading the input or writing an output failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// An encoder refused the data (not an I/O failure).
    #[error("{}: cannot encode: {message}", path.display())]
    Encode {
        /// The output file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// An option is invalid (unknown illuminant, bad grid, nothing to write…).
    #[error("invalid option: {0}")]
    BadOption(String),
    /// The cancel flag was raised.
    #[error("cancelled")]
    Cancelled,
}

impl TextureError {
    /// True for errors caused by the input or the options (a client error), false for I/O and
    /// encoder failures and cancellation.
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            TextureError::Decode { .. }
                | TextureError::Unsupported { .. }
                | TextureError::TooLarge { .. }
                | TextureError::BadOption(_)
        )
    }
}

impl From<ExrError> for TextureError {
    fn from(e: ExrError) -> Self {
        match e {
            ExrError::Io { path, source } => TextureError::Io { path, source },
            ExrError::Encode { path, message } => TextureError::Encode { path, message },
            ExrError::Decode { name, message } => TextureError::Decode { name, message },
            ExrError::Unsupported { name, message } => TextureError::Unsupported { name, message },
            ExrError::Cancelled => TextureError::Cancelled,
        }
    }
}

/// [`TextureError::Cancelled`] once `cancel` is raised.
pub(crate) fn check_cancel(cancel: &AtomicBool) -> Result<(), TextureError> {
    if cancel.load(Ordering::Relaxed) {
        Err(TextureError::Cancelled)
    } else {
        Ok(())
    }
}
