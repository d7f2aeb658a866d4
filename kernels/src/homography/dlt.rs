//! Normalised DLT (the linear estimate of OpenCV's homography kernel) and the LM refinement.

use crate::optim::{LeastSquaresProblem, LevenbergMarquardt, LmParams};
use glam::Vec2;

/// Row-major 3×3 matrix.
pub(crate) type Mat3 = [f64; 9];

/// The normalised DLT on `(src[i], dst[i])`, or `None` when a point set has no spread in x or y.
///
/// Both sets are centred and scaled per axis by the mean absolute deviation (so the mean |x|, |y| is 1), the
/// 9×9 normal matrix `LᵀL` of the two DLT rows per point is built in f64, and its eigenvector of the smallest
/// eigenvalue (Jacobi) is the normalised homography; it is then de-normalised and scaled to `h33 = 1`.
pub(crate) fn dlt(src: &[Vec2], dst: &[Vec2]) -> Option<Mat3> {
    let n = src.len() as f64;
    let mean = |p: &[Vec2]| {
        let (sx, sy) = p.iter().fold((0.0, 0.0), |(a, b), v| (a + f64::from(v.x), b + f64::from(v.y)));
        (sx / n, sy / n)
    };
    let (cs, cd) = (mean(src), mean(dst));
    let spread = |p: &[Vec2], c: (f64, f64)| {
        p.iter().fold((0.0, 0.0), |(a, b), v| (a + (f64::from(v.x) - c.0).abs(), b + (f64::from(v.y) - c.1).abs()))
    };
    let (ss, sd) = (spread(src, cs), spread(dst, cd));
    if ss.0 < f64::EPSILON || ss.1 < f64::EPSILON || sd.0 < f64::EPSILON || sd.1 < f64::EPSILON {
        return None;
    }
    let (ssx, ssy, sdx, sdy) = (n / ss.0, n / ss.1, n / sd.0, n / sd.1);
    let mut ata = [[0.0f64; 9]; 9];
    for (s, d) in src.iter().zip(dst) {
        let (x, y) = ((f64::from(s.x) - cs.0) * ssx, (f64::from(s.y) - cs.1) * ssy);
        let (u, v) = ((f64::from(d.x) - cd.0) * sdx, (f64::from(d.y) - cd.1) * sdy);
        let lx = [x, y, 1.0, 0.0, 0.0, 0.0, -u * x, -u * y, -u];
        let ly = [0.0, 0.0, 0.0, x, y, 1.0, -v * x, -v * y, -v];
        for j in 0..9 {
            for k in j..9 {
                ata[j][k] += lx[j] * lx[k] + ly[j] * ly[k];
            }
        }
    }
    for j in 0..9 {
        for k in 0..j {
            ata[j][k] = ata[k][j];
        }
    }
    let h0 = smallest_eigenvector(ata);
    // H = T_dst⁻¹ · H0 · T_src, with T_src = [ssx 0 −cx·ssx; 0 ssy −cy·ssy; 0 0 1], T_dst⁻¹ = [1/sdx 0 cx; 0 1/sdy cy; 0 0 1].
    let t_src = [ssx, 0.0, -cs.0 * ssx, 0.0, ssy, -cs.1 * ssy, 0.0, 0.0, 1.0];
    let t_dst_inv = [1.0 / sdx, 0.0, cd.0, 0.0, 1.0 / sdy, cd.1, 0.0, 0.0, 1.0];
    let h = mul(&mul(&t_dst_inv, &h0), &t_src);
    if h[8] == 0.0 || h[8].is_nan() {
        return None;
    }
    let h = h.map(|v| v / h[8]);
    h.iter().all(|v| v.is_finite()).then_some(h)
}

pub(crate) fn mul(a: &Mat3, b: &Mat3) -> Mat3 {
    let mut c = [0.0; 9];
    for i in 0..3 {
        for j in 0..3 {
            c[i * 3 + j] = a[i * 3] * b[j] + a[i * 3 + 1] * b[3 + j] + a[i * 3 + 2] * b[6 + j];
        }
    }
    c
}

/// Unit eigenvector of the smallest eigenvalue of a symmetric 9×9 matrix, by cyclic Jacobi rotations.
fn smallest_eigenvector(mut a: [[f64; 9]; 9]) -> Mat3 {
    let mut v = [[0.0f64; 9]; 9];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..60 {
        let off: f64 = (0..9).flat_map(|p| ((p + 1)..9).map(move |q| (p, q))).map(|(p, q)| a[p][q] * a[p][q]).sum();
        let diag: f64 = (0..9).map(|p| a[p][p] * a[p][p]).sum();
        if off <= 1e-32 * diag || off == 0.0 {
            break;
        }
        for p in 0..9 {
            for q in (p + 1)..9 {
                if a[p][q] == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..9 {
                    let (akp, akq) = (a[k][p], a[k][q]);
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..9 {
                    let (apk, aqk) = (a[p][k], a[q][k]);
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for row in v.iter_mut() {
                    let (vp, vq) = (row[p], row[q]);
                    row[p] = c * vp - s * vq;
                    row[q] = s * vp + c * vq;
                }
            }
        }
    }
    let min = (0..9).min_by(|&i, &j| a[i][i].total_cmp(&a[j][j])).unwrap_or(8);
    std::array::from_fn(|r| v[r][min])
}

/// Reprojection residuals `H·src − dst` (2 per point) over the 8 free entries (h33 = 1), analytic Jacobian.
struct Reproj<'a> {
    src: &'a [Vec2],
    dst: &'a [Vec2],
}

impl LeastSquaresProblem for Reproj<'_> {
    fn num_residuals(&self) -> usize {
        2 * self.src.len()
    }
    fn num_params(&self) -> usize {
        8
    }
    fn residuals(&mut self, h: &[f64], r: &mut [f64]) {
        for (i, (s, d)) in self.src.iter().zip(self.dst).enumerate() {
            let (x, y) = (f64::from(s.x), f64::from(s.y));
            let w = h[6] * x + h[7] * y + 1.0;
            let iw = if w.abs() > f64::EPSILON { 1.0 / w } else { 0.0 };
            r[2 * i] = (h[0] * x + h[1] * y + h[2]) * iw - f64::from(d.x);
            r[2 * i + 1] = (h[3] * x + h[4] * y + h[5]) * iw - f64::from(d.y);
        }
    }
    fn jacobian(&mut self, h: &[f64], jac: &mut [f64]) -> bool {
        for (i, s) in self.src.iter().enumerate() {
            let (x, y) = (f64::from(s.x), f64::from(s.y));
            let w = h[6] * x + h[7] * y + 1.0;
            let iw = if w.abs() > f64::EPSILON { 1.0 / w } else { 0.0 };
            let u = (h[0] * x + h[1] * y + h[2]) * iw;
            let v = (h[3] * x + h[4] * y + h[5]) * iw;
            let jx = &mut jac[16 * i..16 * i + 8];
            jx.copy_from_slice(&[x * iw, y * iw, iw, 0.0, 0.0, 0.0, -u * x * iw, -u * y * iw]);
            let jy = &mut jac[16 * i + 8..16 * i + 16];
            jy.copy_from_slice(&[0.0, 0.0, 0.0, x * iw, y * iw, iw, -v * x * iw, -v * y * iw]);
        }
        true
    }
}

/// Minimises the squared reprojection error over `h` (h33 = 1) with Levenberg-Marquardt, run to convergence.
/// Returns `None` if the solver fails (non-finite start); the caller keeps the linear estimate then.
pub(crate) fn refine(src: &[Vec2], dst: &[Vec2], h: &Mat3) -> Option<Mat3> {
    let params = LmParams {
        gradient_tolerance: 1e-15,
        step_tolerance: 1e-15,
        cost_tolerance: 1e-15,
        max_iterations: 200,
        ..Default::default()
    };
    let mut x: [f64; 8] = std::array::from_fn(|i| h[i]);
    let start = x;
    LevenbergMarquardt::new(params).minimize(&mut Reproj { src, dst }, &mut x).ok()?;
    if !x.iter().all(|v| v.is_finite()) {
        x = start;
    }
    Some([x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7], 1.0])
}

/// Squared reprojection error of one correspondence, as OpenCV's RANSAC computes it (f64, stored as f32).
#[inline]
pub(crate) fn reproj_err2(h: &Mat3, s: Vec2, d: Vec2) -> f32 {
    let (x, y) = (f64::from(s.x), f64::from(s.y));
    let ww = 1.0 / (h[6] * x + h[7] * y + 1.0);
    let dx = (h[0] * x + h[1] * y + h[2]) * ww - f64::from(d.x);
    let dy = (h[3] * x + h[4] * y + h[5]) * ww - f64::from(d.y);
    (dx * dx + dy * dy) as f32
}
