//! Rodrigues' rotation formula, both ways, with the Jacobians `cv::Rodrigues` returns.
//!
//! ```text
//! vector → matrix:  θ = |r|;  θ < DBL_EPSILON → R = I
//!                   else  k = r/θ,  R = cos θ·I + (1 − cos θ)·k·kᵀ + sin θ·[k]ₓ
//!                   J (3×9): row i = ∂vec(R)/∂rᵢ, vec row-major
//! matrix → vector:  any |Rᵢⱼ| > 100 → r = 0, J = 0;  R ← U·Vᵀ (SVD);  a = (R₂₁−R₁₂, R₀₂−R₂₀, R₁₀−R₀₁)
//!                   s = |a|/2, c = clamp((tr R − 1)/2, −1, 1), θ = acos c
//!                   s < 1e-5: c > 0 → r = 0 (rotations below 1e-5 rad collapse to exactly zero)
//!                             else θ ≈ π: axis from the diagonal, signs from R₀₁, R₀₂, R₁₂
//!                   else r = a·θ/(2s)
//!                   J (9×3): row k = ∂r/∂vec(R)ₖ (of the orthonormalised R; the SVD is not differentiated)
//! ```
//!
//! Matches `cv2.Rodrigues` (OpenCV 5.1, `geometry/src/calibration_base.cpp`) in value and Jacobian layout,
//! including the small-angle rule and the zero Jacobian on the θ ≈ π branch. Tolerance: 1e-12 absolute
//! (goldens `rodrigues/*`). The orthonormalisation uses our own Jacobi SVD, so matrices far from a rotation may
//! differ from OpenCV's in the last few ulps.

use super::linalg::{M3, orthonormalize};
use crate::error::{Result, check_finite};

/// A rotation matrix and its 3×9 Jacobian with respect to the rotation vector (`cv2.Rodrigues(rvec)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotationFromVector {
    /// Row-major rotation matrix.
    pub matrix: [[f64; 3]; 3],
    /// `jacobian[i][k] = ∂R_k/∂r_i`, with `R_k` the row-major entries of the matrix (OpenCV's 3×9 layout).
    pub jacobian: [[f64; 9]; 3],
}

/// A rotation vector and its 9×3 Jacobian with respect to the matrix entries (`cv2.Rodrigues(R)`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VectorFromRotation {
    /// Axis times angle, radians.
    pub rvec: [f64; 3],
    /// `jacobian[k][i] = ∂r_i/∂R_k` (OpenCV's 9×3 layout).
    pub jacobian: [[f64; 3]; 9],
}

/// Rotation matrix of the rotation vector `r` (axis × angle in radians), with its Jacobian; as `cv2.Rodrigues`.
///
/// ```
/// let out = peregrine_kernels::geometry::rodrigues([0.0, 0.0, std::f64::consts::FRAC_PI_2])?;
/// assert!((out.matrix[1][0] - 1.0).abs() < 1e-15);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn rodrigues(r: [f64; 3]) -> Result<RotationFromVector> {
    for (i, v) in r.iter().enumerate() {
        check_finite("rodrigues", &format!("rvec[{i}]"), *v)?;
    }
    Ok(rodrigues_unchecked(r))
}

pub(crate) fn rodrigues_unchecked(r: [f64; 3]) -> RotationFromVector {
    let theta = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
    let mut jac = [[0.0; 9]; 3];
    if theta < f64::EPSILON {
        jac[0][5] = -1.0;
        jac[1][6] = -1.0;
        jac[2][1] = -1.0;
        jac[0][7] = 1.0;
        jac[1][2] = 1.0;
        jac[2][3] = 1.0;
        return RotationFromVector { matrix: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]], jacobian: jac };
    }
    let (s, c) = theta.sin_cos();
    let c1 = 1.0 - c;
    let it = 1.0 / theta;
    let (x, y, z) = (r[0] * it, r[1] * it, r[2] * it);
    let rrt = [x * x, x * y, x * z, x * y, y * y, y * z, x * z, y * z, z * z];
    let rx = [0.0, -z, y, z, 0.0, -x, -y, x, 0.0];
    let eye = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let mut m = [[0.0; 3]; 3];
    for k in 0..9 {
        m[k / 3][k % 3] = c * eye[k] + c1 * rrt[k] + s * rx[k];
    }
    // ∂(k kᵀ)/∂kᵢ and ∂[k]ₓ/∂kᵢ, row-major.
    let drrt = [
        [x + x, y, z, y, 0.0, 0.0, z, 0.0, 0.0],
        [0.0, x, 0.0, x, y + y, z, 0.0, z, 0.0],
        [0.0, 0.0, x, 0.0, 0.0, y, x, y, z + z],
    ];
    let drx = [
        [0.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    ];
    let k = [x, y, z];
    for i in 0..3 {
        let ri = k[i];
        let a0 = -s * ri;
        let a1 = (s - 2.0 * c1 * it) * ri;
        let a2 = c1 * it;
        let a3 = (c - s * it) * ri;
        let a4 = s * it;
        for j in 0..9 {
            jac[i][j] = a0 * eye[j] + a1 * rrt[j] + a2 * drrt[i][j] + a3 * rx[j] + a4 * drx[i][j];
        }
    }
    RotationFromVector { matrix: m, jacobian: jac }
}

/// Rotation vector of the 3×3 matrix `m` (orthonormalised first), with its Jacobian; as `cv2.Rodrigues`.
///
/// A matrix with an entry beyond ±100 gives a zero vector and Jacobian, as OpenCV's range check does.
///
/// ```
/// use peregrine_kernels::geometry::{rodrigues, rodrigues_inverse};
/// let r = [0.1, -0.2, 0.3];
/// let back = rodrigues_inverse(&rodrigues(r)?.matrix)?;
/// assert!((back.rvec[2] - 0.3).abs() < 1e-14);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn rodrigues_inverse(m: &[[f64; 3]; 3]) -> Result<VectorFromRotation> {
    for (i, row) in m.iter().enumerate() {
        for (j, v) in row.iter().enumerate() {
            check_finite("rodrigues_inverse", &format!("matrix[{i}][{j}]"), *v)?;
        }
    }
    Ok(rodrigues_inverse_unchecked(m))
}

pub(crate) fn rodrigues_inverse_unchecked(m: &M3) -> VectorFromRotation {
    let mut jac = [[0.0; 3]; 9];
    if m.iter().flatten().any(|v| v.abs() > 100.0) {
        return VectorFromRotation { rvec: [0.0; 3], jacobian: jac };
    }
    let rm = orthonormalize(m);
    let mut r = [rm[2][1] - rm[1][2], rm[0][2] - rm[2][0], rm[1][0] - rm[0][1]];
    let s = ((r[0] * r[0] + r[1] * r[1] + r[2] * r[2]) * 0.25).sqrt();
    let c = ((rm[0][0] + rm[1][1] + rm[2][2] - 1.0) * 0.5).clamp(-1.0, 1.0);
    let theta = c.acos();
    if s < 1e-5 {
        if c > 0.0 {
            r = [0.0; 3];
            // The 3×9 form has -0.5 at (0,5), (1,6), (2,1) and 0.5 at (0,7), (1,2), (2,3); transposed to 9×3.
            jac[5][0] = -0.5;
            jac[6][1] = -0.5;
            jac[1][2] = -0.5;
            jac[7][0] = 0.5;
            jac[2][1] = 0.5;
            jac[3][2] = 0.5;
        } else {
            let mut x = ((rm[0][0] + 1.0) * 0.5).max(0.0).sqrt();
            let y = ((rm[1][1] + 1.0) * 0.5).max(0.0).sqrt() * if rm[0][1] < 0.0 { -1.0 } else { 1.0 };
            let mut z = ((rm[2][2] + 1.0) * 0.5).max(0.0).sqrt() * if rm[0][2] < 0.0 { -1.0 } else { 1.0 };
            if x.abs() < y.abs() && x.abs() < z.abs() && ((rm[1][2] > 0.0) != (y * z > 0.0)) {
                z = -z;
            }
            let n = (x * x + y * y + z * z).sqrt();
            let th = theta / n;
            x *= th;
            r = [x, y * th, z * th];
        }
        return VectorFromRotation { rvec: r, jacobian: jac };
    }
    let vth = 1.0 / (2.0 * s);
    let dtheta_dtr = -1.0 / s;
    let dvth_dtheta = -vth * c / s;
    let d1 = 0.5 * dvth_dtheta * dtheta_dtr;
    let d2 = 0.5 * dtheta_dtr;
    // var = [a; vth; θ] as functions of vec(R) (5×9), then r = θ·vth·a chained through [a·vth; θ] (4×5, 3×4).
    let dvar_dr: [[f64; 9]; 5] = [
        [0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, -1.0, 0.0],
        [0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        [d1, 0.0, 0.0, 0.0, d1, 0.0, 0.0, 0.0, d1],
        [d2, 0.0, 0.0, 0.0, d2, 0.0, 0.0, 0.0, d2],
    ];
    let dvar2_dvar: [[f64; 5]; 4] =
        [[vth, 0.0, 0.0, r[0], 0.0], [0.0, vth, 0.0, r[1], 0.0], [0.0, 0.0, vth, r[2], 0.0], [0.0, 0.0, 0.0, 0.0, 1.0]];
    let domega_dvar2: [[f64; 4]; 3] =
        [[theta, 0.0, 0.0, r[0] * vth], [0.0, theta, 0.0, r[1] * vth], [0.0, 0.0, theta, r[2] * vth]];
    let mut t0 = [[0.0; 5]; 3];
    for i in 0..3 {
        for j in 0..5 {
            t0[i][j] = (0..4).map(|k| domega_dvar2[i][k] * dvar2_dvar[k][j]).sum();
        }
    }
    let mut j3 = [[0.0; 9]; 3];
    for i in 0..3 {
        for j in 0..9 {
            j3[i][j] = (0..5).map(|k| t0[i][k] * dvar_dr[k][j]).sum();
        }
    }
    // Each row of the 3×9 form, read as a 3×3 matrix, is transposed; then the whole is transposed to 9×3.
    for i in 0..3 {
        for k in 0..9 {
            let kt = (k % 3) * 3 + k / 3;
            jac[k][i] = j3[i][kt];
        }
    }
    let f = vth * theta;
    VectorFromRotation { rvec: [r[0] * f, r[1] * f, r[2] * f], jacobian: jac }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn jacobian_matches_central_differences() {
        let r = [0.3, -0.7, 1.1];
        let out = rodrigues(r).unwrap();
        for i in 0..3 {
            let h = 1e-6;
            let mut rp = r;
            let mut rn = r;
            rp[i] += h;
            rn[i] -= h;
            let (p, n) = (rodrigues(rp).unwrap().matrix, rodrigues(rn).unwrap().matrix);
            for k in 0..9 {
                let fd = (p[k / 3][k % 3] - n[k / 3][k % 3]) / (2.0 * h);
                assert!((fd - out.jacobian[i][k]).abs() < 1e-8, "{i} {k}");
            }
        }
    }

    #[test]
    fn round_trip_and_small_angle_rule() {
        let r = [0.3, -0.7, 1.1];
        let back = rodrigues_inverse(&rodrigues(r).unwrap().matrix).unwrap();
        for i in 0..3 {
            assert!((back.rvec[i] - r[i]).abs() < 1e-14);
        }
        let tiny = rodrigues_inverse(&rodrigues([9.9e-6, 0.0, 0.0]).unwrap().matrix).unwrap();
        assert_eq!(tiny.rvec, [0.0; 3]);
        let small = rodrigues_inverse(&rodrigues([1.1e-5, 0.0, 0.0]).unwrap().matrix).unwrap();
        // θ = acos((tr − 1)/2) near 1 carries ~1e-16/θ relative error (OpenCV uses the same formula).
        assert!((small.rvec[0] - 1.1e-5).abs() < 1e-10 * 1.1e-5 * 1e5);
        let pi = rodrigues_inverse(&rodrigues([std::f64::consts::PI, 0.0, 0.0]).unwrap().matrix).unwrap();
        assert!((pi.rvec[0].abs() - std::f64::consts::PI).abs() < 1e-12);
    }

    #[test]
    fn non_finite_is_an_error() {
        assert!(rodrigues([f64::NAN, 0.0, 0.0]).is_err());
        let mut m = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
        m[1][2] = f64::INFINITY;
        assert!(rodrigues_inverse(&m).is_err());
    }
}
