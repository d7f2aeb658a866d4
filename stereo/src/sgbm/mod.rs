//! Semi-global block matching, bit-exact with OpenCV 5.1's `cv::StereoSGBM` (modes SGBM and 3WAY).
//!
//! ```text
//! for each row y (3WAY: within each of 4 fixed row stripes, started afresh `overlap` rows early):
//!     pix(x, d)  = BT(xsobel clipped to ±ftzero) + BT(raw intensity) >> 2        (cost.rs)
//!     C(x, d)    = P2 + Σ_block pix                                             (box, replicated borders)
//!     L_r(x, d)  = C + min(L_r(prev, d), L_r(prev, d±1) + P1, min_k L_r(prev, k) + P2) − (min_k L_r(prev, k) + P2)
//!     S(x, d)    = Σ_r L_r   (SGBM: left, up-left, up, up-right, right; 3WAY: left, up, right)
//!     d*         = argmin_d S, rejected by the uniqueness test, refined by a parabola, checked left-right
//! disp = medianBlur3x3(disp);  filter_speckles(disp, (minD − 1)·16, speckle_window_size, 16·speckle_range)
//! ```
//!
//! Everything is int16 with OpenCV's saturating vector arithmetic and in OpenCV's operation order, so the output
//! (int16, 4 fractional bits, invalid = (minDisparity − 1)·16) is equal to `cv2.StereoSGBM.compute` bit for bit
//! (tolerance: exact). The vector width only matters for the tie-breaking of 3WAY's argmin, which follows
//! OpenCV's 8-lane (SSE) build; we compute with 16 lanes and reproduce the 8-lane rule.
//!
//! Effective parameters, as OpenCV derives them: `ftzero = max(pre_filter_cap, 15) | 1`; `P1 = P1 > 0 ? P1 : 2`;
//! `P2 = max(P2 > 0 ? P2 : 5, P1 + 1)`; uniqueness < 0 means 10; `disp12_max_diff <= 0` behaves as 1 (the
//! left-right check is always on); block size <= 0 means 5 (3WAY: 3, as OpenCV's 3WAY code reads it).
//!
//! Deliberate differences: inputs OpenCV would accept but compute garbage or crash on are refused with an error
//! (see [`StereoSgbm::validate`]); MODE_HH and MODE_HH4 are not implemented (refused).

mod cost;
mod median;
mod sgbm5;
#[cfg(test)]
mod tests;
mod three_way;

use peregrine_kernels::{Image, ImageView};

use crate::{Error, Result};

/// Which aggregation OpenCV runs (`cv::StereoSGBM::MODE_*`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SgbmMode {
    /// `MODE_SGBM` (0): 5 directions in a single pass (left, up-left, up, up-right, then right).
    #[default]
    Sgbm,
    /// `MODE_SGBM_3WAY` (2): 3 directions (left, up, right), rows split in 4 fixed stripes.
    ThreeWay,
}

/// Parameters of [`StereoSgbm`], with OpenCV's names; `Default` is `cv2.StereoSGBM.create()`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StereoSgbm {
    /// Smallest disparity searched (may be negative). Default 0.
    pub min_disparity: i32,
    /// Number of disparities, a positive multiple of 16. Default 16.
    pub num_disparities: i32,
    /// Matched block size, odd (1..=127); 0 or negative means OpenCV's internal default. Default 3.
    pub block_size: i32,
    /// Penalty for a disparity change of 1 between neighbours; <= 0 means 2. Default 0.
    pub p1: i32,
    /// Penalty for larger changes; <= 0 means 5, and it is raised to P1 + 1. Default 0.
    pub p2: i32,
    /// Left-right check tolerance in pixels; <= 0 behaves as 1. Default 0.
    pub disp12_max_diff: i32,
    /// Clip of the x-Sobel prefilter, 0..=63 (values below 15 act as 15). Default 0.
    pub pre_filter_cap: i32,
    /// Uniqueness margin in percent, < 100 (negative means 10). Default 0.
    pub uniqueness_ratio: i32,
    /// Largest speckle region (pixels) to invalidate; 0 disables speckle filtering. Default 0.
    pub speckle_window_size: i32,
    /// Largest disparity step inside a speckle region, in pixels (multiplied by 16 internally). Default 0. A
    /// negative range with speckle filtering on is refused (OpenCV would invalidate every region).
    pub speckle_range: i32,
    /// Aggregation mode. Default [`SgbmMode::Sgbm`].
    pub mode: SgbmMode,
}

impl Default for StereoSgbm {
    fn default() -> Self {
        StereoSgbm {
            min_disparity: 0,
            num_disparities: 16,
            block_size: 3,
            p1: 0,
            p2: 0,
            disp12_max_diff: 0,
            pre_filter_cap: 0,
            uniqueness_ratio: 0,
            speckle_window_size: 0,
            speckle_range: 0,
            mode: SgbmMode::Sgbm,
        }
    }
}

/// The values the algorithm actually uses, derived from [`StereoSgbm`] as OpenCV derives them.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Geometry {
    pub width: usize,
    pub height: usize,
    pub min_d: i32,
    /// Number of disparities (a multiple of 16).
    pub nd: usize,
    /// First and one-past-last column with a disparity: `max(maxD, 0)`, `width + min(minD, 0)`.
    pub min_x1: usize,
    pub max_x1: usize,
    pub width1: usize,
    pub sw2: usize,
    pub sh2: usize,
    pub ftzero: i32,
    pub p1: i32,
    pub p2: i32,
    pub uniqueness: i32,
    pub disp12: i32,
}

impl Geometry {
    pub fn invalid(&self) -> i16 {
        ((self.min_d - 1) * 16) as i16
    }
}

const WHAT: &str = "stereo_sgbm";

fn bad(name: &'static str, value: impl ToString, reason: &'static str) -> Error {
    Error::InvalidParameter { what: WHAT, name, value: value.to_string(), reason }
}

impl StereoSgbm {
    /// Checks the parameters alone (image sizes are checked by [`StereoSgbm::compute`]).
    ///
    /// Refused: `num_disparities` not a positive multiple of 16; an even block size or one above 127;
    /// `pre_filter_cap` outside 0..=63; `uniqueness_ratio` >= 100 (OpenCV's 3WAY divides by zero there); P1 or P2
    /// above 32767 (they are int16 in OpenCV); disparities whose ×16 values do not fit int16.
    pub fn validate(&self) -> Result<()> {
        if self.num_disparities <= 0 || self.num_disparities % 16 != 0 {
            return Err(bad("num_disparities", self.num_disparities, "must be a positive multiple of 16"));
        }
        if self.block_size > 0 && (self.block_size % 2 == 0 || self.block_size > 127) {
            return Err(bad("block_size", self.block_size, "must be odd and at most 127 (or <= 0 for the default)"));
        }
        if !(0..=63).contains(&self.pre_filter_cap) {
            return Err(bad("pre_filter_cap", self.pre_filter_cap, "must be in 0..=63 (0 means 15)"));
        }
        if self.uniqueness_ratio >= 100 {
            return Err(bad("uniqueness_ratio", self.uniqueness_ratio, "must be below 100"));
        }
        if self.p1 > i16::MAX as i32 || self.p2 > i16::MAX as i32 {
            return Err(bad("p1/p2", format!("{}/{}", self.p1, self.p2), "must be at most 32767"));
        }
        let max_d = self.min_disparity as i64 + self.num_disparities as i64;
        if self.min_disparity < -2047 || max_d > 2047 {
            return Err(bad(
                "min_disparity",
                self.min_disparity,
                "disparities ×16 must fit int16 (min_disparity >= -2047, min + num <= 2047)",
            ));
        }
        Ok(())
    }

    fn geometry(&self, width: usize, height: usize) -> Result<Geometry> {
        self.validate()?;
        let min_d = self.min_disparity;
        let max_d = min_d + self.num_disparities;
        let min_x1 = max_d.max(0) as i64;
        let max_x1 = width as i64 + min_d.min(0) as i64;
        let half = match self.mode {
            SgbmMode::Sgbm => (if self.block_size > 0 { self.block_size } else { 5 }) / 2,
            SgbmMode::ThreeWay => {
                if self.block_size > 0 {
                    self.block_size / 2
                } else {
                    1
                }
            }
        } as usize;
        // OpenCV reads past its cost row when fewer columns than half a block remain; we refuse such images.
        if max_x1 - min_x1 < 2 * half as i64 + 1 {
            return Err(bad(
                "num_disparities",
                format!("[{min_d}, {max_d}) on width {width}"),
                "the image is narrower than the disparity range plus the block",
            ));
        }
        let p1 = if self.p1 > 0 { self.p1 } else { 2 };
        let p2 = (if self.p2 > 0 { self.p2 } else { 5 }).max(p1 + 1);
        if p2 > i16::MAX as i32 {
            return Err(bad("p2", p2, "P1 + 1 must be at most 32767"));
        }
        Ok(Geometry {
            width,
            height,
            min_d,
            nd: self.num_disparities as usize,
            min_x1: min_x1 as usize,
            max_x1: max_x1 as usize,
            width1: (max_x1 - min_x1) as usize,
            sw2: half,
            sh2: half,
            ftzero: self.pre_filter_cap.max(15) | 1,
            p1,
            p2,
            uniqueness: if self.uniqueness_ratio >= 0 { self.uniqueness_ratio } else { 10 },
            disp12: if self.disp12_max_diff > 0 { self.disp12_max_diff } else { 1 },
        })
    }

    /// Computes the disparity of `left` against `right` (rectified, 8-bit grey, same size), as
    /// `cv2.StereoSGBM.compute`: int16 with 4 fractional bits, invalid pixels `(min_disparity - 1) * 16`.
    ///
    /// ```
    /// use peregrine_kernels::Image;
    /// use peregrine_stereo::sgbm::StereoSgbm;
    /// let left = Image::<u8>::from_fn(64, 16, |x, y| ((x * 7 + y * 3) % 251) as u8);
    /// let right = Image::<u8>::from_fn(64, 16, |x, y| (((x + 4) * 7 + y * 3) % 251) as u8);
    /// let disp = StereoSgbm::default().compute(left.view(), right.view()).unwrap();
    /// assert_eq!(disp.size(), (64, 16));
    /// ```
    pub fn compute(&self, left: ImageView<'_, u8>, right: ImageView<'_, u8>) -> Result<Image<i16>> {
        left.require_non_empty(WHAT)?;
        right.require_non_empty(WHAT)?;
        if left.size() != right.size() {
            return Err(peregrine_kernels::Error::SizeMismatch {
                what: "stereo_sgbm: right image",
                expected: left.size(),
                got: right.size(),
            }
            .into());
        }
        let g = self.geometry(left.width(), left.height())?;
        let raw = match self.mode {
            SgbmMode::Sgbm => sgbm5::compute(&g, left, right),
            SgbmMode::ThreeWay => three_way::compute(&g, self.block_size, left, right),
        };
        let mut disp = median::median3(&raw);
        if self.speckle_window_size > 0 {
            // SGBM gives the range in pixels; the map is in 1/16 px (BM passes its range raw).
            crate::postprocess::filter_speckles(
                &mut disp.view_mut(),
                g.invalid(),
                self.speckle_window_size as usize,
                self.speckle_range.saturating_mul(16),
            )?;
        }
        Ok(disp)
    }
}
