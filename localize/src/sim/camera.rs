//! An SR4000-like time-of-flight camera: pinhole geometry, range noise, flying pixels, dropouts, range wrap.
//!
//! ```text
//! camera frame: x right, y UP, z forward (metres); pixel (u, v) with v growing downwards
//! fx = (W/2) / tan(hfov/2), fy = (H/2) / tan(vfov/2), cx = (W−1)/2, cy = (H−1)/2
//! ray(u, v) = ((u − cx)/fx, −(v − cy)/fy, 1)                 (so the hit's z is the ray parameter)
//! r  = |hit − origin|;  r' = r + σ(r)·n,  σ(r) = σ  or  σ·(r/r_ref)²  (depth_dependent)
//! r' > max_range: invalid, or r' mod max_range when range_wrap
//! flying pixel: where a 4-neighbour's clean range differs by > edge_jump, with probability p_fly,
//!               r' = a·r + (1−a)·r_neighbour, a ~ U(0, 1)
//! amplitude = 2000 · albedo · |cos(incidence)| / r²;  invalid when < min_amplitude or with probability p_drop
//! pixel = r'·ray/|ray|  (XYZ), invalid pixels are (0, 0, 0) with amplitude 0
//! ```
//! The mounting ([`Mounting`]) puts the camera at `height` above the floor, `forward` ahead of the robot's centre,
//! looking along the robot's heading, pitched down by `tilt_deg`. The robot frame is X forward, Y left, Z up.
//! Randomness is drawn from one [`Rng`] stream per (seed, frame, row), so a frame does not depend on the thread count.

use super::rng::Rng;
use super::scene::Scene;
use super::trajectory::Pose2;
use glam::DVec3;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Range noise model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NoiseModel {
    /// Standard deviation of the range noise in metres (default 0.01).
    pub sigma: f64,
    /// When true, σ(r) = σ·(r / ref_range)² (ToF noise grows as the amplitude falls with r²).
    pub depth_dependent: bool,
    /// Reference range of the depth-dependent model (default 2.5 m).
    pub ref_range: f64,
}

impl Default for NoiseModel {
    fn default() -> Self {
        NoiseModel { sigma: 0.01, depth_dependent: false, ref_range: 2.5 }
    }
}

/// The simulated camera (defaults: SR4000, 176 × 144, 43.6° × 34.6°, 5 m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TofCamera {
    /// Columns (176).
    pub width: usize,
    /// Rows (144).
    pub height: usize,
    /// Horizontal field of view, degrees (43.6).
    pub hfov_deg: f64,
    /// Vertical field of view, degrees (34.6).
    pub vfov_deg: f64,
    /// Unambiguous range, metres (5).
    pub max_range: f64,
    /// Range noise.
    pub noise: NoiseModel,
    /// Probability that a pixel at a depth edge is a flying pixel (0.5).
    pub flying_prob: f64,
    /// Range jump between 4-neighbours that makes a depth edge, metres (0.10).
    pub edge_jump: f64,
    /// Probability that a pixel drops out (0.002).
    pub dropout_prob: f64,
    /// Pixels with a lower amplitude are invalid (3.0).
    pub min_amplitude: f64,
    /// Wrap ranges beyond `max_range` instead of invalidating them (false).
    pub range_wrap: bool,
}

impl Default for TofCamera {
    fn default() -> Self {
        TofCamera {
            width: 176,
            height: 144,
            hfov_deg: 43.6,
            vfov_deg: 34.6,
            max_range: 5.0,
            noise: NoiseModel::default(),
            flying_prob: 0.5,
            edge_jump: 0.10,
            dropout_prob: 0.002,
            min_amplitude: 3.0,
            range_wrap: false,
        }
    }
}

/// How the camera sits on the robot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Mounting {
    /// Height of the optical centre above the floor, metres (default 0.9).
    pub height: f64,
    /// Distance of the optical centre ahead of the robot's centre, metres (default 0.1).
    pub forward: f64,
    /// Downward pitch of the optical axis, degrees (default 10).
    pub tilt_deg: f64,
}

impl Default for Mounting {
    fn default() -> Self {
        Mounting { height: 0.9, forward: 0.1, tilt_deg: 10.0 }
    }
}

impl Mounting {
    /// A camera-frame point (x right, y up, z forward) in the robot frame (X forward, Y left, Z up, origin on
    /// the floor under the robot's centre).
    #[must_use]
    pub fn cam_to_robot(&self, p: DVec3) -> DVec3 {
        let (s, c) = self.tilt_deg.to_radians().sin_cos();
        // Axes of the camera in the robot frame.
        let right = DVec3::new(0.0, -1.0, 0.0);
        let up = DVec3::new(s, 0.0, c);
        let fwd = DVec3::new(c, 0.0, -s);
        DVec3::new(self.forward, 0.0, self.height) + right * p.x + up * p.y + fwd * p.z
    }

    /// Inverse of [`Mounting::cam_to_robot`].
    #[must_use]
    pub fn robot_to_cam(&self, q: DVec3) -> DVec3 {
        let (s, c) = self.tilt_deg.to_radians().sin_cos();
        let d = q - DVec3::new(self.forward, 0.0, self.height);
        DVec3::new(-d.y, s * d.x + c * d.z, c * d.x - s * d.z)
    }
}

/// One camera frame: XYZ per pixel (row-major, 3 floats a pixel) and amplitude.
#[derive(Debug, Clone, PartialEq)]
pub struct TofFrame {
    /// Columns.
    pub width: usize,
    /// Rows.
    pub height: usize,
    /// `height × width × 3` camera coordinates in metres; invalid pixels are (0, 0, 0) (or non-finite in foreign data).
    pub xyz: Vec<f32>,
    /// `height × width` amplitude (0 where invalid).
    pub amplitude: Vec<f32>,
}

impl TofCamera {
    /// `(fx, fy, cx, cy)` from the fields of view.
    #[must_use]
    pub fn intrinsics(&self) -> (f64, f64, f64, f64) {
        let fx = self.width as f64 / 2.0 / (self.hfov_deg.to_radians() / 2.0).tan();
        let fy = self.height as f64 / 2.0 / (self.vfov_deg.to_radians() / 2.0).tan();
        (fx, fy, (self.width as f64 - 1.0) / 2.0, (self.height as f64 - 1.0) / 2.0)
    }

    /// Checks the parameters.
    pub fn validate(&self) -> crate::Result<()> {
        use crate::Error;
        if self.width < 8 || self.height < 8 || self.width > 4096 || self.height > 4096 {
            return Err(Error::param("camera size", format!("{}x{}", self.width, self.height), "must be 8..=4096"));
        }
        for (n, v) in [("hfov_deg", self.hfov_deg), ("vfov_deg", self.vfov_deg)] {
            if !(v > 1.0 && v < 170.0) {
                return Err(Error::param(n, v, "field of view must be in (1, 170) degrees"));
            }
        }
        if !(self.max_range.is_finite() && self.max_range > 0.0) {
            return Err(Error::param("max_range", self.max_range, "must be finite and > 0"));
        }
        if !(self.noise.sigma.is_finite() && self.noise.sigma >= 0.0) {
            return Err(Error::param("noise.sigma", self.noise.sigma, "must be finite and >= 0"));
        }
        if !(self.noise.ref_range.is_finite() && self.noise.ref_range > 0.0) {
            return Err(Error::param("noise.ref_range", self.noise.ref_range, "must be finite and > 0"));
        }
        for (n, v) in [("flying_prob", self.flying_prob), ("dropout_prob", self.dropout_prob)] {
            if !(0.0..=1.0).contains(&v) {
                return Err(Error::param(n, v, "probability must be in [0, 1]"));
            }
        }
        if !(self.edge_jump.is_finite() && self.edge_jump > 0.0 && self.min_amplitude.is_finite()) {
            return Err(Error::param("edge_jump", self.edge_jump, "must be finite and > 0"));
        }
        Ok(())
    }

    /// Renders the frame seen from robot pose `pose` with the camera on `mount`; `seed` and `frame` select the
    /// noise stream.
    pub fn render(
        &self,
        scene: &Scene,
        mount: &Mounting,
        pose: Pose2,
        seed: u64,
        frame: u64,
    ) -> crate::Result<TofFrame> {
        self.validate()?;
        let (w, h) = (self.width, self.height);
        let (fx, fy, cx, cy) = self.intrinsics();
        let (sy, cyaw) = pose.theta.sin_cos();
        let to_world = |q: DVec3| DVec3::new(cyaw * q.x - sy * q.y, sy * q.x + cyaw * q.y, q.z);
        let origin = to_world(mount.cam_to_robot(DVec3::ZERO)) + DVec3::new(pose.x, pose.y, 0.0);
        let cam0 = mount.cam_to_robot(DVec3::ZERO);
        // Clean range, hit albedo·|cos|, per pixel.
        let mut clean = vec![(f64::INFINITY, 0.0f64); w * h];
        clean.par_chunks_mut(w).enumerate().for_each(|(v, row)| {
            for (u, px) in row.iter_mut().enumerate() {
                let ray = DVec3::new((u as f64 - cx) / fx, -(v as f64 - cy) / fy, 1.0);
                let d = to_world(mount.cam_to_robot(ray) - cam0);
                if let Some(hit) = scene.cast(origin, d) {
                    let len = d.length();
                    let cos = hit.normal.dot(d / len).abs();
                    *px = (hit.t * len, hit.albedo * cos);
                }
            }
        });
        let mut xyz = vec![0f32; w * h * 3];
        let mut amp = vec![0f32; w * h];
        let clean_ref = &clean;
        xyz.par_chunks_mut(w * 3).zip(amp.par_chunks_mut(w)).enumerate().for_each(|(v, (xrow, arow))| {
            let mut rng = Rng::stream(seed, frame.wrapping_mul(1 << 20).wrapping_add(v as u64));
            for u in 0..w {
                let (r, refl) = clean_ref[v * w + u];
                // Draw every random number for every pixel so the stream does not depend on the scene.
                let (n, fly, a, drop) = (rng.normal(), rng.uniform(), rng.uniform(), rng.uniform());
                if !r.is_finite() {
                    continue;
                }
                let mut range = r;
                if fly < self.flying_prob {
                    let mut far: Option<f64> = None;
                    for (du, dv) in [(-1i64, 0i64), (1, 0), (0, -1), (0, 1)] {
                        let (nu, nv) = (u as i64 + du, v as i64 + dv);
                        if nu < 0 || nv < 0 || nu >= w as i64 || nv >= h as i64 {
                            continue;
                        }
                        let rn = clean_ref[nv as usize * w + nu as usize].0;
                        let rn = if rn.is_finite() { rn } else { self.max_range * 2.0 };
                        if (rn - r).abs() > self.edge_jump && far.is_none_or(|f| (rn - r).abs() > (f - r).abs()) {
                            far = Some(rn);
                        }
                    }
                    if let Some(rn) = far {
                        range = a * r + (1.0 - a) * rn;
                    }
                }
                let sigma = if self.noise.depth_dependent {
                    self.noise.sigma * (range / self.noise.ref_range).powi(2)
                } else {
                    self.noise.sigma
                };
                range += sigma * n;
                let amplitude = 2000.0 * refl / (r * r);
                if range > self.max_range {
                    if !self.range_wrap {
                        continue;
                    }
                    range -= self.max_range * (range / self.max_range).floor();
                }
                if range <= 0.0 || amplitude < self.min_amplitude || drop < self.dropout_prob {
                    continue;
                }
                let ray = DVec3::new((u as f64 - cx) / fx, -(v as f64 - cy) / fy, 1.0);
                let p = ray * (range / ray.length());
                xrow[u * 3] = p.x as f32;
                xrow[u * 3 + 1] = p.y as f32;
                xrow[u * 3 + 2] = p.z as f32;
                arow[u] = amplitude as f32;
            }
        });
        Ok(TofFrame { width: w, height: h, xyz, amplitude: amp })
    }
}
