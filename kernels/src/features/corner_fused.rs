//! The fast corner response: one fused, row-streaming pass per band of output rows, in vector lanes (loops of
//! compile-time arity that LLVM vectorizes, and AVX-512 intrinsics for them where the build has AVX-512).
//!
//! ```text
//! for each output row y of the band:
//!     for each product row p in y − block/2 .. (border-mapped, cached in a ring of `block` rows):
//!         for each source row q in p − R ..= p + R (border-mapped, cached in a ring of 2R+1 padded f32 rows)
//!         vs, vd = Σ smooth_i · row_i,  Σ deriv_i · row_i                    (vertical Sobel passes)
//!         Dx, Dy = scale·Σ deriv_j · vs[x+j],  scale·Σ smooth_j · vd[x+j]    (horizontal passes; the
//!                  integer-tap sums are exact for u8 input up to ksize 7, then rounded once by the scale)
//!         product row = (Dx², Dx·Dy, Dy²), padded by the border rule (0 for a constant border)
//!     V     = Σ over the block product rows, in f64                           (column sums, direct)
//!     out   = response(f32(Σ_j V[x + j]))                                     (row sums in f64, direct)
//! ```
//!
//! Every value is the same sequence of f32 operations wherever the band starts (rings are caches of rows that are
//! always computed the same way; sums are direct, never running), so the output does not depend on the thread
//! count. The SIMD body and the scalar tail evaluate the same expressions in the same order, so they agree bit for
//! bit as well (no FMA contraction: Rust does not contract `a * b + c`).

use super::corner::{CornerInput, CornerSpec, Response};
use crate::{Border, Image, ImageView, par};
use wide::f32x8;

const L: usize = 8;

#[inline(always)]
fn ld(s: &[f32], i: usize) -> f32x8 {
    let a: [f32; L] = s[i..i + L].try_into().expect("slice of 8");
    f32x8::from(a)
}

#[inline(always)]
fn st(s: &mut [f32], i: usize, v: f32x8) {
    s[i..i + L].copy_from_slice(&v.to_array());
}

/// `Σ_k w_k · buf[o_k + x]` for one lane group.
#[inline(always)]
fn wsum_v(buf: &[f32], terms: &[(usize, f32)], x: usize) -> f32x8 {
    let (o, w) = terms[0];
    let mut acc = f32x8::splat(w) * ld(buf, o + x);
    for &(o, w) in &terms[1..] {
        acc += f32x8::splat(w) * ld(buf, o + x);
    }
    acc
}

/// The scalar twin of [`wsum_v`] (same order).
#[inline(always)]
fn wsum_s(buf: &[f32], terms: &[(usize, f32)], x: usize) -> f32 {
    let (o, w) = terms[0];
    let mut acc = w * buf[o + x];
    for &(o, w) in &terms[1..] {
        acc += w * buf[o + x];
    }
    acc
}

/// [`weighted_rows`] for a constant number `N` of terms (so the loop unrolls and vectorizes; same order).
#[inline(always)]
fn wsum_fixed<const N: usize>(dst: &mut [f32], buf: &[f32], terms: &[(usize, f32)]) {
    let n = dst.len();
    let rows: [&[f32]; N] = std::array::from_fn(|k| &buf[terms[k].0..terms[k].0 + n]);
    let ws: [f32; N] = std::array::from_fn(|k| terms[k].1);
    let x0 = z512::wsum(dst, &rows, &ws);
    for (x, d) in dst.iter_mut().enumerate().skip(x0) {
        let mut acc = ws[0] * rows[0][x];
        for k in 1..N {
            acc += ws[k] * rows[k][x];
        }
        *d = acc;
    }
}

/// `dst[x] = Σ_k w_k · buf[o_k + x]` for `x in 0..dst.len()`.
pub(super) fn weighted_rows(dst: &mut [f32], buf: &[f32], terms: &[(usize, f32)]) {
    match terms.len() {
        1 => return wsum_fixed::<1>(dst, buf, terms),
        2 => return wsum_fixed::<2>(dst, buf, terms),
        3 => return wsum_fixed::<3>(dst, buf, terms),
        4 => return wsum_fixed::<4>(dst, buf, terms),
        5 => return wsum_fixed::<5>(dst, buf, terms),
        6 => return wsum_fixed::<6>(dst, buf, terms),
        7 => return wsum_fixed::<7>(dst, buf, terms),
        _ => {}
    }
    let n = dst.len();
    let mut x = 0;
    while x + L <= n {
        st(dst, x, wsum_v(buf, terms, x));
        x += L;
    }
    for x in x..n {
        dst[x] = wsum_s(buf, terms, x);
    }
}

/// A ring of `n` cached rows keyed by image row, plus one extra slot holding the constant row.
/// Offset in `ring` of virtual source row `q` converted to f32 and padded by `r` columns each side through
/// `xmap` (the border's column table; `None` = the constant); the constant row when `q` falls outside a constant
/// border. Shared by the f64 band here and the exact f32 band of `corner_exact`.
pub(super) fn padded_src_row<T: CornerInput>(
    ring: &mut Ring,
    src: ImageView<'_, T>,
    xmap: &[Option<usize>],
    r: usize,
    border: Border,
    q: isize,
) -> usize {
    let Some(qi) = border.index(q, src.height()) else {
        return ring.constant();
    };
    let cval = border.value() as f32;
    ring.get(qi, |row| {
        let s = src.row(qi);
        let w = s.len();
        for (d, &v) in row[r..r + w].iter_mut().zip(s) {
            *d = v.to_f32();
        }
        for i in (0..r).chain(r + w..w + 2 * r) {
            row[i] = xmap[i].map_or(cval, |xi| s[xi].to_f32());
        }
    })
}

pub(super) struct Ring {
    pub(super) data: Vec<f32>,
    pub(super) len: usize,
    pub(super) tags: Vec<usize>,
}

impl Ring {
    pub(super) fn new(n: usize, len: usize, constant: f32) -> Self {
        let mut data = vec![0.0; (n + 1) * len];
        data[n * len..].fill(constant);
        Ring { data, len, tags: vec![usize::MAX; n] }
    }
    /// Offset of the constant row.
    pub(super) fn constant(&self) -> usize {
        self.tags.len() * self.len
    }
    /// Offset of row `key`, computing it with `fill` on a miss.
    pub(super) fn get(&mut self, key: usize, fill: impl FnOnce(&mut [f32])) -> usize {
        let slot = key % self.tags.len();
        let off = slot * self.len;
        if self.tags[slot] != key {
            fill(&mut self.data[off..off + self.len]);
            self.tags[slot] = key;
        }
        off
    }
}

/// Per-band state: rings and scratch rows.
struct Band<'s, 'a, T> {
    src: ImageView<'a, T>,
    spec: &'s CornerSpec,
    r: usize,
    xmap: Vec<Option<usize>>,
    src_ring: Ring,
    prod_ring: Ring,
    vs: Vec<f32>,
    vd: Vec<f32>,
    /// Unscaled Dx and Dy of one row.
    dx: Vec<f32>,
    dy: Vec<f32>,
    /// Horizontal terms: (offset into vs, weight) for Dx and (offset into vd, weight) for Dy.
    hx: Vec<(usize, f32)>,
    hy: Vec<(usize, f32)>,
    /// Reused per row: vertical terms (smooth, deriv) and the product-row offsets of a block window.
    ts: Vec<(usize, f32)>,
    td: Vec<(usize, f32)>,
    offs: Vec<usize>,
}

impl<'s, 'a, T: CornerInput> Band<'s, 'a, T> {
    fn new(src: ImageView<'a, T>, spec: &'s CornerSpec) -> Self {
        let w = src.width();
        let r = spec.taps.radius();
        let wp = w + 2 * r;
        let wb = w + spec.block - 1;
        let terms = |taps: &[f32], off0: usize| -> Vec<(usize, f32)> {
            taps.iter().enumerate().filter(|(_, t)| **t != 0.0).map(|(j, &t)| (off0 + j, t)).collect()
        };
        let hx = terms(&spec.taps.deriv, r - spec.taps.deriv.len() / 2);
        let hy = terms(&spec.taps.smooth, r - spec.taps.smooth.len() / 2);
        Band {
            src,
            spec,
            r,
            xmap: spec.border.table(w, r, r),
            src_ring: Ring::new(2 * r + 1, wp, spec.border.value() as f32),
            prod_ring: Ring::new(spec.block, 3 * wb, 0.0),
            vs: vec![0.0; wp],
            vd: vec![0.0; wp],
            dx: vec![0.0; w],
            dy: vec![0.0; w],
            hx,
            hy,
            ts: Vec::new(),
            td: Vec::new(),
            offs: Vec::new(),
        }
    }

    /// Offset of the padded f32 source row for virtual row `q`.
    fn src_row(&mut self, q: isize) -> usize {
        padded_src_row(&mut self.src_ring, self.src, &self.xmap, self.r, self.spec.border, q)
    }

    /// Offset of the product row (a | b | c, each `w + block − 1` wide) for virtual row `p`.
    fn prod_row(&mut self, p: isize) -> usize {
        let h = self.src.height();
        let Some(pi) = self.spec.border.index(p, h) else {
            return self.prod_ring.constant();
        };
        if self.prod_ring.tags[pi % self.prod_ring.tags.len()] == pi {
            return (pi % self.prod_ring.tags.len()) * self.prod_ring.len;
        }
        // Vertical Sobel passes over the padded source rows.
        let r = self.r as isize;
        let mut rows = [0usize; 64];
        let n = 2 * self.r + 1;
        for i in 0..n {
            rows[i] = self.src_row(pi as isize + i as isize - r);
        }
        let spec = self.spec;
        for (taps, terms) in [(&spec.taps.smooth, &mut self.ts), (&spec.taps.deriv, &mut self.td)] {
            let off0 = self.r - taps.len() / 2;
            terms.clear();
            terms.extend(taps.iter().enumerate().filter(|(_, v)| **v != 0.0).map(|(i, &v)| (rows[off0 + i], v)));
        }
        weighted_rows(&mut self.vs, &self.src_ring.data, &self.ts);
        weighted_rows(&mut self.vd, &self.src_ring.data, &self.td);
        // Horizontal passes and products, straight into the ring slot.
        let w = self.src.width();
        let block = self.spec.block;
        let ax = block / 2;
        let wb = w + block - 1;
        let (dx, dy) = (&mut self.dx[..w], &mut self.dy[..w]);
        weighted_rows(dx, &self.vs, &self.hx);
        weighted_rows(dy, &self.vd, &self.hy);
        let border = self.spec.border;
        let scale = self.spec.scale as f32;
        let (dx, dy) = (&*dx, &*dy);
        self.prod_ring.get(pi, |row| {
            let (ra, rest) = row.split_at_mut(wb);
            let (rb, rc) = rest.split_at_mut(wb);
            let (pa, pb, pc) = (&mut ra[ax..ax + w], &mut rb[ax..ax + w], &mut rc[ax..ax + w]);
            for x in 0..w {
                let (gx, gy) = (dx[x] * scale, dy[x] * scale);
                pa[x] = gx * gx;
                pb[x] = gx * gy;
                pc[x] = gy * gy;
            }
            for ch in [ra, rb, rc] {
                for i in (0..ax).chain(ax + w..wb) {
                    ch[i] = border.index(i as isize - ax as isize, w).map_or(0.0, |xi| ch[ax + xi]);
                }
            }
        })
    }

    /// Computes output row `y` into `out`.
    fn output_row(&mut self, y: usize, out: &mut [f32], va: &mut [f64], hs: &mut [f32]) {
        let block = self.spec.block;
        let ay = (block / 2) as isize;
        let w = self.src.width();
        let wb = w + block - 1;
        let mut offs = std::mem::take(&mut self.offs);
        offs.clear();
        for k in 0..block {
            offs.push(self.prod_row(y as isize - ay + k as isize));
        }
        // Column sums of the three channels into va = [A | B | C], in f64 (OpenCV's box filter sums f32 data in
        // double and rounds once; mirrored windows then give identical sums, which keeps exact ties exact).
        let data = &self.prod_ring.data;
        sum_rows(&mut va[..3 * wb], data, &offs);
        self.offs = offs;
        let (sa, rest) = va.split_at(wb);
        let (sb, sc) = rest.split_at(wb);
        let (ha, rest) = hs.split_at_mut(w);
        let (hb, hc) = rest.split_at_mut(w);
        for (dst, s) in [(&mut *ha, sa), (&mut *hb, sb), (&mut *hc, sc)] {
            hsum_row(dst, s, block);
        }
        respond_row(self.spec.response, out, ha, hb, hc);
    }
}

/// `dst[x] = f32(Σ_{j<B} s[x + j])`, the sum in f64 in order of `j` (a constant `B` so the loop vectorizes).
#[inline(always)]
fn hsum_fixed<const B: usize>(dst: &mut [f32], s: &[f64]) {
    let s = &s[..dst.len() + B - 1];
    let x0 = z512::hsum::<B>(dst, s);
    for (x, d) in dst.iter_mut().enumerate().skip(x0) {
        let mut acc = s[x];
        for j in 1..B {
            acc += s[x + j];
        }
        *d = acc as f32;
    }
}

/// `dst[x] = f32(Σ_{j<block} s[x + j])` (f64 sums, in order of `j`).
fn hsum_row(dst: &mut [f32], s: &[f64], block: usize) {
    match block {
        1 => hsum_fixed::<1>(dst, s),
        2 => hsum_fixed::<2>(dst, s),
        3 => hsum_fixed::<3>(dst, s),
        4 => hsum_fixed::<4>(dst, s),
        5 => hsum_fixed::<5>(dst, s),
        6 => hsum_fixed::<6>(dst, s),
        7 => hsum_fixed::<7>(dst, s),
        _ => {
            let s = &s[..dst.len() + block - 1];
            for (x, d) in dst.iter_mut().enumerate() {
                let mut acc = s[x];
                for &v in &s[x + 1..x + block] {
                    acc += v;
                }
                *d = acc as f32;
            }
        }
    }
}

/// `out[x] = response(a[x], b[x], c[x])`.
fn respond_row(r: Response, out: &mut [f32], a: &[f32], b: &[f32], c: &[f32]) {
    let n = out.len();
    let (a, b, c) = (&a[..n], &b[..n], &c[..n]);
    match r {
        Response::Harris(k) => {
            for x in 0..n {
                out[x] = respond_s(Response::Harris(k), a[x], b[x], c[x]);
            }
        }
        Response::MinEig => {
            for x in 0..n {
                out[x] = respond_s(Response::MinEig, a[x], b[x], c[x]);
            }
        }
    }
}

/// [`sum_rows`] for a constant number `B` of rows: one pass, one store per element.
#[inline(always)]
fn sum_fixed<const B: usize>(dst: &mut [f64], buf: &[f32], offs: &[usize]) {
    let n = dst.len();
    let rows: [&[f32]; B] = std::array::from_fn(|k| &buf[offs[k]..offs[k] + n]);
    let x0 = z512::sum(dst, &rows);
    for (x, d) in dst.iter_mut().enumerate().skip(x0) {
        let mut acc = f64::from(rows[0][x]);
        for r in &rows[1..] {
            acc += f64::from(r[x]);
        }
        *d = acc;
    }
}

/// 512-bit versions of the fixed-arity loops (the autovectorizer keeps to 256 bits on these CPUs): the same IEEE
/// operations per element in the same order (f32→f64 conversion is exact, `cvtpd_ps` rounds to nearest-even as
/// `as f32`), so results are bit-identical. Each returns how many leading elements it did; the caller's scalar loop
/// finishes the rest. Without AVX-512 in the build they do nothing.
mod z512 {
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
    use core::arch::x86_64::*;

    /// `dst[x] = Σ_k ws[k] · rows[k][x]` (f32, in order of `k`); every row is at least `dst.len()` long.
    #[inline(always)]
    pub(super) fn wsum<const N: usize>(dst: &mut [f32], rows: &[&[f32]; N], ws: &[f32; N]) -> usize {
        #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
        {
            let n = dst.len();
            assert!(rows.iter().all(|r| r.len() >= n));
            // SAFETY: AVX-512F is enabled for the whole build (the cfg above).
            let wv: [__m512; N] = std::array::from_fn(|k| unsafe { _mm512_set1_ps(ws[k]) });
            let mut x = 0;
            while x + 16 <= n {
                // SAFETY: AVX-512F is in the build; x + 16 <= n <= the length of `dst` and of every row (asserted).
                unsafe {
                    let mut acc = _mm512_mul_ps(wv[0], _mm512_loadu_ps(rows[0].as_ptr().add(x)));
                    for k in 1..N {
                        acc = _mm512_add_ps(acc, _mm512_mul_ps(wv[k], _mm512_loadu_ps(rows[k].as_ptr().add(x))));
                    }
                    _mm512_storeu_ps(dst.as_mut_ptr().add(x), acc);
                }
                x += 16;
            }
            x
        }
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
        {
            let _ = (dst, rows, ws);
            0
        }
    }

    /// `dst[x] = Σ_k f64(rows[k][x])` (in order of `k`); every row is at least `dst.len()` long.
    #[inline(always)]
    pub(super) fn sum<const B: usize>(dst: &mut [f64], rows: &[&[f32]; B]) -> usize {
        #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
        {
            let n = dst.len();
            assert!(rows.iter().all(|r| r.len() >= n));
            let mut x = 0;
            while x + 8 <= n {
                // SAFETY: AVX-512F is in the build; x + 8 <= n <= the length of `dst` and of every row (asserted).
                unsafe {
                    let mut acc = _mm512_cvtps_pd(_mm256_loadu_ps(rows[0].as_ptr().add(x)));
                    for r in &rows[1..] {
                        acc = _mm512_add_pd(acc, _mm512_cvtps_pd(_mm256_loadu_ps(r.as_ptr().add(x))));
                    }
                    _mm512_storeu_pd(dst.as_mut_ptr().add(x), acc);
                }
                x += 8;
            }
            x
        }
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
        {
            let _ = (dst, rows);
            0
        }
    }

    /// `dst[x] = f32(Σ_{j<B} s[x + j])` (f64, in order of `j`); `s` is at least `dst.len() + B − 1` long.
    #[inline(always)]
    pub(super) fn hsum<const B: usize>(dst: &mut [f32], s: &[f64]) -> usize {
        #[cfg(all(target_arch = "x86_64", target_feature = "avx512f"))]
        {
            let n = dst.len();
            assert!(s.len() + 1 >= n + B);
            let mut x = 0;
            while x + 8 <= n {
                // SAFETY: AVX-512F is in the build; x + j + 8 <= n + B − 1 <= s.len() for j < B, x + 8 <= dst.len().
                unsafe {
                    let mut acc = _mm512_loadu_pd(s.as_ptr().add(x));
                    for j in 1..B {
                        acc = _mm512_add_pd(acc, _mm512_loadu_pd(s.as_ptr().add(x + j)));
                    }
                    _mm256_storeu_ps(dst.as_mut_ptr().add(x), _mm512_cvtpd_ps(acc));
                }
                x += 8;
            }
            x
        }
        #[cfg(not(all(target_arch = "x86_64", target_feature = "avx512f")))]
        {
            let _ = (dst, s);
            0
        }
    }
}

/// `dst[i] = Σ_k buf[o_k + i]` in f64, in the order of `offs`.
fn sum_rows(dst: &mut [f64], buf: &[f32], offs: &[usize]) {
    match offs.len() {
        1 => return sum_fixed::<1>(dst, buf, offs),
        2 => return sum_fixed::<2>(dst, buf, offs),
        3 => return sum_fixed::<3>(dst, buf, offs),
        4 => return sum_fixed::<4>(dst, buf, offs),
        5 => return sum_fixed::<5>(dst, buf, offs),
        6 => return sum_fixed::<6>(dst, buf, offs),
        7 => return sum_fixed::<7>(dst, buf, offs),
        _ => {}
    }
    let n = dst.len();
    let r0 = &buf[offs[0]..offs[0] + n];
    for (d, &v) in dst.iter_mut().zip(r0) {
        *d = f64::from(v);
    }
    for &o in &offs[1..] {
        let r = &buf[o..o + n];
        for (d, &v) in dst.iter_mut().zip(r) {
            *d += f64::from(v);
        }
    }
}

/// The Harris or min-eigenvalue response of one pixel's scaled sums (a, b, c), scalar (also the exact band's tail).
#[inline(always)]
pub(super) fn respond_s(r: Response, a: f32, b: f32, c: f32) -> f32 {
    match r {
        Response::Harris(k) => {
            let t = a + c;
            a * c - b * b - k * t * t
        }
        Response::MinEig => {
            let (a, c) = (a * 0.5, c * 0.5);
            let d = a - c;
            (a + c) - (d * d + b * b).sqrt()
        }
    }
}

/// Computes rows `rows` of the response into `out` (packed, `width` per row); specs that
/// [`super::corner_exact::eligible`] accepts take the exact-integer path.
pub(crate) fn response_rows<T: CornerInput>(
    src: ImageView<'_, T>,
    spec: &CornerSpec,
    rows: std::ops::Range<usize>,
    out: &mut [f32],
) {
    if super::corner_exact::eligible::<T>(spec) {
        return super::corner_exact::response_rows(src, spec, rows, out);
    }
    let w = src.width();
    let mut band = Band::new(src, spec);
    let mut va = vec![0.0f64; 3 * (w + spec.block - 1)];
    let mut hs = vec![0.0f32; 3 * w];
    for (i, y) in rows.enumerate() {
        band.output_row(y, &mut out[i * w..(i + 1) * w], &mut va, &mut hs);
    }
}

/// The fast response image, row bands in parallel.
pub(crate) fn response<T: CornerInput>(src: ImageView<'_, T>, spec: &CornerSpec) -> Image<f32> {
    let (w, h) = src.size();
    let mut out = Image::<f32>::new(w, h);
    par::row_bands(out.as_mut_slice(), w, |rows, band| response_rows(src, spec, rows, band));
    out
}
