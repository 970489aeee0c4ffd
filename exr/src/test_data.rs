//! Data the unit tests share.

/// `n` bytes of xorshift64 noise from `seed` (incompressible test data).
pub(crate) fn noise_bytes(seed: u64, n: usize) -> Vec<u8> {
    let mut state = seed;
    (0..n)
        .map(|_| {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            state as u8
        })
        .collect()
}
