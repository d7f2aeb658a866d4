//! AVX2-build window loops for windows up to 31 × 31: 128-bit `i16x8` chunks, one per OpenCV group of eight pixels.
//!
//! ```text
//! per row y, chunk c (pixels 8c .. 8c+7):
//!   lo, hi   = (madd(zip(J00,J01), w01) + madd(zip(J10,J11), w23) + 2⁸) >> 9     pixels 0..3, 4..7 as i32
//!   J        = blend(lo, hi << 16)        "paired" i16 order 0 4 1 5 2 6 3 7, no shuffle needed
//!   d        = J − I;  madd(d, Ix) = OpenCV's pair sums dₖ·Ixₖ + dₖ₊₄·Ixₖ₊₄ in i32 lane k
//!   whole groups: qx += f32(pair sums)     OpenCV's f32×4 chain, same operations in the same order
//!   tail chunk:   exact i32 sum S and bound B = Σ|d|·|Ix|; B < 2²⁴ ⇒ OpenCV's serial f32 sum equals S,
//!                 else it is replayed from the stored d rows
//! extract: I as above; Ix, Iy interpolated on the interleaved pairs (>> 14), split into paired order by two
//!          shifts and two blends; A summed in OpenCV's order (natural-order f32×4 per four pixels, serial tail)
//! ```
//!
//! Why 128-bit chunks and not 256-bit vectors: on Zen 1 (this project's AVX2 machine) every 256-bit operation is
//! two 128-bit µops, so the cost is the number of 128-bit chunks; a 21-pixel row is three chunks either way
//! (16 + 8 in ymm + xmm, or 3 × 8), and the 8-pixel chunk is exactly OpenCV's group, so group lanes need no
//! cross-lane permutes (AVX2 has no `vpermt2w`). The loops are monomorphised on the chunk count and on whether a
//! tail chunk exists. The values are the same integers and the f32 operations the same IEEE operations in the same
//! order as [`super::window`]'s scalar oracle, so results are bit-identical to it (and so to OpenCV);
//! `flow::tests` checks this on every width 1..=31.
//!
//! Ranges: `|I|, |J| ≤ 255·32`, `|Ix|, |Iy| ≤ 16·255`, so `|d| ≤ 8160` fits `i16`, a `vpmaddwd` lane is at most
//! 6.7e7 and 31 rows of them (the bound accumulator) stay below 2³¹. Rows are read without masks, up to
//! `⌈w/8⌉·8 + 1 − w ≤ 8` pixels past the window (within the pyramid's `READ_PAST`); the callers check the lengths.
//!
//! Compiled only when the build enables AVX2 and not AVX-512BW/VL (those builds use `z512.rs`).

use super::window::Src;
use crate::simd::Aligned;
use core::arch::x86_64::*;

/// Widest (and tallest) window these loops take.
pub(crate) const MAX_WIN: usize = 31;

/// `i16` per patch row (four chunks).
const L: usize = 32;

/// The prev-frame patch in `i16`, `32 × h`, every chunk in paired order: `I`, `Ix`, `Iy` (zero past `w`); and,
/// for the tail chunk only (`8 × h`), `|Ix|`, `|Iy|` and the last mismatch's `d` rows for the rare serial replay.
#[derive(Default)]
pub(crate) struct Patch8 {
    w: usize,
    h: usize,
    i: Aligned<i16>,
    ix: Aligned<i16>,
    iy: Aligned<i16>,
    aix: Aligned<i16>,
    aiy: Aligned<i16>,
    d: Aligned<i16>,
    /// All-ones in the tail chunk's lanes that hold pixels inside the window (paired order).
    keep: [i16; 8],
}

/// Lane of pixel `j` (0..8) of a chunk in paired order.
fn lane(j: usize) -> usize {
    if j < 4 { 2 * j } else { 2 * (j - 4) + 1 }
}

impl Patch8 {
    /// Sizes the buffers for a `w × h` window (`1 ≤ w, h ≤ MAX_WIN`), allocating only when it changes.
    pub(crate) fn prepare(&mut self, w: usize, h: usize) {
        debug_assert!((1..=MAX_WIN).contains(&w) && h <= MAX_WIN);
        if (self.w, self.h) == (w, h) && self.i.len() == L * h {
            return;
        }
        (self.w, self.h) = (w, h);
        for v in [&mut self.i, &mut self.ix, &mut self.iy] {
            v.reset(L * h);
        }
        for v in [&mut self.aix, &mut self.aiy, &mut self.d] {
            v.reset(8 * h);
        }
        let t = w % 8;
        self.keep = [0; 8];
        for j in 0..t {
            self.keep[lane(j)] = -1;
        }
    }
}

#[inline]
#[target_feature(enable = "avx2")]
fn ld(v: &[i16], at: usize) -> __m128i {
    let s = &v[at..at + 8];
    // SAFETY: `s` holds 8 i16 = 16 bytes; unaligned loads are allowed.
    unsafe { _mm_loadu_si128(s.as_ptr().cast()) }
}

#[inline]
#[target_feature(enable = "avx2")]
fn st(v: &mut [i16], at: usize, x: __m128i) {
    let s = &mut v[at..at + 8];
    // SAFETY: `s` holds 8 i16 = 16 bytes; unaligned stores are allowed.
    unsafe { _mm_storeu_si128(s.as_mut_ptr().cast(), x) }
}

/// A pair of `i16` weights `(lo, hi)` broadcast to every 32-bit lane.
#[inline]
#[target_feature(enable = "avx2")]
fn pair(lo: i32, hi: i32) -> __m128i {
    _mm_set1_epi32((hi << 16) | (lo & 0xFFFF))
}

/// Interleaved `vpmaddwd` pairs: (low halves, high halves) of two vectors.
#[derive(Clone, Copy)]
struct Pairs(__m128i, __m128i);

#[inline]
#[target_feature(enable = "avx2")]
fn zip(a0: __m128i, a1: __m128i) -> Pairs {
    Pairs(_mm_unpacklo_epi16(a0, a1), _mm_unpackhi_epi16(a0, a1))
}

/// The [`Pairs`] of chunk `c` of a u8 row: pixels `8c..8c+8` with `8c+1..8c+9`, zero-extended to `i16`.
#[inline]
#[target_feature(enable = "avx2")]
fn row_pairs<const N: usize>(row: &[u8]) -> [Pairs; N] {
    let row = &row[..8 * N + 1];
    std::array::from_fn(|c| {
        let s = &row[8 * c..8 * c + 9];
        // SAFETY: `s` holds 9 bytes; the loads read bytes 0..8 and 1..9 of it.
        let (a0, a1) = unsafe {
            (
                _mm_cvtepu8_epi16(_mm_loadl_epi64(s.as_ptr().cast())),
                _mm_cvtepu8_epi16(_mm_loadl_epi64(s.as_ptr().add(1).cast())),
            )
        };
        zip(a0, a1)
    })
}

/// The [`Pairs`] of chunk `c` of a derivative row (interleaved `Ix, Iy` words): pixels 0..3 and 4..7 of the chunk,
/// each zipped with the same words one pixel on.
#[inline]
#[target_feature(enable = "avx2")]
fn deriv_pairs<const N: usize>(row: &[i16]) -> [[Pairs; 2]; N] {
    let row = &row[..16 * N + 2];
    std::array::from_fn(|c| {
        let b = 16 * c;
        [zip(ld(row, b), ld(row, b + 2)), zip(ld(row, b + 8), ld(row, b + 10))]
    })
}

/// `(Σ src·w + 2^(S−1)) >> S` as i32 for the four pixels of `a.0`/`b.0` and the four of `a.1`/`b.1`, given the
/// pairs of row y (`a`) and row y + 1 (`b`).
#[inline]
#[target_feature(enable = "avx2")]
fn bilinear<const S: i32>(a: Pairs, b: Pairs, w01: __m128i, w23: __m128i) -> (__m128i, __m128i) {
    let r = _mm_set1_epi32(1 << (S - 1));
    let lo = _mm_add_epi32(_mm_madd_epi16(a.0, w01), _mm_add_epi32(_mm_madd_epi16(b.0, w23), r));
    let hi = _mm_add_epi32(_mm_madd_epi16(a.1, w01), _mm_add_epi32(_mm_madd_epi16(b.1, w23), r));
    (_mm_srai_epi32::<S>(lo), _mm_srai_epi32::<S>(hi))
}

/// Pixels 0..3 (`lo`) and 4..7 (`hi`), i32 values in `i16` range, as `i16` in paired order.
#[inline]
#[target_feature(enable = "avx2")]
fn paired(lo: __m128i, hi: __m128i) -> __m128i {
    _mm_blend_epi16::<0xAA>(lo, _mm_slli_epi32::<16>(hi))
}

#[inline]
#[target_feature(enable = "avx2")]
fn hsum_cv(q: __m128) -> f32 {
    let mut a = [0.0f32; 4];
    // SAFETY: `a` holds four f32.
    unsafe { _mm_storeu_ps(a.as_mut_ptr(), q) };
    (a[0] + a[2]) + (a[1] + a[3])
}

#[inline]
#[target_feature(enable = "avx2")]
fn hsum_i32(v: __m128i) -> i32 {
    let s = _mm_add_epi32(v, _mm_shuffle_epi32::<0b01_00_11_10>(v));
    _mm_cvtsi128_si32(_mm_add_epi32(s, _mm_shuffle_epi32::<0b10_11_00_01>(s)))
}

/// Checks the read extents of a window of `w × h` in chunks of eight: `img` rows `0..=h`, `⌈w/8⌉·8 + 1` pixels each.
fn check_img(img: Src<'_, u8>, w: usize, h: usize) {
    assert!(w >= 1 && img.at + h * img.stride + w.div_ceil(8) * 8 < img.buf.len());
}

/// Extracts the patch at `img`/`der` with weights `wt` and returns `[A11, A12, A22]` (unscaled f32 sums in
/// OpenCV's order, as [`super::window::a_sums`]).
pub(crate) fn extract(img: Src<'_, u8>, der: Src<'_, i16>, wt: [i32; 4], p: &mut Patch8) -> [f32; 3] {
    let (w, h) = (p.w, p.h);
    check_img(img, w, h);
    assert!(der.at + h * der.stride + 2 * w.div_ceil(8) * 8 + 2 <= der.buf.len());
    // SAFETY: (every arm) this module is compiled only when the build enables AVX2 (see `flow/mod.rs`).
    unsafe {
        match (w.div_ceil(8), !w.is_multiple_of(8)) {
            (1, false) => extract_n::<1, false>(img, der, wt, p),
            (1, true) => extract_n::<1, true>(img, der, wt, p),
            (2, false) => extract_n::<2, false>(img, der, wt, p),
            (2, true) => extract_n::<2, true>(img, der, wt, p),
            (3, false) => extract_n::<3, false>(img, der, wt, p),
            (3, true) => extract_n::<3, true>(img, der, wt, p),
            (4, false) => extract_n::<4, false>(img, der, wt, p),
            _ => extract_n::<4, true>(img, der, wt, p),
        }
    }
}

/// [`extract`] for `N` chunks, the last one a tail chunk when `T`.
#[target_feature(enable = "avx2")]
fn extract_n<const N: usize, const T: bool>(
    img: Src<'_, u8>,
    der: Src<'_, i16>,
    wt: [i32; 4],
    p: &mut Patch8,
) -> [f32; 3] {
    let (w, h) = (p.w, p.h);
    let groups = if T { N - 1 } else { N };
    let nt = w - 8 * groups;
    let (w01, w23) = (pair(wt[0], wt[1]), pair(wt[2], wt[3]));
    // SAFETY: `keep` holds eight i16.
    let keep = unsafe { _mm_loadu_si128(p.keep.as_ptr().cast()) };
    let (mut a11, mut a12, mut a22, mut tail) =
        (_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps());
    let irow = |y: usize| &img.buf[img.at + y * img.stride..];
    let drow = |y: usize| &der.buf[der.at + y * der.stride..];
    let mut it = row_pairs::<N>(irow(0));
    let mut gt = deriv_pairs::<N>(drow(0));
    for y in 0..h {
        let jt = row_pairs::<N>(irow(y + 1));
        let g1 = deriv_pairs::<N>(drow(y + 1));
        for c in 0..N {
            let at = y * L + 8 * c;
            let (lo, hi) = bilinear::<9>(it[c], jt[c], w01, w23);
            st(&mut p.i, at, paired(lo, hi));
            // (Ix, Iy) of pixels 0..3 and 4..7, natural order, one pixel per i32 lane.
            let r = |k: usize| bilinear::<14>(gt[c][k], g1[c][k], w01, w23);
            let ((r0, r1), (r2, r3)) = (r(0), r(1));
            let (g03, g47) = (_mm_packs_epi32(r0, r1), _mm_packs_epi32(r2, r3));
            let mut ix = _mm_blend_epi16::<0xAA>(g03, _mm_slli_epi32::<16>(g47));
            let mut iy = _mm_blend_epi16::<0xAA>(_mm_srli_epi32::<16>(g03), g47);
            let is_tail = T && c == N - 1;
            if is_tail {
                ix = _mm_and_si128(ix, keep);
                iy = _mm_and_si128(iy, keep);
                st(&mut p.aix, 8 * y, _mm_abs_epi16(ix));
                st(&mut p.aiy, 8 * y, _mm_abs_epi16(iy));
            }
            st(&mut p.ix, at, ix);
            st(&mut p.iy, at, iy);
            // Products per pixel in f32 (exact: |Ix|, |Iy| ≤ 4080, so every product is below 2²⁴), from the i32
            // (Ix, Iy) lanes split by two shuffles: the multiplies run on both FP multiply pipes, where vpmaddwd
            // would queue on the one pipe that the interpolation keeps busy.
            let prods = |a: __m128i, b: __m128i| {
                let (a, b) = (_mm_castsi128_ps(a), _mm_castsi128_ps(b));
                let fx = _mm_cvtepi32_ps(_mm_castps_si128(_mm_shuffle_ps::<0b10_00_10_00>(a, b)));
                let fy = _mm_cvtepi32_ps(_mm_castps_si128(_mm_shuffle_ps::<0b11_01_11_01>(a, b)));
                (_mm_mul_ps(fx, fx), _mm_mul_ps(fx, fy), _mm_mul_ps(fy, fy))
            };
            let (p0, p1) = (prods(r0, r1), prods(r2, r3));
            if !is_tail {
                for q in [p0, p1] {
                    a11 = _mm_add_ps(a11, q.0);
                    a12 = _mm_add_ps(a12, q.1);
                    a22 = _mm_add_ps(a22, q.2);
                }
            } else {
                // The row's remaining pixels in order, into one f32 each (OpenCV's scalar tail): the three sums run
                // as lanes 0..2 of one f32x4, fed from (A11, A12, A22, 0) quadruples by a 4 × 4 transpose.
                let z = _mm_setzero_ps();
                for (k, q) in [p0, p1].into_iter().enumerate() {
                    let n = nt.saturating_sub(4 * k).min(4);
                    if n == 0 {
                        break;
                    }
                    let (u0, u1) = (_mm_unpacklo_ps(q.0, q.1), _mm_unpacklo_ps(q.2, z));
                    tail = _mm_add_ps(tail, _mm_movelh_ps(u0, u1));
                    if n > 1 {
                        tail = _mm_add_ps(tail, _mm_movehl_ps(u1, u0));
                    }
                    if n > 2 {
                        let (v0, v1) = (_mm_unpackhi_ps(q.0, q.1), _mm_unpackhi_ps(q.2, z));
                        tail = _mm_add_ps(tail, _mm_movelh_ps(v0, v1));
                        if n > 3 {
                            tail = _mm_add_ps(tail, _mm_movehl_ps(v1, v0));
                        }
                    }
                }
            }
        }
        it = jt;
        gt = g1;
    }
    let mut t = [0.0f32; 4];
    // SAFETY: `t` holds four f32.
    unsafe { _mm_storeu_ps(t.as_mut_ptr(), tail) };
    [t[0] + hsum_cv(a11), t[1] + hsum_cv(a12), t[2] + hsum_cv(a22)]
}

/// `(Σ diff·Ix, Σ diff·Iy)` of the next-frame window at `img` with weights `wt`, as
/// [`super::window::mismatch_scalar`] (bit-identical).
pub(crate) fn mismatch(img: Src<'_, u8>, wt: [i32; 4], p: &mut Patch8) -> (f32, f32) {
    let w = p.w;
    check_img(img, w, p.h);
    // SAFETY: (every arm) this module is compiled only when the build enables AVX2 (see `flow/mod.rs`).
    unsafe {
        match (w.div_ceil(8), !w.is_multiple_of(8)) {
            (1, false) => mismatch_n::<1, false>(img, wt, p),
            (1, true) => mismatch_n::<1, true>(img, wt, p),
            (2, false) => mismatch_n::<2, false>(img, wt, p),
            (2, true) => mismatch_n::<2, true>(img, wt, p),
            (3, false) => mismatch_n::<3, false>(img, wt, p),
            (3, true) => mismatch_n::<3, true>(img, wt, p),
            (4, false) => mismatch_n::<4, false>(img, wt, p),
            _ => mismatch_n::<4, true>(img, wt, p),
        }
    }
}

/// [`mismatch`] for `N` chunks, the last one a tail chunk when `T`.
#[target_feature(enable = "avx2")]
fn mismatch_n<const N: usize, const T: bool>(img: Src<'_, u8>, wt: [i32; 4], p: &mut Patch8) -> (f32, f32) {
    let (w, h) = (p.w, p.h);
    let groups = if T { N - 1 } else { N };
    let (w01, w23) = (pair(wt[0], wt[1]), pair(wt[2], wt[3]));
    let zero = _mm_setzero_si128();
    let (mut qx, mut qy) = (_mm_setzero_ps(), _mm_setzero_ps());
    let (mut sx, mut sy, mut bx, mut by) = (zero, zero, zero, zero);
    let irow = |y: usize| &img.buf[img.at + y * img.stride..];
    let mut jt = row_pairs::<N>(irow(0));
    for y in 0..h {
        let kt = row_pairs::<N>(irow(y + 1));
        for c in 0..N {
            let at = y * L + 8 * c;
            let (lo, hi) = bilinear::<9>(jt[c], kt[c], w01, w23);
            let d = _mm_sub_epi16(paired(lo, hi), ld(&p.i, at));
            let (mx, my) = (_mm_madd_epi16(d, ld(&p.ix, at)), _mm_madd_epi16(d, ld(&p.iy, at)));
            if T && c == N - 1 {
                st(&mut p.d, 8 * y, d);
                sx = _mm_add_epi32(sx, mx);
                sy = _mm_add_epi32(sy, my);
                let ad = _mm_abs_epi16(d);
                bx = _mm_add_epi32(bx, _mm_madd_epi16(ad, ld(&p.aix, 8 * y)));
                by = _mm_add_epi32(by, _mm_madd_epi16(ad, ld(&p.aiy, 8 * y)));
            } else {
                // OpenCV's group chain: lane k adds f32(dₖ·Ixₖ + dₖ₊₄·Ixₖ₊₄), group after group, row after row.
                qx = _mm_add_ps(qx, _mm_cvtepi32_ps(mx));
                qy = _mm_add_ps(qy, _mm_cvtepi32_ps(my));
            }
        }
        jt = kt;
    }
    let (t1, t2) = if T {
        // The tail: when Σ|d|·|Ix| < 2²⁴ every partial sum of OpenCV's serial f32 sum is an exact f32, so it equals
        // the exact i32 sum. The bound is summed with every lane clamped to 2²⁴ (the same verdict, no overflow); the
        // sums themselves wrap in i32, which only matters when the bound fails and they are not used.
        let exact = _mm_set1_epi32(1 << 24);
        let ok = |b: __m128i| hsum_i32(_mm_min_epi32(b, exact)) < 1 << 24;
        let (ex, ey) = (ok(bx), ok(by));
        let (mut t1, mut t2) = (hsum_i32(sx) as f32, hsum_i32(sy) as f32);
        if !(ex && ey) {
            // Some partial sum may not be an exact f32: replay OpenCV's serial sum.
            let (mut r1, mut r2) = (0.0f32, 0.0f32);
            let base = 8 * groups;
            for y in 0..h {
                for j in 0..w - base {
                    let dv = i32::from(p.d[8 * y + lane(j)]);
                    r1 += (dv * i32::from(p.ix[y * L + base + lane(j)])) as f32;
                    r2 += (dv * i32::from(p.iy[y * L + base + lane(j)])) as f32;
                }
            }
            if !ex {
                t1 = r1;
            }
            if !ey {
                t2 = r2;
            }
        }
        (t1, t2)
    } else {
        (0.0, 0.0)
    };
    (t1 + hsum_cv(qx), t2 + hsum_cv(qy))
}

/// `Σ |diff|` over the window at `img` (the LK error numerator), as [`super::window::abs_diff_sum`].
pub(crate) fn abs_diff_sum(img: Src<'_, u8>, wt: [i32; 4], p: &Patch8) -> i64 {
    let w = p.w;
    check_img(img, w, p.h);
    // SAFETY: (every arm) this module is compiled only when the build enables AVX2 (see `flow/mod.rs`).
    unsafe {
        match (w.div_ceil(8), !w.is_multiple_of(8)) {
            (1, false) => abs_diff_sum_n::<1, false>(img, wt, p),
            (1, true) => abs_diff_sum_n::<1, true>(img, wt, p),
            (2, false) => abs_diff_sum_n::<2, false>(img, wt, p),
            (2, true) => abs_diff_sum_n::<2, true>(img, wt, p),
            (3, false) => abs_diff_sum_n::<3, false>(img, wt, p),
            (3, true) => abs_diff_sum_n::<3, true>(img, wt, p),
            (4, false) => abs_diff_sum_n::<4, false>(img, wt, p),
            _ => abs_diff_sum_n::<4, true>(img, wt, p),
        }
    }
}

/// [`abs_diff_sum`] for `N` chunks, the last one a tail chunk when `T`.
#[target_feature(enable = "avx2")]
fn abs_diff_sum_n<const N: usize, const T: bool>(img: Src<'_, u8>, wt: [i32; 4], p: &Patch8) -> i64 {
    let h = p.h;
    let (w01, w23) = (pair(wt[0], wt[1]), pair(wt[2], wt[3]));
    let ones = _mm_set1_epi16(1);
    // SAFETY: `keep` holds eight i16.
    let keep = unsafe { _mm_loadu_si128(p.keep.as_ptr().cast()) };
    let mut s = _mm_setzero_si128();
    let irow = |y: usize| &img.buf[img.at + y * img.stride..];
    let mut jt = row_pairs::<N>(irow(0));
    for y in 0..h {
        let kt = row_pairs::<N>(irow(y + 1));
        for c in 0..N {
            let (lo, hi) = bilinear::<9>(jt[c], kt[c], w01, w23);
            let mut d = _mm_abs_epi16(_mm_sub_epi16(paired(lo, hi), ld(&p.i, y * L + 8 * c)));
            if T && c == N - 1 {
                d = _mm_and_si128(d, keep);
            }
            s = _mm_add_epi32(s, _mm_madd_epi16(d, ones));
        }
        jt = kt;
    }
    i64::from(hsum_i32(s))
}
