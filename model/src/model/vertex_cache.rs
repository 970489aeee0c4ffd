//! The vertex cache's storage: a table built at load (or copied from a file), or the rows of a
//! mapped model file used in place, so that the render processes of one machine share one copy
//! of them (the system's page cache) and a load reads nothing it does not touch.

use super::row::Stored;
use std::sync::Arc;

/// The cached vertex spectra, one [`Stored`] row per vertex: a slice over rows either owned or
/// in a mapped file.
pub struct VertexCache {
    /// The first row; valid for `len` rows as long as `_hold` lives (see [`VertexCache::new`]).
    rows: *const Stored,
    len: usize,
    _hold: Hold,
}

/// What keeps the rows alive (held, never read: dropping it frees them).
#[allow(dead_code, reason = "held for the rows' lifetime, never read")]
enum Hold {
    Built(Vec<Stored>),
    Mapped(Arc<memmap2::Mmap>),
}

// SAFETY: the rows are never written after construction, and what holds them (a vector, or a
// read-only map behind an `Arc`) may be sent and shared between threads.
unsafe impl Send for VertexCache {}
// SAFETY: as above; `&VertexCache` only ever reads.
unsafe impl Sync for VertexCache {}

impl VertexCache {
    /// The cache of a built table.
    pub fn built(rows: Vec<Stored>) -> VertexCache {
        VertexCache {
            rows: rows.as_ptr(),
            len: rows.len(),
            _hold: Hold::Built(rows),
        }
    }

    /// The `len` rows at byte `offset` of `map`, in place, when they lie inside it, start at a
    /// row's alignment and the machine is little-endian (the file's order); `None` otherwise.
    pub fn mapped(map: Arc<memmap2::Mmap>, offset: usize, len: usize) -> Option<VertexCache> {
        let bytes = len.checked_mul(std::mem::size_of::<Stored>())?;
        let end = offset.checked_add(bytes)?;
        let start = map.get(offset..end)?.as_ptr();
        if cfg!(target_endian = "big") || start.align_offset(std::mem::align_of::<Stored>()) != 0 {
            return None;
        }
        Some(VertexCache {
            rows: start.cast::<Stored>(),
            len,
            _hold: Hold::Mapped(map),
        })
    }

    /// Whether the rows are read in place from a mapped file.
    pub fn is_mapped(&self) -> bool {
        matches!(self._hold, Hold::Mapped(_))
    }
}

impl std::ops::Deref for VertexCache {
    type Target = [Stored];

    #[inline(always)]
    fn deref(&self) -> &[Stored] {
        // SAFETY: `rows` points at `len` initialised rows (a vector's, or bytes of the map that
        // `mapped` checked to lie inside it, aligned for `Stored`, whose every bit pattern is
        // valid: `u16`s), kept alive and unchanged by `_hold` as long as `self` lives. A mapped
        // file changed or cut by another process while mapped would break this; model files are
        // written whole and renamed into place ([`uplift_durable::write_atomic`]), which leaves
        // a mapped file as it was.
        unsafe { std::slice::from_raw_parts(self.rows, self.len) }
    }
}

impl std::fmt::Debug for VertexCache {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "VertexCache({} rows, mapped: {})",
            self.len,
            self.is_mapped()
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use uplift_spectral::spectrum::N_SAMPLES;

    #[test]
    fn a_built_cache_reads_its_rows() {
        let rows: Vec<Stored> = (0..10).map(|i| [i as u16; N_SAMPLES]).collect();
        let c = VertexCache::built(rows.clone());
        assert_eq!(&c[..], &rows[..]);
        assert!(!c.is_mapped());
    }

    #[test]
    fn mapped_rows_are_read_in_place_and_bounds_are_checked() {
        let dir = std::env::temp_dir().join(format!("uplift-vc-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rows");
        let mut bytes = vec![0u8; 64];
        for i in 0..5u16 {
            bytes.extend((0..N_SAMPLES).flat_map(|j| (i * 100 + j as u16).to_le_bytes()));
        }
        std::fs::write(&path, &bytes).unwrap();
        let file = std::fs::File::open(&path).unwrap();
        // SAFETY: a file of this test's own, not changed while mapped.
        let map = Arc::new(unsafe { memmap2::Mmap::map(&file) }.unwrap());
        let c = VertexCache::mapped(map.clone(), 64, 5).expect("in bounds");
        assert!(c.is_mapped());
        assert_eq!(c.len(), 5);
        assert_eq!(c[3][7], 307);
        assert!(VertexCache::mapped(map.clone(), 64, 6).is_none());
        assert!(VertexCache::mapped(map.clone(), 65, 1).is_none());
        assert!(VertexCache::mapped(map, usize::MAX, 1).is_none());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
