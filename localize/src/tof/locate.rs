//! Steps 4–5 on a frame: identification against the map, one pose per identification, Chebyshev, median.
//!
//! ```text
//! corners  = detect_corners(frame)                      (fewer than 2 usable: NotLocalized, not an error)
//! rels     = relations(corners, variant), sorted level 1 first, then longest N first
//! index    = stored relations of the variant whose two landmarks were each seen ≥ min_landmark_views times
//! consensus (default):
//!     for r in rels while hypotheses < max_hypotheses:
//!         for every stored s near r with identifies(r, s), once per landmark pair:
//!             hypothesis (r, s, pose_from_pair(robot(r.a), robot(r.b), map(s.a), map(s.b)))
//!     vote the hypotheses' poses into (10 cm, 10 cm, 3°) cells; best cell = most votes in its 3×3×3 block
//!     identifications = hypotheses within (20 cm, 20 cm, 6°) of the best cell, one per relation, in relation
//!                       order (level 1 first), at most max_identifications
//! paper order (consensus = false):
//!     for r in rels while identifications < max_identifications:
//!         best = candidate with the smallest Σ_k |r_k − s_k| / τ_k;  other = best candidate naming other landmarks
//!         skip r if other exists and d(best) ≥ ratio · d(other)        (ambiguous)
//!         identification (r, best)
//! pose = median(chebyshev_filter(identification poses, k))                 (faithful: always this, the paper's)
//! invariant with refine (default; our addition, see super::refine):
//!     the identifications of each of the verify_cells (3) best distinct consensus cells give a pose as above;
//!     each pose is refined by least squares over all corners matched to landmarks by proximity, and the one
//!     explaining the most corners (inliers; then the smaller RMS) is the frame's pose; with `track` and the
//!     previous frame's pose as a prior (`locate_with_prior`), the prior's cell is verified too and wins when it
//!     explains ≥ track_ratio (0.8) of the best cell's inliers (the lab's copies of identical furniture explain
//!     a frame as well as the truth, and only continuity tells them apart)
//! ```
//! Longest pairs first: the heading error of an estimate falls as 1 / baseline. Endpoints are put in
//! correspondence by their canonical order ([`super::relations`]): first with first.
//!
//! **Why the consensus.** The laboratory, like the paper's room, has identical chairs and tables: a relation
//! between two corners of one chair matches the same relation on the other chair within every tolerance, and
//! with 1 cm of noise the wrong one is as often the nearer. Resolving relations one at a time then gives
//! identification precisions of 10–20 % and medians far from the truth (measured: 49–150 cm for the invariant
//! variant). Each candidate implies a pose, and only the right ones agree: voting on the poses and keeping the
//! candidates of the winning cell resolves the ambiguity with a few hundred hash updates. The paper's resolution is
//! kept (`consensus: false`) for comparison. Landmarks seen fewer than 3 times while mapping are
//! viewpoint-dependent (occlusion junctions, edges leaving the image) and are not indexed.
//!
//! `consensus` is our addition, not the paper's; the rest of steps 4–5 is as the paper: the
//! identification test, ≤ 10 identifications (level 1 first), one pose each, Chebyshev k = 1.6, median.

use super::corners::{CornerDetector, FrameStats, ObservedCorner, detect_corners_with, harris_corners};
use super::map::TofMap;
use super::params::{TofParams, Variant};
use super::pose::{chebyshev_filter, median_pose, pose_from_pair};
use super::refine::{LandmarkGrid, RefineSchedule};
use super::relations::{RelationIndex, identifies, relations, tolerances};
use crate::error::{Error, Result};
use crate::sim::{Pose2, TofFrame};
use glam::{DVec2, DVec3};

/// One identification: an observed relation matched to a stored one, and the pose it implies.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Identification {
    /// Level of the relation.
    pub level: u8,
    /// Observed endpoints (indices into [`FrameResult::corners`]), canonical order.
    pub observed: (usize, usize),
    /// Map landmarks they were put in correspondence with, same order.
    pub landmarks: (u32, u32),
    /// Pose estimate of this identification.
    pub estimate: Pose2,
    /// Survived the Chebyshev filter.
    pub kept: bool,
}

/// Why a frame was not localized.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NotLocalized {
    /// Every pixel of the frame had invalid (or non-finite) depth.
    AllInvalidDepth,
    /// Fewer than two usable corners.
    FewCorners {
        /// Usable corners.
        usable: usize,
    },
    /// Fewer identifications than `min_identifications`.
    FewIdentifications {
        /// Identifications found.
        found: usize,
    },
}

/// The outcome of localizing one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameResult {
    /// The pose, when localized.
    pub pose: Result<Pose2, NotLocalized>,
    /// Corners used (both levels).
    pub corners: Vec<ObservedCorner>,
    /// Identifications, in the order found.
    pub identifications: Vec<Identification>,
    /// Pixel and corner counts.
    pub stats: FrameStats,
    /// Relations dropped for a near-zero slope denominator (faithful variant).
    pub degenerate_relations: usize,
    /// Corners within the last refinement radius of a map landmark at the final pose (0 without `refine`).
    pub inliers: usize,
}

/// A map with its relation index, ready to localize frames: the library side of `peregrine tof locate`.
#[derive(Debug, Clone)]
pub struct Localizer {
    /// The map.
    pub map: TofMap,
    /// Parameters (the variant among them).
    pub params: TofParams,
    /// Corner detector ([`harris_corners`] unless replaced).
    pub detector: CornerDetector,
    index: RelationIndex,
    grid: LandmarkGrid,
}

impl Localizer {
    /// Indexes the relations of `params.variant` in `map`; an error when the map holds none.
    pub fn new(map: TofMap, params: TofParams) -> Result<Localizer> {
        params.validate()?;
        let mut index = RelationIndex::new(tolerances(&params));
        for (i, r) in map.relations.iter().enumerate() {
            let views = |l: u32| map.landmarks[l as usize].count;
            if r.variant == params.variant
                && views(r.a) >= params.min_landmark_views
                && views(r.b) >= params.min_landmark_views
            {
                index.insert(i as u32, r.level, &r.desc);
            }
        }
        if index.cells() == 0 || map.landmarks.is_empty() {
            return Err(Error::EmptyMap);
        }
        let grid = LandmarkGrid::new(&map, params.min_landmark_views);
        Ok(Localizer { map, params, detector: harris_corners, index, grid })
    }

    /// Localizes one frame (module doc). Errors only for unusable input (wrong shape, all-invalid depth); a frame
    /// that cannot be localized is an `Ok` with `pose: Err(NotLocalized)`.
    pub fn locate(&self, frame: &TofFrame) -> Result<FrameResult> {
        self.locate_with_prior(frame, None)
    }

    /// [`Localizer::locate`] with the pose of the previous frame as a prior (used by the invariant variant with
    /// `refine` and `track`; ignored otherwise): the consensus cell of the prior is verified besides the best
    /// cells, and it is kept when it explains at least `track_ratio` of the corners that the best cell explains.
    pub fn locate_with_prior(&self, frame: &TofFrame, prior: Option<Pose2>) -> Result<FrameResult> {
        let (corners, stats) = detect_corners_with(frame, &self.params, self.detector)?;
        Ok(self.locate_corners_with_prior(corners, stats, prior))
    }

    /// Steps 3–5 on corners found elsewhere (or synthesised by a test): relations, identification, pose.
    #[must_use]
    pub fn locate_corners(&self, corners: Vec<ObservedCorner>, stats: FrameStats) -> FrameResult {
        self.locate_corners_with_prior(corners, stats, None)
    }

    /// [`Localizer::locate_corners`] with a prior pose (see [`Localizer::locate_with_prior`]).
    #[must_use]
    pub fn locate_corners_with_prior(
        &self,
        corners: Vec<ObservedCorner>,
        stats: FrameStats,
        prior: Option<Pose2>,
    ) -> FrameResult {
        let p = &self.params;
        let mut res = FrameResult {
            pose: Err(NotLocalized::FewCorners { usable: corners.len() }),
            corners,
            identifications: Vec::new(),
            stats,
            degenerate_relations: 0,
            inliers: 0,
        };
        if res.corners.len() < 2 {
            return res;
        }
        let (mut rels, degenerate) = relations(&res.corners, p.variant, p);
        res.degenerate_relations = degenerate;
        rels.sort_by(|a, b| a.level.cmp(&b.level).then(b.desc[0].total_cmp(&a.desc[0])));
        let refine = p.refine && p.variant == Variant::Invariant;
        let prior = prior.filter(|_| refine && p.track && p.consensus);
        let sets = if p.consensus {
            self.identify_by_consensus(&rels, &res.corners, if refine { p.verify_cells } else { 1 }, prior)
        } else {
            vec![self.identify_first(&rels, &res.corners)]
        };
        // Step 5 on each candidate set (one set unless `refine`): Chebyshev filter, median; then, with `refine`,
        // the verification and least-squares refinement of `super::refine`, keeping the best-supported set.
        let mut best: Option<(Vec<Identification>, Pose2, usize, f64)> = None;
        let mut tracked: Option<(Vec<Identification>, Pose2, usize, f64)> = None;
        let mut most = 0;
        let n_sets = sets.len();
        for (k, mut ids) in sets.into_iter().enumerate() {
            most = most.max(ids.len());
            if ids.len() < p.min_identifications {
                continue;
            }
            let est: Vec<Pose2> = ids.iter().map(|i| i.estimate).collect();
            let keep = chebyshev_filter(&est, p.chebyshev_k);
            for &i in &keep {
                ids[i].kept = true;
            }
            let surv: Vec<Pose2> = keep.iter().map(|&i| est[i]).collect();
            let Some(pose) = median_pose(&surv) else { continue };
            if !refine {
                best = Some((ids, pose, 0, 0.0));
                break;
            }
            let r = super::refine::refine(pose, &res.corners, &self.map, &self.grid, &RefineSchedule::of(p));
            if prior.is_some() && k + 1 == n_sets {
                tracked = Some((ids, r.pose, r.inliers, r.rms));
                continue;
            }
            let better = best.as_ref().is_none_or(|b| r.inliers > b.2 || (r.inliers == b.2 && r.rms < b.3));
            if better {
                best = Some((ids, r.pose, r.inliers, r.rms));
            }
        }
        if let Some(t) = tracked
            && best.as_ref().is_none_or(|b| t.2 as f64 >= p.track_ratio * b.2 as f64)
        {
            best = Some(t);
        }
        match best {
            Some((ids, pose, inliers, _)) => {
                res.identifications = ids;
                res.inliers = inliers;
                res.pose = Ok(pose);
            }
            None => res.pose = Err(NotLocalized::FewIdentifications { found: most }),
        }
        res
    }

    /// The paper's identification: relations in order, each resolved on its own (module doc), first
    /// `max_identifications` kept.
    fn identify_first(&self, rels: &[super::relations::Relation], corners: &[ObservedCorner]) -> Vec<Identification> {
        let p = &self.params;
        let tol = tolerances(p);
        let mut out = Vec::new();
        for r in rels {
            if out.len() >= p.max_identifications {
                break;
            }
            let mut best: Option<(f64, u32)> = None;
            let mut cands: Vec<(f64, u32)> = Vec::new();
            self.index.candidates(r.level, &r.desc, |id| {
                let s = &self.map.relations[id as usize];
                if identifies(&r.desc, &s.desc, &tol) {
                    let d: f64 = (0..3).map(|k| (r.desc[k] - s.desc[k]).abs() / tol[k]).sum();
                    cands.push((d, id));
                    if best.is_none_or(|(bd, _)| d < bd) {
                        best = Some((d, id));
                    }
                }
            });
            let Some((bd, bid)) = best else { continue };
            let bs = self.map.relations[bid as usize];
            let other = cands
                .iter()
                .filter(|&&(_, id)| {
                    let s = &self.map.relations[id as usize];
                    (s.a, s.b) != (bs.a, bs.b)
                })
                .map(|&(d, _)| d)
                .fold(f64::INFINITY, f64::min);
            if other.is_finite() && bd >= p.ratio * other {
                continue;
            }
            let xy = |v: DVec3| DVec2::new(v.x, v.y);
            let (ca, cb) = (&corners[r.a], &corners[r.b]);
            let (la, lb) = (self.map.landmarks[bs.a as usize].pos, self.map.landmarks[bs.b as usize].pos);
            let Some(estimate) = pose_from_pair(xy(ca.robot), xy(cb.robot), xy(la), xy(lb), p.min_baseline) else {
                continue;
            };
            out.push(Identification {
                level: r.level,
                observed: (r.a, r.b),
                landmarks: (bs.a, bs.b),
                estimate,
                kept: false,
            });
        }
        out
    }

    /// Consensus identification: every candidate of every relation (up to `max_hypotheses`) votes for its pose in
    /// a (10 cm, 10 cm, 3°) grid; the identifications are then the candidates, one per relation and in relation
    /// order, whose pose lies within (20 cm, 20 cm, 6°) of the best-supported cell, at most `max_identifications`.
    /// Returns one such set for each of the `cells` best-supported cells that are not within two cells of a better
    /// one (best first; `cells = 1` is the plain consensus), then, with a prior, the set of the prior's cell.
    fn identify_by_consensus(
        &self,
        rels: &[super::relations::Relation],
        corners: &[ObservedCorner],
        cells: usize,
        prior: Option<Pose2>,
    ) -> Vec<Vec<Identification>> {
        let p = &self.params;
        let tol = tolerances(p);
        let xy = |v: DVec3| DVec2::new(v.x, v.y);
        // (relation index, landmarks, pose)
        let mut hyp: Vec<(usize, (u32, u32), Pose2)> = Vec::new();
        for (ri, r) in rels.iter().enumerate() {
            if hyp.len() >= p.max_hypotheses {
                break;
            }
            let (ca, cb) = (&corners[r.a], &corners[r.b]);
            let mut seen: Vec<(u32, u32)> = Vec::new();
            self.index.candidates(r.level, &r.desc, |id| {
                let s = &self.map.relations[id as usize];
                if !identifies(&r.desc, &s.desc, &tol) || seen.contains(&(s.a, s.b)) {
                    return;
                }
                seen.push((s.a, s.b));
                let (la, lb) = (self.map.landmarks[s.a as usize].pos, self.map.landmarks[s.b as usize].pos);
                if let Some(est) = pose_from_pair(xy(ca.robot), xy(cb.robot), xy(la), xy(lb), p.min_baseline) {
                    hyp.push((ri, (s.a, s.b), est));
                }
            });
        }
        if hyp.is_empty() {
            return Vec::new();
        }
        let (cxy, cth) = (0.10, 3f64.to_radians());
        let nth = (std::f64::consts::TAU / cth).ceil() as i64;
        let bin = |q: &Pose2| {
            (
                (q.x / cxy).floor() as i64,
                (q.y / cxy).floor() as i64,
                (crate::sim::wrap_angle(q.theta) / cth).floor() as i64,
            )
        };
        let mut votes: std::collections::HashMap<(i64, i64, i64), u32> = std::collections::HashMap::new();
        for (_, _, q) in &hyp {
            *votes.entry(bin(q)).or_default() += 1;
        }
        let wrap_t = |t: i64| (t + nth / 2).rem_euclid(nth) - nth / 2;
        let support = |c: &(i64, i64, i64)| -> u32 {
            let mut n = 0;
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dt in -1..=1 {
                        n += votes.get(&(c.0 + dx, c.1 + dy, wrap_t(c.2 + dt))).copied().unwrap_or(0);
                    }
                }
            }
            n
        };
        // Cells by support; ties broken by the cell key so the result does not depend on hash order.
        type Cell = (i64, i64, i64);
        let mut ranked: Vec<(u32, std::cmp::Reverse<Cell>)> =
            votes.keys().map(|c| (support(c), std::cmp::Reverse(*c))).collect();
        ranked.sort_unstable_by(|a, b| b.cmp(a));
        let mut chosen: Vec<(i64, i64, i64)> = Vec::new();
        for (_, std::cmp::Reverse(c)) in ranked {
            if chosen.len() >= cells.max(1) {
                break;
            }
            let near =
                |o: &(i64, i64, i64)| (o.0 - c.0).abs() <= 2 && (o.1 - c.1).abs() <= 2 && wrap_t(o.2 - c.2).abs() <= 2;
            if !chosen.iter().any(near) {
                chosen.push(c);
            }
        }
        // The prior's cell goes last (the caller knows it is the prior's).
        if let Some(q) = prior {
            chosen.push(bin(&q));
        }
        chosen
            .iter()
            .map(|best| {
                let centre =
                    Pose2::new((best.0 as f64 + 0.5) * cxy, (best.1 as f64 + 0.5) * cxy, (best.2 as f64 + 0.5) * cth);
                let mut used = vec![false; rels.len()];
                let mut ids = Vec::new();
                for &(ri, lm, q) in &hyp {
                    if ids.len() >= p.max_identifications {
                        break;
                    }
                    let close = (q.x - centre.x).abs() < 2.0 * cxy
                        && (q.y - centre.y).abs() < 2.0 * cxy
                        && crate::sim::wrap_angle(q.theta - centre.theta).abs() < 2.0 * cth;
                    if !close || used[ri] {
                        continue;
                    }
                    used[ri] = true;
                    let r = &rels[ri];
                    ids.push(Identification {
                        level: r.level,
                        observed: (r.a, r.b),
                        landmarks: lm,
                        estimate: q,
                        kept: false,
                    });
                }
                ids
            })
            .collect()
    }

    /// Optional map update: adds a localized frame's corners and relations to the map at its estimated pose, and
    /// indexes the new relations of the active variant. Returns the number of relations added (0 when the frame
    /// was not localized).
    pub fn update_map(&mut self, res: &FrameResult) -> usize {
        let Ok(pose) = res.pose else { return 0 };
        let added = self.map.add_frame(&res.corners, pose, &self.params);
        for &id in &added {
            let r = self.map.relations[id as usize];
            if r.variant == self.params.variant {
                self.index.insert(id, r.level, &r.desc);
            }
        }
        self.grid = LandmarkGrid::new(&self.map, self.params.min_landmark_views);
        added.len()
    }

    /// The active variant.
    pub fn variant(&self) -> Variant {
        self.params.variant
    }
}

/// Builds a map from frames with their true robot poses: the library side of `peregrine tof map`.
/// Frames that cannot be used (all-invalid depth) are skipped and counted in the second value.
pub fn build_map(
    frames: impl IntoIterator<Item = Result<(TofFrame, Pose2)>>,
    p: &TofParams,
) -> Result<(TofMap, usize)> {
    build_map_with(frames, p, harris_corners)
}

/// [`build_map`] with another corner detector.
pub fn build_map_with(
    frames: impl IntoIterator<Item = Result<(TofFrame, Pose2)>>,
    p: &TofParams,
    detector: CornerDetector,
) -> Result<(TofMap, usize)> {
    p.validate()?;
    let mut map = TofMap::new();
    let mut skipped = 0;
    for item in frames {
        let (frame, pose) = item?;
        match detect_corners_with(&frame, p, detector) {
            Ok((corners, _)) => {
                map.add_frame(&corners, pose, p);
            }
            Err(Error::AllInvalidDepth { .. }) => skipped += 1,
            Err(e) => return Err(e),
        }
    }
    Ok((map, skipped))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::{Mounting, Rng};

    /// Corners of world points `pts` seen from robot pose `pose` (all levels 1), as the detector would give them
    /// without noise.
    fn observe(pts: &[DVec3], pose: Pose2, m: &Mounting) -> Vec<ObservedCorner> {
        let (s, c) = pose.theta.sin_cos();
        pts.iter()
            .map(|w| {
                let d = DVec2::new(w.x - pose.x, w.y - pose.y);
                let robot = DVec3::new(c * d.x + s * d.y, -s * d.x + c * d.y, w.z);
                ObservedCorner { level: 1, u: 0.0, v: 0.0, cam: m.robot_to_cam(robot), robot }
            })
            .collect()
    }

    fn world_points(n: usize, seed: u64) -> Vec<DVec3> {
        let mut r = Rng::new(seed);
        (0..n).map(|_| DVec3::new(3.0 + 2.0 * r.uniform(), -1.5 + 3.0 * r.uniform(), 0.1 + 1.5 * r.uniform())).collect()
    }

    #[test]
    fn both_variants_recover_the_pose_of_synthetic_corners() {
        let p = TofParams { min_landmark_views: 1, ..TofParams::default() };
        let pts = world_points(14, 9);
        let map_pose = Pose2::new(0.2, 0.1, 0.05);
        let mut map = TofMap::new();
        map.add_frame(&observe(&pts, map_pose, &p.mounting), map_pose, &p);
        // Faithful: slopes depend on the heading only, so a translated robot with the same heading is found.
        // Invariant: any pose that sees the points.
        for (variant, truth, consensus) in [
            (Variant::Faithful, Pose2::new(0.5, -0.2, 0.05), false),
            (Variant::Invariant, Pose2::new(0.6, -0.3, -0.2), false),
            (Variant::Faithful, Pose2::new(0.5, -0.2, 0.05), true),
            (Variant::Invariant, Pose2::new(0.6, -0.3, -0.2), true),
        ] {
            let loc = Localizer::new(map.clone(), TofParams { variant, consensus, ..p }).unwrap();
            let res = loc.locate_corners(observe(&pts, truth, &p.mounting), FrameStats::default());
            let got = res.pose.unwrap_or_else(|e| panic!("{variant:?}: {e:?}"));
            // Tolerance: noise-free corners, so only rounding: 1e-9 m and 1e-9 rad.
            assert!((got.x - truth.x).abs() < 1e-9 && (got.y - truth.y).abs() < 1e-9, "{variant:?} {got:?}");
            assert!(crate::sim::wrap_angle(got.theta - truth.theta).abs() < 1e-9);
            assert!(res.identifications.len() <= p.max_identifications && !res.identifications.is_empty());
        }
        // Faithful at a heading 5 degrees off: the slopes move by more than τ_sl and nothing is identified.
        let loc = Localizer::new(map.clone(), p).unwrap();
        let res =
            loc.locate_corners(observe(&pts, Pose2::new(0.5, -0.2, 0.05 + 0.087), &p.mounting), FrameStats::default());
        assert!(res.pose.is_err());
    }

    #[test]
    fn the_prior_decides_between_identical_copies() {
        // Two identical groups of corners 3 m apart: a frame of one group is explained equally well by both.
        let p = TofParams { min_landmark_views: 1, variant: Variant::Invariant, ..TofParams::default() };
        let pts = world_points(10, 3);
        let copy: Vec<DVec3> = pts.iter().map(|q| *q + DVec3::new(0.0, 3.0, 0.0)).collect();
        let mut map = TofMap::new();
        map.add_frame(&observe(&pts, Pose2::default(), &p.mounting), Pose2::default(), &p);
        map.add_frame(&observe(&copy, Pose2::default(), &p.mounting), Pose2::default(), &p);
        let loc = Localizer::new(map, p).unwrap();
        let truth = Pose2::new(0.3, -0.2, 0.1);
        let twin = Pose2::new(0.3, 2.8, 0.1);
        for (prior, want) in [(Pose2::new(0.35, -0.25, 0.12), truth), (Pose2::new(0.25, 2.85, 0.08), twin)] {
            let res =
                loc.locate_corners_with_prior(observe(&pts, truth, &p.mounting), FrameStats::default(), Some(prior));
            let got = res.pose.unwrap();
            // Tolerance: noise-free corners, so only rounding: 1e-9 m and 1e-9 rad.
            assert!((got.x - want.x).abs() < 1e-9 && (got.y - want.y).abs() < 1e-9, "{got:?} want {want:?}");
            assert!(crate::sim::wrap_angle(got.theta - want.theta).abs() < 1e-9);
            assert_eq!(res.inliers, 10);
        }
    }

    #[test]
    fn few_corners_and_empty_maps() {
        let p = TofParams { min_landmark_views: 1, ..TofParams::default() };
        assert!(matches!(Localizer::new(TofMap::new(), p), Err(Error::EmptyMap)));
        let pts = world_points(6, 2);
        let mut map = TofMap::new();
        map.add_frame(&observe(&pts, Pose2::default(), &p.mounting), Pose2::default(), &p);
        let loc = Localizer::new(map, p).unwrap();
        let one = observe(&pts[..1], Pose2::default(), &p.mounting);
        assert_eq!(loc.locate_corners(one, FrameStats::default()).pose, Err(NotLocalized::FewCorners { usable: 1 }));
        // Corners of an unrelated scene: no identification, reported, not a crash.
        let other = observe(&world_points(6, 77), Pose2::default(), &p.mounting);
        assert!(matches!(
            loc.locate_corners(other, FrameStats::default()).pose,
            Err(NotLocalized::FewIdentifications { .. })
        ));
    }

    #[test]
    fn map_update_adds_and_indexes() {
        let p =
            TofParams { variant: Variant::Invariant, ..TofParams { min_landmark_views: 1, ..TofParams::default() } };
        let pts = world_points(10, 4);
        let mut map = TofMap::new();
        map.add_frame(&observe(&pts[..6], Pose2::default(), &p.mounting), Pose2::default(), &p);
        let mut loc = Localizer::new(map, p).unwrap();
        let before = loc.map.relations.len();
        let truth = Pose2::new(0.1, 0.0, 0.1);
        let res = loc.locate_corners(observe(&pts, truth, &p.mounting), FrameStats::default());
        assert!(res.pose.is_ok());
        assert!(loc.update_map(&res) > 0 && loc.map.relations.len() > before);
        // The new points (6..10) are now known: a frame of them alone localizes.
        let res = loc.locate_corners(observe(&pts[5..], truth, &p.mounting), FrameStats::default());
        assert!(res.pose.is_ok(), "{:?}", res.pose);
    }
}
