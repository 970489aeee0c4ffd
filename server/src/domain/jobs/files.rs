//! The data directory's small helpers: ids, names, media types and private directories.

use std::path::Path;
use std::sync::atomic::{AtomicU64, Ordering};
use uplift_jobs::clock::now_ms;

pub(crate) use uplift_durable::sync_dir;

/// The default replica name: the host name and the process id (`HOSTNAME` in a pod is the pod
/// name).
pub fn default_replica_id() -> String {
    let host = std::env::var("HOSTNAME")
        .ok()
        .filter(|h| !h.is_empty())
        .or_else(|| {
            std::fs::read_to_string("/proc/sys/kernel/hostname")
                .ok()
                .map(|h| h.trim().to_string())
                .filter(|h| !h.is_empty())
        })
        .unwrap_or_else(|| "host".into());
    format!("{host}-{}", std::process::id())
}

/// Creates `dir` (and its parents) and makes it private to the server's user (0700 on Unix):
/// uploads and artifacts are the studio's textures.
pub(crate) fn private_dir(dir: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(dir)?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700))?;
    }
    Ok(())
}

/// Media type of an artifact by its extension.
pub fn content_type(name: &str) -> &'static str {
    if name.ends_with(".png") {
        "image/png"
    } else if name.ends_with(".exr") {
        "image/x-exr"
    } else {
        "application/octet-stream"
    }
}

/// A fresh job id: 16 random hex digits after `j`.
pub fn new_id() -> String {
    use std::hash::{BuildHasher, Hasher};
    static N: AtomicU64 = AtomicU64::new(0);
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_i64(now_ms());
    h.write_u64(N.fetch_add(1, Ordering::Relaxed));
    h.write_u32(std::process::id());
    format!("j{:016x}", h.finish())
}
