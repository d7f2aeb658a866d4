//! AVX2 row pass of StereoBM's `u16` ("shorts") path for 32 or 64 disparities, for builds without AVX-512BW:
//! [`super::z512`]'s algorithm on 256-bit vectors (`V` = 2 or 4 vectors of 16 `u16` lanes), bit-identical to the
//! portable row pass of `matching`.
//!
//! ```text
//! per column j (entering the horizontal window), 32 disparities at a time:
//!     diff = |ln − R_new[j + d]| − |lo − R_old[j + d]|     in i8 lanes (both terms are 0..=126)
//!     vsad[j] += sign_extend(diff)                         two vectors of u16 lanes, wrapping (true sums < 2^15)
//! per pixel x:  sad += vsad[x + win] − vsad[x]              kept in V registers across the row
//!     minsad = horizontal u16 minimum; mind = first lane equal to it (compare, pack to bytes, movemask)
//!     uniqueness: some lane with sad <= thresh (min(sad, thresh) == sad) outside [mind − 1, mind + 1] -> invalid
//! ```
//! AVX2 has no mask registers: the lane masks come from `vpacksswb` of two compares (which interleaves the two
//! vectors by 128-bit lane, undone by one `vpermq`) and `vpmovmskb`; `sad[mind ± 1]` are read back from a stack
//! copy of the sums. Compiled only when the build enables AVX2 and not AVX-512BW; `bm::tests` checks it equals the
//! portable pass.

use core::arch::x86_64::*;

use super::matching::{Geometry, RowSrc, absdiff8, load32, neighbours, simd_row, subpixel, unique_outside};

/// 16 `u16` of `v` from `at`.
#[inline]
#[target_feature(enable = "avx2")]
fn load(v: &[u16], at: usize) -> __m256i {
    let s = &v[at..at + 16];
    // SAFETY: `s` holds 16 u16 = 32 bytes; unaligned loads are allowed.
    unsafe { _mm256_loadu_si256(s.as_ptr().cast()) }
}

/// Stores 16 `u16` into `v` from `at`.
#[inline]
#[target_feature(enable = "avx2")]
fn store(v: &mut [u16], at: usize, x: __m256i) {
    let s = &mut v[at..at + 16];
    // SAFETY: `s` holds 16 u16 = 32 bytes; unaligned stores are allowed.
    unsafe { _mm256_storeu_si256(s.as_mut_ptr().cast(), x) }
}

/// The 32 lane bits (in lane order) of two 16-lane compare results `a` (lanes 0..16) and `b` (16..32).
#[inline]
#[target_feature(enable = "avx2")]
fn mask32(a: __m256i, b: __m256i) -> u64 {
    // packs: bytes a.lo, b.lo, a.hi, b.hi (8 each); vpermq 0b11_01_10_00 puts them back as a, b.
    let p = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_packs_epi16(a, b));
    u64::from(_mm256_movemask_epi8(p) as u32)
}

/// Column `j`'s vertical window sums (`[__m256i; V]`), moved down a row and stored back when `src` is given.
/// A macro for the same reason as in `z512` (the function's result went through the stack).
macro_rules! column {
    ($V:expr, $vsad:expr, $j:expr, $src:expr) => {{
        let (vsad, j): (&mut [u16], usize) = ($vsad, $j);
        let at = j * 16 * $V;
        let mut v = [_mm256_setzero_si256(); $V];
        for (k, vk) in v.iter_mut().enumerate() {
            *vk = load(vsad, at + 16 * k);
        }
        if let Some(s) = $src {
            let (lc, rc) = (s.lcol[j], s.rcol[j]);
            let ln = _mm256_set1_epi8(s.ln[lc] as i8);
            let lo = _mm256_set1_epi8(s.lo[lc] as i8);
            for k in 0..$V / 2 {
                let an = absdiff8(ln, load32(s.rn, rc + 32 * k));
                let ao = absdiff8(lo, load32(s.ro, rc + 32 * k));
                // Both terms are at most 2·cap ≤ 126, so the difference fits i8.
                let d = _mm256_sub_epi8(an, ao);
                let d0 = _mm256_cvtepi8_epi16(_mm256_castsi256_si128(d));
                let d1 = _mm256_cvtepi8_epi16(_mm256_extracti128_si256::<1>(d));
                v[2 * k] = _mm256_add_epi16(v[2 * k], d0);
                v[2 * k + 1] = _mm256_add_epi16(v[2 * k + 1], d1);
                store(vsad, at + 32 * k, v[2 * k]);
                store(vsad, at + 32 * k + 16, v[2 * k + 1]);
            }
        }
        v
    }};
}

/// Least `u16` lane of `v` (`V` ≥ 2 vectors).
#[inline]
#[target_feature(enable = "avx2")]
fn hmin<const V: usize>(v: &[__m256i; V]) -> u16 {
    let mut m = v[0];
    for &s in &v[1..] {
        m = _mm256_min_epu16(m, s);
    }
    let m = _mm_min_epu16(_mm256_castsi256_si128(m), _mm256_extracti128_si256::<1>(m));
    (_mm_cvtsi128_si32(_mm_minpos_epu16(m)) & 0xffff) as u16
}

/// Winner, uniqueness and sub-pixel step of one pixel, as `matching::decide`: `(unique, disp16, cost)`, without
/// branches on the data (as in `z512`).
#[inline]
#[target_feature(enable = "avx2")]
fn decide<const V: usize>(g: &Geometry, sad: &[__m256i; V]) -> (bool, i16, i32) {
    let nd = 16 * V;
    let minsad = hmin(sad);
    let mv = _mm256_set1_epi16(minsad as i16);
    let mut eq = 0u64;
    for k in 0..V / 2 {
        let (a, b) = (_mm256_cmpeq_epi16(sad[2 * k], mv), _mm256_cmpeq_epi16(sad[2 * k + 1], mv));
        eq |= mask32(a, b) << (32 * k);
    }
    let mind = eq.trailing_zeros() as usize;
    let ms = i32::from(minsad);
    let mut unique = true;
    if g.uniqueness_ratio > 0 {
        let thresh = ms + ms * g.uniqueness_ratio / 100;
        let tv = _mm256_set1_epi16(thresh.clamp(0, i32::from(u16::MAX)) as u16 as i16);
        // Unsigned s <= t  ⇔  min(s, t) == s.
        let le_v = |s: __m256i| _mm256_cmpeq_epi16(_mm256_min_epu16(s, tv), s);
        let mut le = 0u64;
        for k in 0..V / 2 {
            le |= mask32(le_v(sad[2 * k]), le_v(sad[2 * k + 1])) << (32 * k);
        }
        unique = unique_outside(le, mind, nd);
    }
    let (pi, ni) = neighbours(mind, nd);
    let mut lanes = [0u16; 64];
    for (k, &s) in sad.iter().enumerate() {
        store(&mut lanes, 16 * k, s);
    }
    let (p, n) = (i32::from(lanes[pi]), i32::from(lanes[ni]));
    let (dv, cv) = subpixel(g, mind, ms, p, n);
    (unique, dv, cv)
}

/// One output row: updates every column of `vsad` (`ncols × 16V`) and `vtext` when `src` is given, then writes the
/// accepted pixels into `drow` / `crow` at `lofs + x`. `V` is 2 (32 disparities) or 4 (64).
#[target_feature(enable = "avx2")]
pub(super) fn row<const V: usize>(
    g: &Geometry,
    vsad: &mut [u16],
    vtext: &mut [i32],
    src: Option<&RowSrc<'_>>,
    drow: &mut [i16],
    crow: &mut [i32],
) {
    simd_row!(V, 16, _mm256_setzero_si256(), _mm256_add_epi16, _mm256_sub_epi16, g, vsad, vtext, src, drow, crow)
}
