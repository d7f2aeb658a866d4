//! The per-iteration work of [`corner_sub_pix`](super::corner_sub_pix): the Gaussian mask, the sub-pixel patch
//! (OpenCV `getRectSubPix` into `f32`) and the gradient sums, each as a scalar oracle and a `wide` fast path.
//!
//! ```text
//! mask[i][j]  = f32(exp(-((i-h)/h)²) · exp(-((j-w)/w)²)),  0 in the zero zone
//! patch(x, y) = bilinear(src, cx - (pw-1)/2 + x, cy - (ph-1)/2 + y)   pw×ph = (2w+3)×(2h+3), f32, replicated border
//! gx = patch[i+1][j+2] - patch[i+1][j],   gy = patch[i+2][j+1] - patch[i][j+1]          (f32, then widened)
//! a += gx²m   b += gx·gy·m   c += gy²m   bb1 += gx²m·px + gx·gy·m·py   bb2 += gx·gy·m·px + gy²m·py   (f64)
//! ```
//!
//! Bilinear set-up is OpenCV's: `ip = floor(c - (n-1)/2)`, `a = c - (n-1)/2 - ip` in `f32`, weights
//! `w00 = (1-a)(1-b), w01 = a(1-b), w10 = (1-a)b, w11 = ab` in `f32`, source indices clamped (BORDER_REPLICATE).
//! The wheel runs IPP's `ippiCopySubpixIntersect` for this step, and its rounding is reproduced exactly (found by
//! bit-exact comparison with `cv2.getRectSubPix` on astronaut/camera at hundreds of random centres):
//! * `u8` patches narrower than 25: `(p00·w00 + p01·w01) + (p10·w10 + p11·w11)`;
//! * `f32`, and `u8` patches 25 or wider: `fma(p11, w11, fma(p10, w10, fma(p01, w01, p00·w00)))`;
//! * where the two taps of a direction fall on the same clamped column (row): the two-tap formula along the other
//!   direction, `p0·(1−t) + p1·t` (plain) or `fma(p1, t, p0·(1−t))` (fused); both clamped: the pixel.
//!
//! Interior patches match bit for bit; at the border 0.17 % of patch pixels still differ by 1 ulp (IPP does
//! something else there that was not pinned down). The oracle emulates FMA in `f64` ([`fma32`]); the fast path
//! uses the CPU's FMA (`wide::f32x8::mul_add`) when the build has it and otherwise falls back to the oracle's
//! sampler for fused patches. `f32::mul_add` is never called.
//!
//! The fast path computes exactly the same per-pixel terms (same `f32` bilinear and gradients, same `f64`
//! products); only the order of the `f64` sums differs (four lanes, then a horizontal add), so each sum differs from
//! the oracle's by a few ulp of Σ|term|.

use crate::features::CornerInput;
use crate::{Depth, ImageView};
use wide::{f32x8, f64x4};

/// The geometry and mask of one refinement window, shared by every corner.
#[derive(Debug, Clone)]
pub(crate) struct Window {
    /// Half-sizes (w, h).
    pub w: usize,
    pub h: usize,
    /// Window size (2w+1, 2h+1).
    pub win_w: usize,
    pub win_h: usize,
    /// OpenCV's `f32` mask, `win_w × win_h`, row-major (the oracle reads it).
    pub mask: Vec<f32>,
    /// Window width rounded up to the `f64x4` lane count; the fast mask is `win_wp × win_h`, zero-padded, in `f64`.
    pub win_wp: usize,
    pub mask_wide: Vec<f64>,
    /// Row stride of the fast path's patch: the gradient rows are read eight at a time up to column
    /// round_up(win_wp, 8) + 1, so the stride is round_up(win_wp, 8) + 8.
    pub patch_stride: usize,
}

impl Window {
    /// Builds the mask of OpenCV `cornerSubPix` for half-sizes (w, h) ≥ 1 and the given zero zone.
    pub fn new(w: usize, h: usize, zero_zone: (i32, i32)) -> Self {
        let (win_w, win_h) = (2 * w + 1, 2 * h + 1);
        let mut mask = vec![0f32; win_w * win_h];
        for i in 0..win_h {
            let y = (i as f32 - h as f32) / h as f32;
            let vy = (-y * y).exp();
            for j in 0..win_w {
                let x = (j as f32 - w as f32) / w as f32;
                mask[i * win_w + j] = vy * (-x * x).exp();
            }
        }
        let (zw, zh) = zero_zone;
        if zw >= 0 && zh >= 0 && (2 * zw as i64 + 1) < win_w as i64 && (2 * zh as i64 + 1) < win_h as i64 {
            let (zw, zh) = (zw as usize, zh as usize);
            for i in h - zh..=h + zh {
                for j in w - zw..=w + zw {
                    mask[i * win_w + j] = 0.0;
                }
            }
        }
        let win_wp = win_w.div_ceil(4) * 4;
        let mut mask_wide = vec![0f64; win_wp * win_h];
        for i in 0..win_h {
            for j in 0..win_w {
                mask_wide[i * win_wp + j] = f64::from(mask[i * win_w + j]);
            }
        }
        let patch_stride = win_wp.div_ceil(8) * 8 + 8;
        Window { w, h, win_w, win_h, mask, win_wp, mask_wide, patch_stride }
    }

    /// Patch size (2w+3, 2h+3).
    pub fn patch_size(&self) -> (usize, usize) {
        (self.win_w + 2, self.win_h + 2)
    }
}

/// The gradient sums of one iteration.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(crate) struct Sums {
    pub a: f64,
    pub b: f64,
    pub c: f64,
    pub bb1: f64,
    pub bb2: f64,
}

/// OpenCV's bilinear set-up for a `n`-wide patch centred on `c`: (first source index, fraction).
#[inline]
fn origin(c: f32, n: usize) -> (i64, f32) {
    let c = c - (n - 1) as f32 * 0.5;
    let ip = c.floor();
    (ip as i64, c - ip)
}

/// Bilinear weights (a11, a12, a21, a22) in OpenCV's `f32` order.
#[inline]
fn weights(a: f32, b: f32) -> [f32; 4] {
    [(1.0 - a) * (1.0 - b), a * (1.0 - b), (1.0 - a) * b, a * b]
}

#[inline]
fn clamp_index(i: i64, n: usize) -> usize {
    i.clamp(0, n as i64 - 1) as usize
}

/// `f32` fused multiply-add `a·b + c` with one rounding, emulated in `f64` (the product is exact in `f64`; the
/// sum is rounded twice, which differs from a true FMA only when the `f64` sum falls exactly on an `f32` rounding
/// midpoint: about once in 2²⁹ operations, by 1 ulp).
#[inline]
pub(crate) fn fma32(a: f32, b: f32, c: f32) -> f32 {
    (f64::from(a) * f64::from(b) + f64::from(c)) as f32
}

/// Patch width from which IPP's `u8 → f32` kernel switches to the fused formulas of the `f32` kernel (found by
/// exact comparison with `cv2.getRectSubPix`: widths ≤ 24 use the plain pairwise sum, widths ≥ 25 the FMA chain,
/// whatever the height). With `cornerSubPix`'s patch of 2w+3 this is w ≥ 11.
const U8_FUSED_FROM_WIDTH: usize = 25;

/// Whether the patch of width `pw` is combined with the fused (`f32`-kernel) formulas.
#[inline]
fn fused_formulas<T: CornerInput>(pw: usize) -> bool {
    T::DEPTH != Depth::U8 || pw >= U8_FUSED_FROM_WIDTH
}

/// IPP's four-tap combine (what the wheel runs), found by exact comparison with `cv2.getRectSubPix`:
/// plain → `(p00·w00 + p01·w01) + (p10·w10 + p11·w11)`; fused → `fma(p11, w11, fma(p10, w10, fma(p01, w01, p00·w00)))`.
#[inline]
fn combine4(fused: bool, p: [f32; 4], w: [f32; 4]) -> f32 {
    if fused {
        fma32(p[3], w[3], fma32(p[2], w[2], fma32(p[1], w[1], p[0] * w[0])))
    } else {
        (p[0] * w[0] + p[1] * w[1]) + (p[2] * w[2] + p[3] * w[3])
    }
}

/// IPP's two-tap combine where one direction is clamped by the border: plain → `p0·(1−t) + p1·t`;
/// fused → `fma(p1, t, p0·(1−t))`.
#[inline]
fn combine2(fused: bool, p0: f32, p1: f32, t: f32) -> f32 {
    if fused { fma32(p1, t, p0 * (1.0 - t)) } else { p0 * (1.0 - t) + p1 * t }
}

/// Scalar oracle of `getRectSubPix(src, (pw, ph), (cx, cy), CV_32F)` with replicated border: `out` holds `ph` rows
/// of stride `stride ≥ pw`. Where a tap pair falls on the same clamped column (row), the two-tap vertical
/// (horizontal) formula is used, as IPP does; where both are clamped the pixel is copied.
pub(crate) fn sample_scalar<T: CornerInput>(
    src: ImageView<'_, T>,
    cx: f32,
    cy: f32,
    (pw, ph): (usize, usize),
    out: &mut [f32],
    stride: usize,
) {
    let (ipx, a) = origin(cx, pw);
    let (ipy, b) = origin(cy, ph);
    let wts = weights(a, b);
    let (cols, rows) = (src.width() as i64, src.height() as i64);
    let fused = fused_formulas::<T>(pw);
    for y in 0..ph {
        let yy = ipy + y as i64;
        let row_clamped = yy < 0 || yy >= rows - 1;
        let r0 = src.row(clamp_index(yy, rows as usize));
        let r1 = src.row(clamp_index(yy + 1, rows as usize));
        for x in 0..pw {
            let xx = ipx + x as i64;
            let col_clamped = xx < 0 || xx >= cols - 1;
            let x0 = clamp_index(xx, cols as usize);
            let x1 = clamp_index(xx + 1, cols as usize);
            let (p00, p01, p10, p11) = (r0[x0].to_f32(), r0[x1].to_f32(), r1[x0].to_f32(), r1[x1].to_f32());
            out[y * stride + x] = match (col_clamped, row_clamped) {
                (false, false) => combine4(fused, [p00, p01, p10, p11], wts),
                (true, false) => combine2(fused, p00, p10, b),
                (false, true) => combine2(fused, p00, p01, a),
                (true, true) => p00,
            };
        }
    }
}

/// Scalar oracle of the gradient sums over the `pw × ph` patch (stride `pw`), in OpenCV's raster order.
pub(crate) fn accumulate_scalar(win: &Window, patch: &[f32]) -> Sums {
    let pw = win.win_w + 2;
    let mut s = Sums::default();
    for i in 0..win.win_h {
        let py = i as f64 - win.h as f64;
        let (up, mid, dn) = (&patch[i * pw..], &patch[(i + 1) * pw..], &patch[(i + 2) * pw..]);
        for j in 0..win.win_w {
            let m = f64::from(win.mask[i * win.win_w + j]);
            let tgx = f64::from(mid[j + 2] - mid[j]);
            let tgy = f64::from(dn[j + 1] - up[j + 1]);
            let gxx = tgx * tgx * m;
            let gxy = tgx * tgy * m;
            let gyy = tgy * tgy * m;
            let px = j as f64 - win.w as f64;
            s.a += gxx;
            s.b += gxy;
            s.c += gyy;
            s.bb1 += gxx * px + gxy * py;
            s.bb2 += gxy * px + gyy * py;
        }
    }
    s
}

/// Scratch of the fast path: the staged source block and the padded patch.
#[derive(Debug, Clone)]
pub(crate) struct Scratch {
    /// (ph+1) rows of `stage_stride` source values as `f32`, zero beyond the pw+1 used columns.
    stage: Vec<f32>,
    stage_stride: usize,
    /// `ph` rows of `patch_stride`, zero beyond the pw real columns.
    pub patch: Vec<f32>,
}

impl Scratch {
    /// Scratch sized for `win`.
    pub fn new(win: &Window) -> Self {
        let (_, ph) = win.patch_size();
        let stage_stride = win.patch_stride + 8;
        Scratch { stage: vec![0.0; (ph + 1) * stage_stride], stage_stride, patch: vec![0.0; ph * win.patch_stride] }
    }
}

/// Fast `getRectSubPix` into `scratch.patch` (stride `win.patch_stride`, zero beyond the pw real columns). When the
/// (pw+1)×(ph+1) source block lies inside the image, it is staged as `f32` and combined eight columns at a time
/// with the same `f32` operations as [`sample_scalar`] (for `f32` input the fused multiply-adds are the CPU's own,
/// so this path is taken only in builds with FMA; elsewhere, and near the border, the oracle fills the patch).
pub(crate) fn sample_wide<T: CornerInput>(
    src: ImageView<'_, T>,
    win: &Window,
    cx: f32,
    cy: f32,
    scratch: &mut Scratch,
) {
    let (pw, ph) = win.patch_size();
    let ps = win.patch_stride;
    let (ipx, a) = origin(cx, pw);
    let (ipy, b) = origin(cy, ph);
    let (cols, rows) = (src.width() as i64, src.height() as i64);
    let inside = ipx >= 0 && ipx + (pw as i64) < cols && ipy >= 0 && ipy + (ph as i64) < rows;
    let fused = fused_formulas::<T>(pw);
    if !inside || (fused && !cfg!(target_feature = "fma")) {
        sample_scalar(src, cx, cy, (pw, ph), &mut scratch.patch, ps);
        for y in 0..ph {
            scratch.patch[y * ps + pw..(y + 1) * ps].fill(0.0);
        }
        return;
    }
    let ss = scratch.stage_stride;
    let (x0, y0) = (ipx as usize, ipy as usize);
    for y in 0..=ph {
        let row = &src.row(y0 + y)[x0..x0 + pw + 1];
        for (d, s) in scratch.stage[y * ss..y * ss + pw + 1].iter_mut().zip(row) {
            *d = s.to_f32();
        }
    }
    let [a11, a12, a21, a22] = weights(a, b);
    let (w11, w12, w21, w22) = (f32x8::splat(a11), f32x8::splat(a12), f32x8::splat(a21), f32x8::splat(a22));
    let load = |s: &[f32]| -> f32x8 {
        let mut v = [0f32; 8];
        v.copy_from_slice(&s[..8]);
        f32x8::from(v)
    };
    // Only the chunks that cover the pw real columns are computed; the patch beyond round_up(pw, 8) stays zero
    // from allocation (nothing else writes there on this path).
    let used = pw.div_ceil(8) * 8;
    for y in 0..ph {
        let (r0, r1) = (&scratch.stage[y * ss..(y + 1) * ss], &scratch.stage[(y + 1) * ss..(y + 2) * ss]);
        let out = &mut scratch.patch[y * ps..y * ps + used];
        for x in (0..used).step_by(8) {
            let (p00, p01, p10, p11) = (load(&r0[x..]), load(&r0[x + 1..]), load(&r1[x..]), load(&r1[x + 1..]));
            let v = if fused {
                p11.mul_add(w22, p10.mul_add(w21, p01.mul_add(w12, p00 * w11)))
            } else {
                (p00 * w11 + p01 * w12) + (p10 * w21 + p11 * w22)
            };
            out[x..x + 8].copy_from_slice(&v.to_array());
        }
        // Column pw reads a real source pixel; zero it and the rest so padded lanes carry exact zeros.
        out[pw..].fill(0.0);
    }
}

/// Fast gradient sums over `scratch.patch` (stride `win.patch_stride`): the `f32` gradients of a row eight at a
/// time (`f32x8`), then the `f64` products and sums four columns at a time (`f64x4`), the padded columns masked
/// by zeros.
pub(crate) fn accumulate_wide(win: &Window, patch: &[f32]) -> Sums {
    const MAXW: usize = 64;
    let ps = win.patch_stride;
    let wp = win.win_wp;
    let zero = f64x4::splat(0.0);
    let (mut a, mut b, mut c, mut bb1, mut bb2) = (zero, zero, zero, zero, zero);
    let w = win.w as f64;
    let load = |s: &[f32]| -> f32x8 {
        let mut v = [0f32; 8];
        v.copy_from_slice(&s[..8]);
        f32x8::from(v)
    };
    let widen = |s: &[f32]| -> f64x4 { f64x4::from([s[0] as f64, s[1] as f64, s[2] as f64, s[3] as f64]) };
    // Gradient rows, f32, padded to a multiple of 8 (the patch stride leaves room: ps ≥ wp + 2, multiple of 8).
    let mut gx = [0f32; MAXW];
    let mut gy = [0f32; MAXW];
    let chunks8 = wp.div_ceil(8) * 8;
    if chunks8 + 2 > ps || chunks8 > MAXW {
        return accumulate_strided(win, patch, ps);
    }
    for i in 0..win.win_h {
        let py = f64x4::splat(i as f64 - win.h as f64);
        let (up, mid, dn) = (&patch[i * ps..(i + 1) * ps], &patch[(i + 1) * ps..(i + 2) * ps], &patch[(i + 2) * ps..]);
        for j in (0..chunks8).step_by(8) {
            gx[j..j + 8].copy_from_slice(&(load(&mid[j + 2..]) - load(&mid[j..])).to_array());
            gy[j..j + 8].copy_from_slice(&(load(&dn[j + 1..]) - load(&up[j + 1..])).to_array());
        }
        let mrow = &win.mask_wide[i * wp..(i + 1) * wp];
        for j in (0..wp).step_by(4) {
            let (tgx, tgy) = (widen(&gx[j..]), widen(&gy[j..]));
            let m = f64x4::from([mrow[j], mrow[j + 1], mrow[j + 2], mrow[j + 3]]);
            let px = f64x4::from([j as f64 - w, (j + 1) as f64 - w, (j + 2) as f64 - w, (j + 3) as f64 - w]);
            let gxx = tgx * tgx * m;
            let gxy = tgx * tgy * m;
            let gyy = tgy * tgy * m;
            a += gxx;
            b += gxy;
            c += gyy;
            bb1 += gxx * px + gxy * py;
            bb2 += gxy * px + gyy * py;
        }
    }
    Sums { a: a.reduce_add(), b: b.reduce_add(), c: c.reduce_add(), bb1: bb1.reduce_add(), bb2: bb2.reduce_add() }
}

/// The oracle's sums over a patch of any row stride (fallback of [`accumulate_wide`] for very wide windows).
fn accumulate_strided(win: &Window, patch: &[f32], stride: usize) -> Sums {
    let (pw, ph) = win.patch_size();
    let mut packed = vec![0f32; pw * ph];
    for y in 0..ph {
        packed[y * pw..(y + 1) * pw].copy_from_slice(&patch[y * stride..y * stride + pw]);
    }
    accumulate_scalar(win, &packed)
}
