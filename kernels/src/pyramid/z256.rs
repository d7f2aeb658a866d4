//! AVX2 rows of the u8 `pyr_down` fast band, for builds with AVX2 but without AVX-512BW/VL: the same two passes as
//! `down.rs`'s `band_rows_u8`, 32 source columns per vertical step and 32 outputs per horizontal step.
//!
//! ```text
//! vp[x + 2] = maddubs((r0, r1), (1, 4)) + maddubs((r2, r3), (6, 4)) + r4       bytes of two rows interleaved
//! out[x]    = (madd(vp[2x], vp[2x+1]; 1, 4) + madd(vp[2x+2], vp[2x+3]; 6, 4) + vp[2x+4] + 128) >> 8
//!             the u16 sums read as i16 pairs, 8 outputs per three loads; four such vectors narrowed by
//!             packus32, >> 8, packus16 and one dword permutation
//! ```
//!
//! Every product and sum is exact (`maddubs` sums at most 6·255 + 4·255 = 2550 in i16, the vertical sum is at most
//! 16·255 = 4080 so `madd` reads it as a non-negative i16, the horizontal sum at most 16·4080 + 128 = 65 408 fits
//! the u16 of `packus32`), so the result equals the scalar oracle bit for bit (`pyramid::tests` checks every width
//! and height on odd strides). Multiply-adds instead of the shifts of `z512.rs`: fewer operations, which matters on
//! CPUs that split every 256-bit operation in two (Zen 1); lane-crossing shuffles are kept to one per 32 outputs.

use core::arch::x86_64::*;
use std::mem::MaybeUninit;

/// `vp[x + 2] = 6·r[2][x] + 4·(r[1][x] + r[3][x]) + r[0][x] + r[4][x]` for `x < w / 32 · 32`; returns that count.
pub(super) fn vertical(r: [&[u8]; 5], vp: &mut [u16]) -> usize {
    // SAFETY: this module is compiled only when the build enables AVX2 (see `pyramid/mod.rs`).
    unsafe { vertical_avx2(r, vp) }
}

#[target_feature(enable = "avx2")]
fn vertical_avx2(r: [&[u8]; 5], vp: &mut [u16]) -> usize {
    let w = r[2].len();
    let n = w / 32 * 32;
    assert!(r.iter().all(|row| row.len() >= n) && vp.len() >= n + 2);
    let w01 = _mm256_set1_epi16(0x0401); // bytes (1, 4): r0 + 4·r1
    let w23 = _mm256_set1_epi16(0x0406); // bytes (6, 4): 6·r2 + 4·r3
    let zero = _mm256_setzero_si256();
    for x in (0..n).step_by(32) {
        // SAFETY: every row holds at least `n` bytes (asserted), so the 32 bytes at `x < n` are in bounds.
        let l = |k: usize| unsafe { _mm256_loadu_si256(r[k].as_ptr().add(x).cast()) };
        let (a, b, c, d, e) = (l(0), l(1), l(2), l(3), l(4));
        // In-lane unpacks: `lo` holds columns 0..8 and 16..24, `hi` columns 8..16 and 24..32.
        let lo = _mm256_add_epi16(
            _mm256_add_epi16(
                _mm256_maddubs_epi16(_mm256_unpacklo_epi8(a, b), w01),
                _mm256_maddubs_epi16(_mm256_unpacklo_epi8(c, d), w23),
            ),
            _mm256_unpacklo_epi8(e, zero),
        );
        let hi = _mm256_add_epi16(
            _mm256_add_epi16(
                _mm256_maddubs_epi16(_mm256_unpackhi_epi8(a, b), w01),
                _mm256_maddubs_epi16(_mm256_unpackhi_epi8(c, d), w23),
            ),
            _mm256_unpackhi_epi8(e, zero),
        );
        // SAFETY: `vp` holds at least `n + 2` entries (asserted): 4 × 8 u16 from `x + 2`, ending at `x + 34 ≤ n + 2`.
        unsafe {
            let p = vp.as_mut_ptr().add(x + 2);
            _mm_storeu_si128(p.cast(), _mm256_castsi256_si128(lo));
            _mm_storeu_si128(p.add(8).cast(), _mm256_castsi256_si128(hi));
            _mm_storeu_si128(p.add(16).cast(), _mm256_extracti128_si256::<1>(lo));
            _mm_storeu_si128(p.add(24).cast(), _mm256_extracti128_si256::<1>(hi));
        }
    }
    n
}

/// `out[x]` of the horizontal pass for `x < out.len() / 32 · 32`, reading `vp[2x ..= 2x + 67]`; returns that count.
pub(super) fn horizontal(vp: &[u16], out: &mut [MaybeUninit<u8>]) -> usize {
    // SAFETY: this module is compiled only when the build enables AVX2 (see `pyramid/mod.rs`).
    unsafe { horizontal_avx2(vp, out) }
}

#[target_feature(enable = "avx2")]
fn horizontal_avx2(vp: &[u16], out: &mut [MaybeUninit<u8>]) -> usize {
    let n = out.len() / 32 * 32;
    if n == 0 {
        return 0;
    }
    assert!(vp.len() >= 2 * (n - 32) + 68);
    let w01 = _mm256_set1_epi32(0x0004_0001); // i16 pairs (1, 4)
    let w23 = _mm256_set1_epi32(0x0004_0006); // i16 pairs (6, 4)
    let lo16 = _mm256_set1_epi32(0xFFFF);
    let rnd = _mm256_set1_epi32(128);
    // packus32 then packus16 leave dword j of the result holding outputs of vector j % 4, half j / 4.
    let order = _mm256_setr_epi32(0, 4, 1, 5, 2, 6, 3, 7);
    for x in (0..n).step_by(32) {
        // Outputs `x + 8q .. x + 8q + 8` as u32: 16 u16 from `2(x + 8q) + o` for o = 0, 2, 4.
        let sum = |q: usize| {
            // SAFETY: 16 u16 from `2x + 16q + o ≤ 2(n − 32) + 52` end at most at `2(n − 32) + 68 ≤ vp.len()`
            // (asserted).
            let ld = |o: usize| unsafe { _mm256_loadu_si256(vp.as_ptr().add(2 * x + 16 * q + o).cast()) };
            _mm256_add_epi32(
                _mm256_add_epi32(_mm256_madd_epi16(ld(0), w01), _mm256_madd_epi16(ld(2), w23)),
                _mm256_add_epi32(_mm256_and_si256(ld(4), lo16), rnd),
            )
        };
        let ab = _mm256_srli_epi16::<8>(_mm256_packus_epi32(sum(0), sum(1)));
        let cd = _mm256_srli_epi16::<8>(_mm256_packus_epi32(sum(2), sum(3)));
        let b = _mm256_permutevar8x32_epi32(_mm256_packus_epi16(ab, cd), order);
        // SAFETY: `x + 32 ≤ n ≤ out.len()`.
        unsafe { _mm256_storeu_si256(out.as_mut_ptr().add(x).cast(), b) };
    }
    n
}
