//! Sparse stereo: disparity of given left-image points along the rectified row, with sub-pixel refinement, a
//! left–right check and a depth-edge check.
//!
//! ```text
//! for each point p = (x, y):
//!     integer search at the rounded pixel: c(d) = ZNCC(left win at p, right win at p − (d, 0)), d in min_d..=max_d
//!     d* = argmax c; reject when c(d*) < min_score or no window fits
//!     left–right: the right window at p − (d*, 0) searched back in the left image finds d* ± lr_max_diff, else reject
//!     sub-pixel: 1-D Lucas–Kanade from d* (refine.rs): L ≈ a·R(· − d) + b, Gaussian weights σ = r/2, bilinear R
//!         -> d, and the weighted ZNCC s at d; reject when it diverges or s < min_refined_score
//!     optional second-peak tests (default off): reject when the best local maximum of the forward scores more
//!         than 1 px from d* exceeds max_peak_ratio · c(d*), or that of the left–right back scores exceeds
//!         max_claim_ratio · (back score at d*) (another left column claims the right window nearly as well)
//!     half-window test (min_half_score = Some(h)): the weighted ZNCC at d of the left, right, top and bottom
//!         halves of the window (centre line included, each re-centred): reject when one is < h (a half without
//!         texture is not judged)
//!     depth-edge check (edge_max_diff = Some(t)): the same search + refinement d(o) for windows centred at the 8
//!         points p + o, o in (±r, 0), (0, ±r), ±(k, k), ±(k, −k) (k = round(r/√2)); a window answers when it fits,
//!         is not flat, scores >= min_score and its refinement converges. For each opposite pair (o, −o):
//!         both answer: |d(o) + d(−o) − 2d| <= t (a plane of any slant gives 0);  one answers: |d(o) − d| <= t;
//!         else reject
//!     confidence = s · (1 − second-best integer score outside d* ± 1 relative to c(d*)), clamped to [0, 1]
//! ```
//! An independent method (not an OpenCV function). Why each step: the parabola on ZNCC scores pulls towards
//! integers; the Lucas–Kanade refinement fits the shift itself (unit tests: ≤ 0.02 px on synthetic sub-pixel
//! shifts). A point on a depth discontinuity has no single disparity in its window: the window matches the
//! stronger-textured side (usually the occluding contour), while the point itself may lie on the other; windows
//! shifted off the point see each side more than the centred one does, and one side of the pair jumps, so such
//! points are rejected instead of returned with the wrong surface's disparity; the pair test lets slanted surfaces
//! through. The half-window test catches what the shifted windows miss right at an occlusion boundary: the window
//! as a whole still scores well (the dominant side matches), but the half lying on the other surface (or on
//! pixels the right camera does not see) does not.
//!
//! Accuracy (the `stereo_gt` example, README; counted over the accepted points): Middlebury motorcycle, 831 GFTT
//! corners with ground truth: 442 accepted (53.2 %), median error 0.084 px, 1.58 % off by > 1 px, 0.45 % by > 2 px
//! (the issue's goal is ≤ 0.1 px and ≤ 2 %: both met; without the half-window test 448, 0.085 px, 2.46 %);
//! synthetic pair with exact disparity: 784 of 1000 (78.4 %), 0.023 px, 0.13 %. Unit-test bounds: 0.02 px on
//! exact sub-pixel shifts (tests.rs).

mod refine;
mod search;
#[cfg(test)]
mod tests;

use peregrine_kernels::ImageView;
use rayon::prelude::*;

use crate::{Error, Result};

/// Sparse matcher parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseParams {
    /// Window side (odd, >= 3). Default 11.
    pub win_size: usize,
    /// Smallest disparity searched. Default 0.
    pub min_disparity: i32,
    /// Largest disparity searched. Default 64.
    pub max_disparity: i32,
    /// Minimum ZNCC score of the integer winner (in [-1, 1]). Default 0.7.
    pub min_score: f32,
    /// Left–right check tolerance in pixels (integer disparities). Default 1.
    pub lr_max_diff: i32,
    /// Minimum Gaussian-weighted ZNCC at the refined disparity (in [-1, 1]). Default 0.9.
    pub min_refined_score: f32,
    /// Depth-edge check: largest disagreement (px) allowed between the point's disparity and those of windows
    /// shifted off it (second difference of an opposite pair, or difference when one side has no answer; see the
    /// module doc); `None` disables the check. Default `Some(1.0)`.
    pub edge_max_diff: Option<f32>,
    /// Half-window test: smallest weighted ZNCC allowed, at the refined disparity, of each of the four half windows
    /// (left, right, top, bottom; a textureless half is not judged); `None` disables it. Default `Some(0.8)`.
    pub min_half_score: Option<f32>,
    /// Second-peak test on the forward integer scores: reject when the best local maximum more than 1 px from the
    /// winner exceeds this ratio of the winner's score; `None` disables it. Default `None`.
    pub max_peak_ratio: Option<f32>,
    /// Uniqueness along the row: the same test on the left–right check's back scores (the right window also
    /// matches another left column nearly as well); `None` disables it. Default `None`.
    pub max_claim_ratio: Option<f32>,
}

impl Default for SparseParams {
    fn default() -> Self {
        SparseParams {
            win_size: 11,
            min_disparity: 0,
            max_disparity: 64,
            min_score: 0.7,
            lr_max_diff: 1,
            min_refined_score: 0.9,
            edge_max_diff: Some(1.0),
            min_half_score: Some(0.8),
            max_peak_ratio: None,
            max_claim_ratio: None,
        }
    }
}

/// The match of one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SparseMatch {
    /// Sub-pixel disparity (left x − right x), or `None` when the point was rejected.
    pub disparity: Option<f32>,
    /// Confidence in [0, 1] (0 when rejected).
    pub confidence: f32,
}

const WHAT: &str = "match_points";

fn invalid(name: &'static str, value: String, reason: &'static str) -> Error {
    Error::InvalidParameter { what: WHAT, name, value, reason }
}

fn check_params(p: &SparseParams) -> Result<()> {
    if p.win_size < 3 || p.win_size.is_multiple_of(2) {
        return Err(invalid("win_size", p.win_size.to_string(), "must be odd and >= 3"));
    }
    if p.max_disparity < p.min_disparity {
        return Err(invalid("max_disparity", p.max_disparity.to_string(), "must be >= min_disparity"));
    }
    if p.lr_max_diff < 0 {
        return Err(invalid("lr_max_diff", p.lr_max_diff.to_string(), "must be >= 0"));
    }
    if !p.min_score.is_finite() {
        return Err(invalid("min_score", p.min_score.to_string(), "must be finite"));
    }
    if !p.min_refined_score.is_finite() {
        return Err(invalid("min_refined_score", p.min_refined_score.to_string(), "must be finite"));
    }
    if let Some(t) = p.edge_max_diff
        && !(t.is_finite() && t > 0.0)
    {
        return Err(invalid("edge_max_diff", t.to_string(), "must be finite and > 0"));
    }
    for (name, v) in [
        ("min_half_score", p.min_half_score),
        ("max_peak_ratio", p.max_peak_ratio),
        ("max_claim_ratio", p.max_claim_ratio),
    ] {
        if let Some(t) = v
            && !t.is_finite()
        {
            return Err(invalid(name, t.to_string(), "must be finite"));
        }
    }
    Ok(())
}

/// Matches left-image points into the right image along their rows (see the module doc).
///
/// Returns one [`SparseMatch`] per point, in order; points whose window leaves the image, has no texture or fails a
/// check are rejected (`disparity: None`), not errors.
///
/// Errors: images of different sizes or empty, an even or too small window, `max_disparity < min_disparity`, a
/// negative `lr_max_diff`, a non-finite score threshold, an `edge_max_diff` that is not finite and positive, a
/// non-finite point (the error names its index).
///
/// ```
/// use peregrine_kernels::Image;
/// use peregrine_stereo::sparse::{SparseParams, match_points};
/// let mut s = 7u32;
/// let base = Image::<u8>::from_fn(200, 40, |_, _| {
///     s = s.wrapping_mul(1_103_515_245).wrapping_add(12345);
///     (s >> 24) as u8
/// });
/// let left = Image::from_fn(150, 40, |x, y| base.get(x + 20, y).unwrap());
/// let right = Image::from_fn(150, 40, |x, y| base.get(x + 32, y).unwrap()); // disparity 12
/// let p = SparseParams { max_disparity: 30, ..Default::default() };
/// let m = match_points(left.view(), right.view(), &[[80.0, 20.0]], &p).unwrap();
/// assert!((m[0].disparity.unwrap() - 12.0).abs() < 0.02);
/// ```
pub fn match_points(
    left: ImageView<'_, u8>,
    right: ImageView<'_, u8>,
    points: &[[f32; 2]],
    p: &SparseParams,
) -> Result<Vec<SparseMatch>> {
    left.require_non_empty(WHAT)?;
    right.require_non_empty(WHAT)?;
    if left.size() != right.size() {
        return Err(
            peregrine_kernels::Error::SizeMismatch { what: WHAT, expected: left.size(), got: right.size() }.into()
        );
    }
    check_params(p)?;
    if let Some(i) = points.iter().position(|pt| !pt[0].is_finite() || !pt[1].is_finite()) {
        return Err(invalid("points", format!("index {i}"), "must be finite"));
    }
    let m = Matcher::new(left, right, p);
    // Points are independent: the parallel map returns, in order, exactly what a sequential one would.
    Ok(points.par_iter().map(|pt| m.match_one(f64::from(pt[0]), f64::from(pt[1]))).collect())
}

/// The per-call state: images, parameters, the Gaussian weights and the edge-check offsets.
struct Matcher<'a> {
    left: ImageView<'a, u8>,
    right: ImageView<'a, u8>,
    p: &'a SparseParams,
    r: usize,
    wts: Vec<f64>,
    offsets: [(i64, i64); 8],
}

impl<'a> Matcher<'a> {
    fn new(left: ImageView<'a, u8>, right: ImageView<'a, u8>, p: &'a SparseParams) -> Self {
        let r = p.win_size / 2;
        let (a, k) = (r as i64, (r as f64 / std::f64::consts::SQRT_2).round() as i64);
        let offsets = [(-a, 0), (a, 0), (0, -a), (0, a), (-k, -k), (k, k), (k, -k), (-k, k)];
        Matcher { left, right, p, r, wts: refine::gaussian_weights(r), offsets }
    }

    fn range(&self) -> (i32, i32) {
        (self.p.min_disparity, self.p.max_disparity)
    }

    /// Integer search + refinement at (x, y) without the left–right and edge checks: `(d, refined score, integer
    /// scores, integer winner)`.
    fn disparity_at(&self, x: f64, y: f64, tpl: &mut Vec<f32>) -> Option<(refine::Refined, Vec<f32>, i32)> {
        let (xi, yi) = (x.round() as i64, y.round() as i64);
        let (d_int, scores) = search::best_integer(&self.left, &self.right, (xi, yi), self.r, self.range(), tpl)?;
        if scores[(d_int - self.p.min_disparity) as usize] < self.p.min_score {
            return None;
        }
        let rf = refine::refine(&self.left, &self.right, (x, y), f64::from(d_int), self.r, &self.wts)?;
        Some((rf, scores, d_int))
    }

    fn match_one(&self, x: f64, y: f64) -> SparseMatch {
        let rejected = SparseMatch { disparity: None, confidence: 0.0 };
        let mut tpl = Vec::new();
        let Some((rf, scores, d_int)) = self.disparity_at(x, y, &mut tpl) else {
            return rejected;
        };
        let (d, s) = (rf.d, rf.score);
        let (xi, yi) = (x.round() as i64, y.round() as i64);
        let Some(back) = search::left_right_ok(
            &self.left,
            &self.right,
            (xi, yi),
            d_int,
            self.r,
            self.range(),
            self.p.lr_max_diff,
            &mut tpl,
        ) else {
            return rejected;
        };
        if s < f64::from(self.p.min_refined_score) {
            return rejected;
        }
        let bi = (d_int - self.p.min_disparity) as usize;
        let best = scores[bi];
        if let Some(t) = self.p.max_peak_ratio
            && search::second_peak(&scores, bi) > t * best
        {
            return rejected;
        }
        if let Some(t) = self.p.max_claim_ratio
            && search::second_peak(&back, bi) > t * back[bi]
        {
            return rejected;
        }
        if let Some(t) = self.p.min_half_score
            && rf.halves.iter().any(|&h| h < f64::from(t))
        {
            return rejected;
        }
        if let Some(t) = self.p.edge_max_diff {
            let t = f64::from(t);
            // Opposite offsets come in pairs (o, −o): on a plane, d(o) + d(−o) − 2d ≈ 0 whatever its slant; across a
            // depth edge one side jumps. With only one side answering, it must agree with d directly.
            let shifted: Vec<Option<f64>> = self
                .offsets
                .iter()
                .map(|&(ox, oy)| self.disparity_at(x + ox as f64, y + oy as f64, &mut tpl).map(|v| v.0.d))
                .collect();
            for pair in shifted.chunks(2) {
                let bad = match (pair[0], pair[1]) {
                    (Some(a), Some(b)) => (a + b - 2.0 * d).abs() > t,
                    (Some(a), None) | (None, Some(a)) => (a - d).abs() > t,
                    (None, None) => false,
                };
                if bad {
                    return rejected;
                }
            }
        }
        let second = scores
            .iter()
            .enumerate()
            .filter(|(j, s)| j.abs_diff(bi) > 1 && s.is_finite())
            .map(|(_, &s)| s)
            .fold(f32::NEG_INFINITY, f32::max);
        let margin =
            if second.is_finite() && best > 0.0 { (1.0 - second.max(0.0) / best).clamp(0.0, 1.0) } else { 1.0 };
        SparseMatch { disparity: Some(d as f32), confidence: (s.clamp(0.0, 1.0) as f32 * margin).clamp(0.0, 1.0) }
    }
}
