//! `solve_pnp_ransac`: PnP robust to gross outliers (OpenCV's solvePnPRansac with SOLVEPNP_ITERATIVE).
//!
//! ```text
//! mn = undistort_points(image);  niters = iterations
//! for it in 0..niters:
//!     S = 5 distinct indices drawn with the seeded generator
//!     pose = EPnP(S)                                         (skipped when degenerate)
//!     inliers = { i : |project(Mᵢ; pose) − pᵢ|² ≤ reprojection_error² }
//!     more inliers than the best so far → keep; niters = ⌈log(1 − confidence) / log(1 − w⁵)⌉, w = inlier ratio
//! pose = solve_pnp(inliers of the best sample, extrinsic guess = its EPnP pose)       (final refinement)
//! ```
//! Defaults are OpenCV's: 100 iterations, 8 px, confidence 0.99. OpenCV draws with `cv::RNG(-1)`; we use our own
//! seeded generator (SplitMix64), so the samples differ and the inlier sets are compared by Jaccard index
//! (≥ 0.95 against OpenCV's on data with 30 % gross outliers, goldens `solve_pnp_ransac/*`). The returned inliers
//! are those of the best sample's model, as OpenCV's. With exactly 5 points the plain [`solve_pnp`] is run (as
//! OpenCV does when N equals the sample size); that needs a planar object or ≥ 6 points, so 5 non-planar points
//! are refused like OpenCV's DLT refuses them.

use glam::{DVec2, DVec3};

use super::epnp::epnp;
use super::pnp::{PnpInit, PnpParams, PnpSolution, Pose, check_geometry, check_inputs, finish, solve_pnp};
use super::project::{Camera, Distortion, project_one, undistort_into};
use super::rodrigues::rodrigues_unchecked;
use crate::error::{Error, Result};
use crate::sampling::{SplitMix64, ransac_iterations};

/// Parameters of [`solve_pnp_ransac`]; `Default` is OpenCV's.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RansacParams {
    /// Most RANSAC iterations (OpenCV `iterationsCount`, 100).
    pub iterations: usize,
    /// Inlier threshold on the reprojection distance, px (OpenCV `reprojectionError`, 8.0).
    pub reprojection_error: f64,
    /// Probability that at least one sample is outlier-free, drives the adaptive iteration count (0.99).
    pub confidence: f64,
    /// Seed of the sample generator (results are a pure function of the inputs and the seed).
    pub seed: u64,
    /// Most LM iterations of the final refinement (see [`PnpParams::max_iterations`]).
    pub max_iterations: usize,
}

impl Default for RansacParams {
    fn default() -> Self {
        RansacParams { iterations: 100, reprojection_error: 8.0, confidence: 0.99, seed: 0, max_iterations: 100 }
    }
}

/// The result of [`solve_pnp_ransac`].
#[derive(Debug, Clone, PartialEq)]
pub struct RansacSolution {
    /// The refined pose, its RMS on the inliers, and the refinement's iteration count.
    pub solution: PnpSolution,
    /// Indices of the inliers, ascending.
    pub inliers: Vec<usize>,
    /// RANSAC iterations run.
    pub ransac_iterations: usize,
}

const SAMPLE: usize = 5;

/// A uniform index below `n` from the top 53 bits.
fn below(rng: &mut SplitMix64, n: usize) -> usize {
    ((rng.next_u64() >> 11) as f64 / (1u64 << 53) as f64 * n as f64) as usize % n
}

fn count_inliers(
    object: &[DVec3],
    image: &[DVec2],
    cam: &Camera,
    dist: &Distortion,
    pose: &Pose,
    thr2: f64,
    mask: &mut [bool],
) -> usize {
    let rm = rodrigues_unchecked(pose.rvec).matrix;
    let mut n = 0;
    for ((p, q), m) in object.iter().zip(image).zip(mask.iter_mut()) {
        let pr = project_one(&rm, pose.tvec, cam, &dist.k, *p);
        let (du, dv) = (pr.u - q.x, pr.v - q.y);
        *m = du * du + dv * dv <= thr2;
        n += usize::from(*m);
    }
    n
}

/// Robust pose from correspondences with outliers, as `cv2.solvePnPRansac` (ITERATIVE, no extrinsic guess).
///
/// ```
/// use glam::DVec3;
/// use peregrine_kernels::geometry::{Camera, Distortion, RansacParams, project_points, solve_pnp_ransac};
/// let cam = Camera { fx: 600.0, fy: 600.0, cx: 320.0, cy: 240.0 };
/// let obj: Vec<DVec3> = (0..30).map(|i| DVec3::new((i % 5) as f64 * 0.2, ((i / 5) % 3) as f64 * 0.3, (i % 7) as f64 * 0.15)).collect();
/// let mut img = project_points(&obj, [0.1, -0.2, 0.05], [-0.3, -0.2, 4.0], &cam, &Distortion::none())?;
/// img[3].x += 60.0; // one gross outlier
/// let out = solve_pnp_ransac(&obj, &img, &cam, &Distortion::none(), &RansacParams::default())?;
/// assert!(!out.inliers.contains(&3) && out.inliers.len() == 29);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn solve_pnp_ransac(
    object: &[DVec3],
    image: &[DVec2],
    cam: &Camera,
    dist: &Distortion,
    params: &RansacParams,
) -> Result<RansacSolution> {
    const WHAT: &str = "solve_pnp_ransac";
    let n = check_inputs(WHAT, object, image, cam)?;
    let thr = params.reprojection_error;
    if !(thr.is_finite() && thr > 0.0) {
        return Err(Error::invalid(WHAT, "reprojection_error", thr, "must be finite and > 0"));
    }
    if !(params.confidence > 0.0 && params.confidence < 1.0) {
        return Err(Error::invalid(WHAT, "confidence", params.confidence, "must lie in (0, 1)"));
    }
    if params.iterations == 0 {
        return Err(Error::invalid(WHAT, "iterations", 0, "must be ≥ 1"));
    }
    if n < SAMPLE {
        return Err(Error::invalid(WHAT, "points", n, "needs at least 5 points (the EPnP sample size)"));
    }
    check_geometry(WHAT, object, image)?;
    if n == SAMPLE {
        let solution = solve_pnp(
            object,
            image,
            cam,
            dist,
            &PnpParams { max_iterations: params.max_iterations, ..Default::default() },
        )?;
        return Ok(RansacSolution { solution, inliers: (0..n).collect(), ransac_iterations: 0 });
    }
    let mut mn = Vec::with_capacity(n);
    undistort_into(image, cam, dist, &mut mn);
    let mut rng = SplitMix64(params.seed);
    let thr2 = thr * thr;
    let mut mask = vec![false; n];
    let mut best_mask = vec![false; n];
    let mut best_count = 0;
    let mut best_pose = None;
    let mut niters = params.iterations;
    let mut it = 0;
    let mut sw = [DVec3::ZERO; SAMPLE];
    let mut si = [DVec2::ZERO; SAMPLE];
    while it < niters {
        it += 1;
        let mut idx = [0usize; SAMPLE];
        for k in 0..SAMPLE {
            loop {
                let c = below(&mut rng, n);
                if !idx[..k].contains(&c) {
                    idx[k] = c;
                    break;
                }
            }
            sw[k] = object[idx[k]];
            si[k] = mn[idx[k]];
        }
        let Some(pose) = epnp(&sw, &si) else { continue };
        let count = count_inliers(object, image, cam, dist, &pose, thr2, &mut mask);
        if count > best_count.max(SAMPLE - 1) {
            best_count = count;
            best_pose = Some(pose);
            std::mem::swap(&mut mask, &mut best_mask);
            niters = ransac_iterations(params.confidence, (n - count) as f64 / n as f64, SAMPLE as i32, niters);
        }
    }
    let Some(pose) = best_pose else {
        return Err(Error::invalid(WHAT, "points", n, "no sample gave a model with at least 5 inliers"));
    };
    let inliers: Vec<usize> = (0..n).filter(|&i| best_mask[i]).collect();
    let io: Vec<DVec3> = inliers.iter().map(|&i| object[i]).collect();
    let ii: Vec<DVec2> = inliers.iter().map(|&i| image[i]).collect();
    let solution = finish(&io, &ii, cam, dist, pose, PnpInit::Guess, params.max_iterations)?;
    Ok(RansacSolution { solution, inliers, ransac_iterations: it })
}
