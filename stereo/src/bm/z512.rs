//! AVX-512BW row pass of StereoBM's `u16` ("shorts") path for 32 or 64 disparities (`K` = 1 or 2 vectors of 32
//! `u16` lanes), the same arithmetic as `matching`'s portable row pass and bit-identical to it.
//!
//! ```text
//! per column j (entering the horizontal window):
//!     diff = |ln − R_new[j + d]| − |lo − R_old[j + d]|     in i8 lanes (both terms are 0..=126)
//!     vsad[j] += sign_extend(diff)                         u16 lanes, wrapping (true sums < 2^15)
//! per pixel x:  sad += vsad[x + win] − vsad[x]              kept in K registers across the row
//!     minsad = horizontal u16 minimum; mind = lowest set bit of (sad == minsad)
//!     uniqueness: any bit of (sad <= thresh) outside [mind − 1, mind + 1]  -> invalid
//! ```
//! Why: LLVM keeps the portable pass's running `sad` in memory and uses 256-bit vectors; here it stays in
//! registers, the byte work is done in 32-byte lanes and the winner search is a mask. Compiled only when the build
//! enables AVX-512BW (the workspace builds with `target-cpu=native`); `bm::tests` checks it equals the portable pass.

use core::arch::x86_64::*;

use super::matching::{Geometry, RowSrc, absdiff8, load32, neighbours, simd_row, subpixel, unique_outside};

/// 32 `u16` of `v` from `at`.
#[inline]
#[target_feature(enable = "avx512f,avx512bw")]
fn load(v: &[u16], at: usize) -> __m512i {
    let s = &v[at..at + 32];
    // SAFETY: `s` holds 32 u16 = 64 bytes; unaligned loads are allowed.
    unsafe { _mm512_loadu_si512(s.as_ptr().cast()) }
}

/// Stores 32 `u16` into `v` from `at`.
#[inline]
#[target_feature(enable = "avx512f,avx512bw")]
fn store(v: &mut [u16], at: usize, x: __m512i) {
    let s = &mut v[at..at + 32];
    // SAFETY: `s` holds 32 u16 = 64 bytes; unaligned stores are allowed.
    unsafe { _mm512_storeu_si512(s.as_mut_ptr().cast(), x) }
}

/// Column `j`'s vertical window sums (`[__m512i; K]`), moved down a row and stored back when `src` is given.
/// A macro rather than a function: LLVM did not inline the function (measured: its result went through the stack).
macro_rules! column {
    ($K:expr, $vsad:expr, $j:expr, $src:expr) => {{
        let (vsad, j): (&mut [u16], usize) = ($vsad, $j);
        let at = j * 32 * $K;
        let mut v = [_mm512_setzero_si512(); $K];
        for (k, vk) in v.iter_mut().enumerate() {
            *vk = load(vsad, at + 32 * k);
        }
        if let Some(s) = $src {
            let (lc, rc) = (s.lcol[j], s.rcol[j]);
            let ln = _mm256_set1_epi8(s.ln[lc] as i8);
            let lo = _mm256_set1_epi8(s.lo[lc] as i8);
            for (k, vk) in v.iter_mut().enumerate() {
                let an = absdiff8(ln, load32(s.rn, rc + 32 * k));
                let ao = absdiff8(lo, load32(s.ro, rc + 32 * k));
                // Both terms are at most 2·cap ≤ 126, so the difference fits i8.
                let d = _mm512_cvtepi8_epi16(_mm256_sub_epi8(an, ao));
                *vk = _mm512_add_epi16(*vk, d);
                store(vsad, at + 32 * k, *vk);
            }
        }
        v
    }};
}

/// Least `u16` lane of `v`.
#[inline]
#[target_feature(enable = "avx512f,avx512bw")]
fn hmin(v: __m512i) -> u16 {
    let m = _mm256_min_epu16(_mm512_castsi512_si256(v), _mm512_extracti64x4_epi64::<1>(v));
    let m = _mm_min_epu16(_mm256_castsi256_si128(m), _mm256_extracti128_si256::<1>(m));
    (_mm_cvtsi128_si32(_mm_minpos_epu16(m)) & 0xffff) as u16
}

/// Winner, uniqueness and sub-pixel step of one pixel, as `matching::decide`: `(unique, disp16, cost)`, computed
/// without branches (the uniqueness outcome is data-dependent and mispredicts; a branch on it measured slower).
#[inline]
#[target_feature(enable = "avx512f,avx512bw")]
fn decide<const K: usize>(g: &Geometry, sad: &[__m512i; K]) -> (bool, i16, i32) {
    let nd = 32 * K;
    let mut m = sad[0];
    for &s in &sad[1..] {
        m = _mm512_min_epu16(m, s);
    }
    let minsad = hmin(m);
    let mv = _mm512_set1_epi16(minsad as i16);
    let mut eq = 0u64;
    for (k, &s) in sad.iter().enumerate() {
        eq |= u64::from(_mm512_cmpeq_epi16_mask(s, mv)) << (32 * k);
    }
    let mind = eq.trailing_zeros() as usize;
    let ms = i32::from(minsad);
    let mut unique = true;
    if g.uniqueness_ratio > 0 {
        let thresh = ms + ms * g.uniqueness_ratio / 100;
        let tv = _mm512_set1_epi16(thresh.clamp(0, i32::from(u16::MAX)) as u16 as i16);
        let mut le = 0u64;
        for (k, &s) in sad.iter().enumerate() {
            le |= u64::from(_mm512_cmple_epu16_mask(s, tv)) << (32 * k);
        }
        unique = unique_outside(le, mind, nd);
    }
    // sad[mind + 1] and sad[mind − 1] (mirrored at the ends) by one lane permute into lanes 0 and 1 (reading them
    // back from a stored copy measured slower: the narrow loads wait for the wide stores).
    let (pi, ni) = neighbours(mind, nd);
    let idx = _mm512_zextsi128_si512(_mm_cvtsi32_si128((pi | ni << 16) as i32));
    let pn =
        if K == 1 { _mm512_permutexvar_epi16(idx, sad[0]) } else { _mm512_permutex2var_epi16(sad[0], idx, sad[K - 1]) };
    let pn = _mm_cvtsi128_si32(_mm512_castsi512_si128(pn)) as u32;
    let (p, n) = ((pn & 0xffff) as i32, (pn >> 16) as i32);
    let (dv, cv) = subpixel(g, mind, ms, p, n);
    (unique, dv, cv)
}

/// One output row: updates every column of `vsad` (`ncols × 32K`) and `vtext` when `src` is given, then writes the
/// accepted pixels into `drow` / `crow` at `lofs + x`.
#[target_feature(enable = "avx512f,avx512bw")]
pub(super) fn row<const K: usize>(
    g: &Geometry,
    vsad: &mut [u16],
    vtext: &mut [i32],
    src: Option<&RowSrc<'_>>,
    drow: &mut [i16],
    crow: &mut [i32],
) {
    simd_row!(K, 32, _mm512_setzero_si512(), _mm512_add_epi16, _mm512_sub_epi16, g, vsad, vtext, src, drow, crow)
}
