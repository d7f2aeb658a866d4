//! `solve_pnp`: the pose of a calibrated camera from 3-D ↔ 2-D correspondences (OpenCV's SOLVEPNP_ITERATIVE).
//!
//! ```text
//! mn = undistort_points(image)                                   normalised image coordinates
//! guess given → (r, t) = guess
//! else Mc = mean(M);  S = Σ (M − Mc)(M − Mc)ᵀ;  eigenvalues W₀ ≥ W₁ ≥ W₂, axes V
//!      W₂/W₁ < 1e-3 → planar:   Rₜ = V (I if the two main axes have no z part; negated if det < 0), Tₜ = −Rₜ·Mc
//!                                H = homography(plane xy of Rₜ·M + Tₜ → mn);  h₁, h₂ normalised
//!                                t = h₃·2/(|h₁| + |h₂|);  R = orthonormalise[h₁ h₂ h₁×h₂];  t += R·Tₜ;  R = R·Rₜ
//!      else (≥ 6 points) DLT:    L (2N×12) rows from M and mn;  p = eigenvector of LᵀL's smallest eigenvalue
//!                                [RR | tt] = p (negated if det RR < 0);  R = U·Vᵀ of RR;  t = tt·|R|/|RR|
//! LM on the 2N reprojection residuals, analytic 2×6 Jacobian per point, normal equations accumulated on the fly
//! (a pinhole-only loop when there is no distortion: same numbers, fewer operations):
//!      (JᵀJ + λ·clamp(diag JᵀJ, 1e-6, 1e32)) δ = −Jᵀr;  accept if the cost falls (λ /= 3) else λ *= 10
//!      stop: relative cost decrease ≤ 1e-14, step ≤ 1e-14·(|x| + 1e-14), zero cost, λ > 1e32 or max_iterations
//! ```
//!
//! **Differences from OpenCV, on purpose.** OpenCV 5.1 refines with its LevMarq (geodesic acceleration, h = 1e-4;
//! λ₀ = 1e-4, ×2 doubling up, ×max(1/3, 1 − (2q − 1)³) down; at most 20 iterations) and stops after the first accepted
//! step with |δ|² < 1e-6, max|Jᵀr| < 1e-6 or a relative energy drop < 1e-6, a little before the minimum; its planar
//! start comes from `findHomography`, which rounds the points to f32 and refines H with 10 such iterations. We run
//! the LM to the minimum from an f64 homography, so our RMS is never above OpenCV's and noisy poses agree within the
//! tolerance below. On noise-free planar data OpenCV's pose is 3e-9 to 6e-7 from the exact one and ours is exact
//! (≤ 1e-14): a re-implementation of OpenCV's start and LevMarq on cv2's own primitives reproduces cv2 to ≤ 1.2e-12,
//! and a 1-ulp change of that LM start moves its result by 2.5e-8 to 7.4e-7 (the geodesic term divides residual
//! rounding by h² = 1e-8), so matching it to 1e-9 would take OpenCV's exact rounding, not only its algorithm; those
//! goldens are measured known failures (`fixtures/cases_pnp.py`). The planar homography is the normalised
//! least-squares DLT without OpenCV's LM refinement of H (the pose LM absorbs it). Coincident or collinear object
//! points, and image points that are all equal or collinear, are errors (OpenCV returns a meaningless pose or
//! throws from deep inside).
//!
//! Tolerance vs `cv2.solvePnP(flags=SOLVEPNP_ITERATIVE)` (goldens `solve_pnp/*`): noise-free poses 1e-9; noisy
//! data: reprojected points within 1e-3 px of OpenCV's, rotation within 1e-3°, translation within 1e-5 relative,
//! RMS ≤ OpenCV's + 1e-6 px.

use glam::{DVec2, DVec3};

use super::homography::find_homography;
use super::linalg::{M3, cholesky_solve, det3, mat_vec3, mul3, orthonormalize, sym_eigen};
use super::project::{
    Camera, Distortion, check_points2, check_points3, check_vec, pose_jacobian, project_one, undistort_into,
};
use super::rodrigues::{rodrigues_inverse_unchecked, rodrigues_unchecked};
use crate::error::{Error, Result};

/// Parameters of [`solve_pnp`]; `Default` is OpenCV's (no extrinsic guess).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpParams {
    /// Start the refinement from this pose (`useExtrinsicGuess = true`) instead of DLT / homography.
    pub extrinsic_guess: Option<Pose>,
    /// Most LM iterations (OpenCV stops at 20; we allow more so the minimum is reached: 100).
    pub max_iterations: usize,
}

impl Default for PnpParams {
    fn default() -> Self {
        PnpParams { extrinsic_guess: None, max_iterations: 100 }
    }
}

/// A camera pose: `X_cam = R(rvec)·X + tvec`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose {
    /// Rotation vector (axis × angle, radians).
    pub rvec: [f64; 3],
    /// Translation.
    pub tvec: [f64; 3],
}

/// How the refinement was started.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PnpInit {
    /// The caller's extrinsic guess.
    Guess,
    /// DLT (non-planar object points).
    Dlt,
    /// Homography (planar object points).
    Homography,
}

/// The result of [`solve_pnp`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PnpSolution {
    /// The refined pose.
    pub pose: Pose,
    /// Root-mean-square reprojection error, `sqrt(Σ |p̂ᵢ − pᵢ|² / N)` px (as cv2.solvePnPGeneric's).
    pub rms: f64,
    /// LM iterations run.
    pub iterations: usize,
    /// How the pose was initialised.
    pub init: PnpInit,
}

pub(crate) const WHAT: &str = "solve_pnp";

/// Checks lengths, finiteness and the camera; returns the number of points.
pub(crate) fn check_inputs(what: &'static str, object: &[DVec3], image: &[DVec2], cam: &Camera) -> Result<usize> {
    if object.len() != image.len() {
        return Err(Error::SizeMismatch { what, expected: (object.len(), 1), got: (image.len(), 1) });
    }
    cam.validate(what)?;
    check_points3(what, object)?;
    check_points2(what, image)?;
    Ok(object.len())
}

/// Eigen-decomposition of the object points' scatter: (descending eigenvalues, axes as rows, centroid).
fn scatter(object: &[DVec3]) -> ([f64; 3], M3, DVec3) {
    let n = object.len() as f64;
    let mc = object.iter().fold(DVec3::ZERO, |a, &p| a + p) / n;
    let mut s = [[0.0; 3]; 3];
    for p in object {
        let d = [p.x - mc.x, p.y - mc.y, p.z - mc.z];
        for i in 0..3 {
            for j in i..3 {
                s[i][j] += d[i] * d[j];
            }
        }
    }
    let (w, v) = sym_eigen(s);
    let axes = [[v[0][2], v[1][2], v[2][2]], [v[0][1], v[1][1], v[2][1]], [v[0][0], v[1][0], v[2][0]]];
    ([w[2], w[1], w[0]], axes, mc)
}

/// Refuses coincident or collinear object points and degenerate image points; returns whether the object is planar.
pub(crate) fn check_geometry(what: &'static str, object: &[DVec3], image: &[DVec2]) -> Result<bool> {
    let (w, _, _) = scatter(object);
    if object.iter().all(|p| *p == object[0]) || !w[0].is_finite() {
        return Err(Error::invalid(what, "object_points", "all equal", "coincident object points give no pose"));
    }
    if w[1] <= 1e-12 * w[0] {
        return Err(Error::invalid(what, "object_points", "collinear", "collinear object points give no pose"));
    }
    let n = image.len() as f64;
    let m = image.iter().fold(DVec2::ZERO, |a, &p| a + p) / n;
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in image {
        let d = *p - m;
        sxx += d.x * d.x;
        sxy += d.x * d.y;
        syy += d.y * d.y;
    }
    let (iw, _) = sym_eigen([[sxx, sxy], [sxy, syy]]);
    if iw[1] <= 0.0 || iw[0] <= 1e-12 * iw[1] {
        return Err(Error::invalid(what, "image_points", "coincident or collinear", "the image points span no area"));
    }
    Ok(w[2] / w[1] < 1e-3)
}

fn init_planar(object: &[DVec3], mn: &[DVec2]) -> Pose {
    let (_, v, mc) = scatter(object);
    let mut rt = v;
    if v[0][2] * v[0][2] + v[1][2] * v[1][2] < 1e-10 {
        rt = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    }
    if det3(&rt) < 0.0 {
        rt = rt.map(|r| r.map(|x| -x));
    }
    let tt = mat_vec3(&rt, [-mc.x, -mc.y, -mc.z]);
    let mxy: Vec<DVec2> = object
        .iter()
        .map(|p| {
            let q = mat_vec3(&rt, [p.x, p.y, p.z]);
            DVec2::new(q[0] + tt[0], q[1] + tt[1])
        })
        .collect();
    let Some(h) = find_homography(&mxy, mn) else {
        return Pose::default();
    };
    let n1 = (h[0][0] * h[0][0] + h[1][0] * h[1][0] + h[2][0] * h[2][0]).sqrt();
    let n2 = (h[0][1] * h[0][1] + h[1][1] * h[1][1] + h[2][1] * h[2][1]).sqrt();
    let h1 = [h[0][0], h[1][0], h[2][0]].map(|x| x / n1.max(f64::EPSILON));
    let h2 = [h[0][1], h[1][1], h[2][1]].map(|x| x / n2.max(f64::EPSILON));
    let s = 2.0 / (n1 + n2).max(f64::EPSILON);
    let mut t = [h[0][2] * s, h[1][2] * s, h[2][2] * s];
    let h3 = super::linalg::cross(h1, h2);
    let m = [[h1[0], h2[0], h3[0]], [h1[1], h2[1], h3[1]], [h1[2], h2[2], h3[2]]];
    let r = rodrigues_unchecked(rodrigues_inverse_unchecked(&m).rvec).matrix;
    let rt_t = mat_vec3(&r, tt);
    for i in 0..3 {
        t[i] += rt_t[i];
    }
    let rr = mul3(&r, &rt);
    Pose { rvec: rodrigues_inverse_unchecked(&rr).rvec, tvec: t }
}

fn init_dlt(object: &[DVec3], mn: &[DVec2]) -> Result<Pose> {
    let mut ll = [[0.0; 12]; 12];
    for (m, q) in object.iter().zip(mn) {
        let (x, y) = (-q.x, -q.y);
        let r1 = [m.x, m.y, m.z, 1.0, 0.0, 0.0, 0.0, 0.0, x * m.x, x * m.y, x * m.z, x];
        let r2 = [0.0, 0.0, 0.0, 0.0, m.x, m.y, m.z, 1.0, y * m.x, y * m.y, y * m.z, y];
        for i in 0..12 {
            let (a, b) = (r1[i], r2[i]);
            if a == 0.0 && b == 0.0 {
                continue;
            }
            for j in i..12 {
                ll[i][j] += a * r1[j] + b * r2[j];
            }
        }
    }
    let (_, v) = sym_eigen(ll);
    let p: [f64; 12] = std::array::from_fn(|i| v[i][0]);
    let mut rr = [[p[0], p[1], p[2]], [p[4], p[5], p[6]], [p[8], p[9], p[10]]];
    let mut tt = [p[3], p[7], p[11]];
    if det3(&rr) < 0.0 {
        rr = rr.map(|r| r.map(|x| -x));
        tt = tt.map(|x| -x);
    }
    let sc = rr.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    if sc <= f64::EPSILON || !sc.is_finite() {
        return Err(Error::invalid(WHAT, "object_points", "degenerate", "the DLT system has no usable solution"));
    }
    let r = orthonormalize(&rr);
    let rn = r.iter().flatten().map(|x| x * x).sum::<f64>().sqrt();
    let t = tt.map(|x| x * rn / sc);
    Ok(Pose { rvec: rodrigues_inverse_unchecked(&r).rvec, tvec: t })
}

/// Cost ½Σr², and when `normal` is given the normal equations JᵀJ (upper triangle) and Jᵀr, at pose `x`.
pub(crate) fn evaluate(
    object: &[DVec3],
    image: &[DVec2],
    cam: &Camera,
    dist: &Distortion,
    x: &[f64; 6],
    normal: Option<(&mut [[f64; 6]; 6], &mut [f64; 6])>,
) -> f64 {
    // Without distortion the projection is the pinhole one and ∂(xd, yd)/∂(x, y) = I, so the loop below skips the
    // distortion polynomial and the Jacobian's known zeros; with k = 0 the general path computes the same numbers
    // (1·a + 0·b = a, a + 0 = a), so both give identical bits.
    if dist.is_zero() {
        accumulate::<false>(object, image, cam, dist, x, normal)
    } else {
        accumulate::<true>(object, image, cam, dist, x, normal)
    }
}

/// [`evaluate`]'s loop; `DIST = false` is the pinhole-only path (valid only for zero distortion).
#[inline(always)]
pub(crate) fn accumulate<const DIST: bool>(
    object: &[DVec3],
    image: &[DVec2],
    cam: &Camera,
    dist: &Distortion,
    x: &[f64; 6],
    normal: Option<(&mut [[f64; 6]; 6], &mut [f64; 6])>,
) -> f64 {
    let rot = rodrigues_unchecked([x[0], x[1], x[2]]);
    let rm = &rot.matrix;
    let t = [x[3], x[4], x[5]];
    let mut cost = 0.0;
    match normal {
        None => {
            for (p, q) in object.iter().zip(image) {
                let (du, dv) = if DIST {
                    let pr = project_one(rm, t, cam, &dist.k, *p);
                    (pr.u - q.x, pr.v - q.y)
                } else {
                    let (u, v, _, _, _) = pinhole(rm, t, cam, *p);
                    (u - q.x, v - q.y)
                };
                cost += du * du + dv * dv;
            }
        }
        Some((a, g)) => {
            *a = [[0.0; 6]; 6];
            *g = [0.0; 6];
            for (p, q) in object.iter().zip(image) {
                if DIST {
                    let pr = project_one(rm, t, cam, &dist.k, *p);
                    let (du, dv) = (pr.u - q.x, pr.v - q.y);
                    cost += du * du + dv * dv;
                    let j = pose_jacobian(&pr, &rot.jacobian, cam, *p);
                    for i in 0..6 {
                        let (ju, jv) = (j[0][i], j[1][i]);
                        g[i] += ju * du + jv * dv;
                        for k in i..6 {
                            a[i][k] += ju * j[0][k] + jv * j[1][k];
                        }
                    }
                } else {
                    let (u, v, iz, xn, yn) = pinhole(rm, t, cam, *p);
                    let (du, dv) = (u - q.x, v - q.y);
                    cost += du * du + dv * dv;
                    // Rows u and v of the 2×6 Jacobian; ju[4] = jv[3] = 0.
                    let mut ju = [0.0; 6];
                    let mut jv = [0.0; 6];
                    for j in 0..3 {
                        let d = &rot.jacobian[j];
                        let dx0 = d[0] * p.x + d[1] * p.y + d[2] * p.z;
                        let dy0 = d[3] * p.x + d[4] * p.y + d[5] * p.z;
                        let dz0 = d[6] * p.x + d[7] * p.y + d[8] * p.z;
                        ju[j] = cam.fx * (iz * (dx0 - xn * dz0));
                        jv[j] = cam.fy * (iz * (dy0 - yn * dz0));
                    }
                    ju[3] = cam.fx * iz;
                    ju[5] = cam.fx * (-xn * iz);
                    jv[4] = cam.fy * iz;
                    jv[5] = cam.fy * (-yn * iz);
                    for i in 0..3 {
                        g[i] += ju[i] * du + jv[i] * dv;
                        for k in i..6 {
                            a[i][k] += ju[i] * ju[k] + jv[i] * jv[k];
                        }
                    }
                    g[3] += ju[3] * du;
                    g[4] += jv[4] * dv;
                    g[5] += ju[5] * du + jv[5] * dv;
                    a[3][3] += ju[3] * ju[3];
                    a[3][5] += ju[3] * ju[5];
                    a[4][4] += jv[4] * jv[4];
                    a[4][5] += jv[4] * jv[5];
                    a[5][5] += ju[5] * ju[5] + jv[5] * jv[5];
                }
            }
        }
    }
    0.5 * cost
}

/// The undistorted projection of one point: (u, v, 1/z, x, y) with the same operations as `project_one` at k = 0.
#[inline(always)]
fn pinhole(rm: &[[f64; 3]; 3], t: [f64; 3], cam: &Camera, p: DVec3) -> (f64, f64, f64, f64, f64) {
    let xc = rm[0][0] * p.x + rm[0][1] * p.y + rm[0][2] * p.z + t[0];
    let yc = rm[1][0] * p.x + rm[1][1] * p.y + rm[1][2] * p.z + t[1];
    let zc = rm[2][0] * p.x + rm[2][1] * p.y + rm[2][2] * p.z + t[2];
    let iz = if zc != 0.0 { 1.0 / zc } else { 1.0 };
    let (x, y) = (xc * iz, yc * iz);
    (x * cam.fx + cam.cx, y * cam.fy + cam.cy, iz, x, y)
}

/// LM on the pose; returns (pose, final cost ½Σr², iterations).
pub(crate) fn refine(
    object: &[DVec3],
    image: &[DVec2],
    cam: &Camera,
    dist: &Distortion,
    start: Pose,
    max_iterations: usize,
) -> (Pose, f64, usize) {
    let mut x = [start.rvec[0], start.rvec[1], start.rvec[2], start.tvec[0], start.tvec[1], start.tvec[2]];
    let mut a = [[0.0; 6]; 6];
    let mut g = [0.0; 6];
    let mut cost = evaluate(object, image, cam, dist, &x, Some((&mut a, &mut g)));
    let mut lambda = 1e-4;
    let mut iters = 0;
    let (mut a_new, mut g_new) = ([[0.0; 6]; 6], [0.0; 6]);
    while iters < max_iterations && cost.is_finite() && cost > 0.0 {
        iters += 1;
        let mut damped = a;
        for i in 0..6 {
            damped[i][i] += lambda * a[i][i].clamp(1e-6, 1e32);
        }
        let rhs = g.map(|v| -v);
        let Some(step) = cholesky_solve(&damped, &rhs) else {
            lambda *= 10.0;
            if lambda > 1e32 {
                break;
            }
            continue;
        };
        let trial: [f64; 6] = std::array::from_fn(|i| x[i] + step[i]);
        let xn = x.iter().map(|v| v * v).sum::<f64>().sqrt();
        let sn = step.iter().map(|v| v * v).sum::<f64>().sqrt();
        let c_new = evaluate(object, image, cam, dist, &trial, Some((&mut a_new, &mut g_new)));
        if c_new.is_finite() && c_new < cost {
            let decrease = cost - c_new;
            x = trial;
            a = a_new;
            g = g_new;
            cost = c_new;
            lambda = (lambda / 3.0).max(1e-12);
            if decrease <= 1e-14 * (cost + decrease) || sn <= 1e-14 * (xn + 1e-14) {
                break;
            }
        } else {
            if sn <= 1e-14 * (xn + 1e-14) {
                break;
            }
            lambda *= 10.0;
            if lambda > 1e32 {
                break;
            }
        }
    }
    (Pose { rvec: [x[0], x[1], x[2]], tvec: [x[3], x[4], x[5]] }, cost, iters)
}

/// The pose of the camera that sees `object` (world points) at `image` (pixels), as
/// `cv2.solvePnP(flags=SOLVEPNP_ITERATIVE)`.
///
/// Needs ≥ 6 points for non-planar objects (DLT) and ≥ 4 for planar ones (3 with an extrinsic guess).
///
/// ```
/// use glam::DVec3;
/// use peregrine_kernels::geometry::{Camera, Distortion, PnpParams, project_points, solve_pnp};
/// let cam = Camera { fx: 600.0, fy: 600.0, cx: 320.0, cy: 240.0 };
/// let obj: Vec<DVec3> = (0..8).map(|i| DVec3::new((i % 2) as f64, ((i / 2) % 2) as f64, (i / 4) as f64)).collect();
/// let (r, t) = ([0.1, 0.2, -0.1], [-0.5, -0.4, 5.0]);
/// let img = project_points(&obj, r, t, &cam, &Distortion::none())?;
/// let sol = solve_pnp(&obj, &img, &cam, &Distortion::none(), &PnpParams::default())?;
/// assert!((sol.pose.tvec[2] - 5.0).abs() < 1e-9 && sol.rms < 1e-9);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn solve_pnp(
    object: &[DVec3],
    image: &[DVec2],
    cam: &Camera,
    dist: &Distortion,
    params: &PnpParams,
) -> Result<PnpSolution> {
    let n = check_inputs(WHAT, object, image, cam)?;
    let min = if params.extrinsic_guess.is_some() { 3 } else { 4 };
    if n < min {
        return Err(Error::invalid(WHAT, "points", n, "needs at least 4 points (3 with an extrinsic guess)"));
    }
    let planar = check_geometry(WHAT, object, image)?;
    let mut mn = Vec::new();
    undistort_into(image, cam, dist, &mut mn);
    let (start, init) = match params.extrinsic_guess {
        Some(g) => {
            check_vec(WHAT, "extrinsic_guess.rvec", g.rvec)?;
            check_vec(WHAT, "extrinsic_guess.tvec", g.tvec)?;
            (g, PnpInit::Guess)
        }
        None if planar => (init_planar(object, &mn), PnpInit::Homography),
        None => {
            if n < 6 {
                return Err(Error::invalid(WHAT, "points", n, "non-planar object points need at least 6 (DLT)"));
            }
            (init_dlt(object, &mn)?, PnpInit::Dlt)
        }
    };
    finish(object, image, cam, dist, start, init, params.max_iterations)
}

pub(crate) fn finish(
    object: &[DVec3],
    image: &[DVec2],
    cam: &Camera,
    dist: &Distortion,
    start: Pose,
    init: PnpInit,
    max_iterations: usize,
) -> Result<PnpSolution> {
    let (pose, cost, iterations) = refine(object, image, cam, dist, start, max_iterations);
    let ok = pose.rvec.iter().chain(&pose.tvec).all(|v| v.is_finite()) && cost.is_finite();
    if !ok {
        return Err(Error::NonFinite { what: WHAT, name: "reprojection cost".into(), value: cost });
    }
    Ok(PnpSolution { pose, rms: (2.0 * cost / object.len() as f64).sqrt(), iterations, init })
}
