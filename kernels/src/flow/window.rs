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
//! Interpolation and products are exact integers. The window sums `A` and `b` are then added in f32 in exactly the
//! order of OpenCV's SSE code (four f32 lanes over groups of eight pixels, a scalar f32 for each row's remaining
//! pixels, then `tail + ((l0 + l2) + (l1 + l3))`): exact integer sums were tried first and gave 1-ulp differences in
//! the points that the 14-bit weights amplify to ~1e-4 px; this order reproduces OpenCV bit for bit (checked with a
//! numpy model on 299 points, then with the parity example). The scalar oracle and the `wide` path (`i32x8`
//! interpolation, `f32x4` accumulation) perform the same IEEE operations, so they agree bit for bit. Patch rows are stored `ws` = ⌈w/8⌉·8 wide with zeros
//! beyond `w`, so a whole vector per chunk contributes nothing past the window; the image buffers carry
//! [`SLACK`](super::pyramid::SLACK) spare columns so those loads stay inside them.

use wide::{f32x4, i16x16, i32x4, i32x8};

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

/// `Σ P·Q` over the window in OpenCV's f32 order: whole groups of eight pixels go, four at a time, into four f32
/// lanes; the remaining pixels of each row into one f32 in row-major order; the result is
/// `tail + ((l0 + l2) + (l1 + l3))`. Products are exact integers (< 2²⁴).
fn cv_sum_pq(p: &[i32], q: &[i32], ws: usize, w: usize, h: usize, fast: bool) -> f32 {
    let full = w / 8 * 8;
    let mut tail = 0.0f32;
    let l = if fast {
        let mut acc = f32x4::ZERO;
        for y in 0..h {
            let r = y * ws;
            for x in (r..r + full).step_by(4) {
                let pp = i32x4::new(p[x..x + 4].try_into().expect("4 values"));
                let qq = i32x4::new(q[x..x + 4].try_into().expect("4 values"));
                acc += (pp * qq).round_float();
            }
            for x in r + full..r + w {
                tail += (p[x] * q[x]) as f32;
            }
        }
        acc.to_array()
    } else {
        let mut acc = [0.0f32; 4];
        for y in 0..h {
            let r = y * ws;
            for x in (r..r + full).step_by(4) {
                for k in 0..4 {
                    acc[k] += (p[x + k] * q[x + k]) as f32;
                }
            }
            for x in r + full..r + w {
                tail += (p[x] * q[x]) as f32;
            }
        }
        acc
    };
    tail + ((l[0] + l[2]) + (l[1] + l[3]))
}

/// `[A11, A12, A22]` (unscaled f32 sums, OpenCV's order) of an extracted patch.
pub(crate) fn a_sums(p: &Patch, w: usize, h: usize, fast: bool) -> [f32; 3] {
    [
        cv_sum_pq(&p.ix, &p.ix, p.ws, w, h, fast),
        cv_sum_pq(&p.ix, &p.iy, p.ws, w, h, fast),
        cv_sum_pq(&p.iy, &p.iy, p.ws, w, h, fast),
    ]
}

/// Extracts the patch at `img`/`der` with weights `wt` (then [`a_sums`] gives the matrix).
pub(crate) fn extract_scalar(img: Src<'_, u8>, der: Src<'_, i16>, wt: [i32; 4], p: &mut Patch, w: usize, h: usize) {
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
}

/// Pixels `s[0..8]` and `s[1..9]` as `i32` lanes.
#[inline(always)]
fn load9(s: &[u8]) -> (i32x8, i32x8) {
    let s: &[u8; 9] = s.try_into().expect("9 bytes");
    (i32x8::new(std::array::from_fn(|k| i32::from(s[k]))), i32x8::new(std::array::from_fn(|k| i32::from(s[k + 1]))))
}

#[inline(always)]
fn load_i32(buf: &[i32], at: usize) -> i32x8 {
    i32x8::new(buf[at..at + 8].try_into().expect("8 values"))
}

/// Eight interleaved `(Ix, Iy)` pairs read as `i32` lanes, split into `(Ix, Iy)` by sign-extending shifts.
#[inline(always)]
fn load_pairs(buf: &[i16], at: usize) -> (i32x8, i32x8) {
    let v: [i16; 16] = buf[at..at + 16].try_into().expect("16 values");
    let raw = i32x8::from_ne_bytes(i16x16::new(v).to_ne_bytes());
    ((raw << 16) >> 16, raw >> 16)
}

/// [`extract_scalar`] in `i32x8` lanes: whole vectors per row (the last one masked to the window), derivatives
/// de-interleaved in registers.
pub(crate) fn extract_fast(img: Src<'_, u8>, der: Src<'_, i16>, wt: [i32; 4], p: &mut Patch, w: usize, h: usize) {
    let [w0, w1, w2, w3] = wt.map(i32x8::splat);
    let (r9, r14) = (i32x8::splat(1 << 8), i32x8::splat(1 << 13));
    let (is, ds) = (img.stride, der.stride);
    let lane = i32x8::new([0, 1, 2, 3, 4, 5, 6, 7]);
    let ws = p.ws;
    for y in 0..h {
        let r0 = img.at + y * is;
        let d0 = der.at + y * ds;
        let row = y * ws;
        // Row slices sized once, so the loads below need one bounds check each.
        let i0 = &img.buf[r0..r0 + ws + 8];
        let i1 = &img.buf[r0 + is..r0 + is + ws + 8];
        let g0 = &der.buf[d0..d0 + 2 * ws + 16];
        let g1 = &der.buf[d0 + ds..d0 + ds + 2 * ws + 16];
        let (pi, pix, piy) = (&mut p.i[row..row + ws], &mut p.ix[row..row + ws], &mut p.iy[row..row + ws]);
        for x in (0..ws).step_by(8) {
            // All-ones lanes inside the window, zero beyond it.
            let keep = lane.simd_lt(i32x8::splat((w - x) as i32));
            let (a0, a1) = load9(&i0[x..x + 9]);
            let (b0, b1) = load9(&i1[x..x + 9]);
            let v = a0 * w0 + a1 * w1 + b0 * w2 + b1 * w3;
            let iv: i32x8 = ((v + r9) >> 9) & keep;
            pi[x..x + 8].copy_from_slice(&iv.to_array());
            let (x00, y00) = load_pairs(g0, 2 * x);
            let (x01, y01) = load_pairs(g0, 2 * x + 2);
            let (x10, y10) = load_pairs(g1, 2 * x);
            let (x11, y11) = load_pairs(g1, 2 * x + 2);
            let gx: i32x8 = ((x00 * w0 + x01 * w1 + x10 * w2 + x11 * w3 + r14) >> 14) & keep;
            let gy: i32x8 = ((y00 * w0 + y01 * w1 + y10 * w2 + y11 * w3 + r14) >> 14) & keep;
            pix[x..x + 8].copy_from_slice(&gx.to_array());
            piy[x..x + 8].copy_from_slice(&gy.to_array());
        }
    }
}

/// `(Σ diff·Ix, Σ diff·Iy)` of the next-frame window at `img` with weights `wt`, in OpenCV's f32 order: per
/// group of eight pixels, lane `k` of an f32×4 accumulator adds `f32(dₖ·Ixₖ + dₖ₊₄·Ixₖ₊₄)` (the pair sum is an exact
/// i32, then rounded); the remaining pixels of each row go into one f32 in row-major order; the result is
/// `tail + ((l0 + l2) + (l1 + l3))`.
pub(crate) fn mismatch_scalar(img: Src<'_, u8>, wt: [i32; 4], p: &Patch, w: usize, h: usize) -> (f32, f32) {
    let full = w / 8 * 8;
    let (mut qx, mut qy) = ([0.0f32; 4], [0.0f32; 4]);
    let (mut t1, mut t2) = (0.0f32, 0.0f32);
    let mut d = [0i32; 8];
    for y in 0..h {
        let r0 = img.at + y * img.stride;
        let row = y * p.ws;
        let diff = |x: usize| {
            let s = |o: usize| i32::from(img.buf[r0 + x + o]);
            let v = s(0) * wt[0] + s(1) * wt[1] + s(img.stride) * wt[2] + s(img.stride + 1) * wt[3];
            ((v + (1 << 8)) >> 9) - p.i[row + x]
        };
        for x in (0..full).step_by(8) {
            for k in 0..8 {
                d[k] = diff(x + k);
            }
            for k in 0..4 {
                let (a, b) = (row + x + k, row + x + k + 4);
                qx[k] += (d[k] * p.ix[a] + d[k + 4] * p.ix[b]) as f32;
                qy[k] += (d[k] * p.iy[a] + d[k + 4] * p.iy[b]) as f32;
            }
        }
        for x in full..w {
            let dv = diff(x);
            t1 += (dv * p.ix[row + x]) as f32;
            t2 += (dv * p.iy[row + x]) as f32;
        }
    }
    (t1 + ((qx[0] + qx[2]) + (qx[1] + qx[3])), t2 + ((qy[0] + qy[2]) + (qy[1] + qy[3])))
}

/// [`mismatch_scalar`] with the interpolation and products in `i32x8` lanes and the f32×4 accumulation in `f32x4`.
pub(crate) fn mismatch_fast(img: Src<'_, u8>, wt: [i32; 4], p: &Patch, w: usize, h: usize) -> (f32, f32) {
    let [w0, w1, w2, w3] = wt.map(i32x8::splat);
    let r9 = i32x8::splat(1 << 8);
    let is = img.stride;
    let full = w / 8 * 8;
    let (mut qx, mut qy) = (f32x4::ZERO, f32x4::ZERO);
    let (mut t1, mut t2) = (0.0f32, 0.0f32);
    let ws = p.ws;
    for y in 0..h {
        let r0 = img.at + y * is;
        let row = y * ws;
        // Row slices sized once, so the loads below need one bounds check each.
        let j0 = &img.buf[r0..r0 + ws + 8];
        let j1 = &img.buf[r0 + is..r0 + is + ws + 8];
        let (pi, pix, piy) = (&p.i[row..row + ws], &p.ix[row..row + ws], &p.iy[row..row + ws]);
        for x in (0..ws).step_by(8) {
            let (a0, a1) = load9(&j0[x..x + 9]);
            let (b0, b1) = load9(&j1[x..x + 9]);
            let v = a0 * w0 + a1 * w1 + b0 * w2 + b1 * w3;
            let jv: i32x8 = (v + r9) >> 9;
            let diff = jv - load_i32(pi, x);
            let px = diff * load_i32(pix, x);
            let py = diff * load_i32(piy, x);
            if x < full {
                let (ax, ay) = (px.to_array(), py.to_array());
                qx += i32x4::new(std::array::from_fn(|k| ax[k] + ax[k + 4])).round_float();
                qy += i32x4::new(std::array::from_fn(|k| ay[k] + ay[k + 4])).round_float();
            } else {
                // The row's remaining pixels, in order (lanes beyond w hold zero patch values but are not added).
                let (px, py) = (px.to_array(), py.to_array());
                for k in 0..w - x {
                    t1 += px[k] as f32;
                    t2 += py[k] as f32;
                }
            }
        }
    }
    let (qx, qy) = (qx.to_array(), qy.to_array());
    (t1 + ((qx[0] + qx[2]) + (qx[1] + qx[3])), t2 + ((qy[0] + qy[2]) + (qy[1] + qy[3])))
}

/// `Σ |diff|` over the window (the LK error numerator).
pub(crate) fn abs_diff_sum(img: Src<'_, u8>, wt: [i32; 4], p: &Patch, w: usize, h: usize) -> i64 {
    let mut s = 0i64;
    for y in 0..h {
        let r0 = img.at + y * img.stride;
        for x in 0..w {
            let px = |o: usize| i32::from(img.buf[r0 + x + o]);
            let v = px(0) * wt[0] + px(1) * wt[1] + px(img.stride) * wt[2] + px(img.stride + 1) * wt[3];
            s += i64::from((((v + (1 << 8)) >> 9) - p.i[y * p.ws + x]).abs());
        }
    }
    s
}
