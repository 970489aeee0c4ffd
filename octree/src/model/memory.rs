//! Where the hot query tables live in memory: the vertex cache asks the kernel for transparent
//! huge pages (`madvise(MADV_HUGEPAGE)` on Linux) before it is first written, so a random query's
//! scattered corner spectra cost fewer TLB misses. Only a hint: where transparent huge pages are
//! disabled (or on other systems) the memory stays as it is.

/// Size of a huge page on x86-64 and aarch64 Linux.
const HUGE_PAGE: usize = 2 << 20;

/// A table of `len` copies of `zero` whose pages are advised for transparent huge pages before
/// they are first written. When `zero` is all zero bits (numbers, arrays of them), a large table
/// is a fresh zeroed mapping from the allocator (`calloc`), untouched until its first writer
/// faults the pages in, so no pass writes the zeros.
pub fn zeroed_table<T: Copy>(len: usize, zero: T) -> Vec<T> {
    let table = vec![zero; len];
    advise_huge_pages(table.as_ptr() as usize, len * std::mem::size_of::<T>());
    table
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
    fn tables_are_zeroed_and_writable() {
        for len in [0, 10, 100_000] {
            let mut t = zeroed_table(len, [0u16; 81]);
            assert_eq!(t.len(), len);
            assert!(t.iter().all(|s| s.iter().all(|&v| v == 0)));
            for (i, s) in t.iter_mut().enumerate() {
                s[i % 81] = i as u16;
            }
            assert!(t.iter().enumerate().all(|(i, s)| s[i % 81] == i as u16));
        }
    }
}
