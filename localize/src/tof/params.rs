//! Parameters of the ToF localizer, with their defaults and validation.

use crate::error::{Error, Result};
use crate::sim::Mounting;
use serde::{Deserialize, Serialize};

/// Which relation descriptor identifies corners.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Variant {
    /// The paper's relations: (N, Sy, Sz) from camera coordinates, tolerances τ_si, τ_sl.
    #[default]
    Faithful,
    /// Pose-invariant relations: (N, Δh, h̄), distance, height difference and mean height of the endpoints above the
    /// floor; tolerances τ_si, τ_h.
    Invariant,
}

impl std::str::FromStr for Variant {
    type Err = Error;
    fn from_str(s: &str) -> Result<Variant> {
        match s {
            "faithful" => Ok(Variant::Faithful),
            "invariant" => Ok(Variant::Invariant),
            _ => Err(Error::param("variant", s, "must be faithful or invariant")),
        }
    }
}

/// Parameters of corner detection, relations, identification and pose (defaults in brackets).
/// Map files store these as JSON; fields missing from an older file take their defaults.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct TofParams {
    /// Depth mapped to grey 0 (0.3 m).
    pub z_near: f64,
    /// Depth mapped to grey 255 (5.0 m).
    pub z_far: f64,
    /// Gaussian σ of level 2 (1.0 px); the kernel size is OpenCV's for an 8-bit image, `round(6σ + 1) | 1`.
    pub sigma: f64,
    /// Harris free parameter (0.04).
    pub harris_k: f64,
    /// Harris block size (3).
    pub block_size: usize,
    /// Sobel aperture (3).
    pub gradient_size: i32,
    /// Maximum level-1 corners (20).
    pub max_corners_l1: usize,
    /// Maximum level-2 corners (30).
    pub max_corners_l2: usize,
    /// good-features quality level (0.01).
    pub quality_level: f64,
    /// Minimum distance between corners of one level, px (4).
    pub min_distance: f64,
    /// A pixel between both neighbours of a row or column, farther than this from each, is a flying pixel (0.10 m).
    pub flying_jump: f64,
    /// Corners closer than this to the image border are dropped: an edge leaving the image makes a corner that
    /// moves with the camera (5 px).
    pub border_margin: usize,
    /// Stored relations are used only when both landmarks were observed at least this often while mapping: a
    /// physical corner is seen from many poses, a viewpoint-dependent one (occlusion junction) about once (3).
    pub min_landmark_views: u32,
    /// Depth spread that separates foreground from background in a corner's 3 × 3 window (0.05 m).
    pub foreground_jump: f64,
    /// Kept corners have a height above the floor in `[height_min, height_max]` (0.05 m, 2.0 m).
    pub height_min: f64,
    /// See `height_min`.
    pub height_max: f64,
    /// Relations with a slope denominator |Δy| or |Δz| below this are not used by the faithful variant (0.01 m).
    pub min_denominator: f64,
    /// Pairs whose endpoints differ in height by less than this are ordered by camera x (0.03 m), see the module doc.
    pub order_eps: f64,
    /// τ_si, distance tolerance (0.005 m).
    pub tau_si: f64,
    /// τ_sl, slope tolerance of the faithful variant (0.005).
    pub tau_sl: f64,
    /// τ_h, height tolerance of the invariant variant (0.01 m).
    pub tau_h: f64,
    /// A relation whose best candidate is not clearly better than the best candidate naming other corners
    /// (distance ratio ≥ this) is ambiguous and skipped (0.7).
    pub ratio: f64,
    /// Resolve candidates by pose consensus (true, our addition; see `locate`) instead of one relation at a time
    /// as the paper (false).
    pub consensus: bool,
    /// Pose hypotheses gathered at most for the consensus (400).
    pub max_hypotheses: usize,
    /// At most this many identifications a frame (10).
    pub max_identifications: usize,
    /// Identifications whose endpoints are closer than this horizontally give no pose (0.15 m).
    pub min_baseline: f64,
    /// Chebyshev k (1.6).
    pub chebyshev_k: f64,
    /// Fewer surviving identifications than this: not localized (1).
    pub min_identifications: usize,
    /// Invariant variant only: verify the `verify_cells` best consensus cells and refine the pose by least squares
    /// over all corners matched to landmarks by proximity (true; our addition, see `refine`). The faithful variant
    /// always reports the paper's Chebyshev + median.
    pub refine: bool,
    /// Consensus cells verified when `refine` (3).
    pub verify_cells: usize,
    /// Correspondence radii of the refinement passes, metres, each ≤ 0.15 (0.15, 0.08, 0.05).
    pub refine_radii: [f64; 3],
    /// Fits at most this many times at each radius, re-pairing corners and landmarks after each fit, until the pose
    /// stops moving (5; 1 = one fit a radius).
    pub refine_iterations: usize,
    /// Scale c of the Cauchy weights `1 / (1 + (e / c)²)` of the final reweighted fits at the last radius, metres
    /// (0.01; 0 turns them off). A wrong correspondence inside the radius then pulls the pose far less than a
    /// right one.
    pub refine_cauchy: f64,
    /// Invariant variant with `refine` only: use the previous frame's pose as a prior in sequences (true; our
    /// addition, see `locate`). Single frames ([`crate::tof::Localizer::locate`]) have no prior.
    pub track: bool,
    /// The prior's cell wins when its inliers are at least this share of the best cell's (0.8).
    pub track_ratio: f64,
    /// Relation descriptor.
    pub variant: Variant,
    /// The camera's mounting on the robot.
    pub mounting: Mounting,
}

impl Default for TofParams {
    fn default() -> Self {
        TofParams {
            z_near: 0.3,
            z_far: 5.0,
            sigma: 1.0,
            harris_k: 0.04,
            block_size: 3,
            gradient_size: 3,
            max_corners_l1: 20,
            max_corners_l2: 30,
            quality_level: 0.01,
            min_distance: 4.0,
            flying_jump: 0.10,
            border_margin: 5,
            min_landmark_views: 3,
            foreground_jump: 0.05,
            height_min: 0.05,
            height_max: 2.0,
            min_denominator: 0.01,
            order_eps: 0.03,
            tau_si: 0.005,
            tau_sl: 0.005,
            tau_h: 0.01,
            ratio: 0.7,
            consensus: true,
            max_hypotheses: 400,
            max_identifications: 10,
            min_baseline: 0.15,
            chebyshev_k: 1.6,
            min_identifications: 1,
            refine: true,
            verify_cells: 3,
            refine_radii: [0.15, 0.08, 0.05],
            refine_iterations: 5,
            refine_cauchy: 0.01,
            track: true,
            track_ratio: 0.8,
            variant: Variant::Faithful,
            mounting: Mounting::default(),
        }
    }
}

impl TofParams {
    /// Checks every parameter; the error names the first bad one.
    pub fn validate(&self) -> Result<()> {
        let pos = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 { Ok(()) } else { Err(Error::param(name, v, "must be finite and > 0")) }
        };
        pos("z_near", self.z_near)?;
        pos("z_far", self.z_far)?;
        if self.z_far <= self.z_near {
            return Err(Error::param("z_far", self.z_far, "must exceed z_near"));
        }
        pos("sigma", self.sigma)?;
        pos("foreground_jump", self.foreground_jump)?;
        pos("flying_jump", self.flying_jump)?;
        pos("min_denominator", self.min_denominator)?;
        pos("tau_si", self.tau_si)?;
        pos("tau_sl", self.tau_sl)?;
        pos("tau_h", self.tau_h)?;
        pos("order_eps", self.order_eps)?;
        if !self.harris_k.is_finite() || !self.min_baseline.is_finite() || self.min_baseline < 0.0 {
            return Err(Error::param("harris_k/min_baseline", self.harris_k, "must be finite (min_baseline >= 0)"));
        }
        if !(self.quality_level > 0.0 && self.quality_level < 1.0) {
            return Err(Error::param("quality_level", self.quality_level, "must be in (0, 1)"));
        }
        if !(self.min_distance.is_finite() && self.min_distance >= 0.0) {
            return Err(Error::param("min_distance", self.min_distance, "must be finite and >= 0"));
        }
        if !(self.height_min.is_finite() && self.height_max.is_finite() && self.height_max > self.height_min) {
            return Err(Error::param("height_max", self.height_max, "height interval must be finite and non-empty"));
        }
        if !(self.ratio > 0.0 && self.ratio <= 1.0) {
            return Err(Error::param("ratio", self.ratio, "must be in (0, 1]"));
        }
        if !(self.chebyshev_k.is_finite() && self.chebyshev_k > 1.0) {
            return Err(Error::param("chebyshev_k", self.chebyshev_k, "must be finite and > 1"));
        }
        if self.block_size == 0 || self.block_size.is_multiple_of(2) {
            return Err(Error::param("block_size", self.block_size, "must be odd and > 0"));
        }
        if self.max_corners_l1 + self.max_corners_l2 == 0 || self.max_corners_l1.max(self.max_corners_l2) > 500 {
            return Err(Error::param("max_corners", self.max_corners_l1, "levels need 1..=500 corners in all"));
        }
        if self.max_identifications == 0 || self.min_identifications == 0 {
            return Err(Error::param("max/min_identifications", self.max_identifications, "must be > 0"));
        }
        if self.verify_cells == 0 || !self.refine_radii.iter().all(|&r| r.is_finite() && r > 0.0 && r <= 0.15) {
            return Err(Error::param(
                "verify_cells/refine_radii",
                self.verify_cells,
                "need >= 1 cell, radii in (0, 0.15]",
            ));
        }
        if !(1..=50).contains(&self.refine_iterations) {
            return Err(Error::param("refine_iterations", self.refine_iterations, "must be in 1..=50"));
        }
        if !(self.refine_cauchy.is_finite() && self.refine_cauchy >= 0.0) {
            return Err(Error::param("refine_cauchy", self.refine_cauchy, "must be finite and >= 0 (0 = off)"));
        }
        if !(self.track_ratio.is_finite() && self.track_ratio > 0.0) {
            return Err(Error::param("track_ratio", self.track_ratio, "must be finite and > 0"));
        }
        let m = &self.mounting;
        if !(m.height.is_finite() && m.forward.is_finite() && m.tilt_deg.is_finite() && m.tilt_deg.abs() < 89.0) {
            return Err(Error::param("mounting", format!("{m:?}"), "must be finite with |tilt| < 89°"));
        }
        Ok(())
    }
}
