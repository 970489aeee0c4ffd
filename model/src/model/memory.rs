//! Where the hot query tables live in memory: the vertex cache asks the kernel for transparent
//! huge pages (`madvise(MADV_HUGEPAGE)` on Linux) before it is first written, so a random query's
//! scattered corner spectra cost fewer TLB misses. Only a hint: where transparent huge pages are
//! disabled (or on other systems) the memory stays as it is.

/// Size of a huge page on x86-64 and aarch64 Linux.
const HUGE_PAGE: usize = 2 << 20;

/// A table of `len` zeroed rows whose pages are advised for transparent huge pages before they
/// are first written: a fresh zeroed mapping from the allocator (`calloc`), untouched until its
/// first writer faults the pages in, so no pass writes the zeros.
///
/// (`vec![[0u16; N]; len]` would write them: the standard library takes the zeroed allocation
/// only for arrays of up to 16 elements. A vector of `u16` zeros takes it, so the table is that
/// vector seen as rows.)
pub fn zeroed_rows<const N: usize>(len: usize) -> Vec<[u16; N]> {
    let mut flat = std::mem::ManuallyDrop::new(vec![0u16; len.checked_mul(N).expect("table size")]);
    let table = if N > 0 && flat.capacity() == len * N {
        // SAFETY: the allocation holds `len · N` initialised `u16`, which is `len` rows of
        // `[u16; N]` (same alignment, no padding), and its layout (`len · N · 2` bytes, align 2)
        // is the layout of `len` rows, so the rows' vector frees it correctly. `flat` is not
        // dropped (ManuallyDrop), so the allocation has one owner.
        unsafe { Vec::from_raw_parts(flat.as_mut_ptr().cast::<[u16; N]>(), len, len) }
    } else {
        drop(std::mem::ManuallyDrop::into_inner(flat));
        vec![[0u16; N]; len]
    };
    advise_huge_pages(
        table.as_ptr() as usize,
        std::mem::size_of_val(table.as_slice()),
    );
    table
}

/// A copy of `values` in a fresh table advised for transparent huge pages before it is written
/// (as [`zeroed_rows`]): for tables read at random, where 4 kB pages would cost a TLB miss per
/// read. For integer types, whose zeroed table comes from the allocator untouched.
pub fn huge_copy<T: Copy + Default>(values: &[T]) -> Vec<T> {
    huge_table(values.len(), |i| values[i])
}

/// A table of `len` values `value(i)` advised for transparent huge pages before it is written
/// (as [`huge_copy`], without a table to copy).
pub fn huge_table<T: Copy + Default>(len: usize, mut value: impl FnMut(usize) -> T) -> Vec<T> {
    let mut table = vec![T::default(); len];
    advise_huge_pages(
        table.as_ptr() as usize,
        std::mem::size_of_val(table.as_slice()),
    );
    for (i, slot) in table.iter_mut().enumerate() {
        *slot = value(i);
    }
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

/// Asks glibc's allocator to give every block of 1 MiB or more its own mapping, returned to the
/// system when freed. By default glibc raises that threshold, up to 32 MiB, each time a large
/// block is freed, so the many freed blocks of 1–32 MiB of a model build stay in its heap and
/// count in the process's memory: 62 MB at the peak of the library fit through `uplift fit`
/// (1,502,376 kB by default, 1,440,684 kB with this). Process-wide, so for binaries to call at
/// start-up (`uplift` does; `uplift-server` runs on mimalloc); a no-op with other C libraries
/// and systems.
pub fn return_large_frees() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        use std::ffi::c_int;
        extern "C" {
            fn mallopt(param: c_int, value: c_int) -> c_int;
        }
        // glibc's `M_MMAP_THRESHOLD` (malloc.h); setting it also stops the dynamic raise.
        const M_MMAP_THRESHOLD: c_int = -3;
        // SAFETY: mallopt only sets an allocator tunable (any value is valid; an error leaves
        // the default, and its result is ignored).
        unsafe {
            mallopt(M_MMAP_THRESHOLD, 1 << 20);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_are_zeroed_and_writable() {
        for len in [0, 10, 100_000] {
            let mut t = zeroed_rows::<81>(len);
            assert_eq!(t.len(), len);
            assert!(t.iter().all(|s| s.iter().all(|&v| v == 0)));
            for (i, s) in t.iter_mut().enumerate() {
                s[i % 81] = i as u16;
            }
            assert!(t.iter().enumerate().all(|(i, s)| s[i % 81] == i as u16));
        }
    }
}
