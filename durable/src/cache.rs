//! The cache of files that are slow to make (the default model, fitted on first use): where it
//! lives, and "load what is cached, else make it and store it". The CLI and the service share
//! it; what is cached and how it is stored (atomically: [`crate::write_atomic`]) is the caller's.

use std::path::{Path, PathBuf};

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

/// Why a cached value could not be had.
#[derive(Debug, thiserror::Error)]
pub enum CacheError<E: std::error::Error + 'static> {
    /// The cache directory could not be created.
    #[error("cache directory {path}: {source}")]
    Dir {
        /// The directory.
        path: String,
        /// The operating system's reason.
        source: std::io::Error,
    },
    /// Making or storing the value failed.
    #[error(transparent)]
    Make(E),
}

/// The value cached as `dir/name`: `load` of that file when it gives one, else (absent or
/// unreadable, e.g. from another format version) `make()`, stored there by `store` once `dir`
/// exists. Returns the value, its path, and whether it was made now.
pub fn load_or_make<T, E: std::error::Error + 'static>(
    dir: &Path,
    name: &str,
    load: impl FnOnce(&Path) -> Option<T>,
    make: impl FnOnce() -> Result<T, E>,
    store: impl FnOnce(&T, &Path) -> Result<(), E>,
) -> Result<(T, PathBuf, bool), CacheError<E>> {
    let path = dir.join(name);
    if let Some(value) = load(&path) {
        return Ok((value, path, false));
    }
    let value = make().map_err(CacheError::Make)?;
    std::fs::create_dir_all(dir).map_err(|source| CacheError::Dir {
        path: dir.display().to_string(),
        source,
    })?;
    store(&value, &path).map_err(CacheError::Make)?;
    Ok((value, path, true))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn makes_once_then_loads() {
        let dir = std::env::temp_dir().join(format!("uplift-cache-test-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let load = |p: &Path| std::fs::read_to_string(p).ok();
        let make = || Ok::<_, std::io::Error>("made".to_string());
        let store = |v: &String, p: &Path| crate::write_atomic(p, v.as_bytes());
        let (v, path, made) = load_or_make(&dir, "x.txt", load, make, store).expect("first");
        assert!(made && v == "made" && path == dir.join("x.txt"));
        let never = || Err(std::io::Error::other("not called"));
        let (v, _, made) = load_or_make(&dir, "x.txt", load, never, store).expect("second");
        assert!(!made && v == "made");
        let _ = std::fs::remove_dir_all(&dir);
    }
}
