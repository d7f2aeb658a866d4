//! AVX2 + FMA tile loops of the f32 matcher (builds without AVX-512), shaped for Zen 1: the f32 tile, and an exact
//! integer tile for integer-valued descriptors ([`knn_exact_int`]).
//!
//! ```text
//! for each band of BAND queries (rayon), for each chunk of CHUNK trains (L2), for each group of 4 trains (L1):
//!     for each pair of queries in the band (the band stays in L1):
//!         acc[i][j] = fma(q − t, q − t, acc[i][j])  (L1: acc + |q − t|)   over the 8-lane columns, 2 × 4 ymm
//!         reduce the 8 accumulators together (extract + add, then two shuffle + add rounds) → 2 × 4 raw sums
//!         per query: one vector compare of its 4 sums with its k-th best raw value; offer only the lanes below
//! integer-valued rows whose sums are exact in f32: the same loops on i16 rows shifted by the minimum,
//!         acc[i][j] += madd(q − t, q − t)  (L1: madd(|q − t|, 1))   16 pairs per instruction, exact in i32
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
//! Measured on the 2-core Zen 1 (thread CPU time): the f32 tile alone on L1-resident rows does 9–10 element pairs
//! per ns (3 × 3 about the same), the whole f32 matcher 8.5, so the tile arithmetic is the limit (mixed FMA and
//! FADD streams issue only ~1.15 ymm ops per cycle there, not 2); the i16 tile alone does 14–17 pairs per ns.

use super::{KBest, Norm};
use crate::image::ImageView;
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
unsafe fn tile_f32<const L1: bool>(q: *const f32, t: *const f32, w: usize) -> (__m128, __m128) {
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
    knn(q, t, w, nq, nt, k, norm)
}

/// A tile element type: `f32` (the general path) or `i16` (the exact integer path).
trait Elem: Sized + Sync {
    /// One 2 × 4 tile on slices (checking every length the pointer tiles rely on).
    ///
    /// # Safety
    /// The CPU must support AVX2 and FMA (this module is compiled only for builds that enable them).
    unsafe fn tile<const L1: bool>(q: &[Self], t: &[Self], w: usize) -> (__m128, __m128);
}

impl Elem for f32 {
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn tile<const L1: bool>(q: &[f32], t: &[f32], w: usize) -> (__m128, __m128) {
        assert!(q.len() >= QB * w && t.len() >= TB * w && w.is_multiple_of(LANES), "tile rows");
        // SAFETY: QB and TB rows of `w` floats, `w` a multiple of 8 (checked above).
        unsafe { tile_f32::<L1>(q.as_ptr(), t.as_ptr(), w) }
    }
}

impl Elem for i16 {
    #[inline]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn tile<const L1: bool>(q: &[i16], t: &[i16], w: usize) -> (__m128, __m128) {
        assert!(q.len() >= QB * w && t.len() >= TB * w && w.is_multiple_of(LANES16), "tile rows");
        // SAFETY: QB and TB rows of `w` values, `w` a multiple of 16 (checked above).
        unsafe { tile_i16::<L1>(q.as_ptr(), t.as_ptr(), w) }
    }
}

/// The band loop: k-best lists of the `nq` queries against the first `nt` trains (packed rows of `w` elements).
fn knn<T: Elem>(q: &[T], t: &[T], w: usize, nq: usize, nt: usize, k: usize, norm: Norm) -> Vec<KBest> {
    const BAND: usize = 32; // queries per rayon task (a multiple of QB): 16 KB of 128-float rows, kept in L1
    let mut out: Vec<KBest> = (0..nq).map(|_| KBest::new(k)).collect();
    out.par_chunks_mut(BAND).enumerate().for_each(|(bi, band)| {
        let qrows = &q[bi * BAND * w..];
        // SAFETY: this module is compiled only when the build enables AVX2 and FMA.
        unsafe {
            if norm == Norm::L1 {
                knn_band::<T, true>(band, qrows, t, w, nt)
            } else {
                knn_band::<T, false>(band, qrows, t, w, nt)
            }
        }
    });
    out
}

/// The k-best lists `band` of the queries whose rows start `qrows`, against the first `nt` rows of `t`.
#[target_feature(enable = "avx2,fma")]
fn knn_band<T: Elem, const L1: bool>(band: &mut [KBest], qrows: &[T], t: &[T], w: usize, nt: usize) {
    const CHUNK: usize = 256; // trains per cache block (a multiple of TB): 128 KB of f32 rows, kept in L2
    let mut c0 = 0;
    while c0 < nt {
        let c1 = (c0 + CHUNK).min(nt);
        let mut tj = c0;
        while tj < c1 {
            let tt = &t[tj * w..(tj + TB) * w];
            let mut qi = 0;
            while qi < band.len() {
                // SAFETY: this function runs only with AVX2 and FMA (its own target features).
                let (s0, s1) = unsafe { T::tile::<L1>(&qrows[qi * w..(qi + QB) * w], tt, w) };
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

/// Lanes of the exact integer path.
const LANES16: usize = 16;

/// The raw sums of one 2 × 4 tile of `i16` rows, exact in `i32` and converted to `f32`: lane sums of
/// `madd(d, d)` (L1: `madd(|d|, 1)`) with `d = q − t` in `i16`.
///
/// # Safety
/// `q` must be valid for reading `2 · w` values, `t` for `4 · w` values, and `w` must be a multiple of 16.
#[inline]
#[target_feature(enable = "avx2,fma")]
unsafe fn tile_i16<const L1: bool>(q: *const i16, t: *const i16, w: usize) -> (__m128, __m128) {
    let mut a = [_mm256_setzero_si256(); QB * TB];
    let ones = _mm256_set1_epi16(1);
    let mut c = 0;
    while c < w {
        // SAFETY: c + 16 ≤ w, so every load stays inside the rows the caller vouches for.
        let (tv, qv) = unsafe {
            let ld = |p: *const i16| _mm256_loadu_si256(p.cast());
            let tv = [ld(t.add(c)), ld(t.add(w + c)), ld(t.add(2 * w + c)), ld(t.add(3 * w + c))];
            (tv, [ld(q.add(c)), ld(q.add(w + c))])
        };
        for i in 0..QB {
            for j in 0..TB {
                let d = _mm256_sub_epi16(qv[i], tv[j]);
                let p = if L1 { _mm256_madd_epi16(_mm256_abs_epi16(d), ones) } else { _mm256_madd_epi16(d, d) };
                a[i * TB + j] = _mm256_add_epi32(a[i * TB + j], p);
            }
        }
        c += LANES16;
    }
    (reduce4_i32(&a[..TB]), reduce4_i32(&a[TB..]))
}

/// The totals of four `i32` accumulators, as exact `f32` (every total is below 2²⁴).
#[inline]
#[target_feature(enable = "avx2,fma")]
fn reduce4_i32(a: &[__m256i]) -> __m128 {
    let h = _mm256_hadd_epi32(_mm256_hadd_epi32(a[0], a[1]), _mm256_hadd_epi32(a[2], a[3]));
    _mm_cvtepi32_ps(_mm_add_epi32(_mm256_castsi256_si128(h), _mm256_extracti128_si256::<1>(h)))
}

/// The exact integer path: when every value of `q` and `t` is an integer and their spread `R = max − min` keeps
/// every sum exact in `f32` (`w · R² < 2²⁴` for L2, `w · R < 2²⁴` and `R < 2¹⁵` for L1), every partial sum of the
/// `f32` paths (scalar and SIMD, in any order) is an exact integer, so their result is the exact integer sum. Here
/// the rows are shifted by `min` into `i16` and summed exactly in `i32` (`vpmaddwd`: 16 pairs per instruction
/// instead of 8, the same 2 × 4 tile): the same distances bit for bit, about 1.5× faster on Zen 1. SIFT
/// descriptors (integers 0..=255, `128 · 255² < 2²⁴`) take this path. `None` when the values do not qualify.
pub(crate) fn knn_exact_int(q: ImageView<'_, f32>, t: ImageView<'_, f32>, k: usize, norm: Norm) -> Option<Vec<KBest>> {
    let w = q.width();
    let (mut lo, mut hi) = (f32::INFINITY, f32::NEG_INFINITY);
    for &v in q.rows().chain(t.rows()).flatten() {
        if v.fract() != 0.0 {
            return None;
        }
        lo = lo.min(v);
        hi = hi.max(v);
    }
    let r = f64::from(hi) - f64::from(lo);
    let bound = if norm == Norm::L1 { w as f64 * r } else { w as f64 * r * r };
    if !(bound < 16_777_216.0 && r < 32_768.0) || t.width() != w {
        return None;
    }
    let wp = w.div_ceil(LANES16) * LANES16;
    let pack = |v: ImageView<'_, f32>| {
        let rows = v.height().div_ceil(super::ROW_MULTIPLE) * super::ROW_MULTIPLE;
        let mut out = vec![0i16; rows * wp];
        for (i, row) in v.rows().enumerate() {
            for (o, &x) in out[i * wp..i * wp + w].iter_mut().zip(row) {
                *o = (x - lo) as i16; // exact: an integer in 0..=R
            }
        }
        out
    };
    let (pq, pt) = (pack(q), pack(t));
    let (nq, nt) = (q.height(), t.height());
    Some(knn(&pq, &pt, wp, nq, nt, k, norm))
}
