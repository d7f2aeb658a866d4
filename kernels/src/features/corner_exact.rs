//! The exact-integer fast path of the corner responses: `u8` input with 3-tap Sobel kernels (ksize 1, 3 or
//! Scharr) and small blocks, where every intermediate is an integer below 2^24 and so exact in f32.
//!
//! ```text
//! eligible: u8 source; taps of radius ≤ 1; no Constant(v) border unless v is an integer in 0..=255;
//!           block² · G² ≤ 2^24 with G = 255 · max(Σ positive, Σ negative deriv taps) · Σ smooth (the largest |Dx|)
//!           (ksize 3: block ≤ 4; ksize 1: block ≤ 16; Scharr: block 1)
//! for each product row p (border-mapped, cached in a ring of `block` rows):
//!     dx, dy     = the unscaled integer Sobel sums of row p                     (exact)
//!     a, b, c    = dx², dx·dy, dy², padded by the border rule (0 for a constant border)   (exact, < 2^24)
//!     ha, hb, hc = Σ_{j<block} a[x + j], …                                      (exact)
//! out[y][x] = response(s²·Σ_k ha_k[x], s²·Σ_k hb_k[x], s²·Σ_k hc_k[x])          (s = OpenCV's scale, s² in f32)
//! ```
//!
//! All sums are exact, so their order is free: the box sums run in 16 f32 lanes (`f32x16`, AVX-512 where the build
//! has it) instead of the f64 sums of the general path (`corner_fused.rs`), and the result does not depend on the
//! thread count or the band start. What it does differently from OpenCV: OpenCV scales the Sobel taps, rounds each
//! scaled gradient and each product to f32 and sums the box in f64; here the block sums of the integer products are
//! exact and the scale is applied once (two roundings: s² and s²·Σ), so A, B and C are within about one f32 ulp of
//! the exact values, as close as OpenCV's own (a few ulps). The general path's tolerance (1e-5·max|R|) applies.

use super::corner::{CornerInput, CornerSpec, Response};
use super::corner_fused::{Ring, padded_src_row, respond_s, weighted_rows};
use crate::{Border, Depth, ImageView};
use wide::f32x16;

const L: usize = 16;

/// Largest integer below which every f32 integer is exact.
const EXACT: f64 = 16_777_216.0;

#[inline(always)]
fn ld(s: &[f32], i: usize) -> f32x16 {
    let a: [f32; L] = s[i..i + L].try_into().expect("slice of 16");
    f32x16::from(a)
}

#[inline(always)]
fn st(s: &mut [f32], i: usize, v: f32x16) {
    s[i..i + L].copy_from_slice(&v.to_array());
}

/// Whether `spec` on a `T` source can take the exact path (see the module doc).
pub(crate) fn eligible<T: CornerInput>(spec: &CornerSpec) -> bool {
    if T::DEPTH != Depth::U8 || spec.taps.radius() > 1 {
        return false;
    }
    if let Border::Constant(v) = spec.border
        && !((0.0..=255.0).contains(&v) && v.fract() == 0.0)
    {
        return false;
    }
    let d = &spec.taps.deriv;
    let pos: f64 = d.iter().filter(|&&t| t > 0.0).map(|&t| f64::from(t)).sum();
    let neg: f64 = d.iter().filter(|&&t| t < 0.0).map(|&t| -f64::from(t)).sum();
    let smooth: f64 = spec.taps.smooth.iter().map(|&t| f64::from(t).abs()).sum();
    let g = 255.0 * pos.max(neg) * smooth;
    let b = spec.block as f64;
    b * b * g * g <= EXACT
}

/// Per-band state: the source ring, the ring of horizontal box sums, scratch rows.
struct Band<'s, 'a, T> {
    src: ImageView<'a, T>,
    spec: &'s CornerSpec,
    r: usize,
    xmap: Vec<Option<usize>>,
    src_ring: Ring,
    /// `block` rows of `[ha | hb | hc]`, `3·w` each; the constant slot is the zero row.
    box_ring: Ring,
    vs: Vec<f32>,
    vd: Vec<f32>,
    dx: Vec<f32>,
    dy: Vec<f32>,
    /// Products `[a | b | c]`, each padded to `w + block − 1`.
    prod: Vec<f32>,
    hx: Vec<(usize, f32)>,
    hy: Vec<(usize, f32)>,
    ts: Vec<(usize, f32)>,
    td: Vec<(usize, f32)>,
    offs: Vec<usize>,
    /// The taps are ksize 3's `[1, 2, 1]` and `[−1, 0, 1]`: the fused two-pass Sobel below.
    sobel3: bool,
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
        Band {
            src,
            spec,
            r,
            xmap: spec.border.table(w, r, r),
            src_ring: Ring::new(2 * r + 1, wp, spec.border.value() as f32),
            box_ring: Ring::new(spec.block, 3 * w, 0.0),
            vs: vec![0.0; wp],
            vd: vec![0.0; wp],
            dx: vec![0.0; w],
            dy: vec![0.0; w],
            prod: vec![0.0; 3 * wb],
            hx: terms(&spec.taps.deriv, r - spec.taps.deriv.len() / 2),
            hy: terms(&spec.taps.smooth, r - spec.taps.smooth.len() / 2),
            ts: Vec::new(),
            td: Vec::new(),
            offs: Vec::new(),
            sobel3: spec.taps.smooth == [1.0, 2.0, 1.0] && spec.taps.deriv == [-1.0, 0.0, 1.0],
        }
    }

    /// Offset of the padded f32 source row for virtual row `q`.
    fn src_row(&mut self, q: isize) -> usize {
        padded_src_row(&mut self.src_ring, self.src, &self.xmap, self.r, self.spec.border, q)
    }

    /// Offset of the horizontal box-sum row `[ha | hb | hc]` of virtual product row `p`.
    fn box_row(&mut self, p: isize) -> usize {
        let h = self.src.height();
        let Some(pi) = self.spec.border.index(p, h) else {
            return self.box_ring.constant();
        };
        let slots = self.box_ring.tags.len();
        if self.box_ring.tags[pi % slots] == pi {
            return (pi % slots) * self.box_ring.len;
        }
        let r = self.r as isize;
        let n = 2 * self.r + 1;
        let mut rows = [0usize; 3];
        for (i, row) in rows.iter_mut().enumerate().take(n) {
            *row = self.src_row(pi as isize + i as isize - r);
        }
        let spec = self.spec;
        let w = self.src.width();
        let block = spec.block;
        let ax = block / 2;
        let wb = w + block - 1;
        if self.sobel3 {
            let d = &self.src_ring.data;
            let len = self.src_ring.len;
            let (r0, r1, r2) = (&d[rows[0]..rows[0] + len], &d[rows[1]..rows[1] + len], &d[rows[2]..rows[2] + len]);
            sobel3_vertical(r0, r1, r2, &mut self.vs, &mut self.vd);
            sobel3_products(&self.vs, &self.vd, &mut self.prod, w, ax, wb);
        } else {
            for (taps, terms) in [(&spec.taps.smooth, &mut self.ts), (&spec.taps.deriv, &mut self.td)] {
                let off0 = self.r - taps.len() / 2;
                terms.clear();
                terms.extend(taps.iter().enumerate().filter(|(_, v)| **v != 0.0).map(|(i, &v)| (rows[off0 + i], v)));
            }
            weighted_rows(&mut self.vs, &self.src_ring.data, &self.ts);
            weighted_rows(&mut self.vd, &self.src_ring.data, &self.td);
            weighted_rows(&mut self.dx, &self.vs, &self.hx);
            weighted_rows(&mut self.dy, &self.vd, &self.hy);
            let (pa, rest) = self.prod.split_at_mut(wb);
            let (pb, pc) = rest.split_at_mut(wb);
            let prods = pa[ax..].iter_mut().zip(&mut pb[ax..]).zip(&mut pc[ax..]);
            for ((&gx, &gy), ((a, b), c)) in self.dx.iter().zip(&self.dy).zip(prods) {
                *a = gx * gx;
                *b = gx * gy;
                *c = gy * gy;
            }
        }
        let (pa, rest) = self.prod.split_at_mut(wb);
        let (pb, pc) = rest.split_at_mut(wb);
        let border = spec.border;
        for ch in [pa, pb, pc] {
            for i in (0..ax).chain(ax + w..wb) {
                ch[i] = border.index(i as isize - ax as isize, w).map_or(0.0, |xi| ch[ax + xi]);
            }
        }
        let prod = &self.prod;
        self.box_ring.get(pi, |row| {
            for ch in 0..3 {
                box_h(&mut row[ch * w..(ch + 1) * w], &prod[ch * wb..(ch + 1) * wb], block);
            }
        })
    }

    /// Computes output row `y` into `out`.
    fn output_row(&mut self, y: usize, out: &mut [f32]) {
        let block = self.spec.block;
        let ay = (block / 2) as isize;
        let mut offs = std::mem::take(&mut self.offs);
        offs.clear();
        for k in 0..block {
            offs.push(self.box_row(y as isize - ay + k as isize));
        }
        let s2 = (self.spec.scale * self.spec.scale) as f32;
        respond_row(self.spec.response, out, &self.box_ring.data, &offs, self.src.width(), s2);
        self.offs = offs;
    }
}

/// `vs = r0 + 2·r1 + r2`, `vd = r2 − r0` over the padded rows (exact integer sums).
fn sobel3_vertical(r0: &[f32], r1: &[f32], r2: &[f32], vs: &mut [f32], vd: &mut [f32]) {
    let n = vs.len();
    let (r0, r1, r2, vd) = (&r0[..n], &r1[..n], &r2[..n], &mut vd[..n]);
    let mut x = 0;
    while x + L <= n {
        let (a, b, c) = (ld(r0, x), ld(r1, x), ld(r2, x));
        st(vs, x, (a + c) + (b + b));
        st(vd, x, c - a);
        x += L;
    }
    for x in x..n {
        vs[x] = (r0[x] + r2[x]) + (r1[x] + r1[x]);
        vd[x] = r2[x] - r0[x];
    }
}

/// `Dx = vs[x + 2] − vs[x]`, `Dy = vd[x] + 2·vd[x + 1] + vd[x + 2]` and their products into `prod`
/// (`[a | b | c]`, each `wb` long, the `w` values at offset `ax`); exact integers.
fn sobel3_products(vs: &[f32], vd: &[f32], prod: &mut [f32], w: usize, ax: usize, wb: usize) {
    let (pa, rest) = prod.split_at_mut(wb);
    let (pb, pc) = rest.split_at_mut(wb);
    let (pa, pb, pc) = (&mut pa[ax..ax + w], &mut pb[ax..ax + w], &mut pc[ax..ax + w]);
    let (vs, vd) = (&vs[..w + 2], &vd[..w + 2]);
    let mut x = 0;
    while x + L <= w {
        let gx = ld(vs, x + 2) - ld(vs, x);
        let m = ld(vd, x + 1);
        let gy = (ld(vd, x) + ld(vd, x + 2)) + (m + m);
        st(pa, x, gx * gx);
        st(pb, x, gx * gy);
        st(pc, x, gy * gy);
        x += L;
    }
    for x in x..w {
        let gx = vs[x + 2] - vs[x];
        let gy = (vd[x] + vd[x + 2]) + (vd[x + 1] + vd[x + 1]);
        pa[x] = gx * gx;
        pb[x] = gx * gy;
        pc[x] = gy * gy;
    }
}

/// `dst[x] = Σ_{j<block} p[x + j]` (exact integer sums).
fn box_h(dst: &mut [f32], p: &[f32], block: usize) {
    let n = dst.len();
    let p = &p[..n + block - 1];
    let mut x = 0;
    while x + L <= n {
        let mut acc = ld(p, x);
        for j in 1..block {
            acc += ld(p, x + j);
        }
        st(dst, x, acc);
        x += L;
    }
    for x in x..n {
        let mut acc = p[x];
        for &v in &p[x + 1..x + block] {
            acc += v;
        }
        dst[x] = acc;
    }
}

/// `out[x] = response(s2·ΣA, s2·ΣB, s2·ΣC)` over the box rows at `offs` (`[ha | hb | hc]`, `w` each).
fn respond_row(r: Response, out: &mut [f32], data: &[f32], offs: &[usize], w: usize, s2: f32) {
    let out = &mut out[..w];
    let sv = f32x16::splat(s2);
    let mut x = 0;
    while x + L <= w {
        let o = offs[0];
        let (mut a, mut b, mut c) = (ld(data, o + x), ld(data, o + w + x), ld(data, o + 2 * w + x));
        for &o in &offs[1..] {
            a += ld(data, o + x);
            b += ld(data, o + w + x);
            c += ld(data, o + 2 * w + x);
        }
        let (a, b, c) = (a * sv, b * sv, c * sv);
        let v = match r {
            Response::Harris(k) => {
                let t = a + c;
                a * c - b * b - f32x16::splat(k) * t * t
            }
            Response::MinEig => {
                let half = f32x16::splat(0.5);
                let (a, c) = (a * half, c * half);
                let d = a - c;
                (a + c) - (d * d + b * b).sqrt()
            }
        };
        st(out, x, v);
        x += L;
    }
    for x in x..w {
        let o = offs[0];
        let (mut a, mut b, mut c) = (data[o + x], data[o + w + x], data[o + 2 * w + x]);
        for &o in &offs[1..] {
            a += data[o + x];
            b += data[o + w + x];
            c += data[o + 2 * w + x];
        }
        let (a, b, c) = (a * s2, b * s2, c * s2);
        out[x] = respond_s(r, a, b, c);
    }
}

/// Computes rows `rows` of the response into `out` (packed, `width` per row); `spec` must be [`eligible`].
pub(crate) fn response_rows<T: CornerInput>(
    src: ImageView<'_, T>,
    spec: &CornerSpec,
    rows: std::ops::Range<usize>,
    out: &mut [f32],
) {
    debug_assert!(eligible::<T>(spec));
    let w = src.width();
    let mut band = Band::new(src, spec);
    for (i, y) in rows.enumerate() {
        band.output_row(y, &mut out[i * w..(i + 1) * w]);
    }
}
