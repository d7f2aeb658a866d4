//! Scale-space extrema: candidate scan, sub-pixel refinement, contrast and edge tests, orientation assignment.
//!
//! ```text
//! thr = floor(0.5·contrastThreshold/L·255)
//! for o, layer in 1..=L, rows r and columns c in [5, size−5):            (rows in parallel)
//!     v = dog[o][layer](r, c);  |v| > thr and v ≥ (v > 0) or ≤ (v ≤ 0) all 26 neighbours (non-strict;
//!         16 columns at a time in SIMD as v ≥ max / v ≤ min of the 27 values)
//!     refine (≤ 5 Newton steps, derivatives /255, 3×3 solve), reject outside layers 1..L or the 5-px border
//!     reject |D + ½∇D·x|·L < contrastThreshold, det H ≤ 0, tr²·r ≥ (r+1)²·det
//!     36-bin orientation histogram on g[o][layer], radius cvRound(4.5 s), σ_w = 1.5 s, s = size/2/2^o,
//!     smoothed [1 4 6 4 1]/16; one keypoint per local peak ≥ 0.8·max, parabola-refined, angle = 360 − 10·bin
//! ```
//! Matches `findScaleSpaceExtrema`, `adjustLocalExtrema` and `calcOrientationHist` of OpenCV's `sift.simd.hpp`
//! (float path). All arithmetic is f32 in OpenCV's order of operations. The 3×3 system is solved as OpenCV's
//! `Matx33f::solve(DECOMP_LU)` does, by Cramer's rule with the determinant.
//! Known difference: OpenCV's AVX-512 build may contract some products and sums into FMAs and uses its own
//! `exp32f`; here each step is rounded separately and `f32::exp` is used. This moves values by an ulp or so.

use rayon::prelude::*;

use super::descriptor::Scratch;
use super::keypoint::KeyPoint;
use super::mathf::{LANES, grad_ori_mag, prefetch_line, round_f32, round_f64};
use crate::image::Image;
use crate::simd::ld16;

/// Border (pixels) in which no extremum is looked for (`SIFT_IMG_BORDER`).
pub(crate) const IMG_BORDER: usize = 5;
const MAX_INTERP_STEPS: usize = 5;
const ORI_HIST_BINS: usize = 36;
const ORI_SIG_FCTR: f32 = 1.5;
const ORI_RADIUS: f32 = 4.5;
const ORI_PEAK_RATIO: f32 = 0.8;

/// The detector parameters the scan needs (already validated, in OpenCV's f32 form).
#[derive(Clone, Copy)]
pub(crate) struct ScanParams {
    pub layers: usize,
    pub contrast_threshold: f32,
    pub edge_threshold: f32,
    pub sigma: f32,
    pub threshold: f32,
}

/// All keypoints of octave `o`, in (layer, row, column, orientation) order: `gauss` are its `layers + 3` Gaussian
/// images, `dog` its `layers + 2` DoG images.
pub(crate) fn scan_octave(gauss: &[Image<f32>], dog: &[Image<f32>], o: usize, p: ScanParams) -> Vec<KeyPoint> {
    let mut out = Vec::new();
    for layer in 1..=p.layers {
        let (w, h) = dog[layer].size();
        if h <= 2 * IMG_BORDER || w <= 2 * IMG_BORDER {
            continue;
        }
        // One scratch per rayon task (reused across its rows); rows are collected in order.
        let rows: Vec<Vec<KeyPoint>> = (IMG_BORDER..h - IMG_BORDER)
            .into_par_iter()
            .map_init(Scratch::default, |s, r| scan_row(gauss, dog, o, layer, r, &p, s))
            .collect();
        for r in rows {
            out.extend(r);
        }
    }
    out
}

#[inline]
fn is_extremum(prev: &[f32], cur: &[f32], next: &[f32], w: usize, i: usize, val: f32) -> bool {
    let idx = [i - w - 1, i - w, i - w + 1, i - 1, i + 1, i + w - 1, i + w, i + w + 1];
    if val > 0.0 {
        idx.iter().all(|&k| val >= cur[k])
            && (idx.iter().all(|&k| val >= next[k] && val >= prev[k]))
            && val >= next[i]
            && val >= prev[i]
    } else {
        idx.iter().all(|&k| val <= cur[k])
            && (idx.iter().all(|&k| val <= next[k] && val <= prev[k]))
            && val <= next[i]
            && val <= prev[i]
    }
}

/// Window rows ahead at which [`orientation_hist`] prefetches the image row a window row will first read.
const ORI_AHEAD: i64 = 4;
/// Columns ahead of the scan at which [`scan_row`] prefetches the next row.
const PREFETCH_AHEAD: usize = 128;
/// Rows below the scanned one that [`scan_row`] prefetches in the Gaussian layer: the largest orientation window
/// below its centre with OpenCV's defaults, cvRound(4.5 · 1.6 · 2^(3.5/3)) + 1 = 17 rows (other parameters only
/// change how much of a window arrives early; the prefetch never changes a result).
const ORI_ROWS_AHEAD: usize = 17;

fn scan_row(
    gauss: &[Image<f32>],
    dog: &[Image<f32>],
    o: usize,
    layer: usize,
    r: usize,
    p: &ScanParams,
    scratch: &mut Scratch,
) -> Vec<KeyPoint> {
    let img = &dog[layer];
    let (w, _) = img.size();
    let (cur, prev, next) = (img.as_slice(), dog[layer - 1].as_slice(), dog[layer + 1].as_slice());
    let mut out = Vec::new();
    let (c0, c1) = (IMG_BORDER, w - IMG_BORDER);
    let mut c = c0;
    while c < c1 {
        // Row r + 1 of the three layers is read here for the first time, and only where a vector passes the
        // earlier tests, which breaks the hardware prefetcher's streams: ask for it a few lines ahead.
        let ahead = (r + 1) * w + c + PREFETCH_AHEAD;
        for s in [prev, cur, next] {
            if let Some(v) = s.get(ahead) {
                prefetch_line(v);
            }
        }
        // The orientation windows of this row's keypoints read the Gaussian layer up to ORI_ROWS_AHEAD rows below.
        if let Some(v) = gauss[layer].as_slice().get((r + ORI_ROWS_AHEAD) * w + c + PREFETCH_AHEAD) {
            prefetch_line(v);
        }
        // 16 columns at a time, the candidate test in SIMD; the last < 16 columns one by one.
        let mut bits = if c + LANES <= c1 {
            extremum_mask(prev, cur, next, w, r * w + c, p.threshold)
        } else {
            let i = r * w + c;
            let val = cur[i];
            u32::from(val.abs() > p.threshold && is_extremum(prev, cur, next, w, i, val))
        };
        let base = c;
        c += if c + LANES <= c1 { LANES } else { 1 };
        while bits != 0 {
            let cc = base + bits.trailing_zeros() as usize;
            bits &= bits - 1;
            scan_candidate(gauss, dog, o, layer, r, cc, p, scratch, &mut out);
        }
    }
    out
}

/// Bit `t` set when column `i + t` (flat index, 16 columns) passes the threshold and is an extremum of its 26
/// neighbours, exactly as [`is_extremum`]: `v ≥ max` of the 27 values when `v > 0`, else `v ≤ min` (the value
/// itself is among the 27, which changes neither test).
#[inline]
fn extremum_mask(prev: &[f32], cur: &[f32], next: &[f32], w: usize, i: usize, thr: f32) -> u32 {
    use wide::f32x16;
    let ld = ld16;
    let v = ld(cur, i);
    let pass = v.abs().simd_gt(f32x16::splat(thr));
    if !pass.any() {
        return 0;
    }
    // The own layer first: a smooth DoG has few 3×3 extrema, so most vectors stop after 8 of the 26 loads.
    let pos = v.simd_gt(f32x16::ZERO);
    let (mut mx, mut mn) = (v, v);
    for k in [i - w - 1, i - w, i - w + 1, i - 1, i + 1, i + w - 1, i + w, i + w + 1] {
        let n = ld(cur, k);
        mx = mx.fast_max(n);
        mn = mn.fast_min(n);
    }
    let pass = pass & pos.select(v.simd_ge(mx), v.simd_le(mn));
    if !pass.any() {
        return 0;
    }
    for layer in [prev, next] {
        for k in [i - w - 1, i - w, i - w + 1, i - 1, i, i + 1, i + w - 1, i + w, i + w + 1] {
            let n = ld(layer, k);
            mx = mx.fast_max(n);
            mn = mn.fast_min(n);
        }
    }
    let ext = pos.select(v.simd_ge(mx), v.simd_le(mn));
    (pass & ext).to_bitmask()
}

/// Refines the candidate at (`r`, `c`) of `dog[layer]` (octave `o`) and appends its oriented keypoints to `out`.
#[allow(clippy::too_many_arguments)]
fn scan_candidate(
    gauss: &[Image<f32>],
    dog: &[Image<f32>],
    o: usize,
    layer: usize,
    r: usize,
    c: usize,
    p: &ScanParams,
    scratch: &mut Scratch,
    out: &mut Vec<KeyPoint>,
) {
    let Some((kpt, layer1, r1, c1)) = adjust_local_extrema(dog, o, layer, r, c, p) else {
        return;
    };
    let scl_octv = kpt.size * 0.5 / (1u32 << o) as f32;
    let mut hist = [0f32; ORI_HIST_BINS];
    let omax = orientation_hist(
        &gauss[layer1],
        c1,
        r1,
        round_f32(ORI_RADIUS * scl_octv),
        ORI_SIG_FCTR * scl_octv,
        &mut hist,
        scratch,
    );
    let mag_thr = omax * ORI_PEAK_RATIO;
    let n = ORI_HIST_BINS;
    for j in 0..n {
        let l = if j > 0 { j - 1 } else { n - 1 };
        let r2 = if j < n - 1 { j + 1 } else { 0 };
        if hist[j] > hist[l] && hist[j] > hist[r2] && hist[j] >= mag_thr {
            let mut bin = j as f32 + 0.5 * (hist[l] - hist[r2]) / (hist[l] - 2.0 * hist[j] + hist[r2]);
            bin = if bin < 0.0 {
                n as f32 + bin
            } else if bin >= n as f32 {
                bin - n as f32
            } else {
                bin
            };
            let mut k = kpt;
            k.angle = 360.0 - (360.0 / n as f32) * bin;
            if (k.angle - 360.0).abs() < f32::EPSILON {
                k.angle = 0.0;
            }
            out.push(k);
        }
    }
}

/// `Matx33f::solve(DECOMP_LU)` of OpenCV for a 3×1 right-hand side: Cramer's rule, zeros when det == 0.
fn solve3(a: [[f32; 3]; 3], b: [f32; 3]) -> [f32; 3] {
    let det = a[0][0] * (a[1][1] * a[2][2] - a[2][1] * a[1][2]) - a[0][1] * (a[1][0] * a[2][2] - a[2][0] * a[1][2])
        + a[0][2] * (a[1][0] * a[2][1] - a[2][0] * a[1][1]);
    if det == 0.0 {
        return [0.0; 3];
    }
    let d = 1.0 / det;
    [
        d * (b[0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (b[1] * a[2][2] - a[1][2] * b[2])
            + a[0][2] * (b[1] * a[2][1] - a[1][1] * b[2])),
        d * (a[0][0] * (b[1] * a[2][2] - a[1][2] * b[2]) - b[0] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * b[2] - b[1] * a[2][0])),
        d * (a[0][0] * (a[1][1] * b[2] - b[1] * a[2][1]) - a[0][1] * (a[1][0] * b[2] - b[1] * a[2][0])
            + b[0] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])),
    ]
}

/// OpenCV's derivative scales for 8-bit-range DoG values (its `img_scale`, `deriv_scale`, ...).
const IMG_SCALE: f32 = 1.0 / 255.0;
const DERIV_SCALE: f32 = IMG_SCALE * 0.5;
const SECOND_DERIV_SCALE: f32 = IMG_SCALE;
const CROSS_DERIV_SCALE: f32 = IMG_SCALE * 0.25;

/// The scaled central-difference gradient (∂x, ∂y, ∂σ) of the DoG at flat index `i` of layer `img` (row stride
/// `w`), between its neighbour layers `prev` and `next`.
#[inline]
fn gradient(img: &[f32], prev: &[f32], next: &[f32], i: usize, w: usize) -> [f32; 3] {
    [
        (img[i + 1] - img[i - 1]) * DERIV_SCALE,
        (img[i + w] - img[i - w]) * DERIV_SCALE,
        (next[i] - prev[i]) * DERIV_SCALE,
    ]
}

/// `adjustLocalExtrema` on the DoG images `dog` of octave `o`: the refined keypoint (in octave-`o` coordinates scaled to the octave-0 image) and its
/// final (layer, row, column), or `None` when rejected.
fn adjust_local_extrema(
    dog: &[Image<f32>],
    o: usize,
    mut layer: usize,
    mut r: usize,
    mut c: usize,
    p: &ScanParams,
) -> Option<(KeyPoint, usize, usize, usize)> {
    let (w, h) = dog[0].size();
    let at = |layer: usize| dog[layer].as_slice();
    let (mut xi, mut xr, mut xc) = (0f32, 0f32, 0f32);
    let mut step = 0;
    while step < MAX_INTERP_STEPS {
        let (img, prev, next) = (at(layer), at(layer - 1), at(layer + 1));
        let i = r * w + c;
        let d_d = gradient(img, prev, next, i, w);
        let v2 = img[i] * 2.0;
        let dxx = (img[i + 1] + img[i - 1] - v2) * SECOND_DERIV_SCALE;
        let dyy = (img[i + w] + img[i - w] - v2) * SECOND_DERIV_SCALE;
        let dss = (next[i] + prev[i] - v2) * SECOND_DERIV_SCALE;
        let dxy = (img[i + w + 1] - img[i + w - 1] - img[i - w + 1] + img[i - w - 1]) * CROSS_DERIV_SCALE;
        let dxs = (next[i + 1] - next[i - 1] - prev[i + 1] + prev[i - 1]) * CROSS_DERIV_SCALE;
        let dys = (next[i + w] - next[i - w] - prev[i + w] + prev[i - w]) * CROSS_DERIV_SCALE;
        let x = solve3([[dxx, dxy, dxs], [dxy, dyy, dys], [dxs, dys, dss]], d_d);
        xi = -x[2];
        xr = -x[1];
        xc = -x[0];
        if xi.abs() < 0.5 && xr.abs() < 0.5 && xc.abs() < 0.5 {
            break;
        }
        let big = (i32::MAX / 3) as f32;
        if xi.abs() > big || xr.abs() > big || xc.abs() > big {
            return None;
        }
        let nc = c as i64 + round_f32(xc) as i64;
        let nr = r as i64 + round_f32(xr) as i64;
        let nl = layer as i64 + round_f32(xi) as i64;
        let b = IMG_BORDER as i64;
        if nl < 1 || nl > p.layers as i64 || nc < b || nc >= w as i64 - b || nr < b || nr >= h as i64 - b {
            return None;
        }
        (c, r, layer) = (nc as usize, nr as usize, nl as usize);
        step += 1;
    }
    if step >= MAX_INTERP_STEPS {
        return None;
    }
    let (img, prev, next) = (at(layer), at(layer - 1), at(layer + 1));
    let i = r * w + c;
    let d_d = gradient(img, prev, next, i, w);
    let t = d_d[0] * xc + d_d[1] * xr + d_d[2] * xi;
    let contr = img[i] * IMG_SCALE + t * 0.5;
    if contr.abs() * (p.layers as f32) < p.contrast_threshold {
        return None;
    }
    let v2 = img[i] * 2.0;
    let dxx = (img[i + 1] + img[i - 1] - v2) * SECOND_DERIV_SCALE;
    let dyy = (img[i + w] + img[i - w] - v2) * SECOND_DERIV_SCALE;
    let dxy = (img[i + w + 1] - img[i + w - 1] - img[i - w + 1] + img[i - w - 1]) * CROSS_DERIV_SCALE;
    let tr = dxx + dyy;
    let det = dxx * dyy - dxy * dxy;
    let et = p.edge_threshold;
    if det <= 0.0 || tr * tr * et >= (et + 1.0) * (et + 1.0) * det {
        return None;
    }
    let scale = (1u32 << o) as f32;
    let kpt = KeyPoint {
        x: (c as f32 + xc) * scale,
        y: (r as f32 + xr) * scale,
        size: p.sigma * 2f32.powf((layer as f32 + xi) / p.layers as f32) * scale * 2.0,
        angle: 0.0,
        response: contr.abs(),
        octave: o as i32 + ((layer as i32) << 8) + (round_f64((xi as f64 + 0.5) * 255.0) << 16),
        class_id: -1,
    };
    Some((kpt, layer, r, c))
}

/// `calcOrientationHist`: the smoothed 36-bin gradient-orientation histogram around (x, y); returns its maximum.
fn orientation_hist(
    img: &Image<f32>,
    x0: usize,
    y0: usize,
    radius: i32,
    sigma: f32,
    hist: &mut [f32; 36],
    s: &mut Scratch,
) -> f32 {
    let s = s.first();
    const N: usize = ORI_HIST_BINS;
    let (w, h) = img.size();
    let data = img.as_slice();
    let expf_scale = -1.0 / (2.0 * sigma * sigma);
    let mut temp = [0f32; N + 4];
    let nd360 = N as f32 / 360.0;
    // Rows and columns with all four neighbours inside the image; each window row is one contiguous run.
    let r = radius as i64;
    let (x0, y0) = (x0 as i64, y0 as i64);
    let (ilo, ihi) = ((-r).max(1 - y0), r.min(h as i64 - 2 - y0));
    let (jlo, jhi) = ((-r).max(1 - x0), r.min(w as i64 - 2 - x0));
    let run = (jhi - jlo + 1).max(0) as usize;
    let cap = run * (ihi - ilo + 1).max(0) as usize;
    // A row's last 16-sample block may write up to 15 values past its samples (overwritten by the next row).
    s.ensure(cap.div_ceil(LANES) * LANES + LANES);
    let mut len = 0;
    if run > 0 {
        use wide::{f32x16, i32x16};
        let jv = i32x16::from(std::array::from_fn::<i32, LANES, _>(|t| jlo as i32 + t as i32));
        let vscale = f32x16::splat(expf_scale);
        for i in ilo..=ihi {
            let k0 = (y0 + i) as usize * w + (x0 + jlo) as usize;
            // The row this window will first read ORI_AHEAD rows further down, asked for now (a hint only).
            if i + ORI_AHEAD <= ihi {
                let a = k0 + (ORI_AHEAD as usize + 1) * w - 1;
                let mut k = a;
                while k <= a + run + 1 {
                    prefetch_line(&data[k]);
                    k += LANES;
                }
                prefetch_line(&data[a + run + 1]);
            }
            let ii = (i * i) as i32;
            // 16 samples at a time, reading past the run (its lanes are overwritten or padding) except where the
            // reads would leave the image; there, one by one.
            for t0 in (0..run).step_by(LANES) {
                let (k, o) = (k0 + t0, len + t0);
                let j = jv + i32x16::splat(t0 as i32);
                let gw = (i32x16::splat(ii) + j * j).round_float() * vscale;
                s.w[o..o + LANES].copy_from_slice(&gw.to_array());
                if k + w + LANES <= data.len() {
                    let ld = |a: usize| ld16(data, a);
                    s.x[o..o + LANES].copy_from_slice(&(ld(k + 1) - ld(k - 1)).to_array());
                    s.y[o..o + LANES].copy_from_slice(&(ld(k - w) - ld(k + w)).to_array());
                } else {
                    for t in 0..LANES.min(run - t0) {
                        s.x[o + t] = data[k + t + 1] - data[k + t - 1];
                        s.y[o + t] = data[k + t - w] - data[k + t + w];
                    }
                }
            }
            len += run;
        }
    }
    let padded = len.div_ceil(LANES) * LANES;
    // The padding lanes hold stale values; their results are never read.
    grad_ori_mag(&mut s.x[..padded], &mut s.y[..padded], &s.w[..padded]);
    // Bins 16 at a time (cvRound, then the wrap), then the votes one by one in sample order. cvRound rounds ties
    // to even: adding and subtracting 1.5·2^23 does exactly that in IEEE f32 for |v| < 2^22 (here 0 ≤ v ≤ 36), on
    // every target (`round_int`'s portable fallback rounds ties away from zero).
    const MAGIC: f32 = 12_582_912.0;
    for k0 in (0..len).step_by(LANES) {
        use wide::{f32x16, i32x16};
        let v = f32x16::splat(nd360) * ld16(&s.x, k0);
        let b = ((v + f32x16::splat(MAGIC)) - f32x16::splat(MAGIC)).trunc_int();
        let n = i32x16::splat(N as i32);
        let b = b.simd_ge(n).select(b - n, b);
        let bins = b.simd_lt(i32x16::ZERO).select(b + n, b).to_array();
        for (t, &m) in s.y[k0..(k0 + LANES).min(len)].iter().enumerate() {
            // Angles lie in [0, 360], so bins are in 0..N after the wrap; the clamp only bounds the index (a NaN
            // angle, which fastAtan2 does not return for finite gradients, would land in bin 0 as before).
            temp[2 + (bins[t].clamp(0, N as i32 - 1) as usize)] += m;
        }
    }
    temp[1] = temp[N + 1];
    temp[0] = temp[N];
    temp[N + 2] = temp[2];
    temp[N + 3] = temp[3];
    let mut maxval = f32::MIN;
    for (i, hv) in hist.iter_mut().enumerate() {
        let t = &temp[i..i + 5];
        *hv = (t[0] + t[4]) * (1.0 / 16.0) + (t[1] + t[3]) * (4.0 / 16.0) + t[2] * (6.0 / 16.0);
        maxval = if i == 0 { *hv } else { maxval.max(*hv) };
    }
    maxval
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `calcOrientationHist` in the per-pixel form of OpenCV's loop (bounds tested inside the loop), on the same
    /// `grad_ori_mag` and smoothing formula as [`orientation_hist`]: the oracle of its row gather and SIMD bins
    /// (OpenCV's own SIMD builds smooth bins with fused multiply-adds in another order; see the module doc).
    fn orientation_hist_per_pixel(img: &Image<f32>, x0: usize, y0: usize, radius: i32, sigma: f32) -> [f32; 36] {
        const N: usize = ORI_HIST_BINS;
        let (w, h) = img.size();
        let data = img.as_slice();
        let expf_scale = -1.0 / (2.0 * sigma * sigma);
        let (mut x, mut y, mut wt) = (Vec::new(), Vec::new(), Vec::new());
        for i in -radius..=radius {
            let yy = y0 as i32 + i;
            if yy <= 0 || yy >= h as i32 - 1 {
                continue;
            }
            for j in -radius..=radius {
                let xx = x0 as i32 + j;
                if xx <= 0 || xx >= w as i32 - 1 {
                    continue;
                }
                let k = yy as usize * w + xx as usize;
                x.push(data[k + 1] - data[k - 1]);
                y.push(data[k - w] - data[k + w]);
                wt.push(((i * i + j * j) as f32) * expf_scale);
            }
        }
        let len = x.len();
        let padded = len.div_ceil(LANES) * LANES;
        for v in [&mut x, &mut y, &mut wt] {
            v.resize(padded, 0.0);
        }
        grad_ori_mag(&mut x, &mut y, &wt);
        let mut temp = [0f32; N + 4];
        for k in 0..len {
            let mut bin = round_f32((N as f32 / 360.0) * x[k]);
            if bin >= N as i32 {
                bin -= N as i32;
            }
            if bin < 0 {
                bin += N as i32;
            }
            temp[(bin + 2) as usize] += y[k];
        }
        temp[1] = temp[N + 1];
        temp[0] = temp[N];
        temp[N + 2] = temp[2];
        temp[N + 3] = temp[3];
        std::array::from_fn(|i| {
            (temp[i] + temp[i + 4]) * (1.0 / 16.0)
                + (temp[i + 1] + temp[i + 3]) * (4.0 / 16.0)
                + temp[i + 2] * (6.0 / 16.0)
        })
    }

    #[test]
    fn orientation_hist_equals_per_pixel_loop() {
        // Windows inside, across every edge and corner (the last rows use the one-by-one reads), radii 0..=17.
        let (w, h) = (67usize, 45usize);
        let img = Image::from_fn(w, h, |x, y| ((x * 37 + y * 101) % 97) as f32 * 0.61 + (x as f32 * 0.2).sin() * 9.0);
        let mut s = Scratch::default();
        let mut n = 0;
        for (y0, x0) in [(22, 33), (1, 1), (0, 40), (44, 66), (43, 2), (44, 0), (30, 65), (10, 1), (44, 33)] {
            for radius in [0, 1, 3, 8, 12, 17] {
                let sigma = 1.5 * radius.max(1) as f32 / 4.5;
                let mut hist = [0f32; 36];
                let max = orientation_hist(&img, x0, y0, radius, sigma, &mut hist, &mut s);
                let want = orientation_hist_per_pixel(&img, x0, y0, radius, sigma);
                let got: Vec<u32> = hist.iter().map(|v| v.to_bits()).collect();
                let exp: Vec<u32> = want.iter().map(|v| v.to_bits()).collect();
                assert_eq!(got, exp, "({x0}, {y0}) radius {radius}");
                assert_eq!(max.to_bits(), want.iter().copied().fold(f32::MIN, f32::max).to_bits());
                n += 1;
            }
        }
        assert_eq!(n, 54);
    }

    #[test]
    fn extremum_mask_equals_scalar_test() {
        // Coarsely quantised values, so that ties with neighbours (the non-strict comparisons) are frequent.
        let w = 41;
        let mut seed = 7u64;
        let mut layer = || -> Vec<f32> {
            (0..w * 5)
                .map(|_| {
                    seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
                    ((seed >> 40) % 7) as f32 - 3.0
                })
                .collect()
        };
        let (prev, cur, next) = (layer(), layer(), layer());
        let mut hits = 0;
        for thr in [-1.0, 0.0, 1.0, 2.0] {
            for r in 1..4 {
                for c in 1..w - LANES {
                    let i = r * w + c;
                    let bits = extremum_mask(&prev, &cur, &next, w, i, thr);
                    for t in 0..LANES {
                        let v = cur[i + t];
                        let want = v.abs() > thr && is_extremum(&prev, &cur, &next, w, i + t, v);
                        assert_eq!(bits >> t & 1 == 1, want, "thr {thr} row {r} column {}", c + t);
                        hits += usize::from(want);
                    }
                }
            }
        }
        assert!(hits > 20, "{hits}");
    }
}
