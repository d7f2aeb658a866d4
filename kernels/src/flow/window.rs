//! The LK window loops: patch extraction (`I`, `Ix`, `Iy` with 14-bit bilinear weights) and the per-iteration
//! mismatch sums `Σ diff·Ix`, `Σ diff·Iy`, `Σ |diff|`.
//!
//! ```text
//! w00 = round((1−a)(1−b)·2¹⁴), w01 = round(a(1−b)·2¹⁴), w10 = round((1−a)b·2¹⁴), w11 = 2¹⁴ − w00 − w01 − w10
//! I(x,y)   = (Σ src·w + 2⁸) >> 9           (intensity ×32)
//! Ix, Iy   = (Σ deriv·w + 2¹³) >> 14
//! diff     = ((Σ J·w + 2⁸) >> 9) − I
//! ```
//!
//! Every sum is an exact integer. The scalar oracle accumulates in `i64`; the `wide` path multiplies in `i32x8`
//! lanes and moves the lane sums into `i64` before they can overflow (a lane holds at most 64 products of
//! |diff·Ix| ≤ 8160·4080), so both paths give identical sums. Patch rows are stored `ws` = ⌈w/8⌉·8 wide with zeros
//! beyond `w`, so a whole vector per chunk contributes nothing past the window; the image buffers carry
//! [`SLACK`](super::pyramid::SLACK) spare columns so those loads stay inside them.

use wide::{i16x16, i32x8};

/// Fixed-point bilinear weights `[w00, w01, w10, w11]` for the fractional offsets `(a, b)`, as OpenCV.
#[inline]
pub(crate) fn weights(a: f32, b: f32) -> [i32; 4] {
    const S: f32 = (1 << 14) as f32;
    let w00 = ((1.0 - a) * (1.0 - b) * S).round_ties_even() as i32;
    let w01 = (a * (1.0 - b) * S).round_ties_even() as i32;
    let w10 = ((1.0 - a) * b * S).round_ties_even() as i32;
    [w00, w01, w10, (1 << 14) - w00 - w01 - w10]
}

/// Per-point scratch: the prev-frame patch and its derivatives, `ws × h` each.
#[derive(Default)]
pub(crate) struct Patch {
    /// Window width the buffers were zeroed for.
    w: usize,
    pub(crate) ws: usize,
    pub(crate) i: Vec<i32>,
    pub(crate) ix: Vec<i32>,
    pub(crate) iy: Vec<i32>,
}

impl Patch {
    /// Sizes the buffers for a `w × h` window (allocating only when the window changes). Lanes beyond `w` are zero
    /// from then on: both extraction paths write only zeros there.
    pub(crate) fn prepare(&mut self, w: usize, h: usize) {
        let ws = w.div_ceil(8) * 8;
        let n = ws * h;
        if (self.w, self.ws) != (w, ws) || self.i.len() != n {
            (self.w, self.ws) = (w, ws);
            for v in [&mut self.i, &mut self.ix, &mut self.iy] {
                v.clear();
                v.resize(n, 0);
            }
        }
    }
}

/// Where a window reads: the image (u8) and derivative (interleaved i16) buffers with their strides, and the
/// buffer offset of the window's top-left pixel.
#[derive(Clone, Copy)]
pub(crate) struct Src<'a, T> {
    pub(crate) buf: &'a [T],
    pub(crate) stride: usize,
    pub(crate) at: usize,
}

/// Sums `(A11, A12, A22)` of a patch already extracted.
fn sums_scalar(p: &Patch, w: usize, h: usize) -> [i64; 3] {
    let mut s = [0i64; 3];
    for y in 0..h {
        for x in 0..w {
            let (gx, gy) = (i64::from(p.ix[y * p.ws + x]), i64::from(p.iy[y * p.ws + x]));
            s[0] += gx * gx;
            s[1] += gx * gy;
            s[2] += gy * gy;
        }
    }
    s
}

/// Extracts the patch at `img`/`der` with weights `wt` and returns `[A11, A12, A22]` as exact integers.
pub(crate) fn extract_scalar(
    img: Src<'_, u8>,
    der: Src<'_, i16>,
    wt: [i32; 4],
    p: &mut Patch,
    w: usize,
    h: usize,
) -> [i64; 3] {
    for y in 0..h {
        let r0 = img.at + y * img.stride;
        let d0 = der.at + y * der.stride;
        for x in 0..w {
            let s = |o: usize| i32::from(img.buf[r0 + x + o]);
            let v = s(0) * wt[0] + s(1) * wt[1] + s(img.stride) * wt[2] + s(img.stride + 1) * wt[3];
            p.i[y * p.ws + x] = (v + (1 << 8)) >> 9;
            let d = |o: usize| i32::from(der.buf[d0 + 2 * x + o]);
            let ds = der.stride;
            let gx = d(0) * wt[0] + d(2) * wt[1] + d(ds) * wt[2] + d(ds + 2) * wt[3];
            let gy = d(1) * wt[0] + d(3) * wt[1] + d(ds + 1) * wt[2] + d(ds + 3) * wt[3];
            p.ix[y * p.ws + x] = (gx + (1 << 13)) >> 14;
            p.iy[y * p.ws + x] = (gy + (1 << 13)) >> 14;
        }
    }
    sums_scalar(p, w, h)
}

#[inline(always)]
fn load_u8(buf: &[u8], at: usize) -> i32x8 {
    let s: &[u8; 8] = buf[at..at + 8].try_into().expect("8 bytes");
    i32x8::new(std::array::from_fn(|k| i32::from(s[k])))
}

#[inline(always)]
fn load_i32(buf: &[i32], at: usize) -> i32x8 {
    i32x8::new(buf[at..at + 8].try_into().expect("8 values"))
}

#[inline(always)]
fn lanes_i64(v: i32x8) -> i64 {
    v.to_array().iter().map(|&x| i64::from(x)).sum()
}

/// Eight interleaved `(Ix, Iy)` pairs read as `i32` lanes, split into `(Ix, Iy)` by sign-extending shifts.
#[inline(always)]
fn load_pairs(buf: &[i16], at: usize) -> (i32x8, i32x8) {
    let raw = i32x8::from_ne_bytes(i16x16::from(&buf[at..at + 16]).to_ne_bytes());
    ((raw << 16) >> 16, raw >> 16)
}

/// [`extract_scalar`] in `i32x8` lanes: whole vectors per row (the last one masked to the window), derivatives
/// de-interleaved in registers, `A` summed in the same pass.
pub(crate) fn extract_fast(
    img: Src<'_, u8>,
    der: Src<'_, i16>,
    wt: [i32; 4],
    p: &mut Patch,
    w: usize,
    h: usize,
) -> [i64; 3] {
    let [w0, w1, w2, w3] = wt.map(i32x8::splat);
    let (r9, r14) = (i32x8::splat(1 << 8), i32x8::splat(1 << 13));
    let (is, ds) = (img.stride, der.stride);
    let lane = i32x8::new([0, 1, 2, 3, 4, 5, 6, 7]);
    let mut out = [0i64; 3];
    let mut acc = [i32x8::ZERO; 3];
    let mut count = 0;
    for y in 0..h {
        let r0 = img.at + y * is;
        let d0 = der.at + y * ds;
        let row = y * p.ws;
        for x in (0..p.ws).step_by(8) {
            // All-ones lanes inside the window, zero beyond it.
            let keep = lane.simd_lt(i32x8::splat((w - x) as i32));
            let v = load_u8(img.buf, r0 + x) * w0
                + load_u8(img.buf, r0 + x + 1) * w1
                + load_u8(img.buf, r0 + x + is) * w2
                + load_u8(img.buf, r0 + x + is + 1) * w3;
            let iv: i32x8 = ((v + r9) >> 9) & keep;
            p.i[row + x..row + x + 8].copy_from_slice(&iv.to_array());
            let o = d0 + 2 * x;
            let (x00, y00) = load_pairs(der.buf, o);
            let (x01, y01) = load_pairs(der.buf, o + 2);
            let (x10, y10) = load_pairs(der.buf, o + ds);
            let (x11, y11) = load_pairs(der.buf, o + ds + 2);
            let gx: i32x8 = ((x00 * w0 + x01 * w1 + x10 * w2 + x11 * w3 + r14) >> 14) & keep;
            let gy: i32x8 = ((y00 * w0 + y01 * w1 + y10 * w2 + y11 * w3 + r14) >> 14) & keep;
            p.ix[row + x..row + x + 8].copy_from_slice(&gx.to_array());
            p.iy[row + x..row + x + 8].copy_from_slice(&gy.to_array());
            // A-sums: |g|² ≤ 4080², 128 products per lane stay below 2³¹.
            acc[0] += gx * gx;
            acc[1] += gx * gy;
            acc[2] += gy * gy;
            count += 1;
            if count == 128 {
                for k in 0..3 {
                    out[k] += lanes_i64(acc[k]);
                    acc[k] = i32x8::ZERO;
                }
                count = 0;
            }
        }
    }
    for k in 0..3 {
        out[k] += lanes_i64(acc[k]);
    }
    out
}

/// `(Σ diff·Ix, Σ diff·Iy)` of the next-frame window at `img` with weights `wt`.
pub(crate) fn mismatch_scalar(
    img: Src<'_, u8>,
    wt: [i32; 4],
    p: &Patch,
    w: usize,
    h: usize,
) -> (i64, i64) {
    let (mut b1, mut b2) = (0i64, 0i64);
    for y in 0..h {
        let r0 = img.at + y * img.stride;
        for x in 0..w {
            let s = |o: usize| i32::from(img.buf[r0 + x + o]);
            let v = s(0) * wt[0] + s(1) * wt[1] + s(img.stride) * wt[2] + s(img.stride + 1) * wt[3];
            let diff = i64::from(((v + (1 << 8)) >> 9) - p.i[y * p.ws + x]);
            b1 += diff * i64::from(p.ix[y * p.ws + x]);
            b2 += diff * i64::from(p.iy[y * p.ws + x]);
        }
    }
    (b1, b2)
}

/// [`mismatch_scalar`] in `i32x8` lanes (whole vectors per row; the zero patch lanes cancel the overhang).
pub(crate) fn mismatch_fast(
    img: Src<'_, u8>,
    wt: [i32; 4],
    p: &Patch,
    w: usize,
    h: usize,
) -> (i64, i64) {
    let [w0, w1, w2, w3] = wt.map(i32x8::splat);
    let r9 = i32x8::splat(1 << 8);
    let is = img.stride;
    let (mut b1, mut b2) = (0i64, 0i64);
    let (mut a1, mut a2) = (i32x8::ZERO, i32x8::ZERO);
    let mut count = 0;
    let _ = w;
    for y in 0..h {
        let r0 = img.at + y * is;
        let row = y * p.ws;
        for x in (0..p.ws).step_by(8) {
            let v = load_u8(img.buf, r0 + x) * w0
                + load_u8(img.buf, r0 + x + 1) * w1
                + load_u8(img.buf, r0 + x + is) * w2
                + load_u8(img.buf, r0 + x + is + 1) * w3;
            let jv: i32x8 = (v + r9) >> 9;
            let diff = jv - load_i32(&p.i, row + x);
            a1 += diff * load_i32(&p.ix, row + x);
            a2 += diff * load_i32(&p.iy, row + x);
            count += 1;
            if count == 64 {
                b1 += lanes_i64(a1);
                b2 += lanes_i64(a2);
                (a1, a2, count) = (i32x8::ZERO, i32x8::ZERO, 0);
            }
        }
    }
    (b1 + lanes_i64(a1), b2 + lanes_i64(a2))
}

/// `Σ |diff|` over the window (the LK error numerator).
pub(crate) fn abs_diff_sum(img: Src<'_, u8>, wt: [i32; 4], p: &Patch, w: usize, h: usize) -> i64 {
    let mut s = 0i64;
    for y in 0..h {
        let r0 = img.at + y * img.stride;
        for x in 0..w {
            let px = |o: usize| i32::from(img.buf[r0 + x + o]);
            let v =
                px(0) * wt[0] + px(1) * wt[1] + px(img.stride) * wt[2] + px(img.stride + 1) * wt[3];
            s += i64::from((((v + (1 << 8)) >> 9) - p.i[y * p.ws + x]).abs());
        }
    }
    s
}
