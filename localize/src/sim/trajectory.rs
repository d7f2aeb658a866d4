//! Planar robot trajectories with ground-truth poses: ellipse loops, straight lines, TUM files.
//!
//! ```text
//! loop(c, (a, b), n, ccw):  φ_i = φ0 ± 2π i / n,  p_i = c + (a cos φ_i, b sin φ_i),  θ_i = heading of dp/dφ
//! line(p, q, n):            p_i = p + (q − p) · i / (n − 1),  θ = atan2(q − p)
//! TUM line: `timestamp tx ty tz qx qy qz qw`; θ = yaw of the quaternion, tz ignored (the robot is planar)
//! ```
//! Timestamps are `i · dt` with dt = 0.1 s (10 Hz, the SR4000's usual rate).

use crate::error::{Error, Result};
use std::path::Path;

/// A planar pose: position in metres, heading `theta` in radians (counter-clockwise from +X).
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Pose2 {
    /// X, metres.
    pub x: f64,
    /// Y, metres.
    pub y: f64,
    /// Heading, radians.
    pub theta: f64,
}

impl Pose2 {
    /// A pose.
    #[must_use]
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose2 { x, y, theta }
    }

    /// A robot-frame point (X forward, Y left) in the world.
    #[must_use]
    pub fn apply(&self, p: glam::DVec2) -> glam::DVec2 {
        let (s, c) = self.theta.sin_cos();
        glam::DVec2::new(self.x + c * p.x - s * p.y, self.y + s * p.x + c * p.y)
    }
}

/// Wraps an angle to (−π, π].
#[must_use]
pub fn wrap_angle(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let mut r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r -= t;
    }
    r
}

/// A timed sequence of poses.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    /// Timestamps, seconds.
    pub times: Vec<f64>,
    /// Robot poses.
    pub poses: Vec<Pose2>,
}

const DT: f64 = 0.1;

impl Trajectory {
    /// An ellipse loop around `center` with semi-axes `radii`, `n` poses, counter-clockwise when `ccw`, starting at
    /// angle `phase` (radians); the heading follows the tangent.
    pub fn ellipse(center: [f64; 2], radii: [f64; 2], n: usize, ccw: bool, phase: f64) -> Result<Trajectory> {
        if n == 0 || !(radii[0] > 0.0 && radii[1] > 0.0) || !center.iter().chain(&radii).all(|v| v.is_finite()) {
            return Err(Error::param("loop", format!("{n} poses, radii {radii:?}"), "needs n > 0, finite radii > 0"));
        }
        let sgn = if ccw { 1.0 } else { -1.0 };
        let mut t = Trajectory::default();
        for i in 0..n {
            let phi = phase + sgn * std::f64::consts::TAU * i as f64 / n as f64;
            let (s, c) = phi.sin_cos();
            let (dx, dy) = (-radii[0] * s * sgn, radii[1] * c * sgn);
            t.times.push(i as f64 * DT);
            t.poses.push(Pose2::new(center[0] + radii[0] * c, center[1] + radii[1] * s, dy.atan2(dx)));
        }
        Ok(t)
    }

    /// The default loop of the laboratory: ellipse 2.0 × 1.2 m around (4, 3), counter-clockwise.
    pub fn lab_loop(n: usize) -> Result<Trajectory> {
        Trajectory::ellipse([4.0, 3.0], [2.0, 1.2], n, true, 0.0)
    }

    /// The default line of the laboratory: (1.5, 2.0) → (6.5, 2.0), heading east.
    pub fn lab_line(n: usize) -> Result<Trajectory> {
        Trajectory::line([1.5, 2.0], [6.5, 2.0], n)
    }

    /// `n` poses evenly spaced from `a` to `b`, heading from `a` to `b`.
    pub fn line(a: [f64; 2], b: [f64; 2], n: usize) -> Result<Trajectory> {
        let len = ((b[0] - a[0]).powi(2) + (b[1] - a[1]).powi(2)).sqrt();
        if n == 0 || !len.is_finite() || len <= 0.0 {
            return Err(Error::param("line", format!("{a:?} -> {b:?}, {n} poses"), "needs n > 0 and a != b"));
        }
        let th = (b[1] - a[1]).atan2(b[0] - a[0]);
        let mut t = Trajectory::default();
        for i in 0..n {
            let f = if n == 1 { 0.0 } else { i as f64 / (n - 1) as f64 };
            t.times.push(i as f64 * DT);
            t.poses.push(Pose2::new(a[0] + (b[0] - a[0]) * f, a[1] + (b[1] - a[1]) * f, th));
        }
        Ok(t)
    }

    /// Parses TUM text (`timestamp tx ty tz qx qy qz qw`, `#` comments); `path` names it in errors.
    pub fn from_tum(text: &str, path: &Path) -> Result<Trajectory> {
        let mut t = Trajectory::default();
        for (i, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            let err = |reason: String| Error::Trajectory { path: path.to_path_buf(), line: i + 1, reason };
            let v: Vec<f64> = line
                .split_whitespace()
                .map(|s| s.parse::<f64>().map_err(|e| err(format!("{s:?}: {e}"))))
                .collect::<Result<_>>()?;
            if v.len() != 8 {
                return Err(err(format!("{} fields, expected 8", v.len())));
            }
            if v.iter().any(|x| !x.is_finite()) {
                return Err(err("non-finite value".into()));
            }
            let (qx, qy, qz, qw) = (v[4], v[5], v[6], v[7]);
            let yaw = (2.0 * (qw * qz + qx * qy)).atan2(1.0 - 2.0 * (qy * qy + qz * qz));
            t.times.push(v[0]);
            t.poses.push(Pose2::new(v[1], v[2], yaw));
        }
        if t.poses.is_empty() {
            return Err(Error::Trajectory { path: path.to_path_buf(), line: 0, reason: "no poses".into() });
        }
        Ok(t)
    }

    /// Reads a TUM file.
    pub fn load_tum(path: impl AsRef<Path>) -> Result<Trajectory> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(Error::io(path))?;
        Trajectory::from_tum(&text, path)
    }

    /// TUM text, one line a pose (tz = 0, rotation about +Z only).
    #[must_use]
    pub fn to_tum(&self) -> String {
        let mut s = String::from("# timestamp tx ty tz qx qy qz qw\n");
        for (t, p) in self.times.iter().zip(&self.poses) {
            let (qz, qw) = (p.theta / 2.0).sin_cos();
            s.push_str(&format!("{t:.6} {:.6} {:.6} 0.000000 0 0 {qz:.9} {qw:.9}\n", p.x, p.y));
        }
        s
    }

    /// Concatenates trajectories (timestamps continue).
    #[must_use]
    pub fn concat(parts: &[Trajectory]) -> Trajectory {
        let mut t = Trajectory::default();
        for p in parts {
            let off = t.times.last().map_or(0.0, |l| l + DT);
            t.times.extend(p.times.iter().map(|x| x - p.times.first().copied().unwrap_or(0.0) + off));
            t.poses.extend_from_slice(&p.poses);
        }
        t
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tum_round_trip_and_errors() {
        let t = Trajectory::lab_loop(12).unwrap();
        let back = Trajectory::from_tum(&t.to_tum(), Path::new("x")).unwrap();
        for (a, b) in t.poses.iter().zip(&back.poses) {
            // Tolerance: 6 decimals written for positions, 9 for the quaternion.
            assert!((a.x - b.x).abs() < 1e-6 && (a.y - b.y).abs() < 1e-6);
            assert!(wrap_angle(a.theta - b.theta).abs() < 1e-7);
        }
        assert!(matches!(Trajectory::from_tum("0 1 2\n", Path::new("x")), Err(Error::Trajectory { line: 1, .. })));
        assert!(Trajectory::from_tum("# only\n", Path::new("x")).is_err());
        assert!(Trajectory::line([0.0, 0.0], [0.0, 0.0], 3).is_err());
    }

    #[test]
    fn loop_heading_is_tangent() {
        let t = Trajectory::ellipse([0.0, 0.0], [1.0, 1.0], 100, true, 0.0).unwrap();
        let (p0, p1) = (t.poses[0], t.poses[1]);
        let h = (p1.y - p0.y).atan2(p1.x - p0.x);
        // Tolerance: on a circle chord and tangent differ by half the step angle, π/100 = 0.0314.
        assert!(wrap_angle(h - p0.theta).abs() < 0.035, "{h} {}", p0.theta);
    }
}
