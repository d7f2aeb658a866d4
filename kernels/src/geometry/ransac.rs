//! `solve_pnp_ransac`: PnP robust to gross outliers (OpenCV's solvePnPRansac with SOLVEPNP_ITERATIVE).
//!
//! ```text
//! mn = undistort_points(image);  niters = iterations
//! for it in 0..niters:
//!     S = 5 distinct indices drawn with the seeded generator
//!     pose = EPnP(S)                                         (skipped when degenerate)
//!     inliers = { i : |project(Mᵢ; pose) − pᵢ|² ≤ reprojection_error² }   (4 points at a time; stop once
//!               n − misses ≤ max(best, 4): that model can no longer be kept, so the result is unchanged)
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
use wide::f64x4;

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

/// The points of one [`solve_pnp_ransac`] call in structure-of-arrays form, for scoring every hypothesis four
/// points at a time.
struct Scorer {
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<f64>,
    u: Vec<f64>,
    v: Vec<f64>,
}

impl Scorer {
    fn new(object: &[DVec3], image: &[DVec2]) -> Self {
        Scorer {
            x: object.iter().map(|p| p.x).collect(),
            y: object.iter().map(|p| p.y).collect(),
            z: object.iter().map(|p| p.z).collect(),
            u: image.iter().map(|p| p.x).collect(),
            v: image.iter().map(|p| p.y).collect(),
        }
    }

    /// Marks in `mask` the points whose squared reprojection error under `pose` is ≤ `thr2` and returns their
    /// count, or stops early (returning a count ≤ `limit`, `mask` partly written) as soon as the count can no
    /// longer exceed `limit`. The test is `project_one`'s arithmetic in the same order, four lanes at a time.
    fn count(&self, cam: &Camera, dist: &Distortion, pose: &Pose, thr2: f64, limit: usize, mask: &mut [bool]) -> usize {
        let rm = rodrigues_unchecked(pose.rvec).matrix;
        let n = self.x.len();
        // The most points that may fail before the model can no longer beat `limit`.
        let allowed = n.saturating_sub(limit);
        let mut misses = 0;
        let distorted = dist.k.iter().any(|&c| c != 0.0);
        let chunks = n / LANES;
        for c in 0..chunks {
            let i = c * LANES;
            let bits = if distorted {
                self.lanes::<true>(i, &rm, pose.tvec, cam, &dist.k, thr2)
            } else {
                self.lanes::<false>(i, &rm, pose.tvec, cam, &dist.k, thr2)
            };
            for (l, m) in mask[i..i + LANES].iter_mut().enumerate() {
                *m = bits >> l & 1 == 1;
            }
            misses += LANES - bits.count_ones() as usize;
            if misses >= allowed {
                return n - misses;
            }
        }
        for i in chunks * LANES..n {
            let p = DVec3::new(self.x[i], self.y[i], self.z[i]);
            let pr = project_one(&rm, pose.tvec, cam, &dist.k, p);
            let (du, dv) = (pr.u - self.u[i], pr.v - self.v[i]);
            mask[i] = du * du + dv * dv <= thr2;
            misses += usize::from(!mask[i]);
        }
        n - misses
    }

    /// The pixel projections of points `i..i + 4` (`project_one`'s formulas; the distortion terms only when
    /// `DISTORTED`, which is exact: with all coefficients zero they add exact zeros).
    #[inline(always)]
    fn project<const DISTORTED: bool>(
        &self,
        i: usize,
        rm: &[[f64; 3]; 3],
        t: [f64; 3],
        cam: &Camera,
        k: &[f64; 8],
    ) -> (f64x4, f64x4) {
        let ld = |s: &[f64]| f64x4::from(<[f64; LANES]>::try_from(&s[i..i + LANES]).unwrap_or([0.0; LANES]));
        let (px, py, pz) = (ld(&self.x), ld(&self.y), ld(&self.z));
        let sp = f64x4::splat;
        let xc = sp(rm[0][0]) * px + sp(rm[0][1]) * py + sp(rm[0][2]) * pz + sp(t[0]);
        let yc = sp(rm[1][0]) * px + sp(rm[1][1]) * py + sp(rm[1][2]) * pz + sp(t[1]);
        let zc = sp(rm[2][0]) * px + sp(rm[2][1]) * py + sp(rm[2][2]) * pz + sp(t[2]);
        let one = sp(1.0);
        let iz = zc.simd_eq(sp(0.0)).bitselect(one, one / zc);
        let x = xc * iz;
        let y = yc * iz;
        let (xd, yd) = if DISTORTED {
            let r2 = x * x + y * y;
            let r4 = r2 * r2;
            let r6 = r4 * r2;
            let cdist = one + sp(k[0]) * r2 + sp(k[1]) * r4 + sp(k[4]) * r6;
            let icdist2 = one / (one + sp(k[5]) * r2 + sp(k[6]) * r4 + sp(k[7]) * r6);
            let radial = cdist * icdist2;
            let a1 = sp(2.0) * x * y;
            let xd = x * radial + sp(k[2]) * a1 + sp(k[3]) * (r2 + sp(2.0) * x * x);
            let yd = y * radial + sp(k[2]) * (r2 + sp(2.0) * y * y) + sp(k[3]) * a1;
            (xd, yd)
        } else {
            (x, y)
        };
        (xd * sp(cam.fx) + sp(cam.cx), yd * sp(cam.fy) + sp(cam.cy))
    }

    /// The inlier bits (bit l for point i + l) of points `i..i + 4`.
    #[inline(always)]
    fn lanes<const DISTORTED: bool>(
        &self,
        i: usize,
        rm: &[[f64; 3]; 3],
        t: [f64; 3],
        cam: &Camera,
        k: &[f64; 8],
        thr2: f64,
    ) -> u32 {
        let (pu, pv) = self.project::<DISTORTED>(i, rm, t, cam, k);
        let ld = |s: &[f64]| f64x4::from(<[f64; LANES]>::try_from(&s[i..i + LANES]).unwrap_or([0.0; LANES]));
        let du = pu - ld(&self.u);
        let dv = pv - ld(&self.v);
        (du * du + dv * dv).simd_le(f64x4::splat(thr2)).to_bitmask()
    }
}

const LANES: usize = 4;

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
    let scorer = Scorer::new(object, image);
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
        let count = scorer.count(cam, dist, &pose, thr2, best_count.max(SAMPLE - 1), &mut mask);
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::project_points;

    /// The four-lane scorer against `project_points` (to 1e-9 px, the projection tolerance) and against the scalar
    /// `project_one` test (same masks, same count), with no distortion, k1..k3 + p1, p2 and the rational model,
    /// on 103 points (a scalar tail of 3).
    #[test]
    fn scorer_matches_project_points() {
        let mut s: u64 = 11;
        let mut uni = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let cam = Camera { fx: 610.0, fy: 590.0, cx: 322.0, cy: 241.0 };
        let object: Vec<DVec3> = (0..103).map(|_| DVec3::new(4.0 * uni(), 4.0 * uni(), 4.0 * uni())).collect();
        let pose = Pose { rvec: [0.3, -0.2, 0.1], tvec: [0.1, 0.2, 3.0] };
        for k in [vec![], vec![-0.2, 0.05, 1e-3, -2e-3, 0.01], vec![-0.3, 0.1, 2e-3, 1e-3, -0.02, 0.1, -0.05, 0.02]] {
            let dist = Distortion::from_slice(&k).unwrap();
            let exact = project_points(&object, pose.rvec, pose.tvec, &cam, &dist).unwrap();
            let image: Vec<DVec2> = exact.iter().map(|p| *p + DVec2::new(16.0 * uni(), 16.0 * uni())).collect();
            let scorer = Scorer::new(&object, &image);
            let rm = rodrigues_unchecked(pose.rvec).matrix;
            let distorted = !k.is_empty();
            for c in 0..object.len() / LANES {
                let i = c * LANES;
                let (pu, pv) = if distorted {
                    scorer.project::<true>(i, &rm, pose.tvec, &cam, &dist.k)
                } else {
                    scorer.project::<false>(i, &rm, pose.tvec, &cam, &dist.k)
                };
                for (l, (u, v)) in pu.to_array().into_iter().zip(pv.to_array()).enumerate() {
                    let e = exact[i + l];
                    assert!((u - e.x).abs() <= 1e-9 && (v - e.y).abs() <= 1e-9, "point {}: {u} {v} vs {e}", i + l);
                }
            }
            let thr2 = 64.0;
            let mut mask = vec![false; object.len()];
            let count = scorer.count(&cam, &dist, &pose, thr2, 0, &mut mask);
            let want: Vec<bool> = object
                .iter()
                .zip(&image)
                .map(|(p, q)| {
                    let pr = project_one(&rm, pose.tvec, &cam, &dist.k, *p);
                    (pr.u - q.x).powi(2) + (pr.v - q.y).powi(2) <= thr2
                })
                .collect();
            assert_eq!(mask, want);
            assert_eq!(count, want.iter().filter(|&&b| b).count());
            assert!(count > 10 && count < object.len() - 10, "{count}: both outcomes are exercised");
            // Early exit: a limit the model cannot beat gives a count ≤ limit; one it can beat, the full count.
            assert!(scorer.count(&cam, &dist, &pose, thr2, count, &mut mask) <= count);
            assert_eq!(scorer.count(&cam, &dist, &pose, thr2, count - 1, &mut mask), count);
        }
    }
}
