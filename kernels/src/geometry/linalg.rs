//! Small fixed-size dense linear algebra for the geometry solvers: cyclic Jacobi eigen-decomposition of symmetric
//! matrices, a 3×3 SVD built on it, and a Cholesky solve.
//!
//! Why not faer here: every matrix in this module is 3×3 to 12×12 and is decomposed once or a few times per call
//! (thousands of times per RANSAC run); faer's general routines allocate their workspace per call and cost more
//! than the arithmetic at these sizes. Cyclic Jacobi is accurate to a few ulps of the largest eigenvalue, has no
//! data-dependent allocation and is deterministic. The general dense solver (`optim`) does use faer.

/// Row-major 3×3 matrix.
pub(crate) type M3 = [[f64; 3]; 3];

/// Eigenvalues in ascending order and the matching unit eigenvectors as columns (`v[i][k]` is component `i` of
/// vector `k`) of the symmetric matrix `a` (only its upper triangle is read), by cyclic Jacobi rotations.
pub(crate) fn sym_eigen<const N: usize>(mut a: [[f64; N]; N]) -> ([f64; N], [[f64; N]; N]) {
    for i in 0..N {
        for j in 0..i {
            a[i][j] = a[j][i];
        }
    }
    let mut v = [[0.0; N]; N];
    for (i, row) in v.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for _sweep in 0..60 {
        let mut off = 0.0;
        let mut diag = 0.0;
        for i in 0..N {
            diag += a[i][i] * a[i][i];
            for j in i + 1..N {
                off += a[i][j] * a[i][j];
            }
        }
        if off <= 1e-32 * diag || off == 0.0 {
            break;
        }
        for p in 0..N {
            for q in p + 1..N {
                let apq = a[p][q];
                if apq == 0.0 {
                    continue;
                }
                let theta = (a[q][q] - a[p][p]) / (2.0 * apq);
                let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
                let t = if theta == 0.0 { 1.0 } else { t };
                let c = 1.0 / (t * t + 1.0).sqrt();
                let s = t * c;
                for k in 0..N {
                    let akp = a[k][p];
                    let akq = a[k][q];
                    a[k][p] = c * akp - s * akq;
                    a[k][q] = s * akp + c * akq;
                }
                for k in 0..N {
                    let apk = a[p][k];
                    let aqk = a[q][k];
                    a[p][k] = c * apk - s * aqk;
                    a[q][k] = s * apk + c * aqk;
                }
                for k in 0..N {
                    let vkp = v[k][p];
                    let vkq = v[k][q];
                    v[k][p] = c * vkp - s * vkq;
                    v[k][q] = s * vkp + c * vkq;
                }
            }
        }
    }
    let mut idx = [0usize; N];
    for (i, x) in idx.iter_mut().enumerate() {
        *x = i;
    }
    // Stable ordering: ascending eigenvalue, ties by original index.
    idx.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]).then(i.cmp(&j)));
    let mut vals = [0.0; N];
    let mut vecs = [[0.0; N]; N];
    for (k, &i) in idx.iter().enumerate() {
        vals[k] = a[i][i];
        for r in 0..N {
            vecs[r][k] = v[r][i];
        }
    }
    (vals, vecs)
}

pub(crate) fn mul3(a: &M3, b: &M3) -> M3 {
    let mut c = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            c[i][j] = a[i][0] * b[0][j] + a[i][1] * b[1][j] + a[i][2] * b[2][j];
        }
    }
    c
}

pub(crate) fn transpose3(a: &M3) -> M3 {
    let mut t = [[0.0; 3]; 3];
    for i in 0..3 {
        for j in 0..3 {
            t[i][j] = a[j][i];
        }
    }
    t
}

pub(crate) fn det3(a: &M3) -> f64 {
    a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
}

pub(crate) fn mat_vec3(a: &M3, x: [f64; 3]) -> [f64; 3] {
    [
        a[0][0] * x[0] + a[0][1] * x[1] + a[0][2] * x[2],
        a[1][0] * x[0] + a[1][1] * x[1] + a[1][2] * x[2],
        a[2][0] * x[0] + a[2][1] * x[1] + a[2][2] * x[2],
    ]
}

pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}

pub(crate) fn norm3(a: [f64; 3]) -> f64 {
    (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt()
}

/// SVD `a = U·diag(s)·Vᵀ` with `s` descending, from the eigen-decomposition of `aᵀa`. A zero third singular
/// value gets `u₃ = u₁ × u₂`.
pub(crate) fn svd3(a: &M3) -> (M3, [f64; 3], M3) {
    let ata = mul3(&transpose3(a), a);
    let (vals, vecs) = sym_eigen(ata);
    let mut v = [[0.0; 3]; 3];
    let mut s = [0.0; 3];
    for k in 0..3 {
        s[k] = vals[2 - k].max(0.0).sqrt();
        for r in 0..3 {
            v[r][k] = vecs[r][2 - k];
        }
    }
    let mut u = [[0.0; 3]; 3];
    let mut cols = [[0.0; 3]; 3];
    for k in 0..3 {
        let vk = [v[0][k], v[1][k], v[2][k]];
        let av = mat_vec3(a, vk);
        let n = norm3(av);
        if n > 1e-300 && s[k] > s[0] * 1e-14 {
            cols[k] = [av[0] / n, av[1] / n, av[2] / n];
        } else if k == 2 {
            cols[2] = cross(cols[0], cols[1]);
        } else {
            // Rank < 2: complete with any orthonormal directions.
            let e = if cols[0][0].abs() < 0.9 { [1.0, 0.0, 0.0] } else { [0.0, 1.0, 0.0] };
            let c = cross(cols[0], e);
            let nc = norm3(c);
            cols[k] = [c[0] / nc, c[1] / nc, c[2] / nc];
        }
    }
    for k in 0..3 {
        for r in 0..3 {
            u[r][k] = cols[k][r];
        }
    }
    (u, s, v)
}

/// The closest rotation-or-reflection to `a` in the Frobenius norm, `U·Vᵀ` of its SVD.
pub(crate) fn orthonormalize(a: &M3) -> M3 {
    let (u, _, v) = svd3(a);
    mul3(&u, &transpose3(&v))
}

/// Solves `a·x = b` for a symmetric positive-definite `a` (upper triangle read) by Cholesky; `None` if a pivot is
/// not positive or not finite.
pub(crate) fn cholesky_solve<const N: usize>(a: &[[f64; N]; N], b: &[f64; N]) -> Option<[f64; N]> {
    let mut l = [[0.0; N]; N];
    for j in 0..N {
        let mut d = a[j][j];
        for k in 0..j {
            d -= l[j][k] * l[j][k];
        }
        if d.is_nan() || d <= 0.0 || d.is_infinite() {
            return None;
        }
        let d = d.sqrt();
        l[j][j] = d;
        for i in j + 1..N {
            let mut s = a[j][i];
            for k in 0..j {
                s -= l[i][k] * l[j][k];
            }
            l[i][j] = s / d;
        }
    }
    let mut y = [0.0; N];
    for i in 0..N {
        let mut s = b[i];
        for k in 0..i {
            s -= l[i][k] * y[k];
        }
        y[i] = s / l[i][i];
    }
    let mut x = [0.0; N];
    for i in (0..N).rev() {
        let mut s = y[i];
        for k in i + 1..N {
            s -= l[k][i] * x[k];
        }
        x[i] = s / l[i][i];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_reconstructs() {
        let a = [[4.0, 1.0, 0.5, 0.1], [1.0, 3.0, 0.2, 0.0], [0.5, 0.2, 2.0, 0.3], [0.1, 0.0, 0.3, 1.0]];
        let (w, v) = sym_eigen(a);
        assert!(w.windows(2).all(|p| p[0] <= p[1]));
        for i in 0..4 {
            for j in 0..4 {
                let s: f64 = (0..4).map(|k| v[i][k] * w[k] * v[j][k]).sum();
                assert!((s - a[i][j]).abs() < 1e-13, "{i} {j}");
            }
        }
    }

    #[test]
    fn svd3_reconstructs_and_polar_is_rotation() {
        let a = [[1.0, 0.2, -0.3], [0.1, 0.9, 0.4], [-0.2, 0.3, 1.1]];
        let (u, s, v) = svd3(&a);
        for i in 0..3 {
            for j in 0..3 {
                let r: f64 = (0..3).map(|k| u[i][k] * s[k] * v[j][k]).sum();
                assert!((r - a[i][j]).abs() < 1e-13);
            }
        }
        let q = orthonormalize(&a);
        let qtq = mul3(&transpose3(&q), &q);
        for i in 0..3 {
            for j in 0..3 {
                assert!((qtq[i][j] - if i == j { 1.0 } else { 0.0 }).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn cholesky_solves() {
        let a = [[4.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 2.0]];
        let x = cholesky_solve(&a, &[1.0, 2.0, 3.0]).unwrap();
        let r = mat_vec3(&a, x);
        assert!((r[0] - 1.0).abs() < 1e-14 && (r[1] - 2.0).abs() < 1e-14 && (r[2] - 3.0).abs() < 1e-14);
        assert!(cholesky_solve(&[[1.0, 2.0], [2.0, 1.0]], &[1.0, 1.0]).is_none());
    }
}
