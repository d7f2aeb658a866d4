//! Block-matching stereo (OpenCV `cv::StereoBM`, `modules/stereo/src/stereobm.cpp`), bit-exact.
//!
//! ```text
//! L', R' = prefilter(L), prefilter(R)                 XSOBEL (default) or NORMALIZED_RESPONSE, values 0..2·cap
//! for every pixel of the valid ROI, for d in 0..ndisp:  SAD of the block_size² window, L'(x) vs R'(x - disp(d))
//!     disp(d) = ndisp - 1 - d + min_disparity
//!     winner with texture, uniqueness and sub-pixel rules (see `matching`)  -> int16, 4 fractional bits
//! disp12_max_diff >= 0: validate_disparity(disp, cost, ...) per row      (left–right check from the cost)
//! everything outside the valid ROI = invalid = (min_disparity - 1)·16
//! speckle_window_size > 0: filter_speckles(disp, invalid, window, speckle_range)   (range raw, in 1/16 px)
//! ```
//!
//! **Tolerance: exact** against cv2.StereoBM 5.1 (goldens `stereo_bm/*`: sizes 97×61 to 371×250, odd sizes, every
//! parameter swept). Rows are processed in parallel bands that read real neighbour rows, so the result does not
//! depend on the thread count (as OpenCV's stripes).
//!
//! Deliberate differences from OpenCV, all in cases where OpenCV's own output is undefined:
//! * `disp12_max_diff >= 0` with `pre_filter_cap > 31` or `block_size > 21`: OpenCV's non-"shorts" path writes
//!   32-bit costs into its 16-bit cost buffer (overlapping, partly uninitialised, thread-order dependent), so its
//!   left–right check reads garbage; we use the true costs.
//! * `min_disparity > 0`: OpenCV writes the last `min_disparity` columns of each row past the row's end, into the
//!   start of the next row; only the spill of the last valid row survives (into row H - block/2, columns
//!   0..min_disparity) when stripes run in order. We reproduce that sequential result.
//! * An empty valid ROI (images narrower than the disparity range plus the block) is an error here; OpenCV returns
//!   an uninitialised map.
//! * A NORMALIZED_RESPONSE window larger than the image replicates the border rows/columns (OpenCV reads outside).

mod matching;
mod prefilter;
#[cfg(all(target_arch = "x86_64", target_feature = "avx2", not(target_feature = "avx512bw")))]
mod z256;
#[cfg(all(target_arch = "x86_64", target_feature = "avx512bw"))]
mod z512;

use peregrine_kernels::{Image, ImageView};

use crate::postprocess::{filter_speckles, validate_disparity_impl};
use crate::{Error, Result};

/// StereoBM's prefilter (OpenCV `PREFILTER_NORMALIZED_RESPONSE` = 0, `PREFILTER_XSOBEL` = 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PreFilterType {
    /// Normalised response: centre-weighted Laplacian-like value minus the local mean (window `pre_filter_size`).
    NormalizedResponse,
    /// Horizontal Sobel, clipped to ±`pre_filter_cap` (OpenCV's default).
    XSobel,
}

/// All of StereoBM's parameters; `Default` is OpenCV's `StereoBM::create()` (64 disparities, block 21).
#[derive(Debug, Clone, PartialEq)]
pub struct StereoBmParams {
    /// Smallest disparity searched (OpenCV `minDisparity`, default 0).
    pub min_disparity: i32,
    /// Number of disparities, a positive multiple of 16 (`numDisparities`, default 64).
    pub num_disparities: i32,
    /// Matching window side, odd, 5..=255 and smaller than both image sides (`blockSize`, default 21).
    pub block_size: i32,
    /// Prefilter (`preFilterType`, default XSOBEL).
    pub pre_filter_type: PreFilterType,
    /// NORMALIZED_RESPONSE window, odd, 5..=255 (`preFilterSize`, default 9; checked for both types as OpenCV).
    pub pre_filter_size: i32,
    /// Prefilter clip, 1..=63 (`preFilterCap`, default 31).
    pub pre_filter_cap: i32,
    /// Minimum Σ|L' − cap| over the window (`textureThreshold`, default 10).
    pub texture_threshold: i32,
    /// Uniqueness margin in percent (`uniquenessRatio`, default 15; 0 disables).
    pub uniqueness_ratio: i32,
    /// Largest speckle region removed, in pixels (`speckleWindowSize`, default 0 = off).
    pub speckle_window_size: i32,
    /// Largest difference inside a region, in 1/16 px for BM (`speckleRange`, default 0).
    pub speckle_range: i32,
    /// Left–right check tolerance in pixels (`disp12MaxDiff`, default −1 = off).
    pub disp12_max_diff: i32,
}

impl Default for StereoBmParams {
    fn default() -> Self {
        StereoBmParams {
            min_disparity: 0,
            num_disparities: 64,
            block_size: 21,
            pre_filter_type: PreFilterType::XSobel,
            pre_filter_size: 9,
            pre_filter_cap: 31,
            texture_threshold: 10,
            uniqueness_ratio: 15,
            speckle_window_size: 0,
            speckle_range: 0,
            disp12_max_diff: -1,
        }
    }
}

impl StereoBmParams {
    /// OpenCV's "shorts" path: 16-bit sums and a 16-bit cost map.
    fn use_shorts(&self) -> bool {
        self.pre_filter_cap <= 31 && self.block_size <= 21
    }
    /// The invalid disparity value, `(min_disparity − 1)·16`.
    pub fn invalid_value(&self) -> i16 {
        ((self.min_disparity - 1) * 16) as i16
    }
}

/// A rectangle `x, y, width, height` in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Roi {
    /// Left column.
    pub x: usize,
    /// Top row.
    pub y: usize,
    /// Width.
    pub width: usize,
    /// Height.
    pub height: usize,
}

/// OpenCV's `getValidDisparityROI` for two full images: the pixels where the whole window and the whole disparity
/// range fit. `None` when empty.
pub fn valid_disparity_roi(
    width: usize,
    height: usize,
    min_disparity: i32,
    num_disparities: i32,
    block_size: i32,
) -> Option<Roi> {
    let sw2 = i64::from(block_size / 2);
    let max_d = i64::from(min_disparity) + i64::from(num_disparities) - 1;
    let xmin = max_d.max(0) + sw2;
    let xmax = width as i64 - sw2;
    let ymin = sw2;
    let ymax = height as i64 - sw2;
    (xmax > xmin && ymax > ymin).then(|| Roi {
        x: xmin as usize,
        y: ymin as usize,
        width: (xmax - xmin) as usize,
        height: (ymax - ymin) as usize,
    })
}

fn bad(name: &'static str, value: i32, reason: &'static str) -> Error {
    Error::InvalidParameter { what: "stereo_bm", name, value: value.to_string(), reason }
}

/// Block-matching disparity of a rectified pair (OpenCV `StereoBM::compute`, int16 output with 4 fractional bits).
///
/// Invalid pixels hold `(min_disparity − 1)·16`. Errors: images of different sizes or empty; parameters outside
/// OpenCV's ranges; images too narrow for the disparity range plus the block (empty valid ROI).
///
/// ```
/// use peregrine_kernels::Image;
/// use peregrine_stereo::bm::{stereo_bm, StereoBmParams};
/// let left = Image::<u8>::from_fn(96, 48, |x, y| ((x * 37 + y * 11) % 251) as u8);
/// let right = Image::<u8>::from_fn(96, 48, |x, y| (((x + 4) * 37 + y * 11) % 251) as u8);
/// let p = StereoBmParams { num_disparities: 16, block_size: 9, ..Default::default() };
/// let disp = stereo_bm(left.view(), right.view(), &p).unwrap();
/// assert_eq!(disp.size(), (96, 48));
/// ```
#[must_use = "returns the disparity map"]
pub fn stereo_bm(left: ImageView<'_, u8>, right: ImageView<'_, u8>, p: &StereoBmParams) -> Result<Image<i16>> {
    stereo_bm_bands(left, right, p, rayon::current_num_threads() * 2)
}

/// [`stereo_bm`] with an explicit number of row bands (the result does not depend on it; tests use it).
pub fn stereo_bm_bands(
    left: ImageView<'_, u8>,
    right: ImageView<'_, u8>,
    p: &StereoBmParams,
    bands: usize,
) -> Result<Image<i16>> {
    compute_impl(left, right, p, bands, true)
}

/// [`stereo_bm_bands`], with `simd = false` forcing the portable row pass (tests compare the two).
fn compute_impl(
    left: ImageView<'_, u8>,
    right: ImageView<'_, u8>,
    p: &StereoBmParams,
    bands: usize,
    simd: bool,
) -> Result<Image<i16>> {
    left.require_non_empty("stereo_bm")?;
    right.require_non_empty("stereo_bm")?;
    if left.size() != right.size() {
        return Err(peregrine_kernels::Error::SizeMismatch {
            what: "stereo_bm",
            expected: left.size(),
            got: right.size(),
        }
        .into());
    }
    let (w, h) = left.size();
    if p.pre_filter_size < 5 || p.pre_filter_size > 255 || p.pre_filter_size % 2 == 0 {
        return Err(bad("pre_filter_size", p.pre_filter_size, "must be odd and within 5..=255"));
    }
    if p.pre_filter_cap < 1 || p.pre_filter_cap > 63 {
        return Err(bad("pre_filter_cap", p.pre_filter_cap, "must be within 1..=63"));
    }
    if p.block_size < 5 || p.block_size > 255 || p.block_size % 2 == 0 || p.block_size as usize >= w.min(h) {
        return Err(bad(
            "block_size",
            p.block_size,
            "must be odd, within 5..=255 and smaller than the image width and height",
        ));
    }
    if p.num_disparities <= 0 || p.num_disparities % 16 != 0 {
        return Err(bad("num_disparities", p.num_disparities, "must be a positive multiple of 16"));
    }
    if p.texture_threshold < 0 {
        return Err(bad("texture_threshold", p.texture_threshold, "must be non-negative"));
    }
    if p.uniqueness_ratio < 0 {
        return Err(bad("uniqueness_ratio", p.uniqueness_ratio, "must be non-negative"));
    }
    if p.min_disparity.checked_add(p.num_disparities).is_none_or(|m| !(-2000..=2000).contains(&m)) {
        return Err(bad("min_disparity", p.min_disparity, "min_disparity + num_disparities must be within ±2000"));
    }
    let invalid = p.invalid_value();
    let nd = p.num_disparities as usize;
    let max_d = i64::from(p.min_disparity) + nd as i64 - 1;
    let lofs = max_d.max(0) as usize;
    let rofs = (-max_d.min(0)) as usize;
    let width1 = w as i64 - rofs as i64 - nd as i64 + 1;
    let roi = valid_disparity_roi(w, h, p.min_disparity, p.num_disparities, p.block_size);
    let roi = match roi {
        Some(r) if lofs < w && rofs < w && width1 >= 1 => r,
        _ => {
            return Err(Error::InvalidParameter {
                what: "stereo_bm",
                name: "num_disparities",
                value: format!(
                    "{} (min_disparity {}, block {}, image {w}×{h})",
                    p.num_disparities, p.min_disparity, p.block_size
                ),
                reason: "the image is too narrow for the disparity range plus the block: no valid pixel",
            });
        }
    };
    let pack = |v: ImageView<'_, u8>| {
        let mut out = Vec::with_capacity(w * h);
        for row in v.rows() {
            out.extend_from_slice(row);
        }
        out
    };
    let (l0, r0) = (pack(left), pack(right));
    let cap = p.pre_filter_cap;
    let pf = |src: &[u8]| {
        let mut dst = vec![0u8; w * h];
        match p.pre_filter_type {
            PreFilterType::XSobel => prefilter::xsobel(src, w, h, cap, &mut dst),
            PreFilterType::NormalizedResponse => {
                prefilter::normalized(src, w, h, p.pre_filter_size as usize, cap, &mut dst)
            }
        }
        dst
    };
    let (lp, rp) = rayon::join(|| pf(&l0), || pf(&r0));
    let g = matching::Geometry {
        w,
        h,
        ndisp: nd,
        min_disp: p.min_disparity,
        w2: (p.block_size / 2) as usize,
        lofs,
        rofs,
        width1: width1 as usize,
        cap,
        texture_threshold: p.texture_threshold,
        uniqueness_ratio: p.uniqueness_ratio,
        y0: roi.y,
        y1: roi.y + roi.height,
        need_cost: p.disp12_max_diff >= 0,
        simd,
    };
    let (rows_d, rows_c) = if p.use_shorts() {
        matching::compute::<u16>(&g, &lp, &rp, invalid, bands)
    } else {
        matching::compute::<i32>(&g, &lp, &rp, invalid, bands)
    };
    let ew = g.ext_width();
    let mut out = Image::<i16>::filled(w, h, invalid);
    for (i, y) in (g.y0..g.y1).enumerate() {
        let drow = &rows_d[i * ew..(i + 1) * ew];
        let cw = g.cost_width();
        let crow = &rows_c[i * cw..(i + 1) * cw];
        let orow = out.row_mut(y);
        orow.copy_from_slice(&drow[..w]);
        if p.disp12_max_diff >= 0 {
            validate_disparity_impl(orow, crow, invalid, p.min_disparity, p.num_disparities, p.disp12_max_diff);
        }
        orow[..roi.x].fill(invalid);
        orow[roi.x + roi.width..].fill(invalid);
    }
    // OpenCV's spill past the row end (min_disparity > 0) of the last valid row into the next row.
    if ew > w && g.y1 < h {
        let i = g.y1 - g.y0 - 1;
        let spill = rows_d[i * ew + w..(i + 1) * ew].to_vec();
        out.row_mut(g.y1)[..spill.len()].copy_from_slice(&spill);
    }
    if p.speckle_window_size > 0 && p.speckle_range >= 0 {
        filter_speckles(&mut out.view_mut(), invalid, p.speckle_window_size as usize, p.speckle_range)?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests;
