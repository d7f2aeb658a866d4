//! AVX-512BW window loops for windows up to 31 × 31: one 32-lane `i16` vector per window row.
//!
//! ```text
//! extract:  I row   = pack((madd(zip(J00,J01), w01) + madd(zip(J10,J11), w23) + 2⁸) >> 9)     natural order
//!           Ix, Iy  = same on the interleaved derivative pairs (>> 14), then de-interleaved by one vpermt2w
//!                     into the "paired" order below;  A = OpenCV-order f32 sums of the products
//! mismatch: d = J − I (i16), dp = d in paired order,  madd(dp, Ix) = OpenCV's pair sums dₖ·Ixₖ + dₖ₊₄·Ixₖ₊₄
//!           whole groups: OpenCV's f32×4 chain (lane k of group g = i32 lane 4g + k);  tail: its serial f32 sum
//!           each as an exact i32 sum S with the bound B = Σ|d|·|Ix|: B < 2²⁴ ⇒ every partial f32 sum is exact, so
//!           the chain equals S; else the chain is replayed from the stored pair sums / d rows
//! ```
//!
//! "Paired" order: inside each whole group of eight pixels the lanes hold pixels `0 4 1 5 2 6 3 7`, so that
//! `vpmaddwd` adds exactly the two products OpenCV's SSE code adds before converting to f32; pixels past the last
//! whole group keep their natural lanes. The values are the same integers and the f32 operations the same IEEE
//! operations in the same order as [`super::window`]'s scalar oracle, so results are bit-identical to it (and so to
//! OpenCV); `flow::tests` checks this on every width 1..=31. Measured on the bench (500 points, 21 × 21, 4 levels,
//! 640×480, 1 thread, loaded 2-core AVX-512 machine): the whole call went from 0.84 to 0.31–0.51 of OpenCV's time
//! with these loops plus the row-ordered points of `lk.rs`.
//!
//! Ranges: `|I|, |J| ≤ 255·32`, `|Ix|, |Iy| ≤ 16·255`, so `|d| ≤ 8160` fits `i16`, a `vpmaddwd` lane is at most
//! 6.7e7 and 31 rows of them (the bound accumulator) stay below 2³¹.
//!
//! Compiled only when the build enables AVX-512BW and AVX-512VL (the workspace builds with `target-cpu=native`).

use super::window::Src;
use crate::simd::Aligned;
use core::arch::x86_64::*;

/// Widest (and tallest) window these loops take.
pub(crate) const MAX_WIN: usize = 31;

/// Lanes per row.
const L: usize = 32;

/// The prev-frame patch in `i16`: `I` in natural order, `Ix`, `Iy` and their absolute values in paired order,
/// plus the last mismatch's `d` rows (natural order) for the rare serial replay; `32 × h` each, zero past `w`.
/// Every row of every buffer starts on a 64-byte boundary, so each row is one whole-cache-line load or store
/// (a 64-byte access across two lines costs about twice as much).
#[derive(Default)]
pub(crate) struct Patch16 {
    w: usize,
    h: usize,
    i: Aligned<i16>,
    ix: Aligned<i16>,
    iy: Aligned<i16>,
    aix: Aligned<i16>,
    aiy: Aligned<i16>,
    d: Aligned<i16>,
    /// The last mismatch's pair sums, per row 16 for x then 16 for y (for the replay of the group chain).
    m: Aligned<i32>,
    /// `vpermw` index from natural to paired order.
    perm: [i16; L],
    /// `vpermt2w` indices from the interleaved (Ix, Iy) pairs of 32 pixels to Ix / Iy in paired order.
    px: [i16; L],
    py: [i16; L],
    /// `vpermt2ps` / `vpermps` indices that lay out the tail pixels' products as (A11, A12, A22, 0) quadruples:
    /// pixels 0..3 of the tail (entries 0, 1), pixels 4..7 (entries 2, 3).
    tidx: [[i32; 16]; 4],
}

/// Pixel held by lane `j` in paired order for a window whose whole groups end at `full`.
fn paired(j: usize, full: usize) -> usize {
    if j < full { 8 * (j / 8) + (j % 8) / 2 + (j % 2) * 4 } else { j }
}

impl Patch16 {
    /// Sizes the buffers for a `w × h` window (`w, h ≤ MAX_WIN`), allocating only when it changes.
    pub(crate) fn prepare(&mut self, w: usize, h: usize) {
        debug_assert!(w <= MAX_WIN && h <= MAX_WIN);
        if (self.w, self.h) == (w, h) && self.i.len() == L * h {
            return;
        }
        (self.w, self.h) = (w, h);
        for v in [&mut self.i, &mut self.ix, &mut self.iy, &mut self.aix, &mut self.aiy, &mut self.d] {
            v.reset(L * h);
        }
        self.m.reset(L * h);
        let full = w / 8 * 8;
        for j in 0..L {
            let s = paired(j, full);
            self.perm[j] = s as i16;
            self.px[j] = (2 * s) as i16;
            self.py[j] = (2 * s + 1) as i16;
        }
        // Tail pixels start at lane `full` of the products of pixels 0..15, or `full − 16` of 16..31.
        let t0 = if full >= 16 { full - 16 } else { full } as i32;
        for q in 0..2 {
            for j in 0..4 {
                let px = t0 + 4 * q as i32 + j as i32;
                let (a, b) = (&mut self.tidx[2 * q], j * 4);
                (a[b], a[b + 1]) = (px.min(15), (16 + px).min(31));
                self.tidx[2 * q + 1][b + 2] = px.min(15);
            }
        }
    }
}

#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn load(v: &[i16], at: usize) -> __m512i {
    let s = &v[at..at + L];
    // SAFETY: `s` holds 32 i16 = 64 bytes; unaligned loads are allowed.
    unsafe { _mm512_loadu_si512(s.as_ptr().cast()) }
}

#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn store(v: &mut [i16], at: usize, x: __m512i) {
    let s = &mut v[at..at + L];
    // SAFETY: `s` holds 32 i16 = 64 bytes; unaligned stores are allowed.
    unsafe { _mm512_storeu_si512(s.as_mut_ptr().cast(), x) }
}

#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn idx(v: &[i16; L]) -> __m512i {
    // SAFETY: 32 i16 = 64 bytes.
    unsafe { _mm512_loadu_si512(v.as_ptr().cast()) }
}

/// A pair of `i16` weights `(lo, hi)` broadcast to every 32-bit lane.
#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn pair(lo: i32, hi: i32) -> __m512i {
    _mm512_set1_epi32((hi << 16) | (lo & 0xFFFF))
}

/// Row `x..x+w` and `x+1..x+w+1` of the u8 buffer at `at`, zero-extended to 32 `i16` lanes (zero past `w`).
#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn row_u8(buf: &[u8], at: usize, m: __mmask32) -> (__m512i, __m512i) {
    debug_assert!(at + (m.count_ones() as usize) < buf.len());
    // SAFETY: the callers check that `at + w + 1 <= buf.len()` for every row read; masked-off bytes are not
    // accessed (AVX-512 masked loads suppress faults there).
    unsafe {
        let p = buf.as_ptr().add(at).cast::<i8>();
        (
            _mm512_cvtepu8_epi16(_mm256_maskz_loadu_epi8(m, p)),
            _mm512_cvtepu8_epi16(_mm256_maskz_loadu_epi8(m, p.add(1))),
        )
    }
}

/// A row's pixels `x` and `x + 1` interleaved as the `vpmaddwd` pairs of [`bilinear`]: (low halves, high halves)
/// of each 128-bit lane. A window row is unpacked once and used as the bottom row of one output row and the top
/// row of the next (measured: the shuffle port is the bottleneck of these loops).
#[derive(Clone, Copy)]
struct Pairs(__m512i, __m512i);

/// [`Pairs`] of `a0` (pixels x) and `a1` (pixels x + 1).
#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn pairs(a0: __m512i, a1: __m512i) -> Pairs {
    Pairs(_mm512_unpacklo_epi16(a0, a1), _mm512_unpackhi_epi16(a0, a1))
}

/// `(Σ src·w + 2^(s−1)) >> s` for 32 pixels given the pairs of row y (`a`) and row y + 1 (`b`); the result is
/// packed to `i16` in natural order.
#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn bilinear<const S: u32>(a: Pairs, b: Pairs, w01: __m512i, w23: __m512i) -> __m512i {
    let r = _mm512_set1_epi32(1 << (S - 1));
    let lo = _mm512_add_epi32(_mm512_madd_epi16(a.0, w01), _mm512_add_epi32(_mm512_madd_epi16(b.0, w23), r));
    let hi = _mm512_add_epi32(_mm512_madd_epi16(a.1, w01), _mm512_add_epi32(_mm512_madd_epi16(b.1, w23), r));
    _mm512_packs_epi32(_mm512_srai_epi32::<S>(lo), _mm512_srai_epi32::<S>(hi))
}

/// Masked load of 64 interleaved derivative words at `at` (two vectors, pixels 0..15 and 16..31) and the same one
/// pixel (two words) further on.
#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn row_deriv(buf: &[i16], at: usize, k0: __mmask32, k1: __mmask32) -> [__m512i; 4] {
    // SAFETY: the callers check that `at + 2w + 2 <= buf.len()` for every row read; only words below 2w from each
    // start are enabled in `k0`/`k1`, masked-off words are not accessed.
    unsafe {
        let p = buf.as_ptr().add(at);
        [
            _mm512_maskz_loadu_epi16(k0, p),
            _mm512_maskz_loadu_epi16(k1, p.add(32)),
            _mm512_maskz_loadu_epi16(k0, p.add(2)),
            _mm512_maskz_loadu_epi16(k1, p.add(34)),
        ]
    }
}

/// The four 128-bit lanes of `v`, by a store to `buf` and four loads.
#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn quarters(v: __m512, buf: &mut [f32; 16]) -> [__m128; 4] {
    // SAFETY: `buf` holds sixteen f32 = 64 bytes; each load reads four of them. The loads are volatile so that
    // the compiler keeps them as loads instead of folding them back into lane extracts.
    unsafe {
        _mm512_storeu_ps(buf.as_mut_ptr(), v);
        std::array::from_fn(|c| std::ptr::read_volatile(buf.as_ptr().add(4 * c).cast::<__m128>()))
    }
}

#[inline]
#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn hsum_cv(q: __m128) -> f32 {
    let mut a = [0.0f32; 4];
    // SAFETY: `a` holds four f32.
    unsafe { _mm_storeu_ps(a.as_mut_ptr(), q) };
    (a[0] + a[2]) + (a[1] + a[3])
}

fn masks(w: usize) -> (__mmask32, __mmask32, __mmask32) {
    let m = (1u32 << w) - 1;
    let k0 = if 2 * w >= 32 { u32::MAX } else { (1u32 << (2 * w)) - 1 };
    let k1 = if 2 * w > 32 { (1u32 << (2 * w - 32)) - 1 } else { 0 };
    (m, k0, k1)
}

/// Extracts the patch at `img`/`der` with weights `wt` and returns `[A11, A12, A22]` (unscaled f32 sums in
/// OpenCV's order, as [`super::window::a_sums`]).
pub(crate) fn extract(img: Src<'_, u8>, der: Src<'_, i16>, wt: [i32; 4], p: &mut Patch16) -> [f32; 3] {
    // SAFETY: this module is compiled only when the build enables AVX-512F/BW/VL (see `flow/mod.rs`).
    unsafe { extract_avx512(img, der, wt, p) }
}

#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn extract_avx512(img: Src<'_, u8>, der: Src<'_, i16>, wt: [i32; 4], p: &mut Patch16) -> [f32; 3] {
    let (w, h) = (p.w, p.h);
    assert!(
        w >= 1 && img.at + h * img.stride + w < img.buf.len() && der.at + h * der.stride + 2 * w + 2 <= der.buf.len()
    );
    let (m, k0, k1) = masks(w);
    let (w01, w23) = (pair(wt[0], wt[1]), pair(wt[2], wt[3]));
    let full = w / 8 * 8;
    let (px, py) = (idx(&p.px), idx(&p.py));
    let (mut a11, mut a12, mut a22) = (_mm_setzero_ps(), _mm_setzero_ps(), _mm_setzero_ps());
    let mut tail = _mm_setzero_ps();
    let lo16 = _mm512_set1_epi32(0xFFFF);
    let tidx: [__m512i; 4] = std::array::from_fn(|k| {
        // SAFETY: sixteen i32 = 64 bytes.
        unsafe { _mm512_loadu_si512(p.tidx[k].as_ptr().cast()) }
    });
    let mut tq = [[0.0f32; 16]; 2];
    let mut st = [[0.0f32; 16]; 3];
    let (i0, i1) = row_u8(img.buf, img.at, m);
    let mut it = pairs(i0, i1);
    let g0 = row_deriv(der.buf, der.at, k0, k1);
    let (mut gl, mut gh) = (pairs(g0[0], g0[2]), pairs(g0[1], g0[3]));
    let upper = full >= 16;
    for y in 0..h {
        let (j0, j1) = row_u8(img.buf, img.at + (y + 1) * img.stride, m);
        let jt = pairs(j0, j1);
        store(&mut p.i, y * L, bilinear::<9>(it, jt, w01, w23));
        it = jt;
        let g1 = row_deriv(der.buf, der.at + (y + 1) * der.stride, k0, k1);
        let (gl1, gh1) = (pairs(g1[0], g1[2]), pairs(g1[1], g1[3]));
        let lo = bilinear::<14>(gl, gl1, w01, w23);
        let hi = bilinear::<14>(gh, gh1, w01, w23);
        (gl, gh) = (gl1, gh1);
        let ix = _mm512_maskz_permutex2var_epi16(m, lo, px, hi);
        let iy = _mm512_maskz_permutex2var_epi16(m, lo, py, hi);
        store(&mut p.ix, y * L, ix);
        store(&mut p.iy, y * L, iy);
        store(&mut p.aix, y * L, _mm512_abs_epi16(ix));
        store(&mut p.aiy, y * L, _mm512_abs_epi16(iy));
        // Products per pixel in natural order: i32 lane x of `lo` (pixels 0..15) and `hi` (16..31) holds the pair
        // (Ix, Iy) of pixel x; one vpmaddwd per product with the other word zeroed.
        let prods = |g: __m512i| {
            let (gx, gy) = (_mm512_and_si512(g, lo16), _mm512_srli_epi32::<16>(g));
            let f = |a: __m512i, b: __m512i| _mm512_cvtepi32_ps(_mm512_madd_epi16(a, b));
            (f(gx, gx), f(gx, gy), f(gy, gy))
        };
        let (fxx0, fxy0, fyy0) = prods(lo);
        // The 128-bit lanes go through a stack copy: loads run on the load ports, where `vextractf32x4` would
        // queue on the shuffle port that the interpolation keeps busy (measured: 2 % of the bench call).
        let (q11, q12, q22) = (quarters(fxx0, &mut st[0]), quarters(fxy0, &mut st[1]), quarters(fyy0, &mut st[2]));
        for c in 0..(full / 4).min(4) {
            a11 = _mm_add_ps(a11, q11[c]);
            a12 = _mm_add_ps(a12, q12[c]);
            a22 = _mm_add_ps(a22, q22[c]);
        }
        let (tx, txy, ty) = if w > 16 {
            let (fxx1, fxy1, fyy1) = prods(hi);
            if full > 16 {
                let (q11, q12, q22) =
                    (quarters(fxx1, &mut st[0]), quarters(fxy1, &mut st[1]), quarters(fyy1, &mut st[2]));
                for c in 4..full / 4 {
                    a11 = _mm_add_ps(a11, q11[c - 4]);
                    a12 = _mm_add_ps(a12, q12[c - 4]);
                    a22 = _mm_add_ps(a22, q22[c - 4]);
                }
            }
            if upper { (fxx1, fxy1, fyy1) } else { (fxx0, fxy0, fyy0) }
        } else {
            (fxx0, fxy0, fyy0)
        };
        if full < w {
            // The row's remaining pixels, in order, into one f32 each (OpenCV's scalar tail): the three sums run as
            // lanes 0..2 of one f32x4, fed from (A11, A12, A22, 0) quadruples laid out by two permutes per four
            // pixels.
            for (q, t) in tq.iter_mut().enumerate() {
                let v = _mm512_maskz_permutex2var_ps(0x3333, tx, tidx[2 * q], txy);
                let v = _mm512_mask_permutexvar_ps(v, 0x4444, tidx[2 * q + 1], ty);
                // SAFETY: `t` holds sixteen f32 = 64 bytes.
                unsafe { _mm512_storeu_ps(t.as_mut_ptr(), v) };
            }
            for j in 0..w - full {
                let t = &tq[j / 4][4 * (j % 4)..4 * (j % 4) + 4];
                // SAFETY: `t` holds four f32.
                tail = _mm_add_ps(tail, unsafe { _mm_loadu_ps(t.as_ptr()) });
            }
        }
    }
    let mut t = [0.0f32; 4];
    // SAFETY: `t` holds four f32.
    unsafe { _mm_storeu_ps(t.as_mut_ptr(), tail) };
    let (t11, t12, t22) = (t[0], t[1], t[2]);
    [t11 + hsum_cv(a11), t12 + hsum_cv(a12), t22 + hsum_cv(a22)]
}

/// `(Σ diff·Ix, Σ diff·Iy)` of the next-frame window at `img` with weights `wt`, as
/// [`super::window::mismatch_scalar`] (bit-identical).
pub(crate) fn mismatch(img: Src<'_, u8>, wt: [i32; 4], p: &mut Patch16) -> (f32, f32) {
    // SAFETY: this module is compiled only when the build enables AVX-512F/BW/VL (see `flow/mod.rs`).
    unsafe { mismatch_avx512(img, wt, p) }
}

#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn mismatch_avx512(img: Src<'_, u8>, wt: [i32; 4], p: &mut Patch16) -> (f32, f32) {
    let (w, h) = (p.w, p.h);
    assert!(w >= 1 && img.at + h * img.stride + w < img.buf.len());
    let m = masks(w).0;
    let (w01, w23) = (pair(wt[0], wt[1]), pair(wt[2], wt[3]));
    let full = w / 8 * 8;
    let groups = full / 8;
    let perm = idx(&p.perm);
    let zero = _mm512_setzero_si512();
    let (mut sx, mut sy, mut bx, mut by) = (zero, zero, zero, zero);
    let (j0, j1) = row_u8(img.buf, img.at, m);
    let mut jt = pairs(j0, j1);
    for y in 0..h {
        let (k0, k1) = row_u8(img.buf, img.at + (y + 1) * img.stride, m);
        let kt = pairs(k0, k1);
        let jv = bilinear::<9>(jt, kt, w01, w23);
        jt = kt;
        let d = _mm512_sub_epi16(jv, load(&p.i, y * L));
        store(&mut p.d, y * L, d);
        let dp = _mm512_permutexvar_epi16(perm, d);
        let (ix, iy) = (load(&p.ix, y * L), load(&p.iy, y * L));
        let (mx, my) = (_mm512_madd_epi16(dp, ix), _mm512_madd_epi16(dp, iy));
        // SAFETY: row `y` of `p.m` holds 32 i32: the 16 pair sums of x, then those of y.
        unsafe {
            let r = p.m[y * L..y * L + L].as_mut_ptr();
            _mm512_storeu_si512(r.cast(), mx);
            _mm512_storeu_si512(r.add(16).cast(), my);
        }
        sx = _mm512_add_epi32(sx, mx);
        sy = _mm512_add_epi32(sy, my);
        let ad = _mm512_abs_epi16(dp);
        bx = _mm512_add_epi32(bx, _mm512_madd_epi16(ad, load(&p.aix, y * L)));
        by = _mm512_add_epi32(by, _mm512_madd_epi16(ad, load(&p.aiy, y * L)));
    }
    // Whole groups: f32 lane k adds the pair sums of i32 lanes 4g + k, g = 0.., row after row. When their absolute
    // values add up to less than 2²⁴ every partial sum is an exact f32, so the lane is the exact integer sum;
    // otherwise the chain is replayed from the stored pair sums. The bound is summed with every lane clamped to
    // 2²⁴ (the same verdict as the exact sum, without overflow); the sums themselves wrap in i32, which only
    // matters when the bound fails and they are not used.
    let exact = _mm512_set1_epi32(1 << 24);
    let clamp = |b: __m512i| _mm512_min_epi32(b, exact);
    let (cbx, cby) = (clamp(bx), clamp(by));
    // Lanes 4g + k of the whole groups (the low `groups` 128-bit lanes), summed per k.
    let group_sum = |v: __m512i| {
        let mut q = _mm_setzero_si128();
        for g in 0..groups {
            let l = match g {
                0 => _mm512_castsi512_si128(v),
                1 => _mm512_extracti32x4_epi32::<1>(v),
                2 => _mm512_extracti32x4_epi32::<2>(v),
                _ => _mm512_extracti32x4_epi32::<3>(v),
            };
            q = _mm_add_epi32(q, l);
        }
        q
    };
    let group_lanes = |s: __m512i, cb: __m512i, off: usize| -> __m128 {
        let below = _mm_cmplt_epi32_mask(group_sum(cb), _mm512_castsi512_si128(exact)) == 0xF;
        if below {
            _mm_cvtepi32_ps(group_sum(s))
        } else {
            let mut q = _mm_setzero_ps();
            for y in 0..h {
                for g in 0..groups {
                    let r = &p.m[y * L + off + 4 * g..y * L + off + 4 * g + 4];
                    // SAFETY: `r` holds four i32.
                    q = _mm_add_ps(q, _mm_cvtepi32_ps(unsafe { _mm_loadu_si128(r.as_ptr().cast()) }));
                }
            }
            q
        }
    };
    let (qx, qy) = if groups > 0 {
        (group_lanes(sx, cbx, 0), group_lanes(sy, cby, 16))
    } else {
        (_mm_setzero_ps(), _mm_setzero_ps())
    };
    let (t1, t2) = if full < w {
        // The tail's i32 lanes are full/2 .. 16.
        let tm: __mmask16 = !((1u16 << (full / 2)) - 1);
        let tail = |v: __m512i| _mm512_mask_reduce_add_epi32(tm, v);
        let (ex, ey) = (tail(cbx) < 1 << 24, tail(cby) < 1 << 24);
        let (mut t1, mut t2) = (tail(sx) as f32, tail(sy) as f32);
        if !(ex && ey) {
            // Some partial sum may not be an exact f32: replay OpenCV's serial sum.
            let (mut r1, mut r2) = (0.0f32, 0.0f32);
            for y in 0..h {
                for x in full..w {
                    let dv = i32::from(p.d[y * L + x]);
                    r1 += (dv * i32::from(p.ix[y * L + x])) as f32;
                    r2 += (dv * i32::from(p.iy[y * L + x])) as f32;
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
pub(crate) fn abs_diff_sum(img: Src<'_, u8>, wt: [i32; 4], p: &Patch16) -> i64 {
    // SAFETY: this module is compiled only when the build enables AVX-512F/BW/VL (see `flow/mod.rs`).
    unsafe { abs_diff_sum_avx512(img, wt, p) }
}

#[target_feature(enable = "avx512f,avx512bw,avx512vl")]
fn abs_diff_sum_avx512(img: Src<'_, u8>, wt: [i32; 4], p: &Patch16) -> i64 {
    let (w, h) = (p.w, p.h);
    assert!(w >= 1 && img.at + h * img.stride + w < img.buf.len());
    let m = masks(w).0;
    let (w01, w23) = (pair(wt[0], wt[1]), pair(wt[2], wt[3]));
    let ones = _mm512_set1_epi16(1);
    let mut s = _mm512_setzero_si512();
    let (j0, j1) = row_u8(img.buf, img.at, m);
    let mut jt = pairs(j0, j1);
    for y in 0..h {
        let (k0, k1) = row_u8(img.buf, img.at + (y + 1) * img.stride, m);
        let kt = pairs(k0, k1);
        let jv = bilinear::<9>(jt, kt, w01, w23);
        jt = kt;
        let d = _mm512_abs_epi16(_mm512_sub_epi16(jv, load(&p.i, y * L)));
        s = _mm512_add_epi32(s, _mm512_madd_epi16(d, ones));
    }
    i64::from(_mm512_reduce_add_epi32(s))
}
