//! The one atomic file write: a hidden temporary file next to the destination is written, synced,
//! renamed onto it, and the directory synced, so a reader sees the old file or the new, never part.

use std::fs::File;
use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};

/// Writes `bytes` to `path` atomically and durably (file and directory synced).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_atomic_with(
        path,
        true,
        |mut f| {
            f.write_all(bytes)?;
            Ok(f)
        },
        |_, e| e,
    )
}

/// Writes `dest` atomically with a streaming writer: `write` fills a new temporary file next to
/// it (hidden, unique), which is flushed (with `durable`, synced), renamed onto `dest` and (with
/// `durable`) its directory synced. On any error, or a panic, the temporary file is removed and
/// `dest` is untouched. `io` turns an I/O error at a path into the caller's error.
pub fn write_atomic_with<E>(
    dest: &Path,
    durable: bool,
    write: impl FnOnce(File) -> Result<File, E>,
    io: impl Fn(&Path, std::io::Error) -> E,
) -> Result<(), E> {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let dir = dest
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let file_name = dest
        .file_name()
        .map(|f| f.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let tmp = dir.join(format!(
        ".{file_name}.{}.{}.tmp",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ));
    /// Removes the temporary file unless it was renamed.
    struct Guard<'a>(&'a Path, bool);
    impl Drop for Guard<'_> {
        fn drop(&mut self) {
            if !self.1 {
                let _ = std::fs::remove_file(self.0);
            }
        }
    }
    let file = File::options()
        .write(true)
        .create_new(true)
        .open(&tmp)
        .map_err(|e| io(&tmp, e))?;
    let mut guard = Guard(&tmp, false);
    let mut file = write(file)?;
    file.flush().map_err(|e| io(&tmp, e))?;
    if durable {
        file.sync_all().map_err(|e| io(&tmp, e))?;
    }
    drop(file);
    std::fs::rename(&tmp, dest).map_err(|e| io(dest, e))?;
    guard.1 = true;
    if durable {
        sync_dir(dir).map_err(|e| io(dir, e))?;
    }
    Ok(())
}

/// Syncs a directory, so a rename inside it survives a crash (a no-op where directories cannot
/// be opened, off Unix).
pub fn sync_dir(dir: &Path) -> std::io::Result<()> {
    #[cfg(unix)]
    {
        File::open(dir)?.sync_all()
    }
    #[cfg(not(unix))]
    {
        let _ = dir;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_replaces_and_leaves_nothing_behind() {
        let dir = std::env::temp_dir().join(format!("durable-atomic-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("dir");
        let path = dir.join("a.bin");
        write_atomic(&path, b"one").expect("first write");
        write_atomic(&path, b"two").expect("second write");
        assert_eq!(std::fs::read(&path).expect("read"), b"two");
        let failed: Result<(), std::io::Error> = write_atomic_with(
            &path,
            true,
            |_| Err(std::io::Error::other("refused")),
            |_, e| e,
        );
        assert!(failed.is_err());
        assert_eq!(std::fs::read(&path).expect("read"), b"two");
        let names: Vec<_> = std::fs::read_dir(&dir)
            .expect("list")
            .filter_map(|e| e.ok())
            .map(|e| e.file_name())
            .collect();
        assert_eq!(names, vec![std::ffi::OsString::from("a.bin")]);
        std::fs::remove_dir_all(&dir).expect("clean up");
    }
}
