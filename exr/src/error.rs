//! Why a spectral OpenEXR could not be written or read.

use std::path::{Path, PathBuf};

/// An error of the writer or the reader.
#[derive(Debug, thiserror::Error)]
pub enum ExrError {
    /// Reading or writing the file failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The error.
        source: std::io::Error,
    },
    /// The encoder refused the data (not an I/O failure).
    #[error("{}: cannot encode: {message}", path.display())]
    Encode {
        /// The output file.
        path: PathBuf,
        /// What went wrong.
        message: String,
    },
    /// The bytes read are not a readable OpenEXR.
    #[error("{name}: cannot decode: {message}")]
    Decode {
        /// Input name.
        name: String,
        /// What went wrong.
        message: String,
    },
    /// A readable OpenEXR that is not a spectral image of this layout.
    #[error("{name}: unsupported: {message}")]
    Unsupported {
        /// Input name.
        name: String,
        /// What is not supported.
        message: String,
    },
    /// The caller's stop flag was raised, or the strips ended before the image did.
    #[error("cancelled")]
    Cancelled,
}

/// An `exr` crate error about `path`: its I/O errors as [`ExrError::Io`], the rest as
/// [`ExrError::Encode`].
pub(crate) fn from_exr(path: &Path, e: exr::error::Error) -> ExrError {
    match e {
        exr::error::Error::Io(io) => ExrError::Io {
            path: path.to_path_buf(),
            source: io,
        },
        other => ExrError::Encode {
            path: path.to_path_buf(),
            message: other.to_string(),
        },
    }
}
