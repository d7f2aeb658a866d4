//! Our addition to step 5 for the invariant variant (`refine: true`): verification of the consensus and a final
//! least-squares refinement of (x, y, θ). Not in the paper; the faithful variant never uses it.
//!
//! ```text
//! grid     = usable landmarks (seen ≥ min_landmark_views times) in 0.15 m cells
//! for each of the `verify_cells` best-supported, mutually distinct consensus cells:
//!     pose_0 = median(chebyshev_filter(estimates of the cell's identifications, k))      (the paper's step 5)
//!     for radius in refine_radii (0.15, 0.08, 0.05 m):
//!         repeat up to refine_iterations (5) times, until the pose stops moving:
//!             pairs = { (robot(c), landmark) : c observed corner, landmark = nearest usable landmark to
//!                       pose ⊕ robot(c) in 3D, within radius }
//!             stop when |pairs| < 3;  pose = procrustes(pairs)   (closed-form 2D rigid least squares)
//!     if refine_cauchy = c > 0: 5 times at the last radius:
//!         pairs as above; w_i = 1 / (1 + (|pose ⊕ r_i − m_i| / c)²);  pose = weighted procrustes(pairs, w)
//!     inliers = |pairs| at the last radius,  rms = their residual
//! pose = the candidate with the most inliers (then the smaller rms)
//! ```
//! **Why.** The median of ≤ 10 pair estimates has an error of a few centimetres and a degree: each estimate
//! uses two corners 0.15–2 m apart, so 1 cm of corner noise turns into ~0.5° of heading. A frame has 20–50
//! corners, most of them map landmarks; once a pose is roughly known (a consensus cell is 10 cm × 3° wide) they
//! can all be put in correspondence by proximity, and the rigid fit over all of them averages their noise. The
//! same correspondences verify a hypothesis: a wrong consensus cell (identical chairs) explains the two or
//! three corners of its chair but not the rest of the room, so counting inliers over the few best cells removes
//! most of the gross errors that the Chebyshev filter cannot (it filters within one cell's identifications).
//!
//! Re-pairing after each fit (ICP-style) and the Cauchy weights came from the σ = 1 cm evaluation (EVAL.md):
//! with the true pose and the nearest landmark within 8 cm, a fit over a frame's pairs is 1.0–1.1 cm off (median),
//! while one fit per radius gave 1.6–1.9 cm on the loops: a few pairs inside the radius belong to another corner
//! (a chair leg beside a table leg) and a plain least-squares fit follows them. Weighting by 1/(1 + (e/c)²) with
//! c = 1 cm (about the corner noise) keeps their pull small; the pooled median went from 2.2 to 1.8 cm.

use super::corners::ObservedCorner;
use super::map::TofMap;
use super::params::TofParams;
use crate::sim::Pose2;
use glam::{DVec2, DVec3};
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

const CELL: f64 = 0.15;

/// A multiply-rotate hash for the grid's integer cell keys (the std SipHash was most of a query's time: a frame
/// asks for a few thousand cells). Not for untrusted keys; the keys here come from landmark coordinates.
#[derive(Debug, Clone, Copy, Default)]
struct CellHasher(u64);

impl Hasher for CellHasher {
    fn write(&mut self, bytes: &[u8]) {
        for &b in bytes {
            self.write_u64(u64::from(b));
        }
    }
    fn write_i32(&mut self, v: i32) {
        self.write_u64(u64::from(v as u32));
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = (self.0.rotate_left(5) ^ v).wrapping_mul(0x517c_c1b7_2722_0a95);
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

/// The usable landmarks of a map in a 3D grid of 0.15 m cells, for nearest-landmark queries within ≤ 0.15 m.
#[derive(Debug, Clone, Default)]
pub struct LandmarkGrid {
    cells: HashMap<(i32, i32, i32), Vec<u32>, BuildHasherDefault<CellHasher>>,
}

fn cell(p: DVec3) -> (i32, i32, i32) {
    ((p.x / CELL).floor() as i32, (p.y / CELL).floor() as i32, (p.z / CELL).floor() as i32)
}

impl LandmarkGrid {
    /// Indexes the landmarks of `map` seen at least `min_views` times (non-finite positions skipped).
    #[must_use]
    pub fn new(map: &TofMap, min_views: u32) -> Self {
        let mut cells: HashMap<(i32, i32, i32), Vec<u32>, BuildHasherDefault<CellHasher>> = HashMap::default();
        for (i, l) in map.landmarks.iter().enumerate() {
            if l.count >= min_views && l.pos.is_finite() {
                cells.entry(cell(l.pos)).or_default().push(i as u32);
            }
        }
        LandmarkGrid { cells }
    }

    /// The nearest indexed landmark to `p` within `radius` (≤ 0.15 m), with its distance.
    #[must_use]
    pub fn nearest(&self, map: &TofMap, p: DVec3, radius: f64) -> Option<(u32, f64)> {
        if !p.is_finite() {
            return None;
        }
        // Only the cells the ball of `radius` around p overlaps: at most 2 per axis for radius ≤ CELL/2, 3 above.
        let r = radius.min(CELL);
        let (lo, hi) = (cell(p - DVec3::splat(r)), cell(p + DVec3::splat(r)));
        let mut best: Option<(u32, f64)> = None;
        for cx in lo.0..=hi.0 {
            for cy in lo.1..=hi.1 {
                for cz in lo.2..=hi.2 {
                    for &id in self.cells.get(&(cx, cy, cz)).into_iter().flatten() {
                        let d = (map.landmarks[id as usize].pos - p).length();
                        if d < radius && best.is_none_or(|(_, bd)| d < bd) {
                            best = Some((id, d));
                        }
                    }
                }
            }
        }
        best
    }
}

/// The rigid planar transform (robot pose) that best maps robot-frame points onto map points in the least-squares
/// sense, `argmin Σ |m_i − (R(θ) r_i + t)|²` (closed form: centroids, then θ from the cross-covariance);
/// `None` for fewer than two pairs or a degenerate (coincident) set.
///
/// ```
/// use glam::DVec2;
/// use peregrine_localize::{sim::Pose2, tof::refine::procrustes};
/// let truth = Pose2::new(1.0, -2.0, 2.5);
/// let r = [DVec2::new(1.0, 0.0), DVec2::new(2.0, 1.0), DVec2::new(0.5, -1.0)];
/// let pairs: Vec<(DVec2, DVec2)> = r.iter().map(|&p| (p, truth.apply(p))).collect();
/// let p = procrustes(&pairs).unwrap();
/// assert!((p.x - 1.0).abs() < 1e-12 && (p.y + 2.0).abs() < 1e-12 && (p.theta - 2.5).abs() < 1e-12);
/// ```
#[must_use]
pub fn procrustes(pairs: &[(DVec2, DVec2)]) -> Option<Pose2> {
    rigid_fit(pairs, |_| 1.0)
}

/// [`procrustes`] with a weight per pair: `argmin Σ w_i |m_i − (R(θ) r_i + t)|²`; `None` when the lengths differ,
/// a weight is negative or non-finite, or the weights sum to zero.
#[must_use]
pub fn procrustes_weighted(pairs: &[(DVec2, DVec2)], w: &[f64]) -> Option<Pose2> {
    if pairs.len() != w.len() || !w.iter().all(|&x| x.is_finite() && x >= 0.0) {
        return None;
    }
    rigid_fit(pairs, |i| w[i])
}

fn rigid_fit(pairs: &[(DVec2, DVec2)], w: impl Fn(usize) -> f64) -> Option<Pose2> {
    let n: f64 = (0..pairs.len()).map(&w).sum();
    if pairs.len() < 2 || n.is_nan() || n <= 0.0 {
        return None;
    }
    let rc = pairs.iter().enumerate().map(|(i, p)| p.0 * w(i)).sum::<DVec2>() / n;
    let mc = pairs.iter().enumerate().map(|(i, p)| p.1 * w(i)).sum::<DVec2>() / n;
    let (mut dot, mut cross) = (0.0, 0.0);
    for (i, &(r, m)) in pairs.iter().enumerate() {
        let (a, b) = (r - rc, m - mc);
        dot += w(i) * (a.x * b.x + a.y * b.y);
        cross += w(i) * (a.x * b.y - a.y * b.x);
    }
    if !(dot.is_finite() && cross.is_finite()) || dot.hypot(cross) < 1e-12 {
        return None;
    }
    let theta = cross.atan2(dot);
    let (s, c) = theta.sin_cos();
    let t = mc - DVec2::new(c * rc.x - s * rc.y, s * rc.x + c * rc.y);
    Some(Pose2::new(t.x, t.y, theta))
}

/// A refined pose with its support.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Refined {
    /// The pose after the last successful fit (the start pose when no fit was possible).
    pub pose: Pose2,
    /// Corners within the last radius of a landmark.
    pub inliers: usize,
    /// RMS 3D distance of the inliers to their landmarks, metres.
    pub rms: f64,
}

/// Correspondences of `corners` seen from `pose` with the grid's landmarks within `radius`.
fn pairs_at(
    pose: Pose2,
    corners: &[ObservedCorner],
    map: &TofMap,
    grid: &LandmarkGrid,
    radius: f64,
) -> (Vec<(DVec2, DVec2)>, f64) {
    let mut pairs = Vec::with_capacity(corners.len());
    let mut sq = 0.0;
    for c in corners {
        let w = pose.apply(DVec2::new(c.robot.x, c.robot.y));
        if let Some((id, d)) = grid.nearest(map, DVec3::new(w.x, w.y, c.robot.z), radius) {
            let l = map.landmarks[id as usize].pos;
            pairs.push((DVec2::new(c.robot.x, c.robot.y), DVec2::new(l.x, l.y)));
            sq += d * d;
        }
    }
    (pairs, sq)
}

/// How [`refine`] iterates: the radii, the fits per radius and the Cauchy scale of the final reweighted fits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefineSchedule {
    /// Correspondence radii, metres, each ≤ 0.15, in the order used.
    pub radii: [f64; 3],
    /// Fits at most at each radius (≥ 1).
    pub iterations: usize,
    /// Cauchy scale of the final reweighted fits, metres (0: none).
    pub cauchy: f64,
}

impl RefineSchedule {
    /// The schedule of a parameter set (`refine_radii`, `refine_iterations`, `refine_cauchy`).
    #[must_use]
    pub fn of(p: &TofParams) -> Self {
        RefineSchedule { radii: p.refine_radii, iterations: p.refine_iterations, cauchy: p.refine_cauchy }
    }
}

/// Reweighted fits at the last radius when the Cauchy scale is > 0.
const CAUCHY_FITS: usize = 5;

/// Refines `start` by nearest-landmark correspondences at each radius of the schedule in turn, then by
/// Cauchy-reweighted fits at the last radius (module doc).
#[must_use]
pub fn refine(
    start: Pose2,
    corners: &[ObservedCorner],
    map: &TofMap,
    grid: &LandmarkGrid,
    s: &RefineSchedule,
) -> Refined {
    let (radii, iters, irls) = (&s.radii, s.iterations.max(1), s.cauchy);
    let mut out = Refined { pose: start, inliers: 0, rms: f64::INFINITY };
    'radii: for &r in radii {
        for _ in 0..iters {
            let (pairs, _) = pairs_at(out.pose, corners, map, grid, r);
            if pairs.len() < 3 {
                break 'radii;
            }
            let Some(p) = procrustes(&pairs) else { break 'radii };
            let moved = (p.x - out.pose.x).hypot(p.y - out.pose.y) + (p.theta - out.pose.theta).abs();
            out.pose = p;
            if moved < 1e-7 {
                break;
            }
        }
    }
    let last = radii.last().copied().unwrap_or(0.05);
    if irls > 0.0 {
        for _ in 0..CAUCHY_FITS {
            let (pairs, _) = pairs_at(out.pose, corners, map, grid, last);
            if pairs.len() < 3 {
                break;
            }
            let w: Vec<f64> = pairs
                .iter()
                .map(|&(rp, m)| {
                    let e = (out.pose.apply(rp) - m).length() / irls;
                    1.0 / (1.0 + e * e)
                })
                .collect();
            let Some(p) = procrustes_weighted(&pairs, &w) else { break };
            out.pose = p;
        }
    }
    let (pairs, sq) = pairs_at(out.pose, corners, map, grid, last);
    out.inliers = pairs.len();
    out.rms = if pairs.is_empty() { f64::INFINITY } else { (sq / pairs.len() as f64).sqrt() };
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tof::map::Landmark;

    #[test]
    fn procrustes_rejects_degenerate_sets_and_refine_recovers_the_pose() {
        assert!(procrustes(&[]).is_none());
        let p = DVec2::new(1.0, 1.0);
        assert!(procrustes(&[(p, p), (p, p)]).is_none());
        // Landmarks on a 1 m lattice of three heights; corners are the landmarks seen from `truth`.
        let truth = Pose2::new(2.0, 1.5, 0.7);
        let lm: Vec<Landmark> = (0..24)
            .map(|i| Landmark {
                pos: DVec3::new(f64::from(i % 6), f64::from(i / 6), 0.2 + 0.4 * f64::from(i % 3)),
                count: 5,
            })
            .collect();
        let map = TofMap::for_lookup(lm.clone(), Vec::new());
        let (s, c) = truth.theta.sin_cos();
        let corners: Vec<ObservedCorner> = lm
            .iter()
            .map(|l| {
                let d = DVec2::new(l.pos.x - truth.x, l.pos.y - truth.y);
                let robot = DVec3::new(c * d.x + s * d.y, -s * d.x + c * d.y, l.pos.z);
                ObservedCorner { level: 1, u: 0.0, v: 0.0, cam: robot, robot }
            })
            .collect();
        let grid = LandmarkGrid::new(&map, 3);
        // Start 6 cm and 1.5° off: the lattice is far coarser than the radii, so every corner finds its own.
        let start = Pose2::new(2.04, 1.46, 0.7 + 0.026);
        for schedule in [
            RefineSchedule { radii: [0.15, 0.08, 0.05], iterations: 1, cauchy: 0.0 },
            RefineSchedule::of(&TofParams::default()),
        ] {
            let r = refine(start, &corners, &map, &grid, &schedule);
            // Tolerance: noise-free points, so only rounding (1e-9).
            assert!(
                (r.pose.x - 2.0).abs() < 1e-9 && (r.pose.y - 1.5).abs() < 1e-9 && (r.pose.theta - 0.7).abs() < 1e-9,
                "{schedule:?}: {:?}",
                r.pose
            );
            assert_eq!(r.inliers, 24);
            assert!(r.rms < 1e-9);
        }
        // Landmarks seen too rarely are not indexed.
        assert!(LandmarkGrid::new(&map, 6).nearest(&map, lm[0].pos, 0.1).is_none());
        // A wrong correspondence inside the last radius: one corner 4 cm off its landmark. The plain fit is pulled
        // towards it; the Cauchy-reweighted fit much less.
        let mut bad = corners.clone();
        bad[7].robot.x += 0.04;
        let err = |s: &RefineSchedule| {
            let p = refine(truth, &bad, &map, &grid, s).pose;
            (p.x - truth.x).hypot(p.y - truth.y)
        };
        let plain = err(&RefineSchedule { radii: [0.15, 0.08, 0.05], iterations: 5, cauchy: 0.0 });
        let robust = err(&RefineSchedule::of(&TofParams::default()));
        assert!(plain > 1e-3 && robust < 0.25 * plain, "plain {plain}, robust {robust}");
    }

    #[test]
    fn weighted_procrustes_checks_its_weights() {
        let pairs = [(DVec2::ZERO, DVec2::X), (DVec2::Y, DVec2::new(1.0, 1.0))];
        assert!(procrustes_weighted(&pairs, &[1.0]).is_none());
        assert!(procrustes_weighted(&pairs, &[1.0, f64::NAN]).is_none());
        assert!(procrustes_weighted(&pairs, &[-1.0, 1.0]).is_none());
        assert!(procrustes_weighted(&pairs, &[0.0, 0.0]).is_none());
        let p = procrustes_weighted(&pairs, &[2.0, 0.5]).unwrap();
        // Tolerance: an exact translation by (1, 0), so rounding only.
        assert!((p.x - 1.0).abs() < 1e-12 && p.y.abs() < 1e-12 && p.theta.abs() < 1e-12);
    }
}
