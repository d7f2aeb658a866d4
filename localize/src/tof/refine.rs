//! Our addition to step 5 for the invariant variant (`refine: true`): verification of the consensus and a final
//! least-squares refinement of (x, y, θ). Not in the paper; the faithful variant never uses it.
//!
//! ```text
//! grid     = usable landmarks (seen ≥ min_landmark_views times) in 0.15 m cells
//! for each of the `verify_cells` best-supported, mutually distinct consensus cells:
//!     pose_0 = median(chebyshev_filter(estimates of the cell's identifications, k))      (the paper's step 5)
//!     for radius in refine_radii (0.15, 0.08, 0.05 m):
//!         pairs = { (robot(c), landmark) : c observed corner, landmark = nearest usable landmark to
//!                   pose ⊕ robot(c) in 3D, within radius }
//!         stop when |pairs| < 3;  pose = procrustes(pairs)   (closed-form 2D rigid least squares)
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

use super::corners::ObservedCorner;
use super::map::TofMap;
use crate::sim::Pose2;
use glam::{DVec2, DVec3};
use std::collections::HashMap;

const CELL: f64 = 0.15;

/// The usable landmarks of a map in a 3D grid of 0.15 m cells, for nearest-landmark queries within ≤ 0.15 m.
#[derive(Debug, Clone, Default)]
pub struct LandmarkGrid {
    cells: HashMap<(i32, i32, i32), Vec<u32>>,
}

fn cell(p: DVec3) -> (i32, i32, i32) {
    ((p.x / CELL).floor() as i32, (p.y / CELL).floor() as i32, (p.z / CELL).floor() as i32)
}

impl LandmarkGrid {
    /// Indexes the landmarks of `map` seen at least `min_views` times (non-finite positions skipped).
    #[must_use]
    pub fn new(map: &TofMap, min_views: u32) -> Self {
        let mut cells: HashMap<(i32, i32, i32), Vec<u32>> = HashMap::new();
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
        let (cx, cy, cz) = cell(p);
        let mut best: Option<(u32, f64)> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    for &id in self.cells.get(&(cx + dx, cy + dy, cz + dz)).into_iter().flatten() {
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
    if pairs.len() < 2 {
        return None;
    }
    let n = pairs.len() as f64;
    let rc = pairs.iter().map(|p| p.0).sum::<DVec2>() / n;
    let mc = pairs.iter().map(|p| p.1).sum::<DVec2>() / n;
    let (mut dot, mut cross) = (0.0, 0.0);
    for &(r, m) in pairs {
        let (a, b) = (r - rc, m - mc);
        dot += a.x * b.x + a.y * b.y;
        cross += a.x * b.y - a.y * b.x;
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

/// Refines `start` by nearest-landmark correspondences at each radius of `radii` in turn (module doc).
#[must_use]
pub fn refine(start: Pose2, corners: &[ObservedCorner], map: &TofMap, grid: &LandmarkGrid, radii: &[f64]) -> Refined {
    let mut out = Refined { pose: start, inliers: 0, rms: f64::INFINITY };
    for &r in radii {
        let (pairs, _) = pairs_at(out.pose, corners, map, grid, r);
        if pairs.len() < 3 {
            break;
        }
        let Some(p) = procrustes(&pairs) else { break };
        out.pose = p;
    }
    let last = radii.last().copied().unwrap_or(0.05);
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
        let r = refine(start, &corners, &map, &grid, &[0.15, 0.08, 0.05]);
        // Tolerance: noise-free points, so only rounding (1e-9).
        assert!((r.pose.x - 2.0).abs() < 1e-9 && (r.pose.y - 1.5).abs() < 1e-9 && (r.pose.theta - 0.7).abs() < 1e-9);
        assert_eq!(r.inliers, 24);
        assert!(r.rms < 1e-9);
        // Landmarks seen too rarely are not indexed.
        assert!(LandmarkGrid::new(&map, 6).nearest(&map, lm[0].pos, 0.1).is_none());
    }
}
