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

/// The same decomposition as [`sym_eigen`] (ascending eigenvalues, unit eigenvectors as columns, upper triangle
/// read) by Householder tridiagonalisation and implicit QL with Wilkinson-type shifts: about 10× fewer operations
/// than cyclic Jacobi at N = 12, for the EPnP 12×12 MᵀM of every RANSAC sample.
///
/// ```text
/// for k in 0..N−2:  v = Householder vector zeroing A[k+2.., k];  A ← H A H;  Z ← H Z      (Z = Qᵀ)
/// d = diag(A), e = sub-diagonal
/// for l in 0..N:  while e[l] is not negligible (|e[m]| ≤ ε·max(|dᵢ| + |eᵢ|) splits the block at m):
///     shift from the leading 2×2 block, chase the bulge with Givens rotations from m−1 down to l, rotate Z's rows
/// sort (d, Z) ascending by value, ties by index
/// ```
///
/// Entries must be finite and well below 1e150 in magnitude (the plane rotations use `√(f² + g²)` without
/// scaling); a block that does not converge in 60 QL steps is left as it is (deterministic, no panic).
pub(crate) fn sym_eigen_ql<const N: usize>(mut a: [[f64; N]; N]) -> ([f64; N], [[f64; N]; N]) {
    for i in 0..N {
        for j in 0..i {
            a[i][j] = a[j][i];
        }
    }
    // z[i] is the i-th column of Q (A = Q T Qᵀ) while reducing, then the i-th eigenvector.
    let mut z = [[0.0; N]; N];
    for (i, row) in z.iter_mut().enumerate() {
        row[i] = 1.0;
    }
    for k in 0..N.saturating_sub(2) {
        let mut sigma = 0.0;
        for row in &a[k + 2..] {
            sigma += row[k] * row[k];
        }
        if sigma == 0.0 {
            continue;
        }
        let x0 = a[k + 1][k];
        let norm = (sigma + x0 * x0).sqrt();
        let alpha = if x0 > 0.0 { -norm } else { norm };
        let mut v = [0.0; N];
        v[k + 1] = x0 - alpha;
        for i in k + 2..N {
            v[i] = a[i][k];
        }
        // |v|² = σ + (x₀ − α)²; H = I − β v vᵀ.
        let beta = 2.0 / (sigma + v[k + 1] * v[k + 1]);
        // p = β A v, w = p − (β/2)(vᵀp) v, A ← A − v wᵀ − w vᵀ on the trailing block.
        let mut p = [0.0; N];
        for i in k + 1..N {
            let mut s = 0.0;
            for j in k + 1..N {
                s += a[i][j] * v[j];
            }
            p[i] = beta * s;
        }
        let mut vp = 0.0;
        for i in k + 1..N {
            vp += v[i] * p[i];
        }
        let half = 0.5 * beta * vp;
        let mut w = [0.0; N];
        for i in k + 1..N {
            w[i] = p[i] - half * v[i];
        }
        for i in k + 1..N {
            for j in k + 1..N {
                a[i][j] -= v[i] * w[j] + w[i] * v[j];
            }
        }
        a[k + 1][k] = alpha;
        a[k][k + 1] = alpha;
        for i in k + 2..N {
            a[i][k] = 0.0;
            a[k][i] = 0.0;
        }
        // Z ← H Z (rows k+1.. change): z[j] -= β v[j] (Σᵢ v[i] z[i]).
        let mut s = [0.0; N];
        for i in k + 1..N {
            for c in 0..N {
                s[c] += v[i] * z[i][c];
            }
        }
        for j in k + 1..N {
            let f = beta * v[j];
            for c in 0..N {
                z[j][c] -= f * s[c];
            }
        }
    }
    let mut d = [0.0; N];
    let mut e = [0.0; N];
    for i in 0..N {
        d[i] = a[i][i];
        if i + 1 < N {
            e[i] = a[i + 1][i];
        }
    }
    // Deflation threshold relative to the whole matrix (as Jacobi's stopping rule): a test relative to the two
    // neighbouring diagonal entries would chase eigenvalues that are zero to within rounding (EPnP's MᵀM has two
    // or more) for many extra steps without changing the eigenvectors beyond ε‖A‖.
    let mut norm = 0.0f64;
    for i in 0..N {
        norm = norm.max(d[i].abs() + e[i].abs());
    }
    let tol = f64::EPSILON * norm;
    for l in 0..N {
        let mut steps = 0;
        loop {
            let mut m = l;
            while m + 1 < N {
                if e[m].abs() <= tol {
                    break;
                }
                m += 1;
            }
            if m == l || steps == 60 {
                break;
            }
            steps += 1;
            let mut g = (d[l + 1] - d[l]) / (2.0 * e[l]);
            let r = (g * g + 1.0).sqrt();
            g = d[m] - d[l] + e[l] / (g + if g >= 0.0 { r } else { -r });
            let (mut s, mut c, mut p) = (1.0, 1.0, 0.0);
            let mut deflated = false;
            for i in (l..m).rev() {
                let f = s * e[i];
                let b = c * e[i];
                let r = (f * f + g * g).sqrt();
                e[i + 1] = r;
                if r == 0.0 {
                    d[i + 1] -= p;
                    e[m] = 0.0;
                    deflated = true;
                    break;
                }
                let ir = 1.0 / r;
                s = f * ir;
                c = g * ir;
                g = d[i + 1] - p;
                let r = (d[i] - g) * s + 2.0 * c * b;
                p = s * r;
                d[i + 1] = g + p;
                g = c * r - b;
                let (lo, hi) = z.split_at_mut(i + 1);
                let (zi, zi1) = (&mut lo[i], &mut hi[0]);
                for k in 0..N {
                    let f = zi1[k];
                    zi1[k] = s * zi[k] + c * f;
                    zi[k] = c * zi[k] - s * f;
                }
            }
            if deflated {
                continue;
            }
            d[l] -= p;
            e[l] = g;
            e[m] = 0.0;
        }
    }
    let mut idx = [0usize; N];
    for (i, x) in idx.iter_mut().enumerate() {
        *x = i;
    }
    idx.sort_by(|&i, &j| d[i].total_cmp(&d[j]).then(i.cmp(&j)));
    let mut vals = [0.0; N];
    let mut vecs = [[0.0; N]; N];
    for (k, &i) in idx.iter().enumerate() {
        vals[k] = d[i];
        for r in 0..N {
            vecs[r][k] = z[i][r];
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
    svd3_impl(a, false)
}

/// [`svd3`] with the eigen-decomposition of `aᵀa` by [`sym_eigen_ql`] instead of Jacobi (fewer steps; the same
/// accuracy to rounding, but not bit-identical, so the solvers that match OpenCV to 1e-9 keep [`svd3`]).
pub(crate) fn svd3_ql(a: &M3) -> (M3, [f64; 3], M3) {
    svd3_impl(a, true)
}

fn svd3_impl(a: &M3, ql: bool) -> (M3, [f64; 3], M3) {
    let ata = mul3(&transpose3(a), a);
    let (vals, vecs) = if ql { sym_eigen_ql(ata) } else { sym_eigen(ata) };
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

    /// `sym_eigen_ql(a)` against the definition (A v = λ v, VᵀV = I, ascending) and against Jacobi's eigenvalues.
    fn check_ql<const N: usize>(a: [[f64; N]; N]) {
        let (w, v) = sym_eigen_ql(a);
        let (wj, _) = sym_eigen(a);
        let scale = w.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1.0);
        for k in 0..N {
            assert!((w[k] - wj[k]).abs() < 1e-13 * scale, "value {k}: {} vs {}", w[k], wj[k]);
            for i in 0..N {
                let av: f64 = (0..N).map(|j| a[i][j] * v[j][k]).sum();
                assert!((av - w[k] * v[i][k]).abs() < 1e-13 * scale, "A v = λ v, {k} {i}");
            }
            for l in 0..N {
                let d: f64 = (0..N).map(|i| v[i][k] * v[i][l]).sum();
                assert!((d - if k == l { 1.0 } else { 0.0 }).abs() < 1e-13, "orthonormal {k} {l}");
            }
        }
        assert!(w.windows(2).all(|p| p[0] <= p[1]));
    }

    /// QL at N = 12 on a full-rank matrix, a rank-10 MᵀM (two exact zero eigenvalues, as EPnP's 5-point samples
    /// give), a diagonal and a repeated-value one; at N = 3 on full-rank, rank-1 and already-diagonal matrices.
    #[test]
    fn ql_eigen_matches_definition_and_jacobi() {
        let mut s: u64 = 7;
        let mut uni = move || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for rows in [16, 10] {
            let m: Vec<[f64; 12]> = (0..rows).map(|_| std::array::from_fn(|_| uni())).collect();
            check_ql::<12>(std::array::from_fn(|i| std::array::from_fn(|j| m.iter().map(|r| r[i] * r[j]).sum())));
        }
        check_ql::<12>(std::array::from_fn(|i| std::array::from_fn(|j| if i == j { (i % 5) as f64 } else { 0.0 })));
        check_ql::<12>(std::array::from_fn(|i| std::array::from_fn(|j| if i == j { 2.0 } else { 1.0 })));
        for rows in [5, 1] {
            let m: Vec<[f64; 3]> = (0..rows).map(|_| std::array::from_fn(|_| uni())).collect();
            check_ql::<3>(std::array::from_fn(|i| std::array::from_fn(|j| m.iter().map(|r| r[i] * r[j]).sum())));
        }
        check_ql::<3>([[3.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 2.0]]);
    }

    #[test]
    fn svd3_reconstructs_and_polar_is_rotation() {
        let a = [[1.0, 0.2, -0.3], [0.1, 0.9, 0.4], [-0.2, 0.3, 1.1]];
        for (u, s, v) in [svd3(&a), svd3_ql(&a)] {
            for i in 0..3 {
                for j in 0..3 {
                    let r: f64 = (0..3).map(|k| u[i][k] * s[k] * v[j][k]).sum();
                    assert!((r - a[i][j]).abs() < 1e-13);
                }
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
