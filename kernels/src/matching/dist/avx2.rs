//! AVX2 + FMA tile loop of the f32 matcher (builds without AVX-512), shaped for Zen 1.
//!
//! ```text
//! for each band of BAND queries (rayon), for each chunk of CHUNK trains (L2), for each group of 4 trains (L1):
//!     for each pair of queries in the band (the band stays in L1):
//!         acc[i][j] = fma(q − t, q − t, acc[i][j])  (L1: acc + |q − t|)   over the 8-lane columns, 2 × 4 ymm
//!         reduce the 8 accumulators together (extract + add, then two shuffle + add rounds) → 2 × 4 raw sums
//!         per query: one vector compare of its 4 sums with its k-th best raw value; offer only the lanes below
//! ```
//!
//! Each lane does the same IEEE operations in the same order as the `wide::f32x8` tile of the generic path, and the
//! reduction adds in `f32x8::reduce_add`'s tree, `((l0 + l4) + (l2 + l6)) + ((l1 + l5) + (l3 + l7))`, so the
//! distances are bit-identical to it. What changes is the work around the arithmetic: no bounds checks or pointer
//! reloads in the column loop (the generic loop spent about as many integer instructions as vector ones), one
//! reduction for eight sums instead of eight, and a compare that skips `offer` for the tiles that cannot enter.
//! Zen 1 splits each ymm op into two 128-bit µops: the 8 subtractions of a column step run on the two FADD pipes
//! and the 8 FMAs on the two FMA pipes, 8 cycles per step against 6 for the 12 half-loads, so 2 × 4 (8
//! accumulators + 4 train vectors + 1 query vector + 1 difference of 16 registers) is the balanced shape.

use super::{KBest, Norm};
use core::arch::x86_64::*;
use rayon::prelude::*;

/// Lanes of a vector.
pub(crate) const LANES: usize = 8;
/// Queries per tile.
pub(crate) const QB: usize = 2;
/// Trains per tile.
pub(crate) const TB: usize = 4;

/// The raw sums of one 2 × 4 tile: `[q0·t0, q0·t1, q0·t2, q0·t3]`, `[q1·t0, ..]`.
///
/// # Safety
/// `q` must be valid for reading `2 · w` floats, `t` for `4 · w` floats, and `w` must be a multiple of 8.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn tile<const L1: bool>(q: *const f32, t: *const f32, w: usize) -> (__m128, __m128) {
    let mut a = [_mm256_setzero_ps(); QB * TB];
    let abs_mask = _mm256_castsi256_ps(_mm256_set1_epi32(0x7fff_ffff));
    let mut c = 0;
    while c < w {
        // SAFETY: c + 8 ≤ w, so every load stays inside the rows the caller vouches for.
        let (tv, qv) = unsafe {
            let tv = [
                _mm256_loadu_ps(t.add(c)),
                _mm256_loadu_ps(t.add(w + c)),
                _mm256_loadu_ps(t.add(2 * w + c)),
                _mm256_loadu_ps(t.add(3 * w + c)),
            ];
            (tv, [_mm256_loadu_ps(q.add(c)), _mm256_loadu_ps(q.add(w + c))])
        };
        for i in 0..QB {
            for j in 0..TB {
                let d = _mm256_sub_ps(qv[i], tv[j]);
                let k = i * TB + j;
                a[k] = if L1 { _mm256_add_ps(a[k], _mm256_and_ps(d, abs_mask)) } else { _mm256_fmadd_ps(d, d, a[k]) };
            }
        }
        c += LANES;
    }
    (reduce4(&a[..TB]), reduce4(&a[TB..]))
}

/// The horizontal sums of four accumulators, each in `f32x8::reduce_add`'s order.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn reduce4(a: &[__m256]) -> __m128 {
    // h[i] = lanes i + (i + 4)
    let h: [__m128; 4] =
        std::array::from_fn(|k| _mm_add_ps(_mm256_castps256_ps128(a[k]), _mm256_extractf128_ps::<1>(a[k])));
    // r = [h0₀ + h0₂, h0₁ + h0₃, h1₀ + h1₂, h1₁ + h1₃] (and the same for h2, h3)
    let r01 = _mm_add_ps(_mm_shuffle_ps::<0x44>(h[0], h[1]), _mm_shuffle_ps::<0xEE>(h[0], h[1]));
    let r23 = _mm_add_ps(_mm_shuffle_ps::<0x44>(h[2], h[3]), _mm_shuffle_ps::<0xEE>(h[2], h[3]));
    // s[k] = r₂ₖ + r₂ₖ₊₁
    _mm_add_ps(_mm_shuffle_ps::<0x88>(r01, r23), _mm_shuffle_ps::<0xDD>(r01, r23))
}

/// Offers the lanes of `s` (trains `tj..tj + 4`, those below `nt` only) whose raw value can enter `best`.
#[inline]
#[target_feature(enable = "avx2,fma")]
fn offer4<const L1: bool>(best: &mut KBest, s: __m128, tj: usize, nt: usize) {
    let mut m = _mm_movemask_ps(_mm_cmplt_ps(s, _mm_set1_ps(best.raw_worst))) as u32;
    if nt - tj < TB {
        m &= (1 << (nt - tj)) - 1;
    }
    if m == 0 {
        return;
    }
    let mut v = [0f32; 4];
    // SAFETY: `v` holds 4 floats; unaligned stores are allowed.
    unsafe { _mm_storeu_ps(v.as_mut_ptr(), s) };
    while m != 0 {
        let b = m.trailing_zeros() as usize;
        if L1 {
            best.offer::<false>(v[b], tj + b);
        } else {
            best.offer::<true>(v[b], tj + b);
        }
        m &= m - 1;
    }
}

/// SIMD k-best. `q` holds `nq_pad` rows and `t` holds `nt_pad` rows of `w` floats (`w` a multiple of [`LANES`],
/// row counts multiples of `ROW_MULTIPLE`); only the first `nq` / `nt` rows are real.
pub(crate) fn knn_simd_f32(q: &[f32], t: &[f32], w: usize, nq: usize, nt: usize, k: usize, norm: Norm) -> Vec<KBest> {
    if norm == Norm::L1 { knn::<true>(q, t, w, nq, nt, k) } else { knn::<false>(q, t, w, nq, nt, k) }
}

fn knn<const L1: bool>(q: &[f32], t: &[f32], w: usize, nq: usize, nt: usize, k: usize) -> Vec<KBest> {
    const BAND: usize = 32; // queries per rayon task (a multiple of QB): 16 KB of 128-float rows, kept in L1
    assert!(w > 0 && w.is_multiple_of(LANES), "row width {w} must be a positive multiple of {LANES}");
    let mut out: Vec<KBest> = (0..nq).map(|_| KBest::new(k)).collect();
    out.par_chunks_mut(BAND).enumerate().for_each(|(bi, band)| {
        let qrows = &q[bi * BAND * w..];
        // SAFETY: this module is compiled only when the build enables AVX2 and FMA.
        unsafe { knn_band::<L1>(band, qrows, t, w, nt) }
    });
    out
}

/// The k-best lists `band` of the queries whose rows start `qrows`, against the first `nt` rows of `t`.
#[target_feature(enable = "avx2,fma")]
fn knn_band<const L1: bool>(band: &mut [KBest], qrows: &[f32], t: &[f32], w: usize, nt: usize) {
    const CHUNK: usize = 256; // trains per cache block (a multiple of TB): 128 KB, kept in L2
    let mut c0 = 0;
    while c0 < nt {
        let c1 = (c0 + CHUNK).min(nt);
        let mut tj = c0;
        while tj < c1 {
            let tt = &t[tj * w..(tj + TB) * w];
            let mut qi = 0;
            while qi < band.len() {
                let qq = &qrows[qi * w..(qi + QB) * w];
                // SAFETY: `qq` holds QB = 2 rows and `tt` TB = 4 rows of `w` floats (the slicing checks it), and
                // `w` is a multiple of 8 (asserted by the caller).
                let (s0, s1) = unsafe { tile::<L1>(qq.as_ptr(), tt.as_ptr(), w) };
                offer4::<L1>(&mut band[qi], s0, tj, nt);
                if qi + 1 < band.len() {
                    offer4::<L1>(&mut band[qi + 1], s1, tj, nt);
                }
                qi += QB;
            }
            tj += TB;
        }
        c0 = c1;
    }
}
