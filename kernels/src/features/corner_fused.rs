//! The fast corner response: one fused, row-streaming pass per band of output rows, in `f32x8` lanes.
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
use crate::{Image, ImageView, par};
use wide::{f32x8, f64x4};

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

/// `dst[x] = Σ_k w_k · buf[o_k + x]` for `x in 0..dst.len()`.
fn weighted_rows(dst: &mut [f32], buf: &[f32], terms: &[(usize, f32)]) {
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
struct Ring {
    data: Vec<f32>,
    len: usize,
    tags: Vec<usize>,
}

impl Ring {
    fn new(n: usize, len: usize, constant: f32) -> Self {
        let mut data = vec![0.0; (n + 1) * len];
        data[n * len..].fill(constant);
        Ring { data, len, tags: vec![usize::MAX; n] }
    }
    /// Offset of the constant row.
    fn constant(&self) -> usize {
        self.tags.len() * self.len
    }
    /// Offset of row `key`, computing it with `fill` on a miss.
    fn get(&mut self, key: usize, fill: impl FnOnce(&mut [f32])) -> usize {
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
            hx,
            hy,
            ts: Vec::new(),
            td: Vec::new(),
            offs: Vec::new(),
        }
    }

    /// Offset of the padded f32 source row for virtual row `q`.
    fn src_row(&mut self, q: isize) -> usize {
        let Some(qi) = self.spec.border.index(q, self.src.height()) else {
            return self.src_ring.constant();
        };
        let (src, xmap, r, cval) = (self.src, &self.xmap, self.r, self.spec.border.value() as f32);
        self.src_ring.get(qi, |row| {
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
        let (vs, vd, hx, hy, border) = (&self.vs, &self.vd, &self.hx, &self.hy, self.spec.border);
        let scale = self.spec.scale as f32;
        let scale_v = f32x8::splat(scale);
        self.prod_ring.get(pi, |row| {
            let (ra, rest) = row.split_at_mut(wb);
            let (rb, rc) = rest.split_at_mut(wb);
            let mut x = 0;
            while x + L <= w {
                let dx = wsum_v(vs, hx, x) * scale_v;
                let dy = wsum_v(vd, hy, x) * scale_v;
                st(ra, ax + x, dx * dx);
                st(rb, ax + x, dx * dy);
                st(rc, ax + x, dy * dy);
                x += L;
            }
            for x in x..w {
                let dx = wsum_s(vs, hx, x) * scale;
                let dy = wsum_s(vd, hy, x) * scale;
                ra[ax + x] = dx * dx;
                rb[ax + x] = dx * dy;
                rc[ax + x] = dy * dy;
            }
            for ch in [ra, rb, rc] {
                for i in (0..ax).chain(ax + w..wb) {
                    ch[i] = border.index(i as isize - ax as isize, w).map_or(0.0, |xi| ch[ax + xi]);
                }
            }
        })
    }

    /// Computes output row `y` into `out`.
    fn output_row(&mut self, y: usize, out: &mut [f32], va: &mut [f64]) {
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
        let mut x = 0;
        while x + L <= w {
            let hsum = |s: &[f64]| {
                let (mut lo, mut hi) = (ld64(s, x), ld64(s, x + 4));
                for j in 1..block {
                    lo += ld64(s, x + j);
                    hi += ld64(s, x + 4 + j);
                }
                to_f32x8(lo, hi)
            };
            st(out, x, respond_v(self.spec.response, hsum(sa), hsum(sb), hsum(sc)));
            x += L;
        }
        for x in x..w {
            let hsum = |s: &[f64]| {
                let mut acc = s[x];
                for j in 1..block {
                    acc += s[x + j];
                }
                acc as f32
            };
            out[x] = respond_s(self.spec.response, hsum(sa), hsum(sb), hsum(sc));
        }
    }
}

#[inline(always)]
fn ld64(s: &[f64], i: usize) -> f64x4 {
    let a: [f64; 4] = s[i..i + 4].try_into().expect("slice of 4");
    f64x4::from(a)
}

#[inline(always)]
fn to_f32x8(lo: f64x4, hi: f64x4) -> f32x8 {
    let (lo, hi) = (lo.to_array(), hi.to_array());
    f32x8::from([
        lo[0] as f32,
        lo[1] as f32,
        lo[2] as f32,
        lo[3] as f32,
        hi[0] as f32,
        hi[1] as f32,
        hi[2] as f32,
        hi[3] as f32,
    ])
}

/// `dst[i] = Σ_k buf[o_k + i]` in f64, in the order of `offs`.
fn sum_rows(dst: &mut [f64], buf: &[f32], offs: &[usize]) {
    let n = dst.len();
    let ld4 = |i: usize| {
        let a: [f32; 4] = buf[i..i + 4].try_into().expect("slice of 4");
        f64x4::from([f64::from(a[0]), f64::from(a[1]), f64::from(a[2]), f64::from(a[3])])
    };
    let mut x = 0;
    while x + 4 <= n {
        let mut acc = ld4(offs[0] + x);
        for &o in &offs[1..] {
            acc += ld4(o + x);
        }
        dst[x..x + 4].copy_from_slice(&acc.to_array());
        x += 4;
    }
    for x in x..n {
        let mut acc = f64::from(buf[offs[0] + x]);
        for &o in &offs[1..] {
            acc += f64::from(buf[o + x]);
        }
        dst[x] = acc;
    }
}

#[inline(always)]
fn respond_v(r: Response, a: f32x8, b: f32x8, c: f32x8) -> f32x8 {
    match r {
        Response::Harris(k) => {
            let t = a + c;
            a * c - b * b - f32x8::splat(k) * t * t
        }
        Response::MinEig => {
            let half = f32x8::splat(0.5);
            let (a, c) = (a * half, c * half);
            let d = a - c;
            (a + c) - (d * d + b * b).sqrt()
        }
    }
}

#[inline(always)]
fn respond_s(r: Response, a: f32, b: f32, c: f32) -> f32 {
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

/// Computes rows `rows` of the response into `out` (packed, `width` per row).
pub(crate) fn response_rows<T: CornerInput>(
    src: ImageView<'_, T>,
    spec: &CornerSpec,
    rows: std::ops::Range<usize>,
    out: &mut [f32],
) {
    let w = src.width();
    let mut band = Band::new(src, spec);
    let mut va = vec![0.0f64; 3 * (w + spec.block - 1)];
    for (i, y) in rows.enumerate() {
        band.output_row(y, &mut out[i * w..(i + 1) * w], &mut va);
    }
}

/// The fast response image, row bands in parallel.
pub(crate) fn response<T: CornerInput>(src: ImageView<'_, T>, spec: &CornerSpec) -> Image<f32> {
    let (w, h) = src.size();
    let mut out = Image::<f32>::new(w, h);
    par::row_bands(out.as_mut_slice(), w, |rows, band| response_rows(src, spec, rows, band));
    out
}
