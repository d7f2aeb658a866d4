//! Pinhole projection with OpenCV's distortion model, its Jacobians, and the inverse (point undistortion).
//!
//! ```text
//! Xc = R·X + t;  z⁻ = 1/Xc.z (1 when Xc.z = 0, as OpenCV);  x = Xc.x·z⁻, y = Xc.y·z⁻;  r² = x² + y²
//! radial = (1 + k1 r² + k2 r⁴ + k3 r⁶) / (1 + k4 r² + k5 r⁴ + k6 r⁶)
//! xd = x·radial + 2 p1 x y + p2 (r² + 2x²);   yd = y·radial + p1 (r² + 2y²) + 2 p2 x y
//! u = fx·xd + cx;  v = fy·yd + cy
//! Jacobian rows (2 per point: u, v), columns [r(3), t(3), fx fy, cx cy, dist(n)]   (cv2.projectPoints' layout)
//!
//! undistort: x₀ = (u − cx)/fx, y₀ = (v − cy)/fy; x = x₀, y = y₀
//!            repeat 5 times (OpenCV's default criteria: COUNT 5):
//!                icdist = (1 + k4 r² + k5 r⁴ + k6 r⁶)/(1 + k1 r² + k2 r⁴ + k3 r⁶)
//!                icdist < 0 → (x, y) = (x₀, y₀), stop
//!                x = (x₀ − Δx)·icdist, y = (y₀ − Δy)·icdist         (Δ = the tangential terms at (x, y))
//! ```
//!
//! Matches `cv2.projectPoints` (values and the full Jacobian) and `cv2.undistortPoints` without `R`/`P` (normalised
//! output) of OpenCV 5.1 for 0, 4, 5 or 8 distortion coefficients. The thin-prism (s1..s4) and tilt (τx, τy) terms
//! are not supported: 12 or 14 coefficients are refused. Tolerance: projections 1e-9 px, Jacobians
//! 1e-9·max(1, max|J|), undistorted points 1e-12 (goldens `project_points/*`, `undistort_points/*`). The Jacobian
//! is written as the 2×2 derivative of the distortion map times the derivative of (x, y), which equals OpenCV's
//! expanded form up to rounding.

use glam::{DVec2, DVec3};

use super::rodrigues::rodrigues_unchecked;
use crate::error::{Error, Result};

/// Pinhole intrinsics: focal lengths and principal point in pixels (`K = [fx 0 cx; 0 fy cy; 0 0 1]`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
}

impl Camera {
    /// Refuses zero, tiny or non-finite focal lengths (a singular camera matrix) and a non-finite principal point.
    pub fn validate(&self, what: &'static str) -> Result<()> {
        for (name, v) in [("fx", self.fx), ("fy", self.fy), ("cx", self.cx), ("cy", self.cy)] {
            if !v.is_finite() {
                return Err(Error::NonFinite { what, name: format!("camera.{name}"), value: v });
            }
        }
        for (name, v) in [("fx", self.fx), ("fy", self.fy)] {
            if v.abs() < 1e-12 {
                return Err(Error::invalid(what, name, v, "the camera matrix is singular (zero focal length)"));
            }
        }
        Ok(())
    }
}

/// OpenCV's distortion coefficients `k1, k2, p1, p2[, k3[, k4, k5, k6]]`; missing ones are zero.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion {
    /// `[k1, k2, p1, p2, k3, k4, k5, k6]`.
    pub k: [f64; 8],
    /// How many coefficients the caller gave (0, 4, 5 or 8): the number of distortion Jacobian columns.
    pub count: usize,
}

impl Distortion {
    /// No distortion (an empty coefficient list).
    pub fn none() -> Self {
        Self::default()
    }

    /// From a list of 0, 4, 5 or 8 coefficients in OpenCV's order. Other lengths (including the 12- and 14-term
    /// thin-prism/tilt models) and non-finite values are errors.
    pub fn from_slice(c: &[f64]) -> Result<Self> {
        if !matches!(c.len(), 0 | 4 | 5 | 8) {
            return Err(Error::invalid(
                "distortion",
                "coefficients",
                c.len(),
                "must hold 0, 4, 5 or 8 values (k1,k2,p1,p2[,k3[,k4,k5,k6]])",
            ));
        }
        let mut k = [0.0; 8];
        for (i, v) in c.iter().enumerate() {
            if !v.is_finite() {
                return Err(Error::NonFinite { what: "distortion", name: format!("coefficient {i}"), value: *v });
            }
            k[i] = *v;
        }
        Ok(Distortion { k, count: c.len() })
    }

    /// True when every coefficient is zero.
    pub fn is_zero(&self) -> bool {
        self.k.iter().all(|&v| v == 0.0)
    }
}

/// One projected point: pixel position, the normalised point, and the distortion quantities the derivatives use.
#[derive(Clone, Copy)]
pub(crate) struct Proj {
    pub u: f64,
    pub v: f64,
    /// 1/z (1 when z = 0).
    pub iz: f64,
    pub x: f64,
    pub y: f64,
    /// ∂(xd, yd)/∂(x, y), row-major.
    pub dd: [f64; 4],
}

#[inline]
pub(crate) fn distort(k: &[f64; 8], x: f64, y: f64) -> (f64, f64, [f64; 4]) {
    let r2 = x * x + y * y;
    let r4 = r2 * r2;
    let r6 = r4 * r2;
    let cdist = 1.0 + k[0] * r2 + k[1] * r4 + k[4] * r6;
    let icdist2 = 1.0 / (1.0 + k[5] * r2 + k[6] * r4 + k[7] * r6);
    let radial = cdist * icdist2;
    let a1 = 2.0 * x * y;
    let xd = x * radial + k[2] * a1 + k[3] * (r2 + 2.0 * x * x);
    let yd = y * radial + k[2] * (r2 + 2.0 * y * y) + k[3] * a1;
    let drad = (k[0] + 2.0 * k[1] * r2 + 3.0 * k[4] * r4) * icdist2
        - cdist * icdist2 * icdist2 * (k[5] + 2.0 * k[6] * r2 + 3.0 * k[7] * r4);
    let dxx = radial + 2.0 * x * x * drad + 2.0 * k[2] * y + 6.0 * k[3] * x;
    let dxy = 2.0 * x * y * drad + 2.0 * k[2] * x + 2.0 * k[3] * y;
    let dyy = radial + 2.0 * y * y * drad + 6.0 * k[2] * y + 2.0 * k[3] * x;
    (xd, yd, [dxx, dxy, dxy, dyy])
}

#[inline]
pub(crate) fn project_one(rm: &[[f64; 3]; 3], t: [f64; 3], cam: &Camera, k: &[f64; 8], p: DVec3) -> Proj {
    let xc = rm[0][0] * p.x + rm[0][1] * p.y + rm[0][2] * p.z + t[0];
    let yc = rm[1][0] * p.x + rm[1][1] * p.y + rm[1][2] * p.z + t[1];
    let zc = rm[2][0] * p.x + rm[2][1] * p.y + rm[2][2] * p.z + t[2];
    let iz = if zc != 0.0 { 1.0 / zc } else { 1.0 };
    let x = xc * iz;
    let y = yc * iz;
    let (xd, yd, dd) = distort(k, x, y);
    Proj { u: xd * cam.fx + cam.cx, v: yd * cam.fy + cam.cy, iz, x, y, dd }
}

/// ∂(u, v)/∂(r, t) of one point (rows u, v; columns r0 r1 r2 t0 t1 t2), given `∂R/∂r` in OpenCV's 3×9 layout.
#[inline]
pub(crate) fn pose_jacobian(pr: &Proj, dr: &[[f64; 9]; 3], cam: &Camera, p: DVec3) -> [[f64; 6]; 2] {
    let (x, y, iz) = (pr.x, pr.y, pr.iz);
    // ∂(x, y)/∂(r, t)
    let mut dx = [0.0; 6];
    let mut dy = [0.0; 6];
    for j in 0..3 {
        let d = &dr[j];
        let dx0 = d[0] * p.x + d[1] * p.y + d[2] * p.z;
        let dy0 = d[3] * p.x + d[4] * p.y + d[5] * p.z;
        let dz0 = d[6] * p.x + d[7] * p.y + d[8] * p.z;
        dx[j] = iz * (dx0 - x * dz0);
        dy[j] = iz * (dy0 - y * dz0);
    }
    dx[3] = iz;
    dx[5] = -x * iz;
    dy[4] = iz;
    dy[5] = -y * iz;
    let [a, b, c, e] = pr.dd;
    let mut out = [[0.0; 6]; 2];
    for j in 0..6 {
        out[0][j] = cam.fx * (a * dx[j] + b * dy[j]);
        out[1][j] = cam.fy * (c * dx[j] + e * dy[j]);
    }
    out
}

pub(crate) fn check_points3(what: &'static str, pts: &[DVec3]) -> Result<()> {
    for (i, p) in pts.iter().enumerate() {
        for (c, v) in [("x", p.x), ("y", p.y), ("z", p.z)] {
            if !v.is_finite() {
                return Err(Error::NonFinite { what, name: format!("object point {i}.{c}"), value: v });
            }
        }
    }
    Ok(())
}

pub(crate) fn check_points2(what: &'static str, pts: &[DVec2]) -> Result<()> {
    for (i, p) in pts.iter().enumerate() {
        for (c, v) in [("x", p.x), ("y", p.y)] {
            if !v.is_finite() {
                return Err(Error::NonFinite { what, name: format!("image point {i}.{c}"), value: v });
            }
        }
    }
    Ok(())
}

pub(crate) fn check_vec(what: &'static str, name: &str, v: [f64; 3]) -> Result<()> {
    for (i, x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(Error::NonFinite { what, name: format!("{name}[{i}]"), value: *x });
        }
    }
    Ok(())
}

/// Projects 3-D object points with the pose (`rvec`, `tvec`), the camera and the distortion; as
/// `cv2.projectPoints`. An empty point list gives an empty result.
///
/// ```
/// use glam::DVec3;
/// use peregrine_kernels::geometry::{Camera, Distortion, project_points};
/// let cam = Camera { fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0 };
/// let p = project_points(&[DVec3::new(0.1, 0.0, 1.0)], [0.0; 3], [0.0; 3], &cam, &Distortion::none())?;
/// assert!((p[0].x - 370.0).abs() < 1e-12);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn project_points(
    object: &[DVec3],
    rvec: [f64; 3],
    tvec: [f64; 3],
    cam: &Camera,
    dist: &Distortion,
) -> Result<Vec<DVec2>> {
    const WHAT: &str = "project_points";
    check_vec(WHAT, "rvec", rvec)?;
    check_vec(WHAT, "tvec", tvec)?;
    cam.validate(WHAT)?;
    check_points3(WHAT, object)?;
    let rm = rodrigues_unchecked(rvec).matrix;
    Ok(object
        .iter()
        .map(|&p| {
            let pr = project_one(&rm, tvec, cam, &dist.k, p);
            DVec2::new(pr.u, pr.v)
        })
        .collect())
}

/// Projections and their Jacobian, row-major `2N × (10 + n)`: rows `u₀, v₀, u₁, v₁…`, columns
/// `[∂/∂r (3), ∂/∂t (3), ∂/∂(fx, fy), ∂/∂(cx, cy), ∂/∂dist (n)]`, as the `jacobian` of `cv2.projectPoints`;
/// `n = dist.count`, or 5 without distortion (OpenCV's empty list means five zero coefficients).
///
/// ```
/// use glam::DVec3;
/// use peregrine_kernels::geometry::{Camera, Distortion, project_points_jacobian};
/// let cam = Camera { fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0 };
/// let (_, j) = project_points_jacobian(&[DVec3::new(0.1, 0.0, 1.0)], [0.0; 3], [0.0; 3], &cam, &Distortion::none())?;
/// assert_eq!(j.len(), 2 * 15);
/// assert!((j[3] - 500.0).abs() < 1e-12); // ∂u/∂t_x = fx/z
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn project_points_jacobian(
    object: &[DVec3],
    rvec: [f64; 3],
    tvec: [f64; 3],
    cam: &Camera,
    dist: &Distortion,
) -> Result<(Vec<DVec2>, Vec<f64>)> {
    const WHAT: &str = "project_points_jacobian";
    check_vec(WHAT, "rvec", rvec)?;
    check_vec(WHAT, "tvec", tvec)?;
    cam.validate(WHAT)?;
    check_points3(WHAT, object)?;
    let rot = rodrigues_unchecked(rvec);
    // OpenCV treats an empty coefficient list as five zeros, so the Jacobian then has 5 distortion columns.
    let nd = if dist.count == 0 { 5 } else { dist.count };
    let cols = 10 + nd;
    let k = &dist.k;
    let mut jac = vec![0.0; 2 * object.len() * cols];
    let mut pts = Vec::with_capacity(object.len());
    for (i, &p) in object.iter().enumerate() {
        let pr = project_one(&rot.matrix, tvec, cam, k, p);
        pts.push(DVec2::new(pr.u, pr.v));
        let jp = pose_jacobian(&pr, &rot.jacobian, cam, p);
        let (ru, rv) = jac.split_at_mut((2 * i + 1) * cols);
        let ru = &mut ru[2 * i * cols..];
        let rv = &mut rv[..cols];
        ru[..6].copy_from_slice(&jp[0]);
        rv[..6].copy_from_slice(&jp[1]);
        let (x, y) = (pr.x, pr.y);
        let r2 = x * x + y * y;
        let r4 = r2 * r2;
        let r6 = r4 * r2;
        let cdist = 1.0 + k[0] * r2 + k[1] * r4 + k[4] * r6;
        let icdist2 = 1.0 / (1.0 + k[5] * r2 + k[6] * r4 + k[7] * r6);
        let (xd, yd, _) = distort(k, x, y);
        ru[6] = xd;
        rv[7] = yd;
        ru[8] = 1.0;
        rv[9] = 1.0;
        let a1 = 2.0 * x * y;
        let a2 = r2 + 2.0 * x * x;
        let a3 = r2 + 2.0 * y * y;
        let terms: [(f64, f64); 8] = [
            (x * icdist2 * r2, y * icdist2 * r2),
            (x * icdist2 * r4, y * icdist2 * r4),
            (a1, a3),
            (a2, a1),
            (x * icdist2 * r6, y * icdist2 * r6),
            (-x * cdist * icdist2 * icdist2 * r2, -y * cdist * icdist2 * icdist2 * r2),
            (-x * cdist * icdist2 * icdist2 * r4, -y * cdist * icdist2 * icdist2 * r4),
            (-x * cdist * icdist2 * icdist2 * r6, -y * cdist * icdist2 * icdist2 * r6),
        ];
        for (c, (tx, ty)) in terms.iter().take(nd).enumerate() {
            ru[10 + c] = cam.fx * tx;
            rv[10 + c] = cam.fy * ty;
        }
    }
    Ok((pts, jac))
}

/// Normalised, undistorted coordinates of pixel points: `cv2.undistortPoints(pts, K, dist)` (no `R`, no `P`),
/// with OpenCV's default criteria (5 fixed-point iterations).
///
/// ```
/// use glam::DVec2;
/// use peregrine_kernels::geometry::{Camera, Distortion, undistort_points};
/// let cam = Camera { fx: 500.0, fy: 500.0, cx: 320.0, cy: 240.0 };
/// let n = undistort_points(&[DVec2::new(370.0, 240.0)], &cam, &Distortion::none())?;
/// assert!((n[0].x - 0.1).abs() < 1e-15);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn undistort_points(image: &[DVec2], cam: &Camera, dist: &Distortion) -> Result<Vec<DVec2>> {
    const WHAT: &str = "undistort_points";
    cam.validate(WHAT)?;
    check_points2(WHAT, image)?;
    let mut out = Vec::with_capacity(image.len());
    undistort_into(image, cam, dist, &mut out);
    Ok(out)
}

pub(crate) fn undistort_into(image: &[DVec2], cam: &Camera, dist: &Distortion, out: &mut Vec<DVec2>) {
    out.clear();
    let k = &dist.k;
    let (ifx, ify) = (1.0 / cam.fx, 1.0 / cam.fy);
    let zero = dist.is_zero();
    for p in image {
        let x0 = (p.x - cam.cx) * ifx;
        let y0 = (p.y - cam.cy) * ify;
        let (mut x, mut y) = (x0, y0);
        if !zero {
            for _ in 0..5 {
                let r2 = x * x + y * y;
                let icdist =
                    (1.0 + ((k[7] * r2 + k[6]) * r2 + k[5]) * r2) / (1.0 + ((k[4] * r2 + k[1]) * r2 + k[0]) * r2);
                if icdist < 0.0 {
                    x = x0;
                    y = y0;
                    break;
                }
                let dx = 2.0 * k[2] * x * y + k[3] * (r2 + 2.0 * x * x);
                let dy = k[2] * (r2 + 2.0 * y * y) + 2.0 * k[3] * x * y;
                x = (x0 - dx) * icdist;
                y = (y0 - dy) * icdist;
            }
        }
        out.push(DVec2::new(x, y));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fd_check(dist: &[f64]) {
        let cam = Camera { fx: 520.0, fy: 515.0, cx: 321.0, cy: 239.0 };
        let d = Distortion::from_slice(dist).unwrap();
        let obj = [DVec3::new(0.1, -0.2, 0.3), DVec3::new(-0.3, 0.25, -0.1)];
        let (r, t) = ([0.2, -0.1, 0.3], [0.05, -0.02, 2.0]);
        let (_, j) = project_points_jacobian(&obj, r, t, &cam, &d).unwrap();
        let cols = 10 + if d.count == 0 { 5 } else { d.count };
        let h = 1e-6;
        for c in 0..cols {
            let eval = |s: f64| {
                let (mut r2, mut t2, mut cam2, mut d2) = (r, t, cam, d);
                match c {
                    0..=2 => r2[c] += s,
                    3..=5 => t2[c - 3] += s,
                    6 => cam2.fx += s,
                    7 => cam2.fy += s,
                    8 => cam2.cx += s,
                    9 => cam2.cy += s,
                    _ => d2.k[c - 10] += s,
                }
                project_points(&obj, r2, t2, &cam2, &d2).unwrap()
            };
            let (p, n) = (eval(h), eval(-h));
            for i in 0..obj.len() {
                let fu = (p[i].x - n[i].x) / (2.0 * h);
                let fv = (p[i].y - n[i].y) / (2.0 * h);
                assert!((fu - j[2 * i * cols + c]).abs() < 1e-5 * fu.abs().max(1.0), "u col {c}");
                assert!((fv - j[(2 * i + 1) * cols + c]).abs() < 1e-5 * fv.abs().max(1.0), "v col {c}");
            }
        }
    }

    #[test]
    fn jacobian_matches_central_differences() {
        fd_check(&[]);
        fd_check(&[-0.28, 0.09, 0.001, -0.0015]);
        fd_check(&[-0.28, 0.09, 0.001, -0.0015, 0.02]);
        fd_check(&[-0.28, 0.09, 0.001, -0.0015, 0.02, 0.01, -0.02, 0.005]);
    }

    #[test]
    fn undistort_inverts_small_distortion() {
        let cam = Camera { fx: 520.0, fy: 515.0, cx: 321.0, cy: 239.0 };
        let d = Distortion::from_slice(&[-0.05, 0.01, 0.0005, -0.0003, 0.0]).unwrap();
        let obj = [DVec3::new(0.1, -0.05, 1.0)];
        let px = project_points(&obj, [0.0; 3], [0.0; 3], &cam, &d).unwrap();
        let n = undistort_points(&px, &cam, &d).unwrap();
        assert!((n[0].x - 0.1).abs() < 1e-8 && (n[0].y + 0.05).abs() < 1e-8);
    }

    #[test]
    fn bad_input_is_an_error() {
        let cam = Camera { fx: 0.0, fy: 500.0, cx: 0.0, cy: 0.0 };
        assert!(project_points(&[DVec3::ONE], [0.0; 3], [0.0; 3], &cam, &Distortion::none()).is_err());
        let cam = Camera { fx: 500.0, ..cam };
        assert!(
            project_points(&[DVec3::new(f64::NAN, 0.0, 1.0)], [0.0; 3], [0.0; 3], &cam, &Distortion::none()).is_err()
        );
        assert!(Distortion::from_slice(&[0.0; 3]).is_err());
        assert!(Distortion::from_slice(&[0.0; 12]).is_err());
        assert!(undistort_points(&[DVec2::new(f64::INFINITY, 0.0)], &cam, &Distortion::none()).is_err());
    }
}
