//! Sub-pixel corner refinement, matching OpenCV 5.1's `cornerSubPix`.
//!
//! ```text
//! max_iters = clamp(max_count, 1, 100) (100 if unset);  eps2 = epsilon² (0 if unset)
//! mask      = Gaussian over the (2w+1)×(2h+1) window, zero in the zero zone        (see subpix_window)
//! for each corner cT:
//!     cI = cT
//!     repeat:
//!         patch = getRectSubPix(src, (2w+3)×(2h+3), cI) in f32, bilinear, replicated border
//!         (a, b, c, bb1, bb2) = Σ mask·(gx², gx·gy, gy², gx²·px + gx·gy·py, gx·gy·px + gy²·py)   in f64
//!         det = a·c − b²;  stop if |det| ≤ DBL_EPSILON²
//!         cN = f32(cI + [c·bb1 − b·bb2, −b·bb1 + a·bb2] / det);  err = |cN − cI|² (f32)
//!         stop (keeping cI) if cN is outside [0, cols) × [0, rows);  cI = cN
//!     until ++iter ≥ max_iters or err ≤ eps2
//!     if |cI.x − cT.x| > w or |cI.y − cT.y| > h: cI = cT      (did not converge near the start)
//! ```
//!
//! (px, py) is the pixel's offset from the window centre. The equations solve, in the least-squares sense, for the
//! point q such that every gradient in the window is orthogonal to the vector from q to its pixel.
//!
//! Border: the patch replicates the image border (as `getRectSubPix`), so corners within a window of the edge are
//! refined from clamped samples; the point may not leave the image.
//!
//! Matches `cv2.cornerSubPix` to **max ≤ 2e-3 px, median ≤ 1e-4 px** (the project tolerance). Measured against
//! opencv-python-headless 5.1.0.95 on camera, coins and motorcycle (grey), 500 GFTT corners (quality 0.01,
//! distance 7) as found and perturbed by ±1.5 px, u8 and f32 input, windows 3, 5, 11, zero zones −1, 1, 3
//! (60 runs, 30,000 corners): median |Δ| = 0 (bit-identical), worst |Δ| = 6.1e-5 px. That is because the patch
//! sampler reproduces the wheel's IPP `getRectSubPix` rounding (see `subpix_window`); the residual comes from the
//! few border pixels whose IPP rounding is not reproduced.
//!
//! Deliberate differences from OpenCV:
//! * Every corner is validated before any is moved: a bad corner returns an error and leaves the slice untouched
//!   (OpenCV throws half-way, after refining the corners before it).
//! * Criteria that OpenCV's `TermCriteria::isValid` rejects are errors here (`max_count == Some(0)`, a negative or
//!   non-finite epsilon, neither criterion set); OpenCV silently clamps them.
//!
//! Fast path: the patch is interpolated eight columns at a time (`f32x8`) from a staged block, and the sums run
//! four columns at a time (`f64x4`) over a zero-padded mask; the per-pixel values are bit-identical to the oracle,
//! only the `f64` summation order differs. Corners are refined in parallel on the current rayon pool; each corner
//! is independent, so the result does not depend on the thread count.

use crate::error::{Error, Result, check_finite};
use crate::features::CornerInput;
use crate::features::subpix_window::{
    Scratch, Sums, Window, accumulate_scalar, accumulate_wide, sample_scalar, sample_wide,
};
use crate::simd::{self, SimdLevel};
use crate::{ImageView, TermCriteria};
use rayon::prelude::*;

const WHAT: &str = "corner_sub_pix";

/// OpenCV's cap on the iteration count.
const MAX_ITERS: u32 = 100;

/// Corners per parallel task.
const CHUNK: usize = 16;

/// Parameters of [`corner_sub_pix`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SubPixParams {
    /// Half of the search window, (w, h): the window is (2w+1)×(2h+1) (default (5, 5)).
    pub win_size: (usize, usize),
    /// Half of the dead zone in the middle, or (-1, -1) for none (default).
    pub zero_zone: (i32, i32),
    /// Stop after `max_count` iterations or when the step is below `epsilon` (default 30, 0.01).
    pub criteria: TermCriteria,
}

impl Default for SubPixParams {
    fn default() -> Self {
        SubPixParams { win_size: (5, 5), zero_zone: (-1, -1), criteria: TermCriteria::new(30, 0.01) }
    }
}

/// OpenCV `cornerSubPix(image, corners, winSize, zeroZone, criteria)`: refines `corners` in place.
///
/// `win_size` is OpenCV's `winSize` (half-sizes); `max_count` above 100 is capped at 100 as in OpenCV.
///
/// Errors: [`Error::EmptyImage`]; [`Error::InvalidParameter`] for a zero half-size or invalid criteria;
/// [`Error::ImageTooSmall`] unless the image is at least (2w+5)×(2h+5); [`Error::NonFinite`] for a NaN/infinite
/// coordinate or epsilon; [`Error::PointOutside`] for a corner outside `[0, width) × [0, height)`. On error the
/// corners are left unchanged.
///
/// ```
/// use peregrine_kernels::{Image, features::{corner_sub_pix, SubPixParams}};
/// // A blurred checkerboard X-corner whose true position is (20.3, 20.6).
/// let img = Image::from_fn(40, 40, |x, y| {
///     128.0 + 100.0 * ((x as f32 - 20.3) / 2.0).tanh() * ((y as f32 - 20.6) / 2.0).tanh()
/// });
/// let mut pts = [glam::Vec2::new(21.0, 21.0)];
/// corner_sub_pix(img.view(), &mut pts, &SubPixParams::default())?;
/// assert!((pts[0] - glam::Vec2::new(20.3, 20.6)).length() < 0.05);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn corner_sub_pix<T: CornerInput>(
    src: ImageView<'_, T>,
    corners: &mut [glam::Vec2],
    params: &SubPixParams,
) -> Result<()> {
    let (max_iters, eps2) = check(src, corners, params)?;
    if corners.is_empty() {
        return Ok(());
    }
    let (w, h) = params.win_size;
    let win = Window::new(w, h, params.zero_zone);
    let level = simd::level();
    let run = |chunk: &mut [glam::Vec2]| {
        let mut scratch = Scratch::new(&win);
        let mut patch = Vec::new();
        for p in chunk {
            *p = match level {
                SimdLevel::Scalar => refine_scalar(src, &win, *p, max_iters, eps2, &mut patch),
                SimdLevel::Wide => refine_wide(src, &win, *p, max_iters, eps2, &mut scratch),
            };
        }
    };
    if rayon::current_num_threads() <= 1 || corners.len() <= CHUNK {
        run(corners);
    } else {
        corners.par_chunks_mut(CHUNK).for_each(run);
    }
    Ok(())
}

/// Validates the call and returns (max_iters, eps²).
fn check<T: CornerInput>(src: ImageView<'_, T>, corners: &[glam::Vec2], params: &SubPixParams) -> Result<(u32, f64)> {
    src.require_non_empty(WHAT)?;
    let (w, h) = params.win_size;
    if w == 0 || h == 0 {
        return Err(Error::invalid(WHAT, "win_size", format!("({w}, {h})"), "half-sizes must be at least 1"));
    }
    let min_width = w.saturating_mul(2).saturating_add(5);
    let min_height = h.saturating_mul(2).saturating_add(5);
    if src.width() < min_width || src.height() < min_height {
        return Err(Error::ImageTooSmall {
            what: WHAT,
            width: src.width(),
            height: src.height(),
            min_width,
            min_height,
        });
    }
    let crit = params.criteria;
    let max_iters = match crit.max_count {
        Some(0) => {
            return Err(Error::invalid(WHAT, "criteria.max_count", 0, "must be at least 1"));
        }
        Some(n) => n.min(MAX_ITERS),
        None => MAX_ITERS,
    };
    let eps2 = match crit.epsilon {
        Some(e) => {
            check_finite(WHAT, "criteria.epsilon", e)?;
            if e < 0.0 {
                return Err(Error::invalid(WHAT, "criteria.epsilon", e, "must be ≥ 0"));
            }
            e * e
        }
        None if crit.max_count.is_none() => {
            return Err(Error::invalid(WHAT, "criteria", "(none, none)", "set max_count, epsilon or both"));
        }
        None => 0.0,
    };
    let (cols, rows) = (src.width() as f32, src.height() as f32);
    for (index, p) in corners.iter().enumerate() {
        for (axis, v) in [("x", p.x), ("y", p.y)] {
            if !v.is_finite() {
                let name = format!("corners[{index}].{axis}");
                return Err(Error::NonFinite { what: WHAT, name, value: f64::from(v) });
            }
        }
        if !contains(*p, cols, rows) {
            return Err(Error::PointOutside {
                what: WHAT,
                index,
                x: f64::from(p.x),
                y: f64::from(p.y),
                width: src.width(),
                height: src.height(),
            });
        }
    }
    Ok((max_iters, eps2))
}

/// OpenCV's `Rect(0, 0, cols, rows).contains(p)` on a float point: `0 ≤ x < cols && 0 ≤ y < rows` (checked with
/// cv2: x = −0.4 is refused, x = cols − 0.4 accepted).
#[inline]
fn contains(p: glam::Vec2, cols: f32, rows: f32) -> bool {
    p.x >= 0.0 && p.x < cols && p.y >= 0.0 && p.y < rows
}

/// One Newton-like step from the sums, or `None` when the system is singular. Same operation order as OpenCV.
#[inline]
fn step(c_i: glam::Vec2, s: &Sums) -> Option<glam::Vec2> {
    let det = s.a * s.c - s.b * s.b;
    if det.abs() <= f64::EPSILON * f64::EPSILON {
        return None;
    }
    let scale = 1.0 / det;
    let x = (f64::from(c_i.x) + s.c * scale * s.bb1 - s.b * scale * s.bb2) as f32;
    let y = (f64::from(c_i.y) - s.b * scale * s.bb1 + s.a * scale * s.bb2) as f32;
    Some(glam::Vec2::new(x, y))
}

/// The iteration of one corner, generic over how a patch's sums are computed.
#[inline]
fn iterate(
    c_t: glam::Vec2,
    win: &Window,
    (cols, rows): (f32, f32),
    max_iters: u32,
    eps2: f64,
    mut sums_at: impl FnMut(glam::Vec2) -> Sums,
) -> glam::Vec2 {
    let mut c_i = c_t;
    let mut iter = 0;
    while let Some(c_n) = step(c_i, &sums_at(c_i)) {
        let (dx, dy) = (c_n.x - c_i.x, c_n.y - c_i.y);
        let err = f64::from(dx * dx + dy * dy);
        if !contains(c_n, cols, rows) {
            break;
        }
        c_i = c_n;
        iter += 1;
        if iter >= max_iters || err <= eps2 {
            break;
        }
    }
    if (c_i.x - c_t.x).abs() > win.w as f32 || (c_i.y - c_t.y).abs() > win.h as f32 {
        c_i = c_t;
    }
    c_i
}

/// Scalar oracle for one corner.
fn refine_scalar<T: CornerInput>(
    src: ImageView<'_, T>,
    win: &Window,
    c_t: glam::Vec2,
    max_iters: u32,
    eps2: f64,
    patch: &mut Vec<f32>,
) -> glam::Vec2 {
    let (pw, ph) = win.patch_size();
    patch.resize(pw * ph, 0.0);
    let size = (src.width() as f32, src.height() as f32);
    iterate(c_t, win, size, max_iters, eps2, |c| {
        sample_scalar(src, c.x, c.y, (pw, ph), patch, pw);
        accumulate_scalar(win, patch)
    })
}

/// Fast path for one corner.
fn refine_wide<T: CornerInput>(
    src: ImageView<'_, T>,
    win: &Window,
    c_t: glam::Vec2,
    max_iters: u32,
    eps2: f64,
    scratch: &mut Scratch,
) -> glam::Vec2 {
    let size = (src.width() as f32, src.height() as f32);
    iterate(c_t, win, size, max_iters, eps2, |c| {
        sample_wide(src, win, c.x, c.y, scratch);
        accumulate_wide(win, &scratch.patch)
    })
}

/// Test hook: refines with an explicit implementation level.
#[cfg(test)]
pub(crate) fn corner_sub_pix_with<T: CornerInput>(
    level: SimdLevel,
    src: ImageView<'_, T>,
    corners: &mut [glam::Vec2],
    params: &SubPixParams,
) -> Result<()> {
    let (max_iters, eps2) = check(src, corners, params)?;
    let win = Window::new(params.win_size.0, params.win_size.1, params.zero_zone);
    let mut scratch = Scratch::new(&win);
    let mut patch = Vec::new();
    for p in corners.iter_mut() {
        *p = match level {
            SimdLevel::Scalar => refine_scalar(src, &win, *p, max_iters, eps2, &mut patch),
            SimdLevel::Wide => refine_wide(src, &win, *p, max_iters, eps2, &mut scratch),
        };
    }
    Ok(())
}
