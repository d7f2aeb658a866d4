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
//! are computed 16 samples at a time (`wide`; 8 a step in AVX2 intrinsics on AVX2 builds without AVX-512), and only
//! the histogram votes stay scalar, in sample order. The float descriptors are integers 0..255, norm about 512.
//! Known differences: OpenCV's first ‖v‖² is a 16-lane FMA sum on AVX-512 builds (here a plain sequential sum),
//! and its `exp32f` is its own polynomial; both move the result by an ulp, which at most flips a rounding.

use super::mathf::{LANES, grad_ori_mag, prefetch_line, round_f32};
use crate::image::Image;
use crate::simd::ld16;

const D: usize = 4;
const N: usize = 8;
/// Length of one descriptor.
pub const DESCRIPTOR_SIZE: usize = D * D * N;
const SCL_FCTR: f32 = 3.0;
const MAG_THR: f32 = 0.2;
const INT_DESCR_FCTR: f32 = 512.0;

/// The per-sample buffers of one descriptor window (also used by the orientation histogram in `extrema.rs`, which
/// uses the gradient and weight buffers). After [`grad_ori_mag`], `x` holds the orientations and `y` the weighted
/// magnitudes.
#[derive(Default)]
pub(crate) struct Samples {
    pub(super) x: Vec<f32>,
    pub(super) y: Vec<f32>,
    pub(super) rbin: Vec<f32>,
    pub(super) cbin: Vec<f32>,
    pub(super) w: Vec<f32>,
    /// Per window row: the bracket of its accepted columns (see [`row_brackets`]).
    row_lo: Vec<i32>,
    row_hi: Vec<i32>,
}

impl Samples {
    /// Makes every buffer at least `n` long (never shrinks, never clears: callers overwrite what they read).
    pub(super) fn ensure(&mut self, n: usize) {
        for v in [&mut self.x, &mut self.y, &mut self.rbin, &mut self.cbin, &mut self.w] {
            if v.len() < n {
                v.resize(n, 0.0);
            }
        }
    }
}

/// Scratch buffers reused between keypoints of one thread: one sample set per descriptor of a group (see
/// [`calc_descriptors`]); the orientation histogram uses the first.
#[derive(Default)]
pub(crate) struct Scratch {
    sets: [Samples; GROUP],
    /// Row brackets of the windows being prefetched.
    pre: (Vec<i32>, Vec<i32>),
}

impl Scratch {
    /// The first sample set (the orientation histogram's).
    pub(super) fn first(&mut self) -> &mut Samples {
        &mut self.sets[0]
    }
}

/// Descriptors computed together, their votes interleaved (see [`accumulate`]).
const GROUP: usize = 4;

/// One descriptor to compute: the pyramid image and the keypoint in that image's coordinates.
#[derive(Clone, Copy)]
pub(crate) struct Window<'a> {
    /// The Gaussian-pyramid image of the keypoint's octave and layer.
    pub img: &'a Image<f32>,
    /// Keypoint position in `img`'s pixels.
    pub x: f32,
    /// Keypoint position in `img`'s pixels.
    pub y: f32,
    /// `360 − angle` (degrees), 0 for 360.
    pub ori: f32,
    /// `size·scale/2`: the keypoint scale in `img`'s pixels.
    pub scl: f32,
}

/// Where a window lies in its image: centre pixel, radius, and the rotation divided by the histogram width.
struct Geometry {
    ptx: i64,
    pty: i64,
    radius: i64,
    cos_t: f32,
    sin_t: f32,
}

impl Geometry {
    fn new(win: &Window<'_>) -> Self {
        let (cols, rows) = win.img.size();
        let (ptx, pty) = (round_f32(win.x) as i64, round_f32(win.y) as i64);
        let angle_rad = win.ori * (std::f64::consts::PI / 180.0) as f32;
        let hist_width = SCL_FCTR * win.scl;
        let radius = round_f32(hist_width * std::f32::consts::SQRT_2 * (D + 1) as f32 * 0.5) as i64;
        let diag = ((cols as f64) * (cols as f64) + (rows as f64) * (rows as f64)).sqrt() as i64;
        let (cos_t, sin_t) = (angle_rad.cos() / hist_width, angle_rad.sin() / hist_width);
        Self { ptx, pty, radius: radius.min(diag), cos_t, sin_t }
    }
}

/// For window rows `ilo..=ihi`, 16 rows at a time, the bracket of each row's accepted columns intersected with
/// `[jlo, jhi]` (`lo > hi` when empty) into `row_lo` / `row_hi` (`row_lo[i − ilo]`): both bin tests
/// `a·j + b ∈ (−2.5, 2.5)` solved for `j`, floored / ceiled and widened by one column each side. In f32, whose
/// error (≤ 3 ulp of at most ~6·10³ columns, under 0.003 column) the widening covers; the exact tests are applied
/// to the bracket afterwards. A test with `|a| < 1e-3` gives no bracket (the whole row).
#[allow(clippy::too_many_arguments)]
fn row_brackets(
    ilo: i64,
    ihi: i64,
    jlo: i64,
    jhi: i64,
    cos_t: f32,
    sin_t: f32,
    row_lo: &mut Vec<i32>,
    row_hi: &mut Vec<i32>,
) {
    use wide::f32x16;
    let n = (ihi - ilo + 1).max(0) as usize;
    let padded = n.div_ceil(LANES) * LANES;
    for v in [&mut *row_lo, &mut *row_hi] {
        if v.len() < padded {
            v.resize(padded, 0);
        }
    }
    let iota = f32x16::from(std::array::from_fn::<f32, LANES, _>(|t| t as f32));
    let (flo, fhi) = (f32x16::splat(jlo as f32), f32x16::splat(jhi as f32));
    let (m25, p25, one) = (f32x16::splat(-2.5), f32x16::splat(2.5), f32x16::ONE);
    let tests = [(sin_t, false), (cos_t, true)].map(|(a, neg)| ((a.abs() >= 1e-3).then(|| 1.0 / a), neg));
    for r0 in (0..padded).step_by(LANES) {
        let fi = f32x16::splat((ilo + r0 as i64) as f32) + iota;
        let (fs, fc) = (fi * f32x16::splat(sin_t), fi * f32x16::splat(cos_t));
        let (mut lo, mut hi) = (flo, fhi);
        for (inv, neg) in tests {
            if let Some(inv) = inv {
                let b = if neg { -fs } else { fc };
                let (u, v) = ((m25 - b) * f32x16::splat(inv), (p25 - b) * f32x16::splat(inv));
                lo = lo.fast_max(u.fast_min(v).floor() - one);
                hi = hi.fast_min(u.fast_max(v).ceil() + one);
            }
        }
        // Bounded before the conversion (an empty row keeps lo > hi).
        let (lo, hi) = (lo.fast_min(fhi + one), hi.fast_max(flo - one));
        row_lo[r0..r0 + LANES].copy_from_slice(&lo.fast_trunc_int().to_array());
        row_hi[r0..r0 + LANES].copy_from_slice(&hi.fast_trunc_int().to_array());
    }
}

/// Asks the cache for the image lines the window scan of `win` will read (each window row's bracketed run and the
/// rows above and below it), so that they arrive while the previous group of descriptors is being computed.
fn prefetch(win: &Window<'_>, row_lo: &mut Vec<i32>, row_hi: &mut Vec<i32>) {
    let g = Geometry::new(win);
    let (cols, rows) = win.img.size();
    let data = win.img.as_slice();
    let (ilo, ihi) = ((-g.radius).max(1 - g.pty), g.radius.min(rows as i64 - 2 - g.pty));
    let (jlo0, jhi0) = ((-g.radius).max(1 - g.ptx), g.radius.min(cols as i64 - 2 - g.ptx));
    if ilo > ihi || jlo0 > jhi0 {
        return;
    }
    row_brackets(ilo, ihi, jlo0, jhi0, g.cos_t, g.sin_t, row_lo, row_hi);
    for i in ilo..=ihi {
        let (lo, hi) = (row_lo[(i - ilo) as usize] as i64 - 1, row_hi[(i - ilo) as usize] as i64 + 1);
        if lo > hi {
            continue;
        }
        for r in [i - 1, i, i + 1] {
            let row = (g.pty + r) as usize * cols;
            let (a, b) = (row + (g.ptx + lo) as usize, row + (g.ptx + hi) as usize);
            let mut k = a;
            while k <= b {
                prefetch_line(&data[k]);
                k += 16;
            }
            prefetch_line(&data[b]);
        }
    }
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
    s: &mut Samples,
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
    // A row's last 16-sample block may write up to 15 values past the samples.
    s.ensure(cap.div_ceil(LANES) * LANES + LANES);
    use wide::f32x16;
    let iota = f32x16::from(std::array::from_fn::<f32, LANES, _>(|t| t as f32));
    let (vcos, vsin, vhalf, vh) = (f32x16::splat(cos_t), f32x16::splat(sin_t), f32x16::splat(half), f32x16::splat(0.5));
    let (vm1, vd) = (f32x16::splat(-1.0), f32x16::splat(D as f32));
    row_brackets(ilo, ihi, jlo0, jhi0, cos_t, sin_t, &mut s.row_lo, &mut s.row_hi);
    let mut n = 0;
    for i in ilo..=ihi {
        let fi = i as f32;
        let (fs, fc) = (fi * sin_t, fi * cos_t);
        let (vfs, vfc) = (f32x16::splat(fs), f32x16::splat(fc));
        let (lo, hi) = (s.row_lo[(i - ilo) as usize] as i64, s.row_hi[(i - ilo) as usize] as i64);
        // The lines of the row below the row GATHER_AHEAD rows further down (the first this window reads of
        // them): asked for now, so that they arrive from L2 or further before that row's loads need them.
        let ia = i + GATHER_AHEAD;
        if ia <= ihi {
            let (plo, phi) = (s.row_lo[(ia - ilo) as usize] as i64 - 1, s.row_hi[(ia - ilo) as usize] as i64 + 1);
            if plo <= phi {
                let row = (pty + ia + 1) as usize * cols;
                let (a, b) = (row + (ptx + plo) as usize, row + (ptx + phi) as usize);
                let mut k = a;
                while k <= b {
                    prefetch_line(&data[k]);
                    k += 16;
                }
                prefetch_line(&data[b]);
            }
        }
        // The exact f32 bin tests on the bracket, 16 columns at a time; the accepted columns are one run.
        let (mut first, mut last) = (i64::MAX, i64::MIN);
        let mut j0 = lo;
        while j0 <= hi {
            let fj = f32x16::splat(j0 as f32) + iota;
            let c_rot = fj * vcos - vfs;
            let r_rot = fj * vsin + vfc;
            let rbin = r_rot + vhalf - vh;
            let cbin = c_rot + vhalf - vh;
            let ok = rbin.simd_gt(vm1) & rbin.simd_lt(vd) & cbin.simd_gt(vm1) & cbin.simd_lt(vd);
            let mut bits = ok.to_bitmask();
            if hi - j0 + 1 < LANES as i64 {
                bits &= (1u32 << (hi - j0 + 1)) - 1;
            }
            if bits != 0 {
                first = first.min(j0 + bits.trailing_zeros() as i64);
                last = j0 + 31 - bits.leading_zeros() as i64;
            }
            j0 += LANES as i64;
        }
        let (lo, hi) = (first, last);
        if lo > hi {
            continue;
        }
        let len = (hi - lo + 1) as usize;
        let k0 = (pty + i) as usize * cols + (ptx + lo) as usize;
        fill_row(data, cols, k0, len, lo, [fs, fc, cos_t, sin_t, exp_scale], n, s);
        n += len;
    }
    n
}

/// Samples `o..o + len` of `s` from the `len` image pixels of one window row run, at flat indices `k0..` (window
/// columns `j0..`; `g = [fi·sin_t, fi·cos_t, cos_t, sin_t, exp_scale]` of the row): gradients into `x`, `y`, bin
/// coordinates into `rbin`, `cbin` and the Gaussian exponent into `w`. Up to 15 values past the samples may be
/// written (padding, or overwritten by the next row).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn fill_row(data: &[f32], cols: usize, k0: usize, len: usize, j0: i64, g: [f32; 5], o: usize, s: &mut Samples) {
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma",
        not(target_feature = "avx512f")
    ))]
    avx2_gather::row(data, cols, k0, len, j0, g, o, s);
    #[cfg(not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma",
        not(target_feature = "avx512f")
    )))]
    fill_row_wide(data, cols, k0, len, j0, g, o, s);
}

/// [`fill_row`] on `wide` vectors, 16 samples a step.
#[cfg_attr(
    all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma", not(target_feature = "avx512f")),
    allow(dead_code)
)]
#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn fill_row_wide(data: &[f32], cols: usize, k0: usize, len: usize, j0: i64, g: [f32; 5], o: usize, s: &mut Samples) {
    use wide::f32x16;
    let [fs, fc, cos_t, sin_t, exp_scale] = g;
    let iota = f32x16::from(std::array::from_fn::<f32, LANES, _>(|t| t as f32));
    let (vcos, vsin, vfs, vfc) = (f32x16::splat(cos_t), f32x16::splat(sin_t), f32x16::splat(fs), f32x16::splat(fc));
    let (vhalf, vh, vexp) = (f32x16::splat((D / 2) as f32), f32x16::splat(0.5), f32x16::splat(exp_scale));
    // 16 samples at a time; a block may run past the row's run (its extra lanes are overwritten by the next
    // row or left as padding), except near the end of the image, where the reads would leave it.
    for t0 in (0..len).step_by(LANES) {
        let (k, o) = (k0 + t0, o + t0);
        if k + cols + LANES <= data.len() {
            let ld = |a: usize| ld16(data, a);
            let x = ld(k + 1) - ld(k - 1);
            let y = ld(k - cols) - ld(k + cols);
            s.x[o..o + LANES].copy_from_slice(&x.to_array());
            s.y[o..o + LANES].copy_from_slice(&y.to_array());
        } else {
            for t in 0..LANES.min(len - t0) {
                s.x[o + t] = data[k + t + 1] - data[k + t - 1];
                s.y[o + t] = data[k + t - cols] - data[k + t + cols];
            }
        }
        let fj = f32x16::splat((j0 + t0 as i64) as f32) + iota;
        let c_rot = fj * vcos - vfs;
        let r_rot = fj * vsin + vfc;
        s.rbin[o..o + LANES].copy_from_slice(&(r_rot + vhalf - vh).to_array());
        s.cbin[o..o + LANES].copy_from_slice(&(c_rot + vhalf - vh).to_array());
        s.w[o..o + LANES].copy_from_slice(&((c_rot * c_rot + r_rot * r_rot) * vexp).to_array());
    }
}

/// The AVX2 form of [`fill_row`]: 8 samples a step, on raw pointers. The `wide` loop's bounds checks and
/// the pointers it kept reloading from the stack (16 general registers do not hold five buffers, the image and
/// their bounds) cost more than its vector arithmetic.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma", not(target_feature = "avx512f")))]
mod avx2_gather {
    use super::{D, Samples};
    use std::arch::x86_64::*;

    /// Samples `o..o + len` of `s` from the `len` image pixels at flat indices `k0..` (window columns `j0..`):
    /// the same f32 operations as [`super::fill_row_wide`] (`g = [fi·sin_t, fi·cos_t, cos_t, sin_t,
    /// exp_scale]` of the row), so the same values. Up to 7 values past the samples are written (padding, or
    /// overwritten by the next row).
    #[inline(always)]
    #[allow(clippy::too_many_arguments)]
    pub(super) fn row(
        data: &[f32],
        cols: usize,
        k0: usize,
        len: usize,
        j0: i64,
        g: [f32; 5],
        o: usize,
        s: &mut Samples,
    ) {
        let [fs, fc, cos_t, sin_t, exp_scale] = g;
        let end = o + len.div_ceil(8) * 8;
        assert!([s.x.len(), s.y.len(), s.rbin.len(), s.cbin.len(), s.w.len()].iter().all(|&l| end <= l));
        // Every sample has its four neighbours inside the image, so the first one's upper neighbour exists.
        assert!(k0 > cols && k0 + len + cols <= data.len());
        let p = data.as_ptr();
        let (px, py, pr, pc, pw) =
            (s.x.as_mut_ptr(), s.y.as_mut_ptr(), s.rbin.as_mut_ptr(), s.cbin.as_mut_ptr(), s.w.as_mut_ptr());
        // SAFETY: AVX2 (this module's cfg). Stores: `o + t0 + 8 <= end` <= every buffer's length (asserted).
        // Loads: from `k − cols >= k0 − cols >= 1` up to `k + cols + 7 < data.len()` (tested before the vector
        // loads; the near-the-end blocks go one sample at a time through checked indexing).
        unsafe {
            let v = _mm256_set1_ps;
            let iota = _mm256_setr_ps(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
            let (vcos, vsin, vfs, vfc) = (v(cos_t), v(sin_t), v(fs), v(fc));
            let (vhalf, vh, vexp) = (v((D / 2) as f32), v(0.5), v(exp_scale));
            let mut t0 = 0;
            while t0 < len {
                let (k, oo) = (k0 + t0, o + t0);
                if k + cols + 8 <= data.len() {
                    let x = _mm256_sub_ps(_mm256_loadu_ps(p.add(k + 1)), _mm256_loadu_ps(p.add(k - 1)));
                    let y = _mm256_sub_ps(_mm256_loadu_ps(p.add(k - cols)), _mm256_loadu_ps(p.add(k + cols)));
                    _mm256_storeu_ps(px.add(oo), x);
                    _mm256_storeu_ps(py.add(oo), y);
                } else {
                    for t in 0..8.min(len - t0) {
                        *px.add(oo + t) = data[k + t + 1] - data[k + t - 1];
                        *py.add(oo + t) = data[k + t - cols] - data[k + t + cols];
                    }
                }
                let fj = _mm256_add_ps(v((j0 + t0 as i64) as f32), iota);
                let c_rot = _mm256_sub_ps(_mm256_mul_ps(fj, vcos), vfs);
                let r_rot = _mm256_add_ps(_mm256_mul_ps(fj, vsin), vfc);
                _mm256_storeu_ps(pr.add(oo), _mm256_sub_ps(_mm256_add_ps(r_rot, vhalf), vh));
                _mm256_storeu_ps(pc.add(oo), _mm256_sub_ps(_mm256_add_ps(c_rot, vhalf), vh));
                let r2 = _mm256_add_ps(_mm256_mul_ps(c_rot, c_rot), _mm256_mul_ps(r_rot, r_rot));
                _mm256_storeu_ps(pw.add(oo), _mm256_mul_ps(r2, vexp));
                t0 += 8;
            }
        }
    }
}

/// Window rows ahead at which [`gather`] prefetches the image lines a row will first read.
const GATHER_AHEAD: i64 = 4;

/// Length of the histogram with its border cells and the orientation wrap bins.
const HL: usize = (D + 2) * (D + 2) * (N + 2);
/// Offsets of a sample's 8 trilinear votes from its base bin: (row, column, orientation) corners in OpenCV's order.
const OFF: [usize; 8] =
    [0, 1, N + 2, N + 3, (D + 2) * (N + 2), (D + 2) * (N + 2) + 1, (D + 3) * (N + 2), (D + 3) * (N + 2) + 1];
/// Largest base bin whose 8 votes stay inside the histogram (real samples have base ≤ 287).
const MAX_BASE: usize = HL - 1 - OFF[7];

/// The window scan and the gradient pass of `calcSIFTDescriptor` for `win` into `s`; returns the sample count.
fn prepare(win: &Window<'_>, s: &mut Samples) -> usize {
    let (cols, rows) = win.img.size();
    let data = win.img.as_slice();
    let Geometry { ptx, pty, radius, cos_t, sin_t } = Geometry::new(win);
    let len = gather(data, cols, rows, ptx, pty, radius, cos_t, sin_t, s);
    let padded = len.div_ceil(LANES) * LANES;
    // The padding lanes hold stale values; their results are never read.
    grad_ori_mag(&mut s.x[..padded], &mut s.y[..padded], &s.w[..padded]);
    // Up to the next multiple of 8, the AVX2 votes read zeros past the samples: magnitude 0 and bins 0, whose
    // votes are +0.0 at an in-range base (so they need no lane mask).
    let pad8 = len.div_ceil(8) * 8;
    for v in [&mut s.x, &mut s.y, &mut s.rbin, &mut s.cbin] {
        v[len..pad8].fill(0.0);
    }
    len
}

/// The trilinear votes of samples `k0..k0 + 16` of `s` (`len` samples, keypoint orientation `ori`): `wts[v][t]`
/// goes to bin `base[t] + OFF[v]`. Lanes at or past `len` get weight +0.0 and base 0, which leave every bin as it
/// is (`x + 0.0 == x` for the bins' values, which are never −0.0).
///
/// The same f32 operations as OpenCV's scalar loop, so the same values, 16 samples at a time.
#[inline]
#[cfg_attr(
    all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma", not(target_feature = "avx512f")),
    allow(dead_code)
)]
fn votes(s: &Samples, k0: usize, len: usize, ori: f32, wts: &mut [[f32; LANES]; 8], base: &mut [usize; LANES]) {
    use wide::f32x16;
    if k0 >= len {
        *wts = [[0.0; LANES]; 8];
        *base = [0; LANES];
        return;
    }
    let ld = |v: &[f32]| ld16(v, k0);
    let bins_per_rad = N as f32 / 360.0;
    let mag = ld(&s.y);
    let (rbin, cbin) = (ld(&s.rbin), ld(&s.cbin));
    let obin = (ld(&s.x) - f32x16::splat(ori)) * f32x16::splat(bins_per_rad);
    let (r0, c0, o0) = (rbin.floor(), cbin.floor(), obin.floor());
    let (rbin, cbin, obin) = (rbin - r0, cbin - c0, obin - o0);
    // Integer-valued f32 from here (exact): wrap the orientation bin, then the flat bin index.
    let n8 = f32x16::splat(N as f32);
    let o0 = o0.simd_lt(f32x16::ZERO).select(o0 + n8, o0);
    let o0 = o0.simd_ge(n8).select(o0 - n8, o0);
    let one = f32x16::ONE;
    let idx = ((r0 + one) * f32x16::splat((D + 2) as f32) + (c0 + one)) * f32x16::splat((N + 2) as f32) + o0;
    let lane = f32x16::from(std::array::from_fn::<f32, LANES, _>(|t| t as f32));
    let valid = lane.simd_lt(f32x16::splat((len - k0) as f32));
    let idx = valid.select(idx, f32x16::ZERO);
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
    // The lanes past `len` (stale values, maybe not finite) vote +0.0.
    let all = [v_rco000, v_rco001, v_rco010, v_rco011, v_rco100, v_rco101, v_rco110, v_rco111];
    for (dst, v) in wts.iter_mut().zip(all) {
        *dst = valid.select(v, f32x16::ZERO).to_array();
    }
    // Exact small integers (the invalid lanes are 0), so the plain conversion is exact.
    let idx = idx.fast_trunc_int().to_array();
    for (b, i) in base.iter_mut().zip(idx) {
        *b = i.max(0) as usize;
    }
}

/// Accumulates the trilinear votes of `K` windows into their histograms, interleaving the windows sample by
/// sample: each histogram still sums every bin's votes in its own sample order (OpenCV's order), and the `K`
/// independent read-modify-write chains overlap in the CPU where one window's consecutive votes to the same bin
/// would wait on each other.
#[cfg_attr(
    all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma", not(target_feature = "avx512f")),
    allow(dead_code)
)]
fn accumulate<const K: usize>(sets: [&Samples; K], lens: [usize; K], oris: [f32; K], hist: &mut [[f32; HL]; K]) {
    let mut wts = [[[0f32; LANES]; 8]; K];
    let mut base = [[0usize; LANES]; K];
    let n = lens.iter().copied().max().unwrap_or(0);
    for k0 in (0..n).step_by(LANES) {
        for k in 0..K {
            votes(sets[k], k0, lens[k], oris[k], &mut wts[k], &mut base[k]);
        }
        for t in 0..LANES {
            for k in 0..K {
                // Real samples have base ≤ 287 (−1 < rbin, cbin < D and 0 ≤ o0 < N); the clamp only bounds what
                // the compiler must check.
                let b = base[k][t].min(MAX_BASE);
                for (v, off) in OFF.iter().enumerate() {
                    hist[k][b + off] += wts[k][v][t];
                }
            }
        }
    }
}

/// The AVX2 form of [`votes`] and [`accumulate`]: the same f32 operations on 8-lane vectors, and the weights
/// written as the (orientation, orientation + 1) pairs that [`accumulate`]'s votes add to adjacent bins, so that
/// each pair of votes is one 64-bit load of weights and one 64-bit read-modify-write of the histogram (the bins
/// and each bin's order of additions are those of [`accumulate`]).
#[cfg(all(target_arch = "x86_64", target_feature = "avx2", target_feature = "fma", not(target_feature = "avx512f")))]
mod avx2 {
    use super::{D, HL, MAX_BASE, N, Samples};
    use std::arch::x86_64::*;

    /// Offsets of the 4 vote pairs from the base bin: the (row, column) corners of [`super::OFF`].
    const PAIR: [usize; 4] = [0, N + 2, (D + 2) * (N + 2), (D + 3) * (N + 2)];

    /// Where the vote pair of sample `t` lies in a row of `wp`: the in-lane unpacks of [`votes8`] put samples 0, 1,
    /// 4, 5 in the first vector and 2, 3, 6, 7 in the second.
    const SLOT: [usize; 8] = [0, 2, 8, 10, 4, 6, 12, 14];

    /// [`super::votes`] of samples `k..k + 8`: pair `p` of sample `t` into `wp[p][SLOT[t]..SLOT[t] + 2]`, the base
    /// bin, clamped to [0, MAX_BASE], into `base[t]`. Lanes past the samples read the zeros [`super::prepare`]
    /// leaves there and vote +0.0 (which leaves every bin as it is: the bins' values are never −0.0) at an
    /// in-range base, so no lane is masked.
    #[inline(always)]
    fn votes8(s: &Samples, k: usize, ori: f32, wp: &mut [[f32; 16]; 4], base: &mut [i32; 8]) {
        let (y, rb, cb, x) = (&s.y[k..k + 8], &s.rbin[k..k + 8], &s.cbin[k..k + 8], &s.x[k..k + 8]);
        // SAFETY: AVX2 intrinsics (enabled by the module's cfg); every load and store is of 8 f32 / i32 inside the
        // 8-element slices above or the 16-element rows of `wp` (offsets 0 and 8).
        unsafe {
            let s1 = |v: f32| _mm256_set1_ps(v);
            let mag = _mm256_loadu_ps(y.as_ptr());
            let (rbin, cbin) = (_mm256_loadu_ps(rb.as_ptr()), _mm256_loadu_ps(cb.as_ptr()));
            let obin = _mm256_mul_ps(_mm256_sub_ps(_mm256_loadu_ps(x.as_ptr()), s1(ori)), s1(N as f32 / 360.0));
            let (r0, c0, o0) = (_mm256_floor_ps(rbin), _mm256_floor_ps(cbin), _mm256_floor_ps(obin));
            let (rbin, cbin, obin) = (_mm256_sub_ps(rbin, r0), _mm256_sub_ps(cbin, c0), _mm256_sub_ps(obin, o0));
            let n8 = s1(N as f32);
            let zero = _mm256_setzero_ps();
            let o0 = _mm256_blendv_ps(o0, _mm256_add_ps(o0, n8), _mm256_cmp_ps::<_CMP_LT_OQ>(o0, zero));
            let o0 = _mm256_blendv_ps(o0, _mm256_sub_ps(o0, n8), _mm256_cmp_ps::<_CMP_GE_OQ>(o0, n8));
            let one = s1(1.0);
            let idx = _mm256_add_ps(
                _mm256_mul_ps(
                    _mm256_add_ps(_mm256_mul_ps(_mm256_add_ps(r0, one), s1((D + 2) as f32)), _mm256_add_ps(c0, one)),
                    s1((N + 2) as f32),
                ),
                o0,
            );
            let v_r1 = _mm256_mul_ps(mag, rbin);
            let v_r0 = _mm256_sub_ps(mag, v_r1);
            let v_rc11 = _mm256_mul_ps(v_r1, cbin);
            let v_rc10 = _mm256_sub_ps(v_r1, v_rc11);
            let v_rc01 = _mm256_mul_ps(v_r0, cbin);
            let v_rc00 = _mm256_sub_ps(v_r0, v_rc01);
            let corners = [v_rc00, v_rc01, v_rc10, v_rc11];
            for (dst, v) in wp.iter_mut().zip(corners) {
                let v1 = _mm256_mul_ps(v, obin);
                let v0 = _mm256_sub_ps(v, v1);
                // (v0, v1) of samples 0, 1, 4, 5 and 2, 3, 6, 7, stored as they are (the pair of sample t is at
                // SLOT[t]): no cross-lane permute, which costs 8 µops a vector on Zen 1.
                _mm256_storeu_ps(dst.as_mut_ptr(), _mm256_unpacklo_ps(v0, v1));
                _mm256_storeu_ps(dst.as_mut_ptr().add(8), _mm256_unpackhi_ps(v0, v1));
            }
            // Exact small integers (≤ 287 for every lane, the zero padding included), so the plain conversion is
            // exact; the clamp is what makes [`accumulate`]'s unchecked indexing sound whatever the floats.
            let bi = _mm256_max_epi32(_mm256_cvttps_epi32(idx), _mm256_setzero_si256());
            let bi = _mm256_min_epi32(bi, _mm256_set1_epi32(MAX_BASE as i32));
            _mm256_storeu_si256(base.as_mut_ptr().cast(), bi);
        }
    }

    /// [`super::accumulate`] with the pair layout of [`votes8`].
    pub(super) fn accumulate<const K: usize>(
        sets: [&Samples; K],
        lens: [usize; K],
        oris: [f32; K],
        hist: &mut [[f32; HL]; K],
    ) {
        let mut wp = [[[0f32; 16]; 4]; K];
        let mut base = [[0i32; 8]; K];
        let n = lens.iter().copied().max().unwrap_or(0);
        for k0 in (0..n).step_by(8) {
            for k in 0..K {
                if k0 < lens[k] {
                    votes8(sets[k], k0, oris[k], &mut wp[k], &mut base[k]);
                } else {
                    wp[k] = [[0.0; 16]; 4];
                    base[k] = [0; 8];
                }
            }
            for t in 0..8 {
                for k in 0..K {
                    let b = base[k][t] as usize;
                    let h = hist[k].as_mut_ptr();
                    for (w, off) in wp[k].iter().zip(PAIR) {
                        let w = &w[SLOT[t]..SLOT[t] + 2];
                        // SAFETY: b ≤ MAX_BASE (votes8 clamps it; the zeroed entries are 0) and off + 1 ≤ OFF[7],
                        // so b + off + 1 ≤ MAX_BASE + OFF[7] = HL − 1: both bins lie inside `hist[k]`.
                        unsafe {
                            *h.add(b + off) += w[0];
                            *h.add(b + off + 1) += w[1];
                        }
                    }
                }
            }
        }
    }
}

/// Folds the orientation wrap and normalises `hist` into the 128 values of `dst`.
fn finish(hist: &mut [f32; HL], dst: &mut [f32]) {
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

/// `calcSIFTDescriptor` of every window of `wins` into the matching 128-float row of `dst`
/// (`dst.len() ≥ 128·wins.len()`), [`GROUP`] windows at a time (see [`accumulate`]).
pub(crate) fn calc_descriptors(wins: &[Window<'_>], s: &mut Scratch, dst: &mut [f32]) {
    for (p, (grp, out)) in wins.chunks(GROUP).zip(dst.chunks_mut(GROUP * DESCRIPTOR_SIZE)).enumerate() {
        let (lo, hi) = &mut s.pre;
        if p == 0 {
            grp.iter().for_each(|w| prefetch(w, lo, hi));
        }
        wins.iter().skip(GROUP * (p + 1)).take(GROUP).for_each(|w| prefetch(w, lo, hi));
        match grp.len() {
            1 => group::<1>(grp, &mut s.sets, out),
            2 => group::<2>(grp, &mut s.sets, out),
            3 => group::<3>(grp, &mut s.sets, out),
            _ => group::<4>(grp, &mut s.sets, out),
        }
    }
}

/// The descriptors of the `K` windows of `wins` (`K ≤ GROUP`) into `out`.
fn group<const K: usize>(wins: &[Window<'_>], sets: &mut [Samples; GROUP], out: &mut [f32]) {
    let mut lens = [0; K];
    let mut oris = [0f32; K];
    for k in 0..K {
        lens[k] = prepare(&wins[k], &mut sets[k]);
        oris[k] = wins[k].ori;
    }
    let mut hist = [[0f32; HL]; K];
    let refs: [&Samples; K] = std::array::from_fn(|k| &sets[k]);
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma",
        not(target_feature = "avx512f")
    ))]
    avx2::accumulate(refs, lens, oris, &mut hist);
    #[cfg(not(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma",
        not(target_feature = "avx512f")
    )))]
    accumulate(refs, lens, oris, &mut hist);
    for (h, d) in hist.iter_mut().zip(out.chunks_mut(DESCRIPTOR_SIZE)) {
        finish(h, d);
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
        let mut s = Samples::default();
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

    /// Where the build has the AVX2 row fill: it against the `wide` one, bit for bit, for runs around the 8- and
    /// 16-sample steps, at an output offset and next to the image's last row (the one-by-one reads).
    #[cfg(all(
        target_arch = "x86_64",
        target_feature = "avx2",
        target_feature = "fma",
        not(target_feature = "avx512f")
    ))]
    #[test]
    fn avx2_fill_equals_wide_fill() {
        let (cols, rows) = (70usize, 9usize);
        let data: Vec<f32> = (0..cols * rows).map(|i| ((i * 7919) % 251) as f32 * 0.37).collect();
        let g = [0.3f32, -1.7, 0.21, -0.13, -0.125];
        for len in [1usize, 7, 8, 9, 15, 16, 17, 33, 60] {
            for (row, o) in [(1usize, 0usize), (4, 5), (rows - 2, 3)] {
                // On the second-to-last row the run ends at the last column with four neighbours.
                let k0 = row * cols + if row == rows - 2 { cols - 1 - len } else { 2 };
                let (mut a, mut b) = (Samples::default(), Samples::default());
                a.ensure(o + len.div_ceil(LANES) * LANES + LANES);
                b.ensure(o + len.div_ceil(LANES) * LANES + LANES);
                avx2_gather::row(&data, cols, k0, len, -7, g, o, &mut a);
                fill_row_wide(&data, cols, k0, len, -7, g, o, &mut b);
                for (x, y) in [(&a.x, &b.x), (&a.y, &b.y), (&a.rbin, &b.rbin), (&a.cbin, &b.cbin), (&a.w, &b.w)] {
                    let bits = |v: &Vec<f32>| v[o..o + len].iter().map(|v| v.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(x), bits(y), "len {len} row {row} offset {o}");
                }
            }
        }
    }

    /// OpenCV's per-sample descriptor loop in scalar code (the oracle of the SIMD weights in [`calc_descriptors`]),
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
        grad_ori_mag(&mut x, &mut y, &w);
        let (o, m) = (x, y);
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
        // Groups of 1 to GROUP + 2 windows (a full group and a partial one), of different sizes, some off the image
        // (no samples).
        let mut n = 0;
        for group in (0..150).map(|g| 1 + g % (GROUP + 2)) {
            let wins: Vec<Window<'_>> = (0..group)
                .map(|_| {
                    let ori = if n < 4 { n as f32 * 90.0 } else { next() * 360.0 };
                    n += 1;
                    let (x, y, scl) = (next() * 130.0 - 16.0, next() * 116.0 - 16.0, 0.5 + next() * 5.0);
                    Window { img: &img, x, y, ori, scl }
                })
                .collect();
            let mut dst = vec![f32::NAN; DESCRIPTOR_SIZE * group];
            calc_descriptors(&wins, &mut s, &mut dst);
            for (w, got) in wins.iter().zip(dst.chunks(DESCRIPTOR_SIZE)) {
                let want = descriptor_scalar(&img, w.x, w.y, w.ori, w.scl);
                assert_eq!(got, &want[..], "({}, {}) ori {} scl {}", w.x, w.y, w.ori, w.scl);
            }
        }
    }
}

/// Speed probe of the descriptor stage (not a correctness test): `cargo test --release -p peregrine-kernels --lib
/// descriptor_speed -- --ignored --nocapture` prints the best time per descriptor over repeated passes.
#[cfg(test)]
mod speed {
    use super::*;

    #[test]
    #[ignore]
    fn descriptor_speed() {
        let (cols, rows) = (1280usize, 960usize);
        let img = Image::from_fn(cols, rows, |x, y| {
            let (x, y) = (x as f32, y as f32);
            (x * 0.071).sin() * (y * 0.043).cos() * 60.0 + (x * 0.013 + y * 0.029).sin() * 40.0 + 128.0
        });
        let mut seed = 5u64;
        let mut next = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (seed >> 33) as f32 / (1u64 << 31) as f32
        };
        let mut wins: Vec<Window<'_>> = (0..2400)
            .map(|_| Window {
                img: &img,
                x: 10.0 + next() * (cols as f32 - 20.0),
                y: 10.0 + next() * (rows as f32 - 20.0),
                ori: next() * 360.0,
                scl: 1.6 * 2f32.powf(next()),
            })
            .collect();
        wins.sort_by(|a, b| a.y.total_cmp(&b.y));
        let mut s = Scratch::default();
        let mut dst = vec![0f32; 16 * DESCRIPTOR_SIZE];
        let mut best = f64::INFINITY;
        for _ in 0..40 {
            let t = std::time::Instant::now();
            for c in wins.chunks(16) {
                calc_descriptors(c, &mut s, &mut dst);
            }
            best = best.min(t.elapsed().as_secs_f64());
        }
        println!(
            "descriptor_speed: {:.3} us per descriptor (best of 40 passes over {})",
            best * 1e6 / 2400.0,
            wins.len()
        );
    }
}
