//! Linear triangulation (OpenCV `triangulatePoints`) and disparity reprojection (OpenCV `reprojectImageTo3D`).
//!
//! ```text
//! triangulate_points(P1, P2, x1, x2):   per point, A = [x·P1₃ − P1₁; y·P1₃ − P1₂; x'·P2₃ − P2₁; y'·P2₃ − P2₂]
//!     X = right singular vector of A for its smallest singular value (4-vector, homogeneous, not normalised)
//! reproject_image_to_3d(disp, Q, handle_missing):  [X Y Z W]ᵀ = Q·[x y d 1]ᵀ, output (X, Y, Z)/W as f32
//!     handle_missing: pixels whose disparity equals the map's minimum get Z = 10000
//! ```
//! Tolerances: triangulation compared after dividing by W, rtol 1e-9 (f64; the SVD is a one-sided Jacobi on the
//! 4×4 system, accurate to a few ulps of the conditioning); reprojection rtol 1e-6 (f32 output of f64 arithmetic).
//! The sign of the homogeneous vector (and so of W) is not specified, as in OpenCV: compare X/W.

use peregrine_kernels::ImageView;

use crate::{Error, Result};

/// Right singular vector of the smallest singular value of a 4×4 matrix (one-sided Jacobi / Hestenes).
fn null_vector(a: [[f64; 4]; 4]) -> [f64; 4] {
    // Columns of U = A·V are orthogonalised by plane rotations applied to both U and V.
    let mut u = a;
    let mut v = [[0.0f64; 4]; 4];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..60 {
        let mut off = 0.0f64;
        for p in 0..3 {
            for q in p + 1..4 {
                let (mut alpha, mut beta, mut gamma) = (0.0, 0.0, 0.0);
                for r in 0..4 {
                    alpha += u[r][p] * u[r][p];
                    beta += u[r][q] * u[r][q];
                    gamma += u[r][p] * u[r][q];
                }
                if gamma == 0.0 || gamma.abs() <= 1e-300 {
                    continue;
                }
                off = off.max(gamma.abs() / (alpha * beta).sqrt());
                let zeta = (beta - alpha) / (2.0 * gamma);
                let t = zeta.signum() / (zeta.abs() + (1.0 + zeta * zeta).sqrt());
                let t = if zeta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (1.0 + t * t).sqrt();
                let s = c * t;
                for r in 0..4 {
                    let (up, uq) = (u[r][p], u[r][q]);
                    u[r][p] = c * up - s * uq;
                    u[r][q] = s * up + c * uq;
                    let (vp, vq) = (v[r][p], v[r][q]);
                    v[r][p] = c * vp - s * vq;
                    v[r][q] = s * vp + c * vq;
                }
            }
        }
        if off < 1e-17 {
            break;
        }
    }
    let norms: Vec<f64> = (0..4).map(|k| (0..4).map(|r| u[r][k] * u[r][k]).sum::<f64>()).collect();
    let mut best = 0;
    for k in 1..4 {
        if norms[k] < norms[best] {
            best = k;
        }
    }
    [v[0][best], v[1][best], v[2][best], v[3][best]]
}

/// Linear (DLT) triangulation of matched points seen by two 3×4 projection matrices (OpenCV `triangulatePoints`).
///
/// Returns one homogeneous 4-vector per point (not normalised; W may be negative). Errors: lengths differ, no
/// points, or a non-finite value.
///
/// ```
/// use peregrine_stereo::triangulate::triangulate_points;
/// let p1 = [[500.0, 0.0, 320.0, 0.0], [0.0, 500.0, 240.0, 0.0], [0.0, 0.0, 1.0, 0.0]];
/// let p2 = [[500.0, 0.0, 320.0, -50.0], [0.0, 500.0, 240.0, 0.0], [0.0, 0.0, 1.0, 0.0]];
/// // the point (0.2, -0.1, 2): left pixel (370, 215), right (345, 215)
/// let x = triangulate_points(&p1, &p2, &[[370.0, 215.0]], &[[345.0, 215.0]]).unwrap();
/// let z = x[0][2] / x[0][3];
/// assert!((z - 2.0).abs() < 1e-9);
/// ```
pub fn triangulate_points(
    p1: &[[f64; 4]; 3],
    p2: &[[f64; 4]; 3],
    pts1: &[[f64; 2]],
    pts2: &[[f64; 2]],
) -> Result<Vec<[f64; 4]>> {
    const WHAT: &str = "triangulate_points";
    if pts1.len() != pts2.len() {
        return Err(Error::InvalidParameter {
            what: WHAT,
            name: "pts2",
            value: format!("{} points vs {}", pts2.len(), pts1.len()),
            reason: "both point lists must have the same length",
        });
    }
    if pts1.is_empty() {
        return Err(Error::InvalidParameter {
            what: WHAT,
            name: "pts1",
            value: "0 points".into(),
            reason: "needs at least one point",
        });
    }
    if p1.iter().chain(p2).flatten().any(|v| !v.is_finite()) {
        return Err(Error::InvalidParameter {
            what: WHAT,
            name: "projection",
            value: "non-finite".into(),
            reason: "must be finite",
        });
    }
    let mut out = Vec::with_capacity(pts1.len());
    for (i, (a, b)) in pts1.iter().zip(pts2).enumerate() {
        if a.iter().chain(b).any(|v| !v.is_finite()) {
            return Err(Error::InvalidParameter {
                what: WHAT,
                name: "points",
                value: format!("index {i}"),
                reason: "must be finite",
            });
        }
        let mut m = [[0.0f64; 4]; 4];
        for k in 0..4 {
            m[0][k] = a[0] * p1[2][k] - p1[0][k];
            m[1][k] = a[1] * p1[2][k] - p1[1][k];
            m[2][k] = b[0] * p2[2][k] - p2[0][k];
            m[3][k] = b[1] * p2[2][k] - p2[1][k];
        }
        out.push(null_vector(m));
    }
    Ok(out)
}

/// Reprojects a float disparity map (pixels, i.e. StereoBM's int16 / 16) to 3D with Q (OpenCV
/// `reprojectImageTo3D`); returns `(X, Y, Z)` per pixel, row-major. With `handle_missing_values`, pixels whose
/// disparity equals the map's minimum get Z = 10000, as OpenCV.
pub fn reproject_image_to_3d(
    disp: ImageView<'_, f32>,
    q: &[[f64; 4]; 4],
    handle_missing_values: bool,
) -> Result<Vec<[f32; 3]>> {
    disp.require_non_empty("reproject_image_to_3d")?;
    if q.iter().flatten().any(|v| !v.is_finite()) {
        return Err(Error::InvalidParameter {
            what: "reproject_image_to_3d",
            name: "q",
            value: "non-finite".into(),
            reason: "must be finite",
        });
    }
    let min_d = if handle_missing_values {
        disp.rows().flat_map(|r| r.iter()).fold(f64::INFINITY, |m, &v| m.min(f64::from(v)))
    } else {
        f64::NAN
    };
    let (w, h) = disp.size();
    let mut out = Vec::with_capacity(w * h);
    for y in 0..h {
        let row = disp.row(y);
        let yf = y as f64;
        for (x, &dv) in row.iter().enumerate() {
            let (xf, d) = (x as f64, f64::from(dv));
            let xx = q[0][0] * xf + q[0][1] * yf + q[0][2] * d + q[0][3];
            let yy = q[1][0] * xf + q[1][1] * yf + q[1][2] * d + q[1][3];
            let zz = q[2][0] * xf + q[2][1] * yf + q[2][2] * d + q[2][3];
            let ww = q[3][0] * xf + q[3][1] * yf + q[3][2] * d + q[3][3];
            let iw = 1.0 / ww;
            let mut z = zz * iw;
            if handle_missing_values && (d - min_d).abs() <= f64::from(f32::EPSILON) {
                z = 10000.0;
            }
            out.push([(xx * iw) as f32, (yy * iw) as f32, z as f32]);
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triangulation_recovers_points_and_rejects_bad_input() {
        let p1 = [[700.0, 0.0, 300.0, 0.0], [0.0, 710.0, 200.0, 0.0], [0.0, 0.0, 1.0, 0.0]];
        let p2 = [[700.0, 3.0, 310.0, -70.0], [1.0, 710.0, 205.0, 2.0], [0.001, 0.0, 1.0, 0.05]];
        let pts = [[0.3, -0.2, 2.5], [-1.0, 0.5, 7.0], [0.0, 0.0, 1.0]];
        let proj = |p: &[[f64; 4]; 3], x: &[f64; 3]| {
            let v: Vec<f64> = p.iter().map(|r| r[0] * x[0] + r[1] * x[1] + r[2] * x[2] + r[3]).collect();
            [v[0] / v[2], v[1] / v[2]]
        };
        let a: Vec<_> = pts.iter().map(|x| proj(&p1, x)).collect();
        let b: Vec<_> = pts.iter().map(|x| proj(&p2, x)).collect();
        let got = triangulate_points(&p1, &p2, &a, &b).unwrap();
        for (g, x) in got.iter().zip(&pts) {
            for k in 0..3 {
                assert!((g[k] / g[3] - x[k]).abs() <= 1e-9 * x[k].abs().max(1.0), "{g:?} vs {x:?}");
            }
        }
        assert!(triangulate_points(&p1, &p2, &a, &b[..2]).is_err());
        assert!(triangulate_points(&p1, &p2, &[], &[]).is_err());
        assert!(triangulate_points(&p1, &p2, &[[f64::NAN, 0.0]], &[[0.0, 0.0]]).is_err());
    }
}
