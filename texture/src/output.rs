//! Outputs written atomically: to a temporary file renamed into place, so that a failed or
//! cancelled run leaves nothing half-written.

use crate::error::TextureError;
use std::fs::File;
use std::path::{Path, PathBuf};
use uplift_durable::write_atomic_with;

/// An I/O error about `path` as a [`TextureError::Io`].
pub(crate) fn io_error(path: &Path, source: std::io::Error) -> TextureError {
    TextureError::Io {
        path: PathBuf::from(path),
        source,
    }
}

/// Writes an output with [`write_atomic_with`] (with `durable`, synced before and after the
/// rename), with I/O errors as [`TextureError::Io`].
pub fn write_output(
    dest: &Path,
    durable: bool,
    write: impl FnOnce(File) -> Result<File, TextureError>,
) -> Result<(), TextureError> {
    write_atomic_with(dest, durable, write, io_error)
}
