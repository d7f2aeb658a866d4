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
//! accumulated in raster order. The float descriptors are therefore integers 0..255, norm about 512.
//! Known differences: OpenCV's first ‖v‖² is a 16-lane FMA sum on AVX-512 builds (here a plain sequential sum),
//! and its `exp32f` is its own polynomial; both move the result by an ulp, which at most flips a rounding.

use super::mathf::{LANES, floor_f32, grad_ori_mag, round_f32};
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
    rbin: Vec<f32>,
    cbin: Vec<f32>,
    pub(super) w: Vec<f32>,
    pub(super) ori: Vec<f32>,
    pub(super) mag: Vec<f32>,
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
    let exp_scale = -1.0 / (D as f32 * D as f32 * 0.5);
    let hist_width = SCL_FCTR * scl;
    let mut radius = round_f32(hist_width * std::f32::consts::SQRT_2 * (D + 1) as f32 * 0.5) as i64;
    let diag = ((cols as f64) * (cols as f64) + (rows as f64) * (rows as f64)).sqrt() as i64;
    radius = radius.min(diag);
    cos_t /= hist_width;
    sin_t /= hist_width;

    s.x.clear();
    s.y.clear();
    s.rbin.clear();
    s.cbin.clear();
    s.w.clear();
    let half = (D / 2) as f32;
    for i in -radius..=radius {
        let r = pty + i;
        let row_ok = r > 0 && r < rows as i64 - 1;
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
                && row_ok
                && c > 0
                && c < cols as i64 - 1
            {
                let k = r as usize * cols + c as usize;
                s.x.push(data[k + 1] - data[k - 1]);
                s.y.push(data[k - cols] - data[k + cols]);
                s.rbin.push(rbin);
                s.cbin.push(cbin);
                s.w.push((c_rot * c_rot + r_rot * r_rot) * exp_scale);
            }
        }
    }

    let len = s.x.len();
    // Pad to whole vectors; a zero gradient adds +0.0 to a valid bin, which changes nothing.
    let padded = len.div_ceil(LANES) * LANES;
    for v in [&mut s.x, &mut s.y, &mut s.rbin, &mut s.cbin, &mut s.w] {
        v.resize(padded, 0.0);
    }
    s.ori.resize(padded, 0.0);
    s.mag.resize(padded, 0.0);
    grad_ori_mag(&s.x, &s.y, &s.w, &mut s.ori, &mut s.mag);

    const HL: usize = (D + 2) * (D + 2) * (N + 2);
    let mut hist = [0f32; HL];
    for k in 0..len {
        let (ori_k, mag) = (s.ori[k], s.mag[k]);
        let (mut rbin, mut cbin) = (s.rbin[k], s.cbin[k]);
        let mut obin = (ori_k - ori) * bins_per_rad;
        let r0 = floor_f32(rbin);
        let c0 = floor_f32(cbin);
        let mut o0 = floor_f32(obin);
        rbin -= r0 as f32;
        cbin -= c0 as f32;
        obin -= o0 as f32;
        if o0 < 0 {
            o0 += N as i32;
        }
        if o0 >= N as i32 {
            o0 -= N as i32;
        }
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
        let idx = (((r0 + 1) as usize * (D + 2) + (c0 + 1) as usize) * (N + 2)) + o0 as usize;
        hist[idx] += v_rco000;
        hist[idx + 1] += v_rco001;
        hist[idx + (N + 2)] += v_rco010;
        hist[idx + (N + 3)] += v_rco011;
        hist[idx + (D + 2) * (N + 2)] += v_rco100;
        hist[idx + (D + 2) * (N + 2) + 1] += v_rco101;
        hist[idx + (D + 3) * (N + 2)] += v_rco110;
        hist[idx + (D + 3) * (N + 2) + 1] += v_rco111;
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
