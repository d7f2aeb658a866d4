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

/// [`prefetch`] hints (`_mm_prefetch`'s): into every cache level, into L2 and below, for writing.
pub(crate) const HINT_T0: i32 = 3;
pub(crate) const HINT_T1: i32 = 2;
pub(crate) const HINT_ET0: i32 = 7;

/// A cache prefetch hint `H` for the address `p`, which may lie outside any object: a hint dereferences nothing,
/// never faults and changes no value (nothing off x86-64).
#[inline(always)]
pub(crate) fn prefetch<const H: i32>(p: *const u8) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: `_mm_prefetch` only hints the cache; it dereferences nothing, so any address is sound.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<H>(p.cast())
    };
    #[cfg(not(target_arch = "x86_64"))]
    let _ = p;
}

/// `s[i..i + 16]` as a vector (panics, like slice indexing, when it runs past `s`).
#[inline(always)]
pub(crate) fn ld16(s: &[f32], i: usize) -> wide::f32x16 {
    let a: [f32; 16] = s[i..i + 16].try_into().unwrap_or([0.0; 16]);
    wide::f32x16::from(a)
}

/// Elements of `elem` bytes from address `addr` to the next 64-byte boundary (0 when `addr` is on one): where a
/// vector loop starts its cache-line-aligned run.
#[inline(always)]
pub(crate) fn to_line(addr: usize, elem: usize) -> usize {
    (64 - addr % 64) % 64 / elem
}

/// Elements of `elem` bytes to skip from `base` so that the address has `target`'s phase modulo 64 bytes.
#[inline(always)]
pub(crate) fn phase_offset(base: usize, target: usize, elem: usize) -> usize {
    (target % 64 + 64 - base % 64) % 64 / elem
}

/// A buffer whose elements start on a 64-byte boundary (`Vec` gives no such alignment), so that 64-byte vectors
/// at multiples of 64 bytes from its start are whole cache lines: a `Vec` with the offset of its first aligned
/// element.
#[derive(Default)]
#[cfg_attr(
    not(all(target_arch = "x86_64", target_feature = "avx2")),
    allow(dead_code) // used by the AVX-512 and AVX2 flow loops (`flow/z512.rs`, `flow/avx2.rs`) and the tests
)]
pub(crate) struct Aligned<T> {
    v: Vec<T>,
    off: usize,
}

#[cfg_attr(not(all(target_arch = "x86_64", target_feature = "avx2")), allow(dead_code))]
impl<T: Copy + Default> Aligned<T> {
    /// `n` zeroed (default) elements from a 64-byte boundary on. For element types whose size divides 64 and
    /// equals their alignment (`i16`, `i32`, `f32`...), which is what makes the offset exact.
    pub(crate) fn reset(&mut self, n: usize) {
        let e = std::mem::size_of::<T>();
        debug_assert!(e != 0 && 64 % e == 0 && std::mem::align_of::<T>() == e, "Aligned needs size | 64, size = align");
        self.v.clear();
        self.v.resize(n + 64 / e, T::default());
        self.off = to_line(self.v.as_ptr() as usize, e);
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
    fn line_helpers() {
        // Exact: elements to the next line, and the offset that gives one address another's phase.
        assert_eq!([0, 4, 60, 63, 64, 80].map(|a| to_line(a, 4)), [0, 15, 1, 0, 0, 12]);
        assert_eq!(to_line(2, 2), 31);
        for (base, target) in [(0, 0), (16, 0), (0, 16), (100, 36), (4, 132), (60, 8)] {
            let off = phase_offset(base, target, 4);
            assert!(off < 16);
            assert_eq!((base + 4 * off) % 64, target % 64, "{base} {target}");
        }
    }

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
