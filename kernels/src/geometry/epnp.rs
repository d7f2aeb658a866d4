//! EPnP (Lepetit, Moreno-Noguer, Fua, IJCV 2009): the minimal solver of [`super::solve_pnp_ransac`].
//!
//! ```text
//! control points c₀ = centroid, c₁..₃ = c₀ + √(λₖ/n)·axisₖ  (principal axes of the object points)
//! αᵢ = barycentric coordinates of each point in the control points (pseudo-inverse on a flat axis)
//! M (2n×12): [αᵢⱼ, 0, −αᵢⱼ·uᵢ] and [0, αᵢⱼ, −αᵢⱼ·vᵢ] per point, (u, v) normalised image coordinates
//! MᵀM (12×12) summed in 3×3 blocks from αᵢⱼαᵢₖ·{1, u, v, u² + v²}, never forming M
//! v₁..v₄ = eigenvectors of MᵀM's four smallest eigenvalues (Householder + QL, `linalg::sym_eigen_ql`)
//! for N in {4, 2, 3} kernel vectors: linearised β from the control-point distances (L·b = ρ, 6×10 subsets),
//!     5 Gauss-Newton steps on β;  camera control points Σ βₖ vₖ (sign: depth of the first point > 0)
//!     R, t by Horn/Umeyama (SVD of the 3×3 cross-covariance Σⱼ ccsⱼ Bⱼᵀ, Bⱼ = Σᵢ αᵢⱼ (pwᵢ − c₀));
//!     mean reprojection error
//! keep the (R, t) with the smallest error; only that one is turned into a rotation vector
//! ```
//! Why EPnP and not P3P: it is what OpenCV's solvePnPRansac runs (5-point samples), so the samples, the inlier
//! test and the iteration count follow the same statistics; it also returns one pose per sample (P3P gives up to
//! four and needs a fourth point to choose). Deterministic, no heap allocation.

use glam::{DVec2, DVec3};

use super::linalg::{M3, cholesky_solve, det3, mul3, svd3_ql, sym_eigen_ql, transpose3};
use super::pnp::Pose;
use super::rodrigues::rodrigues_inverse_unchecked;

const PAIRS: [(usize, usize); 6] = [(0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3)];

/// Least squares `min |A x − b|` for a 6×K system (K ≤ 5) by the normal equations.
fn lstsq<const K: usize>(a: &[[f64; K]; 6], b: &[f64; 6]) -> [f64; K] {
    let mut ata = [[0.0; K]; K];
    let mut atb = [0.0; K];
    for r in 0..6 {
        for i in 0..K {
            atb[i] += a[r][i] * b[r];
            for j in i..K {
                ata[i][j] += a[r][i] * a[r][j];
            }
        }
    }
    cholesky_solve(&ata, &atb).unwrap_or([0.0; K])
}

/// The pose from the points (world, normalised image), or `None` when the configuration is degenerate.
pub(crate) fn epnp(pw: &[DVec3], uv: &[DVec2]) -> Option<Pose> {
    let n = pw.len();
    let nf = n as f64;
    let c0 = pw.iter().fold(DVec3::ZERO, |a, &p| a + p) / nf;
    let mut s = [[0.0; 3]; 3];
    for p in pw {
        let d = [p.x - c0.x, p.y - c0.y, p.z - c0.z];
        for i in 0..3 {
            for j in i..3 {
                s[i][j] += d[i] * d[j];
            }
        }
    }
    let (w, v) = sym_eigen_ql(s);
    // Axes in descending order of spread.
    let mut cw = [[c0.x, c0.y, c0.z]; 4];
    let mut scale = [0.0; 3];
    let mut axis = [[0.0; 3]; 3];
    for k in 0..3 {
        let lam = w[2 - k].max(0.0);
        scale[k] = (lam / nf).sqrt();
        axis[k] = [v[0][2 - k], v[1][2 - k], v[2][2 - k]];
        for i in 0..3 {
            cw[k + 1][i] += scale[k] * axis[k][i];
        }
    }
    if scale[0] <= 0.0 || scale[1] <= 1e-9 * scale[0] {
        return None;
    }
    // MᵀM in 3×3 blocks: block (j, k) = Σᵢ αᵢⱼαᵢₖ [[1, 0, −u], [0, 1, −v], [−u, −v, u² + v²]], so only the ten
    // products αᵢⱼαᵢₖ (j ≤ k) weighted by 1, u, v and u² + v² are summed. For Horn's step the point-side sums
    // ᾱ = mean αᵢ, α₀ (the first point's, for the depth sign) and Bⱼ = Σᵢ αᵢⱼ (pwᵢ − p̄w) are kept as well, so the
    // camera-frame points never need to be stored.
    let mut sums = [[0.0; 4]; 10];
    let mut alpha_mean = [0.0; 4];
    let mut alpha0 = [0.0; 4];
    let mut bw = [[0.0; 3]; 4];
    for (i, (p, q)) in pw.iter().zip(uv).enumerate() {
        let d = [p.x - c0.x, p.y - c0.y, p.z - c0.z];
        let mut a = [0.0; 4];
        for k in 0..3 {
            if scale[k] > 1e-9 * scale[0] {
                a[k + 1] = (axis[k][0] * d[0] + axis[k][1] * d[1] + axis[k][2] * d[2]) / scale[k];
            }
        }
        a[0] = 1.0 - a[1] - a[2] - a[3];
        if i == 0 {
            alpha0 = a;
        }
        let w4 = [1.0, q.x, q.y, q.x * q.x + q.y * q.y];
        let mut pair = 0;
        for j in 0..4 {
            alpha_mean[j] += a[j];
            for c in 0..3 {
                bw[j][c] += a[j] * d[c];
            }
            for k in j..4 {
                let ajk = a[j] * a[k];
                for (s, w) in sums[pair].iter_mut().zip(w4) {
                    *s += ajk * w;
                }
                pair += 1;
            }
        }
    }
    for a in alpha_mean.iter_mut() {
        *a /= nf;
    }
    let mut mtm = [[0.0; 12]; 12];
    let mut pair = 0;
    for j in 0..4 {
        for k in j..4 {
            let [s1, su, sv, sr] = sums[pair];
            pair += 1;
            let (r, c) = (3 * j, 3 * k);
            mtm[r][c] = s1;
            mtm[r + 1][c + 1] = s1;
            mtm[r][c + 2] = -su;
            mtm[r + 1][c + 2] = -sv;
            mtm[r + 2][c + 2] = sr;
            if k != j {
                // The lower-left entries of an off-diagonal block are in the upper triangle too.
                mtm[r + 2][c] = -su;
                mtm[r + 2][c + 1] = -sv;
            }
        }
    }
    let (_, ev) = sym_eigen_ql(mtm);
    let vk: [[f64; 12]; 4] = std::array::from_fn(|k| std::array::from_fn(|i| ev[i][k]));
    // L (6×10) and ρ.
    let mut l = [[0.0; 10]; 6];
    let mut rho = [0.0; 6];
    for (r, &(a, b)) in PAIRS.iter().enumerate() {
        let dv: [[f64; 3]; 4] = std::array::from_fn(|k| std::array::from_fn(|c| vk[k][3 * a + c] - vk[k][3 * b + c]));
        let dot = |i: usize, j: usize| dv[i][0] * dv[j][0] + dv[i][1] * dv[j][1] + dv[i][2] * dv[j][2];
        l[r] = [
            dot(0, 0),
            2.0 * dot(0, 1),
            dot(1, 1),
            2.0 * dot(0, 2),
            2.0 * dot(1, 2),
            dot(2, 2),
            2.0 * dot(0, 3),
            2.0 * dot(1, 3),
            2.0 * dot(2, 3),
            dot(3, 3),
        ];
        rho[r] = (0..3).map(|c| (cw[a][c] - cw[b][c]).powi(2)).sum();
    }
    // Bⱼ is summed around c₀, the centroid of the object points, as Horn's step needs.
    let horn = Horn { alpha_mean, alpha0, bw, pw0: [c0.x, c0.y, c0.z] };
    let mut best: Option<(f64, M3, [f64; 3])> = None;
    for variant in 0..3 {
        let mut beta = [0.0; 4];
        match variant {
            0 => {
                let a: [[f64; 4]; 6] = std::array::from_fn(|r| [l[r][0], l[r][1], l[r][3], l[r][6]]);
                let b4 = lstsq(&a, &rho);
                if b4[0] < 0.0 {
                    let b0 = (-b4[0]).sqrt();
                    beta = [b0, -b4[1] / b0, -b4[2] / b0, -b4[3] / b0];
                } else {
                    let b0 = b4[0].sqrt();
                    beta = [b0, b4[1] / b0, b4[2] / b0, b4[3] / b0];
                }
            }
            1 => {
                let a: [[f64; 3]; 6] = std::array::from_fn(|r| [l[r][0], l[r][1], l[r][2]]);
                let b3 = lstsq(&a, &rho);
                if b3[0] < 0.0 {
                    beta[0] = (-b3[0]).sqrt();
                    beta[1] = if b3[2] < 0.0 { (-b3[2]).sqrt() } else { 0.0 };
                } else {
                    beta[0] = b3[0].sqrt();
                    beta[1] = if b3[2] > 0.0 { b3[2].sqrt() } else { 0.0 };
                }
                if b3[1] < 0.0 {
                    beta[0] = -beta[0];
                }
            }
            _ => {
                let a: [[f64; 5]; 6] = std::array::from_fn(|r| [l[r][0], l[r][1], l[r][2], l[r][3], l[r][4]]);
                let b5 = lstsq(&a, &rho);
                if b5[0] < 0.0 {
                    beta[0] = (-b5[0]).sqrt();
                    beta[1] = if b5[2] < 0.0 { (-b5[2]).sqrt() } else { 0.0 };
                } else {
                    beta[0] = b5[0].sqrt();
                    beta[1] = if b5[2] > 0.0 { b5[2].sqrt() } else { 0.0 };
                }
                if b5[1] < 0.0 {
                    beta[0] = -beta[0];
                }
                beta[2] = if beta[0] != 0.0 { b5[3] / beta[0] } else { 0.0 };
            }
        }
        if !beta.iter().all(|b| b.is_finite()) {
            continue;
        }
        gauss_newton(&l, &rho, &mut beta);
        if let Some((err, r, t)) = pose_from_betas(&vk, &beta, &horn, pw, uv)
            && best.as_ref().is_none_or(|(e, _, _)| err < *e)
        {
            best = Some((err, r, t));
        }
    }
    best.map(|(_, r, t)| Pose { rvec: rodrigues_inverse_unchecked(&r).rvec, tvec: t })
}

fn gauss_newton(l: &[[f64; 10]; 6], rho: &[f64; 6], beta: &mut [f64; 4]) {
    for _ in 0..5 {
        let b = *beta;
        let mut a = [[0.0; 4]; 6];
        let mut r = [0.0; 6];
        for k in 0..6 {
            let lk = &l[k];
            a[k] = [
                2.0 * lk[0] * b[0] + lk[1] * b[1] + lk[3] * b[2] + lk[6] * b[3],
                lk[1] * b[0] + 2.0 * lk[2] * b[1] + lk[4] * b[2] + lk[7] * b[3],
                lk[3] * b[0] + lk[4] * b[1] + 2.0 * lk[5] * b[2] + lk[8] * b[3],
                lk[6] * b[0] + lk[7] * b[1] + lk[8] * b[2] + 2.0 * lk[9] * b[3],
            ];
            let prod = [
                b[0] * b[0],
                b[0] * b[1],
                b[1] * b[1],
                b[0] * b[2],
                b[1] * b[2],
                b[2] * b[2],
                b[0] * b[3],
                b[1] * b[3],
                b[2] * b[3],
                b[3] * b[3],
            ];
            r[k] = rho[k] - (0..10).map(|i| lk[i] * prod[i]).sum::<f64>();
        }
        let d = lstsq(&a, &r);
        if !d.iter().all(|v| v.is_finite()) {
            return;
        }
        for i in 0..4 {
            beta[i] += d[i];
        }
    }
}

/// What Horn's step needs from the points, independent of β (see the MᵀM loop in [`epnp`]).
struct Horn {
    alpha_mean: [f64; 4],
    alpha0: [f64; 4],
    bw: [[f64; 3]; 4],
    pw0: [f64; 3],
}

/// (mean reprojection error, R, t) of the camera control points Σ βₖ vₖ.
fn pose_from_betas(
    vk: &[[f64; 12]; 4],
    beta: &[f64; 4],
    h: &Horn,
    pw: &[DVec3],
    uv: &[DVec2],
) -> Option<(f64, M3, [f64; 3])> {
    let mut ccs = [[0.0; 3]; 4];
    for j in 0..4 {
        for c in 0..3 {
            ccs[j][c] = (0..4).map(|k| beta[k] * vk[k][3 * j + c]).sum();
        }
    }
    // Camera-frame point i is Σⱼ αᵢⱼ ccsⱼ; the first one must lie in front of the camera.
    let z0: f64 = (0..4).map(|j| h.alpha0[j] * ccs[j][2]).sum();
    if z0 < 0.0 {
        for c in ccs.iter_mut() {
            *c = c.map(|x| -x);
        }
    }
    // Horn / Umeyama: centroid Σⱼ ᾱⱼ ccsⱼ, cross-covariance Σᵢ (pcᵢ − p̄c)(pwᵢ − p̄w)ᵀ = Σⱼ ccsⱼ Bⱼᵀ.
    let pc0: [f64; 3] = std::array::from_fn(|c| (0..4).map(|j| h.alpha_mean[j] * ccs[j][c]).sum());
    let mut abt: M3 = [[0.0; 3]; 3];
    for (cc, b) in ccs.iter().zip(&h.bw) {
        for i in 0..3 {
            for j in 0..3 {
                abt[i][j] += cc[i] * b[j];
            }
        }
    }
    let (u, _, v) = svd3_ql(&abt);
    let mut r = mul3(&u, &transpose3(&v));
    if det3(&r) < 0.0 {
        r[2] = r[2].map(|x| -x);
    }
    let pw0 = h.pw0;
    let t: [f64; 3] = std::array::from_fn(|i| pc0[i] - (r[i][0] * pw0[0] + r[i][1] * pw0[1] + r[i][2] * pw0[2]));
    let mut err = 0.0;
    for (w, q) in pw.iter().zip(uv) {
        let x = r[0][0] * w.x + r[0][1] * w.y + r[0][2] * w.z + t[0];
        let y = r[1][0] * w.x + r[1][1] * w.y + r[1][2] * w.z + t[1];
        let z = r[2][0] * w.x + r[2][1] * w.y + r[2][2] * w.z + t[2];
        let iz = 1.0 / z;
        err += ((q.x - x * iz).powi(2) + (q.y - y * iz).powi(2)).sqrt();
    }
    let err = err / pw.len() as f64;
    if !err.is_finite() || !r.iter().flatten().chain(&t).all(|v| v.is_finite()) {
        return None;
    }
    Some((err, r, t))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::rodrigues;

    #[test]
    fn exact_on_noise_free_points() {
        let r = rodrigues([0.2, -0.3, 0.1]).unwrap().matrix;
        let t = [0.1, -0.2, 4.0];
        let pw: Vec<DVec3> = [
            [0.1, 0.2, 0.3],
            [-0.5, 0.4, 0.2],
            [0.6, -0.3, -0.4],
            [0.0, 0.5, -0.6],
            [-0.4, -0.5, 0.5],
            [0.3, 0.3, 0.0],
        ]
        .iter()
        .map(|p| DVec3::new(p[0], p[1], p[2]))
        .collect();
        for n in [5, 6] {
            let uv: Vec<DVec2> = pw[..n]
                .iter()
                .map(|p| {
                    let c: [f64; 3] = std::array::from_fn(|i| r[i][0] * p.x + r[i][1] * p.y + r[i][2] * p.z + t[i]);
                    DVec2::new(c[0] / c[2], c[1] / c[2])
                })
                .collect();
            let pose = epnp(&pw[..n], &uv).unwrap();
            for i in 0..3 {
                assert!((pose.tvec[i] - t[i]).abs() < 1e-8, "n={n} {:?}", pose);
            }
        }
    }
}
