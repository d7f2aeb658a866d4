//! Time-of-flight localizer by Harris corners and spatial relations, after Almansa-Valverde et al.
//!
//! ```text
//! frame (H × W × 3 XYZ, camera frame: x right, y UP, z forward)
//!   1. I_d = linear grey of z over [z_near, z_far] (near dark, far light); invalid pixels filled, never corners
//!   2. level 1 = Harris corners of I_d; level 2 = Harris corners of GaussianBlur_σ(equalizeHist(I_d))
//!      corner 3D = foreground mean of the 3×3 XYZ;  kept when its height is in [height_min, height_max]
//!   3. relations of every same-level pair: faithful (N, Sy = dx/dy, Sz = dx/dz) or invariant (N, Δh, h̄)
//!   4. identification: |N1 − N2| < τ_si, |S1 − S2| < τ_sl (or τ_h), through a grid index; ≤ 10, level 1 first
//!   5. one planar pose (x, y, θ) per identification from its two corners; Chebyshev filter (k = 1.6); median
//!      (invariant variant, our addition: verification of the best consensus cells, least-squares refinement
//!      over all corners matched by proximity, previous-frame prior in sequences: [`refine`], [`locate`])
//!   6. map: relations stored with known poses ([`build_map`]); optionally extended with localized frames
//!      ([`Localizer::update_map`])
//! ```
//! Decisions, each documented where it is made:
//! * axes: camera x right, **y up**, z forward; robot X forward, Y left, Z up; world Z up, floor at 0
//!   ([`crate::sim::camera`]);
//! * the 3D point of a corner is the mean of the foreground pixels of its 3×3 window ([`corners`]);
//! * near-zero slope denominators: the faithful relation is dropped ([`relations`]);
//! * endpoint correspondence: canonical endpoint order (left-to-right, or higher-first for the invariant
//!   variant) ([`relations`]);
//! * several candidates: pose consensus over all candidates (default), or the paper-order closest-candidate rule
//!   with a ratio test ([`locate`]);
//! * the faithful variant reports the paper's Chebyshev + median pose; the invariant variant (with `refine`,
//!   `track`, the defaults) refines it: our additions, documented in [`refine`] and [`locate`];
//! * landmarks seen fewer than 3 times while mapping, and corners within 5 px of the border, are not used;
//! * flying pixels (between both neighbours, far from both) are made invalid before the grey image ([`corners`]);
//! * non-finite coordinates are counted and treated as invalid pixels, so they never reach a pose ([`corners`]).
//!
//! The library calls behind the command line: `peregrine sim tof` → [`crate::sim::write_sequence`];
//! `peregrine tof map DIR --out MAP` → [`map_sequence`] then [`mapfile::save`]; `peregrine tof locate DIR --map
//! MAP` → [`mapfile::load`], [`Localizer::new`], [`locate_sequence`] (and [`eval::metrics`] when the folder has
//! ground truth, [`eval::TopView`] for the plot).

pub mod corners;
pub mod eval;
pub mod locate;
pub mod map;
pub mod mapfile;
pub mod params;
pub mod pose;
pub mod refine;
pub mod relations;

pub use corners::{CornerDetector, FrameStats, ObservedCorner, detect_corners, detect_corners_with, harris_corners};
pub use locate::{FrameResult, Identification, Localizer, NotLocalized, build_map, build_map_with};
pub use map::{Landmark, StoredRelation, TofMap};
pub use params::{TofParams, Variant};

use crate::error::{Error, Result};
use crate::sim::{Sequence, Trajectory};

/// Builds a map from a sequence folder with its ground truth (`peregrine tof map`).
pub fn map_sequence(seq: &Sequence, p: &TofParams) -> Result<TofMap> {
    let gt = seq.ground_truth.as_ref().ok_or_else(|| Error::Sequence {
        path: seq.dir.join("groundtruth.txt"),
        reason: "a map needs the ground-truth poses".into(),
    })?;
    let p = TofParams { mounting: seq.info.mounting, ..*p };
    let frames = (0..seq.len()).map(|i| seq.frame(i).map(|f| (f, gt.poses[i])));
    Ok(build_map(frames, &p)?.0)
}

/// Localizes every frame of a sequence folder (`peregrine tof locate`); `progress(i)` after each frame. Set
/// `loc.params.mounting` to `seq.info.mounting` first (the camera's mounting is in the sequence's camera.json). Returns the
/// per-frame results, the estimated trajectory (localized frames only, with the sequence's timestamps) and the
/// milliseconds [`Localizer::locate`] took on each frame (reading the file excluded).
pub fn locate_sequence(
    loc: &Localizer,
    seq: &Sequence,
    mut progress: impl FnMut(usize),
) -> Result<(Vec<FrameResult>, Trajectory, Vec<f64>)> {
    let mut out = Vec::with_capacity(seq.len());
    let mut traj = Trajectory::default();
    let mut ms = Vec::with_capacity(seq.len());
    // The previous frame's pose, when it was localized (used by the invariant variant's `track`).
    let mut prior = None;
    for i in 0..seq.len() {
        let frame = seq.frame(i)?;
        let t0 = std::time::Instant::now();
        // A frame without any valid depth is "not localized", not the end of the run.
        let r = match loc.locate_with_prior(&frame, prior) {
            Err(Error::AllInvalidDepth { pixels, .. }) => FrameResult {
                pose: Err(NotLocalized::AllInvalidDepth),
                corners: Vec::new(),
                identifications: Vec::new(),
                stats: FrameStats { invalid_pixels: pixels, ..FrameStats::default() },
                degenerate_relations: 0,
                inliers: 0,
            },
            other => other?,
        };
        ms.push(t0.elapsed().as_secs_f64() * 1e3);
        prior = r.pose.ok();
        if let Ok(p) = r.pose {
            traj.times.push(seq.ground_truth.as_ref().map_or(i as f64 * 0.1, |g| g.times[i]));
            traj.poses.push(p);
        }
        out.push(r);
        progress(i);
    }
    Ok((out, traj, ms))
}
