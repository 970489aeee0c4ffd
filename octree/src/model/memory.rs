//! Where the hot query tables live in memory: copies of large tables into allocations that ask the
//! kernel for transparent huge pages (`madvise(MADV_HUGEPAGE)` on Linux), so a random query's
//! scattered corner spectra cost no TLB misses. Only a hint: where huge pages are not enabled
//! (or on other systems) the copy is an ordinary `Vec`.

/// Smallest table worth a huge-page allocation (one 2 MiB page).
const HUGE_PAGE: usize = 2 << 20;

/// `src` copied into a fresh allocation advised for transparent huge pages before its pages are
/// first touched (tables smaller than a huge page are returned as they are).
pub(crate) fn huge_copy<T: Copy>(src: Vec<T>) -> Vec<T> {
    if std::mem::size_of_val(src.as_slice()) < 2 * HUGE_PAGE {
        return src;
    }
    // A large `with_capacity` is a fresh anonymous mapping whose pages are not yet touched: the
    // advice applies before the copy faults them in.
    let mut out = Vec::with_capacity(src.len());
    advise_huge_pages(out.as_ptr() as usize, src.len() * std::mem::size_of::<T>());
    out.extend_from_slice(&src);
    out
}

#[cfg(target_os = "linux")]
fn advise_huge_pages(start: usize, len: usize) {
    use std::ffi::{c_int, c_void};
    extern "C" {
        fn madvise(addr: *mut c_void, len: usize, advice: c_int) -> c_int;
    }
    const MADV_HUGEPAGE: c_int = 14;
    let lo = start.next_multiple_of(HUGE_PAGE);
    let hi = (start + len) / HUGE_PAGE * HUGE_PAGE;
    if hi > lo {
        // SAFETY: `[lo, hi)` is page-aligned and lies inside one live allocation of ours;
        // MADV_HUGEPAGE changes neither its contents nor its validity (it is only a hint, and its
        // result is ignored: without transparent huge pages the memory stays as it is).
        unsafe {
            madvise(lo as *mut c_void, hi - lo, MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn advise_huge_pages(_start: usize, _len: usize) {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn copies_are_equal() {
        let small: Vec<u32> = (0..1000).collect();
        assert_eq!(huge_copy(small.clone()), small);
        let large: Vec<[u16; 81]> = (0..40_000u32)
            .map(|i| std::array::from_fn(|k| (i as usize * 81 + k) as u16))
            .collect();
        assert_eq!(huge_copy(large.clone()), large);
    }
}
