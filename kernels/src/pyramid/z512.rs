//! AVX-512BW rows of the u8 `pyr_down` fast band: the same two passes as `down.rs`'s `band_rows_u8`, 32 source
//! columns per vertical step and 16 outputs per horizontal step.
//!
//! ```text
//! vp[x + 2] = 6·r2[x] + 4·(r1[x] + r3[x]) + r0[x] + r4[x]         u16 lanes, 32 columns per step
//! out[x]    = (vp[2x] + vp[2x+4] + 4·(vp[2x+1] + vp[2x+3]) + 6·vp[2x+2] + 128) >> 8
//!             the u16 sums read as u32 pairs (low half even column, high half odd), 16 outputs per three loads,
//!             narrowed by one vpmovdb
//! ```
//!
//! Integer sums are exact, so the result equals the scalar oracle bit for bit (`pyramid::tests` checks every
//! width and height on odd strides). Compiled only when the build enables AVX-512F/BW/VL.

use core::arch::x86_64::*;
use std::mem::MaybeUninit;

/// `vp[x + 2] = 6·r[2][x] + 4·(r[1][x] + r[3][x]) + r[0][x] + r[4][x]` for `x < w / 32 · 32`; returns that count.
pub(super) fn vertical(r: [&[u8]; 5], vp: &mut [u16]) -> usize {
    // SAFETY: this module is compiled only when the build enables AVX-512F/BW/VL (see `pyramid/mod.rs`).
    unsafe { vertical_avx512(r, vp) }
}

#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn vertical_avx512(r: [&[u8]; 5], vp: &mut [u16]) -> usize {
    let w = r[2].len();
    let n = w / 32 * 32;
    assert!(r.iter().all(|row| row.len() >= n) && vp.len() >= n + 2);
    for x in (0..n).step_by(32) {
        // SAFETY: every row holds at least `n` bytes (asserted), so the 32 bytes at `x < n` are in bounds.
        let l = |k: usize| unsafe { _mm512_cvtepu8_epi16(_mm256_loadu_si256(r[k].as_ptr().add(x).cast())) };
        // 6a = 4a + 2a, 4b = b << 2: shifts instead of multiplies.
        let (c, m) = (l(2), _mm512_add_epi16(l(1), l(3)));
        let v = _mm512_add_epi16(
            _mm512_add_epi16(
                _mm512_add_epi16(_mm512_slli_epi16::<2>(c), _mm512_slli_epi16::<1>(c)),
                _mm512_slli_epi16::<2>(m),
            ),
            _mm512_add_epi16(l(0), l(4)),
        );
        // SAFETY: `vp` holds at least `n + 2` entries (asserted): 32 u16 at `x + 2 ≤ n − 30`.
        unsafe { _mm512_storeu_si512(vp.as_mut_ptr().add(x + 2).cast(), v) };
    }
    n
}

/// `out[x]` of the horizontal pass for `x < out.len() / 16 · 16`, reading `vp[2x ..= 2x + 35]`; returns that count.
pub(super) fn horizontal(vp: &[u16], out: &mut [MaybeUninit<u8>]) -> usize {
    // SAFETY: this module is compiled only when the build enables AVX-512F/BW/VL (see `pyramid/mod.rs`).
    unsafe { horizontal_avx512(vp, out) }
}

#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn horizontal_avx512(vp: &[u16], out: &mut [MaybeUninit<u8>]) -> usize {
    let n = out.len() / 16 * 16;
    if n == 0 {
        return 0;
    }
    assert!(vp.len() >= 2 * (n - 16) + 36);
    let lo16 = _mm512_set1_epi32(0xFFFF);
    let rnd = _mm512_set1_epi32(128);
    for x in (0..n).step_by(16) {
        // SAFETY: 32 u16 from `2x + o ≤ 2(n − 16) + 4` end at most at `2(n − 16) + 36 ≤ vp.len()` (asserted).
        let pairs = |o: usize| unsafe { _mm512_loadu_si512(vp.as_ptr().add(2 * x + o).cast()) };
        let (p0, p1, p2) = (pairs(0), pairs(2), pairs(4));
        let lo = |p: __m512i| _mm512_and_si512(p, lo16);
        let hi = |p: __m512i| _mm512_srli_epi32::<16>(p);
        let (c, m) = (lo(p1), _mm512_add_epi32(hi(p0), hi(p1)));
        let s = _mm512_add_epi32(
            _mm512_add_epi32(_mm512_add_epi32(lo(p0), lo(p2)), rnd),
            _mm512_add_epi32(
                _mm512_slli_epi32::<2>(m),
                _mm512_add_epi32(_mm512_slli_epi32::<2>(c), _mm512_slli_epi32::<1>(c)),
            ),
        );
        let b = _mm512_cvtepi32_epi8(_mm512_srli_epi32::<8>(s));
        // SAFETY: `x + 16 ≤ n ≤ out.len()`.
        unsafe { _mm_storeu_si128(out.as_mut_ptr().add(x).cast(), b) };
    }
    n
}
