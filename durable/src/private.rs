//! Files only the process's user can read, from the moment they exist: the file-creation mask.
//!
//! A mode set with `chmod` after a file is created leaves a window in which it has the umask's
//! default (often 0644), and files made by others for us (SQLite's `-wal` and `-shm`) are never
//! chmodded at all. A umask of 077 makes every file 0600 and every directory 0700 at creation.

/// The mask [`make_private`] sets: no permission for group or others.
pub const PRIVATE_MASK: u32 = 0o077;

/// Makes every file and directory this process creates from now on private to its user (files
/// 0600, directories 0700 at creation), and returns the mask it replaced. The mask is the
/// whole process's, so a program calls this once, before it creates anything it must keep
/// private. A no-op (returning 0) off Unix.
pub fn make_private() -> u32 {
    #[cfg(unix)]
    {
        use rustix::fs::Mode;
        rustix::process::umask(Mode::from_raw_mode(PRIVATE_MASK as _)).bits() as u32
    }
    #[cfg(not(unix))]
    {
        0
    }
}

#[cfg(all(test, unix))]
mod tests {
    use super::*;
    use std::os::unix::fs::PermissionsExt;

    #[test]
    fn files_and_directories_are_private_from_their_creation() {
        let before = make_private();
        let dir = std::env::temp_dir().join(format!("uplift-private-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir(&dir).expect("mkdir");
        let file = dir.join("f");
        std::fs::write(&file, b"x").expect("write");
        let mode = |p: &std::path::Path| std::fs::metadata(p).expect("stat").permissions().mode();
        assert_eq!(mode(&dir) & 0o777, 0o700);
        assert_eq!(mode(&file) & 0o777, 0o600);
        std::fs::remove_dir_all(&dir).expect("clean up");
        // The mask set is the mask reported.
        assert_eq!(make_private(), PRIVATE_MASK);
        if before != PRIVATE_MASK {
            rustix::process::umask(rustix::fs::Mode::from_raw_mode(before as _));
        }
    }
}
