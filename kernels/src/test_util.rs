//! Seeded test inputs shared by the kernels' unit tests (compiled only for tests).

/// `n` pseudo-random bytes: the top byte of a 64-bit LCG (Knuth's MMIX constants) started at `seed`.
pub(crate) fn noise(n: usize, seed: u64) -> Vec<u8> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 56) as u8
        })
        .collect()
}

/// `n` pseudo-random bytes: the top byte of a 32-bit LCG (Numerical Recipes constants) started at `seed`.
pub(crate) fn noise32(n: usize, seed: u32) -> Vec<u8> {
    let mut s = seed;
    (0..n)
        .map(|_| {
            s = s.wrapping_mul(1664525).wrapping_add(1013904223);
            (s >> 24) as u8
        })
        .collect()
}
