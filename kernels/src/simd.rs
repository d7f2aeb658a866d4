//! Which implementation a kernel runs: the scalar oracle or the SIMD path.
//!
//! Every kernel keeps a safe scalar reference beside its SIMD code. The public entry points run the SIMD path unless
//! the environment variable `PEREGRINE_SIMD=scalar` is set; it can only *lower* the level, never raise it above
//! what the build supports. The instruction set of the SIMD path is fixed at compile time by `wide` (see the README,
//! "Build and SIMD"): [`build_features`] says what this build was compiled for.

use std::sync::OnceLock;

/// Implementation level.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum SimdLevel {
    /// Plain Rust, one element at a time: the oracle.
    Scalar,
    /// `wide` vectors (SSE2, AVX2 or AVX-512 lanes, whichever this build was compiled for).
    Wide,
}

/// The level public entry points use.
pub fn level() -> SimdLevel {
    static LEVEL: OnceLock<SimdLevel> = OnceLock::new();
    *LEVEL.get_or_init(|| match std::env::var("PEREGRINE_SIMD").as_deref() {
        Ok("scalar") | Ok("0") | Ok("off") => SimdLevel::Scalar,
        _ => SimdLevel::Wide,
    })
}

/// The x86 vector extensions this build was compiled with, e.g. `"avx2 fma"`, or `"baseline"`.
pub fn build_features() -> &'static str {
    if cfg!(target_feature = "avx512f") {
        "avx512f avx2 fma"
    } else if cfg!(all(target_feature = "avx2", target_feature = "fma")) {
        "avx2 fma"
    } else if cfg!(target_feature = "avx2") {
        "avx2"
    } else if cfg!(target_feature = "sse4.1") {
        "sse4.1"
    } else if cfg!(target_arch = "aarch64") {
        "neon"
    } else {
        "baseline"
    }
}

/// A buffer whose elements start on a 64-byte boundary (`Vec` gives no such alignment), so that 64-byte vectors
/// at multiples of 64 bytes from its start are whole cache lines: a `Vec` with the offset of its first aligned
/// element.
#[derive(Default)]
#[cfg_attr(
    not(all(target_arch = "x86_64", target_feature = "avx512bw", target_feature = "avx512vl")),
    allow(dead_code) // used by the AVX-512 flow loops (`flow/z512.rs`) and the tests
)]
pub(crate) struct Aligned<T> {
    v: Vec<T>,
    off: usize,
}

#[cfg_attr(
    not(all(target_arch = "x86_64", target_feature = "avx512bw", target_feature = "avx512vl")),
    allow(dead_code)
)]
impl<T: Copy + Default> Aligned<T> {
    /// `n` zeroed (default) elements from a 64-byte boundary on. For element types whose size divides 64 and
    /// equals their alignment (`i16`, `i32`, `f32`...), which is what makes the offset exact.
    pub(crate) fn reset(&mut self, n: usize) {
        let e = std::mem::size_of::<T>();
        debug_assert!(e != 0 && 64 % e == 0 && std::mem::align_of::<T>() == e, "Aligned needs size | 64, size = align");
        self.v.clear();
        self.v.resize(n + 64 / e, T::default());
        self.off = (64 - self.v.as_ptr() as usize % 64) % 64 / e;
        self.v.truncate(self.off + n);
    }
    pub(crate) fn len(&self) -> usize {
        self.v.len() - self.off
    }
}

impl<T> std::ops::Deref for Aligned<T> {
    type Target = [T];
    fn deref(&self) -> &[T] {
        &self.v[self.off..]
    }
}

impl<T> std::ops::DerefMut for Aligned<T> {
    fn deref_mut(&mut self) -> &mut [T] {
        &mut self.v[self.off..]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aligned_starts_on_a_cache_line() {
        let mut a: Aligned<i16> = Aligned::default();
        assert_eq!(a.len(), 0);
        for n in [1, 31, 32 * 21, 5] {
            a[..].fill(9);
            a.reset(n);
            assert_eq!((a.len(), a.as_ptr() as usize % 64), (n, 0));
            assert!(a.iter().all(|&v| v == 0), "reset zeroes");
        }
        let mut b: Aligned<i32> = Aligned::default();
        b.reset(100);
        assert_eq!((b.len(), b.as_ptr() as usize % 64), (100, 0));
    }
}
