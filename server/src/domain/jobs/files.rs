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

/// The file that marks a data directory as this server's own.
pub const MARKER: &str = ".uplift-data-dir";

/// What a data directory of an earlier version (before [`MARKER`]) holds, and nothing else; and
/// `lost+found`, which a freshly formatted volume (a Kubernetes claim, say) holds at its root.
const OWN_ENTRIES: [&str; 9] = [
    "lost+found",
    "jobs.sqlite",
    "jobs.sqlite-wal",
    "jobs.sqlite-shm",
    "lock",
    uplift_jobs::postgres::DATA_DIR_TOKEN,
    "uploads",
    "work",
    "artifacts",
];

/// Takes `dir` as the server's data directory: creates it (private, by the process's mask)
/// when it does not exist; an existing one must be the server's own (it holds [`MARKER`]), empty,
/// or hold only what an earlier version kept there ([`OWN_ENTRIES`]), and is then marked. Any
/// other directory is refused, untouched: its mode is never changed, since it may hold anything.
pub(crate) fn claim_data_dir(dir: &Path) -> Result<(), String> {
    let marker = dir.join(MARKER);
    if marker.is_file() {
        return Ok(());
    }
    match std::fs::read_dir(dir) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            std::fs::create_dir_all(dir).map_err(|e| format!("cannot create it: {e}"))?;
        }
        Err(e) => return Err(format!("cannot read it: {e}")),
        Ok(entries) => {
            let mut foreign: Vec<String> = entries
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| !OWN_ENTRIES.contains(&n.as_str()))
                .collect();
            if !foreign.is_empty() {
                foreign.sort();
                let shown = foreign
                    .iter()
                    .take(3)
                    .cloned()
                    .collect::<Vec<_>>()
                    .join(", ");
                let more = foreign.len().saturating_sub(3);
                let more = if more > 0 {
                    format!(" and {more} more")
                } else {
                    String::new()
                };
                return Err(format!(
                    "it already holds files that are not this server's ({shown}{more}) and no \
                     {MARKER} marker; give a new or empty directory (it is made private), or \
                     a subdirectory of this one"
                ));
            }
        }
    }
    std::fs::write(
        &marker,
        b"uplift-server data directory: jobs, uploads, artifacts\n",
    )
    .map_err(|e| format!("cannot write {}: {e}", marker.display()))
}

/// Creates `dir` (and its parents) inside the server's data directory and makes it private to
/// the server's user (0700 on Unix): uploads and artifacts are the studio's textures.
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
