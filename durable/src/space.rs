//! Free space on a file system: what the job service checks a submission's estimated output
//! against before it accepts it.

use std::path::Path;

/// Bytes an unprivileged process can still write on the file system holding `path`
/// (`statvfs`: available blocks × fragment size); `u64::MAX` where that cannot be asked.
pub fn available_bytes(path: &Path) -> std::io::Result<u64> {
    #[cfg(unix)]
    {
        let s = rustix::fs::statvfs(path)?;
        Ok(s.f_bavail.saturating_mul(s.f_frsize))
    }
    #[cfg(not(unix))]
    {
        let _ = path;
        Ok(u64::MAX)
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_temporary_directory_has_some_space_and_a_missing_path_is_an_error() {
        let free = super::available_bytes(&std::env::temp_dir()).expect("statvfs");
        assert!(free > 0);
        assert!(super::available_bytes(std::path::Path::new("/no/such/dir/here")).is_err());
    }
}
