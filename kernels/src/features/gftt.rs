//! Good features to track, matching OpenCV 5.1 `goodFeaturesToTrack` corner for corner and in the same order.
//!
//! ```text
//! eig   = use_harris ? corner_harris(src, block, gradient_size, k) : corner_min_eigen_val(src, block, gradient_size)
//!         (border reflect-101, as OpenCV)
//! max   = max of eig over the mask (0 if the mask is empty)
//! thr   = f32(max · quality_level)                              (OpenCV's threshold() casts to float)
//! cands = pixels 1 <= x < w−1, 1 <= y < h−1 with t(eig) != 0, t(eig) == dilate3×3(t(eig)), mask != 0,
//!         where t(v) = v > thr ? v : 0                          (THRESH_TOZERO: strictly greater)
//! sort cands by value descending, ties by descending raster index (OpenCV's pointer order)
//! if min_distance >= 1:  grid of cells cvRound(min_distance); keep a candidate unless a kept corner in the
//!                        3×3 neighbouring cells has dx² + dy² < min_distance² (dx, dy in f32, as OpenCV)
//! else:                  keep every candidate
//! stop after max_corners kept (0 = no limit)
//! ```
//!
//! Tolerance against OpenCV: the same corners in the same order. A difference can only come from the response map
//! (≤ 1e-5·max|R|, see [`crate::features::corner`]): two candidates whose responses differ by less than that may
//! swap places, and a candidate within that of `thr` or of a neighbour's value may appear or vanish. Measured on
//! skimage's motorcycle (grey, INTER_AREA): 640×480, five settings (min-eig/Harris, mask, min distance 0/4.5/7/10,
//! max corners 0/300/500): identical lists. 1920×1080: identical for max 500/md 7 and Harris max 300; with no limit
//! the same sets came out with 22, 2 and 2 adjacent entries swapped, all near-ties (|Δ| ≤ 3.4e-8·max|R| in cv2's
//! own map, or exactly equal there and broken by address).
//!
//! Fast path: the threshold, dilate and candidate test are one SIMD pass over bands of rows in parallel
//! (`gftt_nms.rs`), then one sort with a total order (so no stability question arises), then the grid walk.
//! Differences from OpenCV, on purpose: an empty image, `quality_level <= 0`, a negative or non-finite
//! `min_distance`, a non-finite `k` or `max_corners < 0` are errors (OpenCV asserts, returns nothing, or — for an
//! infinite `min_distance` — crashes).

use super::gftt_nms;
use crate::error::check_finite;
use crate::features::{CornerInput, corner_harris, corner_min_eigen_val};
use crate::simd::{self, SimdLevel};
use crate::{Border, Error, ImageView, Result};

/// Parameters of [`good_features_to_track`]; defaults are OpenCV's `GFTTDetector::create()` defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GfttParams {
    /// Maximum corners returned, strongest first; 0 means no limit (default 1000). Negative is an error.
    pub max_corners: i32,
    /// Corners weaker than `quality_level · max response` are dropped (default 0.01).
    pub quality_level: f64,
    /// Minimum Euclidean distance between returned corners (default 1).
    pub min_distance: f64,
    /// Neighbourhood for the covariance sums (default 3).
    pub block_size: usize,
    /// Sobel aperture for the gradients (default 3).
    pub gradient_size: i32,
    /// Harris response instead of the minimum eigenvalue (default false).
    pub use_harris: bool,
    /// Harris free parameter (default 0.04).
    pub k: f64,
}

impl Default for GfttParams {
    fn default() -> Self {
        GfttParams {
            max_corners: 1000,
            quality_level: 0.01,
            min_distance: 1.0,
            block_size: 3,
            gradient_size: 3,
            use_harris: false,
            k: 0.04,
        }
    }
}

/// A detected corner: integer pixel position (as f32, as OpenCV returns) and its response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corner {
    /// Column.
    pub x: f32,
    /// Row.
    pub y: f32,
    /// Response (min eigenvalue or Harris) at the corner.
    pub response: f32,
}

fn check_selection(what: &'static str, params: &GfttParams) -> Result<()> {
    if params.max_corners < 0 {
        return Err(Error::invalid(what, "max_corners", params.max_corners, "must be >= 0 (0 = no limit)"));
    }
    check_finite(what, "quality_level", params.quality_level)?;
    if params.quality_level <= 0.0 {
        return Err(Error::invalid(what, "quality_level", params.quality_level, "must be > 0"));
    }
    check_finite(what, "min_distance", params.min_distance)?;
    if params.min_distance < 0.0 {
        return Err(Error::invalid(what, "min_distance", params.min_distance, "must be >= 0"));
    }
    Ok(())
}

fn check_mask(what: &'static str, size: (usize, usize), mask: Option<ImageView<'_, u8>>) -> Result<()> {
    match mask {
        Some(m) if m.size() != size => Err(Error::SizeMismatch { what, expected: size, got: m.size() }),
        _ => Ok(()),
    }
}

/// OpenCV `goodFeaturesToTrack(image, maxCorners, qualityLevel, minDistance, mask, blockSize, gradientSize,
/// useHarrisDetector, k)`.
///
/// Returns the corners strongest first (see the module doc). `mask`, if given, must have the image's size; only
/// pixels where it is non-zero are considered (and only they count for the maximum response).
///
/// ```
/// use peregrine_kernels::{Image, features::{good_features_to_track, GfttParams}};
/// let img = Image::from_fn(32, 32, |x, y| if (8..24).contains(&x) && (8..24).contains(&y) { 200u8 } else { 20 });
/// let c = good_features_to_track(img.view(), None, &GfttParams { max_corners: 4, min_distance: 5.0, ..Default::default() })?;
/// assert_eq!(c.len(), 4);
/// assert!(c.iter().all(|p| (p.x - 7.5).abs() < 2.0 || (p.x - 23.5).abs() < 2.0));
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn good_features_to_track<T: CornerInput>(
    src: ImageView<'_, T>,
    mask: Option<ImageView<'_, u8>>,
    params: &GfttParams,
) -> Result<Vec<Corner>> {
    const WHAT: &str = "good_features_to_track";
    src.require_non_empty(WHAT)?;
    check_selection(WHAT, params)?;
    check_finite(WHAT, "k", params.k)?;
    check_mask(WHAT, src.size(), mask)?;
    let eig = if params.use_harris {
        corner_harris(src, params.block_size, params.gradient_size, params.k, Border::Reflect101)?
    } else {
        corner_min_eigen_val(src, params.block_size, params.gradient_size, Border::Reflect101)?
    };
    select_corners(eig.view(), mask, params)
}

/// The selection half of [`good_features_to_track`], on a response map computed elsewhere.
///
/// Uses `max_corners`, `quality_level` and `min_distance` of `params` (the others are ignored).
///
/// ```
/// use peregrine_kernels::{Image, features::{select_corners, GfttParams}};
/// let mut r = Image::<f32>::new(8, 8);
/// r.row_mut(2)[3] = 5.0;
/// r.row_mut(5)[5] = 7.0;
/// let c = select_corners(r.view(), None, &GfttParams::default())?;
/// assert_eq!(c.iter().map(|p| (p.x, p.y)).collect::<Vec<_>>(), [(5.0, 5.0), (3.0, 2.0)]);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn select_corners(
    response: ImageView<'_, f32>,
    mask: Option<ImageView<'_, u8>>,
    params: &GfttParams,
) -> Result<Vec<Corner>> {
    const WHAT: &str = "select_corners";
    response.require_non_empty(WHAT)?;
    check_selection(WHAT, params)?;
    check_mask(WHAT, response.size(), mask)?;
    let max = max_over_mask(response, mask);
    let thr = (f64::from(max) * params.quality_level) as f32;
    let mut cands = match simd::level() {
        SimdLevel::Scalar => gftt_nms::candidates_scalar(response, mask, thr),
        SimdLevel::Wide => gftt_nms::candidates_fast(response, mask, thr),
    };
    sort_candidates(&mut cands);
    Ok(pick(&cands, response.size(), params))
}

/// Max of the response where the mask is set; 0 when no pixel is (as `minMaxLoc`). NaNs are skipped.
fn max_over_mask(e: ImageView<'_, f32>, mask: Option<ImageView<'_, u8>>) -> f32 {
    use wide::f32x8;
    let mut best = f32::NEG_INFINITY;
    let mut seen = false;
    for y in 0..e.height() {
        let row = e.row(y);
        match mask {
            None => {
                // Lane-wise `v > m ? v : m` (NaN never wins), and a lane-wise "some value is not NaN".
                let mut m = f32x8::splat(f32::NEG_INFINITY);
                let mut ok = f32x8::splat(0.0).simd_ne(f32x8::splat(0.0));
                let mut chunks = row.chunks_exact(8);
                for c in &mut chunks {
                    let a: [f32; 8] = c.try_into().expect("8");
                    let v = f32x8::from(a);
                    m = v.simd_gt(m).select(v, m);
                    ok |= v.simd_eq(v);
                }
                seen |= ok.any();
                for &v in &m.to_array() {
                    if v > best {
                        best = v;
                    }
                }
                for &v in chunks.remainder() {
                    seen |= !v.is_nan();
                    if v > best {
                        best = v;
                    }
                }
            }
            Some(mk) => {
                for (&v, &k) in row.iter().zip(mk.row(y)) {
                    if k != 0 && !v.is_nan() {
                        seen = true;
                        if v > best {
                            best = v;
                        }
                    }
                }
            }
        }
    }
    if seen { best } else { 0.0 }
}

/// Value descending, then raster index descending: a total order, so the result is deterministic.
fn sort_candidates(c: &mut [(f32, usize)]) {
    let cmp = |a: &(f32, usize), b: &(f32, usize)| b.0.total_cmp(&a.0).then(b.1.cmp(&a.1));
    if crate::par::threads() > 1 && c.len() > 1 << 14 {
        use rayon::slice::ParallelSliceMut;
        c.par_sort_unstable_by(cmp);
    } else {
        c.sort_unstable_by(cmp);
    }
}

/// The grid walk over sorted candidates.
fn pick(cands: &[(f32, usize)], (w, h): (usize, usize), params: &GfttParams) -> Vec<Corner> {
    let limit = if params.max_corners > 0 { params.max_corners as usize } else { usize::MAX };
    let mut out = Vec::with_capacity(cands.len().min(limit));
    let to_xy = |i: usize| (i % w, i / w);
    if params.min_distance < 1.0 {
        for &(v, i) in cands.iter().take(limit) {
            let (x, y) = to_xy(i);
            out.push(Corner { x: x as f32, y: y as f32, response: v });
        }
        return out;
    }
    // A cell at least as large as the image gives the same single-cell grid, so clamping changes nothing.
    let cell = (params.min_distance.round_ties_even() as usize).clamp(1, w.max(h));
    let (gw, gh) = (w.div_ceil(cell), h.div_ceil(cell));
    let mut grid: Vec<Vec<(f32, f32)>> = vec![Vec::new(); gw * gh];
    let md2 = params.min_distance * params.min_distance;
    for &(v, i) in cands {
        let (x, y) = to_xy(i);
        let (cx, cy) = (x / cell, y / cell);
        let (fx, fy) = (x as f32, y as f32);
        let mut good = true;
        'scan: for yy in cy.saturating_sub(1)..=(cy + 1).min(gh - 1) {
            for xx in cx.saturating_sub(1)..=(cx + 1).min(gw - 1) {
                for &(px, py) in &grid[yy * gw + xx] {
                    let (dx, dy) = (fx - px, fy - py);
                    if f64::from(dx * dx + dy * dy) < md2 {
                        good = false;
                        break 'scan;
                    }
                }
            }
        }
        if good {
            grid[cy * gw + cx].push((fx, fy));
            out.push(Corner { x: fx, y: fy, response: v });
            if out.len() == limit {
                break;
            }
        }
    }
    out
}

#[cfg(test)]
#[path = "gftt_tests.rs"]
mod tests;
