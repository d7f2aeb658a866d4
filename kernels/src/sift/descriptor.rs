//! The 128-element SIFT descriptor of one keypoint.
//!
//! ```text
//! on g[octave][layer] at p = round(pt·scale), ori = 360 − angle, scl = size·scale/2
//! hist_width = 3·scl;  radius = min(cvRound(hist_width·√2·5/2), ⌊diagonal⌋)
//! for every (i, j) in [−radius, radius]²:
//!     (c_rot, r_rot) = rotate((j, i), ori) / hist_width;  rbin = r_rot + 1.5;  cbin = c_rot + 1.5
//!     if −1 < rbin < 4 and −1 < cbin < 4 and the pixel has 4 neighbours inside the image:
//!         grad (dx = I(x+1)−I(x−1), dy = I(y−1)−I(y+1)), w = exp(−(c_rot²+r_rot²)/8)
//!         obin = (fastAtan2(dy, dx) − ori)·8/360;  trilinear vote of |grad|·w into a 6×6×10 histogram
//! fold the orientation wrap; v = the inner 4×4×8
//! thr = 0.2·‖v‖;  v = min(v, thr);  v = saturate_u8(round(v · 512/max(‖v‖, FLT_EPSILON)))
//! ```
//! Matches `calcSIFTDescriptor` of OpenCV's `sift.simd.hpp`: same f32 operations in the same order, samples
//! accumulated in raster order. Speed without changing a value: the accepted samples of each window row are one run
//! of columns (the bin tests are monotone in the column), found at its two ends and filled with straight-line code
//! instead of testing every pixel of the square window; gradients, angles and magnitudes, then the trilinear weights,
//! are computed 16 samples at a time (`wide`), and only the histogram votes stay scalar, in sample order. The float descriptors are therefore integers 0..255, norm about 512.
//! Known differences: OpenCV's first ‖v‖² is a 16-lane FMA sum on AVX-512 builds (here a plain sequential sum),
//! and its `exp32f` is its own polynomial; both move the result by an ulp, which at most flips a rounding.

use super::mathf::{LANES, grad_ori_mag, round_f32};
use crate::image::Image;

const D: usize = 4;
const N: usize = 8;
/// Length of one descriptor.
pub const DESCRIPTOR_SIZE: usize = D * D * N;
const SCL_FCTR: f32 = 3.0;
const MAG_THR: f32 = 0.2;
const INT_DESCR_FCTR: f32 = 512.0;

/// Scratch buffers reused between keypoints of one thread (also by the orientation histogram in `extrema.rs`,
/// which uses the gradient, weight, orientation and magnitude buffers).
#[derive(Default)]
pub(crate) struct Scratch {
    pub(super) x: Vec<f32>,
    pub(super) y: Vec<f32>,
    pub(super) rbin: Vec<f32>,
    pub(super) cbin: Vec<f32>,
    pub(super) w: Vec<f32>,
    pub(super) ori: Vec<f32>,
    pub(super) mag: Vec<f32>,
}

impl Scratch {
    /// Makes every buffer at least `n` long (never shrinks, never clears: callers overwrite what they read).
    pub(super) fn ensure(&mut self, n: usize) {
        for v in [&mut self.x, &mut self.y, &mut self.rbin, &mut self.cbin, &mut self.w, &mut self.ori, &mut self.mag] {
            if v.len() < n {
                v.resize(n, 0.0);
            }
        }
    }
}

/// Columns `j` of the window row whose real-valued rotated coordinate `a·j + b` lies in (−2.5, 2.5), widened by
/// one column each side so that the f32 evaluation (error ≪ 1e-3 column) cannot fall outside; `None` when `|a|` is
/// too small for the bound to be reliable (then the whole row is tested).
fn bin_interval(a: f32, b: f32) -> Option<(i64, i64)> {
    let (a, b) = (a as f64, b as f64);
    if a.abs() < 1e-3 {
        return None;
    }
    let (u, v) = ((-2.5 - b) / a, (2.5 - b) / a);
    let (lo, hi) = if u < v { (u, v) } else { (v, u) };
    Some((lo.floor() as i64 - 1, hi.ceil() as i64 + 1))
}

/// The window scan of `calcSIFTDescriptor`: for each sample inside the histogram and the image (raster order),
/// its gradient (`x`, `y`), bin coordinates (`rbin`, `cbin`) and Gaussian exponent (`w`) go into `s`; returns the
/// sample count. Buffers are left at least `count` rounded up to [`LANES`] long.
///
/// Each of OpenCV's four bin tests is monotone in the column `j` (`fj·cos_t − fi·sin_t` rounds monotonically), so
/// the accepted samples of a row are one run of consecutive columns: the run's ends are found with the exact f32
/// tests inside an analytic bracket, and the run is filled with straight-line (vectorisable) code. The values and
/// their order equal those of the per-pixel scan (`tests::gather_equals_per_pixel_scan`).
#[allow(clippy::too_many_arguments)]
fn gather(
    data: &[f32],
    cols: usize,
    rows: usize,
    ptx: i64,
    pty: i64,
    radius: i64,
    cos_t: f32,
    sin_t: f32,
    s: &mut Scratch,
) -> usize {
    let half = (D / 2) as f32;
    let exp_scale = -1.0 / (D as f32 * D as f32 * 0.5);
    // Columns with both horizontal neighbours inside the image: c = ptx + j in [1, cols − 2].
    let jlo0 = (-radius).max(1 - ptx);
    let jhi0 = radius.min(cols as i64 - 2 - ptx);
    let ilo = (-radius).max(1 - pty);
    let ihi = radius.min(rows as i64 - 2 - pty);
    if jlo0 > jhi0 || ilo > ihi {
        s.ensure(0);
        return 0;
    }
    let cap = ((ihi - ilo + 1) * (jhi0 - jlo0 + 1)) as usize;
    s.ensure(cap.div_ceil(LANES) * LANES);
    let accept = |fj: f32, fs: f32, fc: f32| {
        let c_rot = fj * cos_t - fs;
        let r_rot = fj * sin_t + fc;
        let rbin = r_rot + half - 0.5;
        let cbin = c_rot + half - 0.5;
        rbin > -1.0 && rbin < D as f32 && cbin > -1.0 && cbin < D as f32
    };
    let mut n = 0;
    for i in ilo..=ihi {
        let fi = i as f32;
        let (fs, fc) = (fi * sin_t, fi * cos_t);
        let (mut lo, mut hi) = (jlo0, jhi0);
        for (a, b) in [(sin_t, fc), (cos_t, -fs)] {
            if let Some((l, h)) = bin_interval(a, b) {
                lo = lo.max(l);
                hi = hi.min(h);
            }
        }
        while lo <= hi && !accept(lo as f32, fs, fc) {
            lo += 1;
        }
        while hi >= lo && !accept(hi as f32, fs, fc) {
            hi -= 1;
        }
        if lo > hi {
            continue;
        }
        let len = (hi - lo + 1) as usize;
        let k0 = (pty + i) as usize * cols + (ptx + lo) as usize;
        let mid = &data[k0 - 1..k0 + len + 1];
        let up = &data[k0 - cols..k0 - cols + len];
        let down = &data[k0 + cols..k0 + cols + len];
        let out = n..n + len;
        let (x, y) = (&mut s.x[out.clone()], &mut s.y[out.clone()]);
        for t in 0..len {
            x[t] = mid[t + 2] - mid[t];
            y[t] = up[t] - down[t];
        }
        let (rb, cb, w) = (&mut s.rbin[out.clone()], &mut s.cbin[out.clone()], &mut s.w[out]);
        for t in 0..len {
            let fj = (lo + t as i64) as f32;
            let c_rot = fj * cos_t - fs;
            let r_rot = fj * sin_t + fc;
            rb[t] = r_rot + half - 0.5;
            cb[t] = c_rot + half - 0.5;
            w[t] = (c_rot * c_rot + r_rot * r_rot) * exp_scale;
        }
        n += len;
    }
    n
}

/// `calcSIFTDescriptor(img, (px, py), ori, scl)` into `dst` (128 floats).
pub(crate) fn calc_descriptor(
    img: &Image<f32>,
    px: f32,
    py: f32,
    ori: f32,
    scl: f32,
    s: &mut Scratch,
    dst: &mut [f32],
) {
    let (cols, rows) = img.size();
    let data = img.as_slice();
    let (ptx, pty) = (round_f32(px) as i64, round_f32(py) as i64);
    let angle_rad = ori * (std::f64::consts::PI / 180.0) as f32;
    let mut cos_t = angle_rad.cos();
    let mut sin_t = angle_rad.sin();
    let bins_per_rad = N as f32 / 360.0;
    let hist_width = SCL_FCTR * scl;
    let mut radius = round_f32(hist_width * std::f32::consts::SQRT_2 * (D + 1) as f32 * 0.5) as i64;
    let diag = ((cols as f64) * (cols as f64) + (rows as f64) * (rows as f64)).sqrt() as i64;
    radius = radius.min(diag);
    cos_t /= hist_width;
    sin_t /= hist_width;

    let len = gather(data, cols, rows, ptx, pty, radius, cos_t, sin_t, s);
    let padded = len.div_ceil(LANES) * LANES;
    // The padding lanes hold stale values; their results are never read.
    grad_ori_mag(&s.x[..padded], &s.y[..padded], &s.w[..padded], &mut s.ori[..padded], &mut s.mag[..padded]);

    const HL: usize = (D + 2) * (D + 2) * (N + 2);
    let mut hist = [0f32; HL];
    // The trilinear weights of 16 samples at a time in SIMD (the same f32 operations as OpenCV's scalar loop, so
    // the same values), then the votes in sample order, so every bin sums its votes in OpenCV's order.
    use wide::f32x16;
    let ld = |v: &[f32], k: usize| -> f32x16 {
        let a: [f32; LANES] = v[k..k + LANES].try_into().unwrap_or([0.0; LANES]);
        f32x16::from(a)
    };
    let (vori, vbpr) = (f32x16::splat(ori), f32x16::splat(bins_per_rad));
    for k0 in (0..len).step_by(LANES) {
        let mag = ld(&s.mag, k0);
        let (rbin, cbin) = (ld(&s.rbin, k0), ld(&s.cbin, k0));
        let obin = (ld(&s.ori, k0) - vori) * vbpr;
        let (r0, c0, o0) = (rbin.floor(), cbin.floor(), obin.floor());
        let (rbin, cbin, obin) = (rbin - r0, cbin - c0, obin - o0);
        // Integer-valued f32 from here (exact): wrap the orientation bin, then the flat bin index.
        let n8 = f32x16::splat(N as f32);
        let o0 = o0.simd_lt(f32x16::ZERO).select(o0 + n8, o0);
        let o0 = o0.simd_ge(n8).select(o0 - n8, o0);
        let one = f32x16::ONE;
        let idx = ((r0 + one) * f32x16::splat((D + 2) as f32) + (c0 + one)) * f32x16::splat((N + 2) as f32) + o0;
        let v_r1 = mag * rbin;
        let v_r0 = mag - v_r1;
        let v_rc11 = v_r1 * cbin;
        let v_rc10 = v_r1 - v_rc11;
        let v_rc01 = v_r0 * cbin;
        let v_rc00 = v_r0 - v_rc01;
        let v_rco111 = v_rc11 * obin;
        let v_rco110 = v_rc11 - v_rco111;
        let v_rco101 = v_rc10 * obin;
        let v_rco100 = v_rc10 - v_rco101;
        let v_rco011 = v_rc01 * obin;
        let v_rco010 = v_rc01 - v_rco011;
        let v_rco001 = v_rc00 * obin;
        let v_rco000 = v_rc00 - v_rco001;
        let wts =
            [v_rco000, v_rco001, v_rco010, v_rco011, v_rco100, v_rco101, v_rco110, v_rco111].map(|v| v.to_array());
        let idx = idx.trunc_int().to_array();
        const OFF: [usize; 8] =
            [0, 1, N + 2, N + 3, (D + 2) * (N + 2), (D + 2) * (N + 2) + 1, (D + 3) * (N + 2), (D + 3) * (N + 2) + 1];
        for t in 0..(len - k0).min(LANES) {
            // In range for real samples: −1 < rbin, cbin < D and 0 ≤ o0 < N.
            let base = idx[t] as usize;
            for (w, off) in wts.iter().zip(OFF) {
                hist[base + off] += w[t];
            }
        }
    }

    let raw = &mut dst[..DESCRIPTOR_SIZE];
    for i in 0..D {
        for j in 0..D {
            let idx = ((i + 1) * (D + 2) + (j + 1)) * (N + 2);
            hist[idx] += hist[idx + N];
            hist[idx + 1] += hist[idx + N + 1];
            raw[(i * D + j) * N..(i * D + j + 1) * N].copy_from_slice(&hist[idx..idx + N]);
        }
    }
    let mut nrm2 = 0f32;
    for &v in raw.iter() {
        nrm2 += v * v;
    }
    let thr = nrm2.sqrt() * MAG_THR;
    nrm2 = 0.0;
    for v in raw.iter_mut() {
        let val = v.min(thr);
        *v = val;
        nrm2 += val * val;
    }
    let scale = INT_DESCR_FCTR / nrm2.sqrt().max(f32::EPSILON);
    for v in raw.iter_mut() {
        *v = round_f32(*v * scale).clamp(0, 255) as f32;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The per-pixel window scan of `calcSIFTDescriptor`, as OpenCV writes it: the oracle of [`gather`].
    #[allow(clippy::too_many_arguments)]
    fn gather_per_pixel(
        data: &[f32],
        cols: usize,
        rows: usize,
        ptx: i64,
        pty: i64,
        radius: i64,
        cos_t: f32,
        sin_t: f32,
    ) -> [Vec<f32>; 5] {
        let half = (D / 2) as f32;
        let exp_scale = -1.0 / (D as f32 * D as f32 * 0.5);
        let mut out: [Vec<f32>; 5] = Default::default();
        for i in -radius..=radius {
            let r = pty + i;
            for j in -radius..=radius {
                let (fi, fj) = (i as f32, j as f32);
                let c_rot = fj * cos_t - fi * sin_t;
                let r_rot = fj * sin_t + fi * cos_t;
                let rbin = r_rot + half - 0.5;
                let cbin = c_rot + half - 0.5;
                let c = ptx + j;
                if rbin > -1.0
                    && rbin < D as f32
                    && cbin > -1.0
                    && cbin < D as f32
                    && r > 0
                    && r < rows as i64 - 1
                    && c > 0
                    && c < cols as i64 - 1
                {
                    let k = r as usize * cols + c as usize;
                    out[0].push(data[k + 1] - data[k - 1]);
                    out[1].push(data[k - cols] - data[k + cols]);
                    out[2].push(rbin);
                    out[3].push(cbin);
                    out[4].push((c_rot * c_rot + r_rot * r_rot) * exp_scale);
                }
            }
        }
        out
    }

    #[test]
    fn gather_equals_per_pixel_scan() {
        let (cols, rows) = (61usize, 47usize);
        let data: Vec<f32> = (0..cols * rows).map(|i| ((i * 7919) % 251) as f32 * 0.37).collect();
        let mut s = Scratch::default();
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as f32 / (1u64 << 31) as f32
        };
        let mut angles: Vec<f32> = vec![0.0, 45.0, 90.0, 180.0, 270.0, 359.9, 0.01, 89.99];
        angles.extend((0..200).map(|_| next() * 360.0));
        for (n, &ori) in angles.iter().enumerate() {
            let scl = 0.3 + next() * 6.0;
            let (ptx, pty) = ((next() * 80.0) as i64 - 10, (next() * 66.0) as i64 - 10);
            let hist_width = SCL_FCTR * scl;
            let radius = round_f32(hist_width * std::f32::consts::SQRT_2 * (D + 1) as f32 * 0.5) as i64;
            let angle_rad = ori * (std::f64::consts::PI / 180.0) as f32;
            let (cos_t, sin_t) = (angle_rad.cos() / hist_width, angle_rad.sin() / hist_width);
            let want = gather_per_pixel(&data, cols, rows, ptx, pty, radius, cos_t, sin_t);
            let len = gather(&data, cols, rows, ptx, pty, radius, cos_t, sin_t, &mut s);
            assert_eq!(len, want[0].len(), "case {n}: ori {ori} scl {scl} at ({ptx}, {pty})");
            for (got, want) in [&s.x, &s.y, &s.rbin, &s.cbin, &s.w].into_iter().zip(&want) {
                let g: Vec<u32> = got[..len].iter().map(|v| v.to_bits()).collect();
                let w: Vec<u32> = want.iter().map(|v| v.to_bits()).collect();
                assert_eq!(g, w, "case {n}: ori {ori} scl {scl} at ({ptx}, {pty})");
            }
        }
    }

    /// OpenCV's per-sample descriptor loop in scalar code (the oracle of the SIMD weights in [`calc_descriptor`]),
    /// from the window samples of [`gather_per_pixel`] to the final 128 values.
    fn descriptor_scalar(img: &Image<f32>, px: f32, py: f32, ori: f32, scl: f32) -> Vec<f32> {
        let (cols, rows) = img.size();
        let (ptx, pty) = (round_f32(px) as i64, round_f32(py) as i64);
        let angle_rad = ori * (std::f64::consts::PI / 180.0) as f32;
        let hist_width = SCL_FCTR * scl;
        let mut radius = round_f32(hist_width * std::f32::consts::SQRT_2 * (D + 1) as f32 * 0.5) as i64;
        let diag = ((cols as f64) * (cols as f64) + (rows as f64) * (rows as f64)).sqrt() as i64;
        radius = radius.min(diag);
        let (cos_t, sin_t) = (angle_rad.cos() / hist_width, angle_rad.sin() / hist_width);
        let [mut x, mut y, rb, cb, mut w] =
            gather_per_pixel(img.as_slice(), cols, rows, ptx, pty, radius, cos_t, sin_t);
        let len = x.len();
        let padded = len.div_ceil(LANES) * LANES;
        for v in [&mut x, &mut y, &mut w] {
            v.resize(padded, 0.0);
        }
        let (mut o, mut m) = (vec![0f32; padded], vec![0f32; padded]);
        grad_ori_mag(&x, &y, &w, &mut o, &mut m);
        let mut hist = [0f32; (D + 2) * (D + 2) * (N + 2)];
        for k in 0..len {
            let (mut rbin, mut cbin) = (rb[k], cb[k]);
            let mut obin = (o[k] - ori) * (N as f32 / 360.0);
            let (r0, c0) = (rbin.floor() as i32, cbin.floor() as i32);
            let mut o0 = obin.floor() as i32;
            rbin -= r0 as f32;
            cbin -= c0 as f32;
            obin -= o0 as f32;
            if o0 < 0 {
                o0 += N as i32;
            }
            if o0 >= N as i32 {
                o0 -= N as i32;
            }
            let v_r1 = m[k] * rbin;
            let v_r0 = m[k] - v_r1;
            let (v_rc11, v_rc01) = (v_r1 * cbin, v_r0 * cbin);
            let (v_rc10, v_rc00) = (v_r1 - v_rc11, v_r0 - v_rc01);
            let idx = (((r0 + 1) as usize * (D + 2) + (c0 + 1) as usize) * (N + 2)) + o0 as usize;
            for (off, v) in [(0, v_rc00), (N + 2, v_rc01), ((D + 2) * (N + 2), v_rc10), ((D + 3) * (N + 2), v_rc11)] {
                let v1 = v * obin;
                hist[idx + off] += v - v1;
                hist[idx + off + 1] += v1;
            }
        }
        let mut raw = vec![0f32; DESCRIPTOR_SIZE];
        for i in 0..D {
            for j in 0..D {
                let idx = ((i + 1) * (D + 2) + (j + 1)) * (N + 2);
                hist[idx] += hist[idx + N];
                hist[idx + 1] += hist[idx + N + 1];
                raw[(i * D + j) * N..(i * D + j + 1) * N].copy_from_slice(&hist[idx..idx + N]);
            }
        }
        let mut nrm2 = 0f32;
        for &v in &raw {
            nrm2 += v * v;
        }
        let thr = nrm2.sqrt() * MAG_THR;
        nrm2 = 0.0;
        for v in raw.iter_mut() {
            *v = v.min(thr);
            nrm2 += *v * *v;
        }
        let scale = INT_DESCR_FCTR / nrm2.sqrt().max(f32::EPSILON);
        raw.iter().map(|&v| round_f32(v * scale).clamp(0, 255) as f32).collect()
    }

    #[test]
    fn descriptor_equals_scalar_loop() {
        let (cols, rows) = (97usize, 83usize);
        let img = Image::from_fn(cols, rows, |x, y| {
            ((x as f32 * 0.31).sin() * (y as f32 * 0.17).cos() * 70.0 + ((x * 5 + y * 11) % 13) as f32) * 0.01
        });
        let mut s = Scratch::default();
        let mut seed = 99u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as f32 / (1u64 << 31) as f32
        };
        let mut dst = vec![0f32; DESCRIPTOR_SIZE];
        for n in 0..300 {
            let ori = if n < 4 { n as f32 * 90.0 } else { next() * 360.0 };
            let (px, py, scl) = (next() * 110.0 - 6.0, next() * 96.0 - 6.0, 0.5 + next() * 5.0);
            calc_descriptor(&img, px, py, ori, scl, &mut s, &mut dst);
            let want = descriptor_scalar(&img, px, py, ori, scl);
            assert_eq!(dst, want, "case {n}: ({px}, {py}) ori {ori} scl {scl}");
        }
    }
}
