//! Homography estimation from point correspondences: OpenCV 5.1's `cv::findHomography` with method 0 (all points)
//! and `RANSAC`.
//!
//! ```text
//! points are f32 (as cv::findHomography converts them); arithmetic in f64
//! dlt(src, dst): centre each set, scale x and y by n / Σ|x − x̄| (resp. y); LᵀL (9×9) of the two DLT rows per
//!     point; h = eigenvector of the smallest eigenvalue; H = T_dst⁻¹·h·T_src; H /= h33
//! refine(src, dst, H): Levenberg-Marquardt on the 8 entries (h33 = 1), residuals H(src) − dst, to convergence
//! method AllPoints: H = dlt(all); if n > 4: H = refine(all, H); inliers = all
//! method Ransac:
//!     niters = max_iters; best = 0
//!     for it in 0..niters:
//!         draw 4 distinct indices (seeded SplitMix64); redraw (≤ 1000 tries) while a triple is collinear in src or
//!         dst, or the 4 triangles' orientations are inconsistent between src and dst (OpenCV's checkSubset)
//!         H = dlt(sample); inliers = { i : |H(srcᵢ) − dstᵢ|² ≤ threshold² }  (squared error rounded to f32)
//!         if |inliers| > max(best, 3): keep; niters = log(1 − confidence) / log(1 − (|inliers|/n)⁴) (≤ max_iters)
//!     repeat (≤ 10 rounds): H = refine(inliers, dlt(inliers)); inliers = { i : |H(srcᵢ) − dstᵢ|² ≤ threshold² }
//!     until the inlier set is stable            (cv2 5.1's mask is the inlier set of its final matrix)
//! ```
//!
//! **Differences from OpenCV.** (1) The refinement runs the workspace's LM (`optim`) to convergence, where OpenCV
//! stops after at most 10 iterations of its own LM: on noisy real matches cv2's method-0 matrix sits ~1.6e-7·‖H‖
//! (max-norm) from the converged minimum, which is what this module returns. (2) RANSAC draws its samples from
//! its own seeded generator ([`RansacParams::seed`]), not `cv::RNG`, so the sample sequence, and therefore the
//! boundary points of the inlier set, can differ; the inlier sets agree with Jaccard ≥ 0.95 on real image pairs.
//! (3) Degenerate input is an `Err` where OpenCV returns an empty matrix.
//!
//! **Tolerance.** Method 0: max |H − H_cv| ≤ 1e-6·max |H_cv| (both with h33 = 1) on noisy real SIFT matches.
//! RANSAC: inlier Jaccard ≥ 0.95 against cv2's mask. Goldens: `fixtures/cases_match.py`.

mod dlt;
#[cfg(test)]
mod real_tests;
#[cfg(test)]
mod tests;

use crate::error::{Error, Result};
use crate::sampling::{SplitMix64, ransac_iterations};
use glam::Vec2;

/// How [`find_homography`] uses the correspondences (OpenCV's `method`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum HomographyMethod {
    /// `method = 0`: least squares on every correspondence (linear estimate, then LM).
    AllPoints,
    /// `cv::RANSAC` with the given parameters.
    Ransac(RansacParams),
}

impl Default for HomographyMethod {
    /// OpenCV's default, `method = 0`.
    fn default() -> Self {
        HomographyMethod::AllPoints
    }
}

/// RANSAC parameters; `Default` = OpenCV's defaults (3 px, 0.995, 2000 iterations).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RansacParams {
    /// Largest reprojection error `|H·src − dst|` (px) of an inlier (`ransacReprojThreshold`). Default 3.
    pub reproj_threshold: f64,
    /// Probability that at least one sample is outlier-free, used to stop early (`confidence`). Default 0.995.
    pub confidence: f64,
    /// Maximum number of samples (`maxIters`). Default 2000.
    pub max_iters: usize,
    /// Seed of the sample generator: the same seed and input give the same result. Default 0.
    pub seed: u64,
}

impl Default for RansacParams {
    fn default() -> Self {
        RansacParams { reproj_threshold: 3.0, confidence: 0.995, max_iters: 2000, seed: 0 }
    }
}

/// A homography and the correspondences it was fitted to.
#[derive(Clone, Debug, PartialEq)]
pub struct Homography {
    /// Row-major 3×3 matrix mapping `src` to `dst` (in homogeneous coordinates), scaled so that `h[2][2] = 1`.
    pub h: [[f64; 3]; 3],
    /// One flag per correspondence: `true` for the inliers (all `true` for [`HomographyMethod::AllPoints`]).
    pub inliers: Vec<bool>,
}

impl Homography {
    /// Maps a point with the homography.
    pub fn apply(&self, p: [f64; 2]) -> [f64; 2] {
        let h = &self.h;
        let w = h[2][0] * p[0] + h[2][1] * p[1] + h[2][2];
        [(h[0][0] * p[0] + h[0][1] * p[1] + h[0][2]) / w, (h[1][0] * p[0] + h[1][1] * p[1] + h[1][2]) / w]
    }
}

const WHAT: &str = "find_homography";

/// Finds the homography `H` with `dst ≈ H·src` (OpenCV's `cv::findHomography(src, dst, method)`).
///
/// ```
/// use glam::Vec2;
/// use peregrine_kernels::homography::{find_homography, HomographyMethod};
/// let src = [Vec2::new(0.0, 0.0), Vec2::new(10.0, 0.0), Vec2::new(10.0, 10.0), Vec2::new(0.0, 10.0), Vec2::new(3.0, 7.0)];
/// let dst: Vec<Vec2> = src.iter().map(|p| Vec2::new(2.0 * p.x + 5.0, p.y - 1.0)).collect();
/// let h = find_homography(&src, &dst, HomographyMethod::AllPoints)?;
/// assert!((h.h[0][0] - 2.0).abs() < 1e-9 && (h.h[1][2] + 1.0).abs() < 1e-9);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
///
/// Errors: `src` and `dst` of different lengths, fewer than 4 correspondences, non-finite coordinates or
/// parameters, degenerate (collinear, or coincident) point sets, and RANSAC finding no valid model.
pub fn find_homography(src: &[Vec2], dst: &[Vec2], method: HomographyMethod) -> Result<Homography> {
    if src.len() != dst.len() {
        return Err(Error::invalid(
            WHAT,
            "dst",
            format!("{} points (src has {})", dst.len(), src.len()),
            "src and dst must hold the same number of points",
        ));
    }
    if src.len() < 4 {
        return Err(Error::invalid(WHAT, "src", src.len(), "a homography needs at least 4 correspondences"));
    }
    for (name, pts) in [("src", src), ("dst", dst)] {
        if let Some(i) = pts.iter().position(|p| !p.is_finite()) {
            let v = if pts[i].x.is_finite() { pts[i].y } else { pts[i].x };
            return Err(Error::NonFinite { what: WHAT, name: format!("{name} point {i}"), value: f64::from(v) });
        }
        if collinear_set(pts) {
            return Err(Error::invalid(WHAT, name, format!("{} points", pts.len()), DEGENERATE));
        }
    }
    let (h, inliers) = match method {
        HomographyMethod::AllPoints => {
            let h = dlt::dlt(src, dst).ok_or_else(|| Error::invalid(WHAT, "src", src.len(), DEGENERATE))?;
            let h = if src.len() > 4 { dlt::refine(src, dst, &h).unwrap_or(h) } else { h };
            (h, vec![true; src.len()])
        }
        // Four points fit exactly: OpenCV solves them directly whatever the method.
        HomographyMethod::Ransac(p) if src.len() > 4 => ransac(src, dst, &p)?,
        HomographyMethod::Ransac(_) => {
            let h = dlt::dlt(src, dst).ok_or_else(|| Error::invalid(WHAT, "src", src.len(), DEGENERATE))?;
            (h, vec![true; 4])
        }
    };
    if !h.iter().all(|v| v.is_finite()) {
        return Err(Error::invalid(WHAT, "src", src.len(), DEGENERATE));
    }
    Ok(Homography { h: [[h[0], h[1], h[2]], [h[3], h[4], h[5]], [h[6], h[7], h[8]]], inliers })
}

const DEGENERATE: &str = "the correspondences are degenerate (collinear or coincident points): no unique homography";

/// All points on one line (or one point): the 2×2 scatter of the centred points has rank < 2.
fn collinear_set(p: &[Vec2]) -> bool {
    let n = p.len() as f64;
    let (mx, my) = p.iter().fold((0.0, 0.0), |(a, b), v| (a + f64::from(v.x) / n, b + f64::from(v.y) / n));
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for v in p {
        let (dx, dy) = (f64::from(v.x) - mx, f64::from(v.y) - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let tr = sxx + syy;
    let det = sxx * syy - sxy * sxy;
    // Smallest eigenvalue / largest ≈ det / tr²; f32 coordinates carry ~1e-7 relative noise.
    tr.is_nan() || tr <= 0.0 || det <= 1e-12 * tr * tr
}

/// Three points on a line, up to f32 precision (OpenCV's `haveCollinearPoints` rule).
fn collinear3(a: Vec2, b: Vec2, c: Vec2) -> bool {
    let (dx1, dy1) = (f64::from(b.x - a.x), f64::from(b.y - a.y));
    let (dx2, dy2) = (f64::from(c.x - a.x), f64::from(c.y - a.y));
    (dx2 * dy1 - dy2 * dx1).abs() <= f64::from(f32::EPSILON) * (dx1.abs() + dy1.abs() + dx2.abs() + dy2.abs())
}

/// A usable minimal sample: no collinear triple on either side and consistent orientations.
fn check_subset(s: &[Vec2; 4], d: &[Vec2; 4]) -> bool {
    const TRIPLES: [[usize; 3]; 4] = [[0, 1, 2], [1, 2, 3], [0, 2, 3], [0, 1, 3]];
    let orient = |p: &[Vec2; 4], t: &[usize; 3]| {
        let (a, b, c) = (p[t[0]], p[t[1]], p[t[2]]);
        f64::from(b.x - a.x) * f64::from(c.y - a.y) - f64::from(b.y - a.y) * f64::from(c.x - a.x)
    };
    let mut flipped = 0;
    for t in &TRIPLES {
        if collinear3(s[t[0]], s[t[1]], s[t[2]]) || collinear3(d[t[0]], d[t[1]], d[t[2]]) {
            return false;
        }
        flipped += usize::from((orient(s, t) > 0.0) != (orient(d, t) > 0.0));
    }
    // A homography preserves all four orientations or (mirroring) reverses all four.
    flipped == 0 || flipped == 4
}

/// A uniform index below `n` (multiply-shift of 64 random bits).
fn below(rng: &mut SplitMix64, n: usize) -> usize {
    ((u128::from(rng.next_u64()) * n as u128) >> 64) as usize
}

/// OpenCV's `RANSACUpdateNumIters` for 4-point homography samples.
fn update_num_iters(confidence: f64, ep: f64, max: usize) -> usize {
    ransac_iterations(confidence, ep, 4, max)
}

fn ransac(src: &[Vec2], dst: &[Vec2], p: &RansacParams) -> Result<(dlt::Mat3, Vec<bool>)> {
    if !(p.reproj_threshold.is_finite() && p.reproj_threshold > 0.0) {
        return Err(Error::invalid(WHAT, "reproj_threshold", p.reproj_threshold, "must be finite and > 0"));
    }
    if !(0.0..=1.0).contains(&p.confidence) {
        return Err(Error::invalid(WHAT, "confidence", p.confidence, "must be in [0, 1]"));
    }
    if p.max_iters == 0 {
        return Err(Error::invalid(WHAT, "max_iters", p.max_iters, "must be at least 1"));
    }
    let n = src.len();
    let thr2 = (p.reproj_threshold * p.reproj_threshold) as f32;
    let mut rng = SplitMix64(p.seed);
    let mut best_mask = vec![false; n];
    let mut best_count = 0usize;
    let mut mask = vec![false; n];
    let mut niters = p.max_iters;
    let mut it = 0;
    while it < niters {
        it += 1;
        let model = {
            let mut sample = None;
            for _ in 0..1000 {
                let mut idx = [0usize; 4];
                for k in 0..4 {
                    idx[k] = loop {
                        let c = below(&mut rng, n);
                        if !idx[..k].contains(&c) {
                            break c;
                        }
                    };
                }
                let s = idx.map(|i| src[i]);
                let d = idx.map(|i| dst[i]);
                if check_subset(&s, &d) {
                    sample = Some((s, d));
                    break;
                }
            }
            let Some((s, d)) = sample else {
                if it == 1 {
                    return Err(Error::invalid(WHAT, "src", n, "RANSAC found no non-degenerate sample"));
                }
                break;
            };
            dlt::dlt(&s, &d)
        };
        let Some(h) = model else { continue };
        let mut count = 0;
        for i in 0..n {
            mask[i] = dlt::reproj_err2(&h, src[i], dst[i]) <= thr2;
            count += usize::from(mask[i]);
        }
        if count > best_count.max(3) {
            best_count = count;
            best_mask.copy_from_slice(&mask);
            niters = update_num_iters(p.confidence, (n - count) as f64 / n as f64, niters);
        }
    }
    if best_count < 4 {
        return Err(Error::invalid(WHAT, "src", n, "RANSAC found no model with at least 4 inliers"));
    }
    // Refine on the inliers, re-select the inliers with the refined matrix, and repeat until the set is stable:
    // cv2 5.1 returns a mask equal to the inlier set of its final matrix (checked on every golden pair).
    let mut h = None;
    for _ in 0..MAX_REFINE_ROUNDS {
        let (is, id): (Vec<Vec2>, Vec<Vec2>) = (0..n).filter(|&i| best_mask[i]).map(|i| (src[i], dst[i])).unzip();
        let Some(lin) = dlt::dlt(&is, &id) else { break };
        let fit = if is.len() > 4 { dlt::refine(&is, &id, &lin).unwrap_or(lin) } else { lin };
        h = Some(fit);
        for i in 0..n {
            mask[i] = dlt::reproj_err2(&fit, src[i], dst[i]) <= thr2;
        }
        if mask == best_mask || mask.iter().filter(|&&b| b).count() < 4 {
            break;
        }
        best_mask.copy_from_slice(&mask);
    }
    let h = h.ok_or_else(|| Error::invalid(WHAT, "src", n, DEGENERATE))?;
    Ok((h, best_mask))
}

/// Refit/re-select rounds after the sampling (the set is usually stable after 1 or 2).
const MAX_REFINE_ROUNDS: usize = 10;
