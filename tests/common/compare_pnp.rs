//! Pose tolerances of the PnP goldens (kinds `pnp_pose_exact`, `pnp_pose_noisy`, `pnp_ransac`).
//!
//! ```text
//! layout  solve_pnp: [rvec, tvec, rms, reprojected points]   solve_pnp_ransac: [rvec, tvec, inlier mask]
//! pnp_pose_exact   max |Δrvec|, |Δtvec| ≤ value                                   (noise-free: 1e-9)
//! pnp_pose_noisy   max |Δ reprojected point| ≤ value px (1e-3), rotation angle of R·R_cvᵀ ≤ 1e-3°,
//!                  |Δt|/|t_cv| ≤ 1e-5, rms ≤ rms_cv + 1e-6 px                      (issue 5's figures)
//! pnp_ransac       Jaccard(inliers, OpenCV's) ≥ value (0.95); equal sets: rotation ≤ 1e-3°, |Δt|/|t| ≤ 1e-5;
//!                  different sets: rotation ≤ 0.1°, |Δt|/|t| ≤ 1e-2 (the poses of different inlier sets differ
//!                  by the noise, not by the algorithm)
//! ```
//! The measure reported is the largest ratio (measured / limit) over the criteria, so ≤ 1 passes.

use peregrine::kernels::geometry::rodrigues;
use peregrine::kernels::io::NpyArray;

use super::compare::{Measure, Tolerance, Verdict};
use super::run::Dense;

fn rotation_deg(a: &[f64], b: &[f64]) -> f64 {
    let (Ok(ra), Ok(rb)) = (rodrigues([a[0], a[1], a[2]]), rodrigues([b[0], b[1], b[2]])) else {
        return f64::INFINITY;
    };
    // trace(Ra·Rbᵀ) = 1 + 2 cos θ
    let tr: f64 = (0..3).map(|i| (0..3).map(|k| ra.matrix[i][k] * rb.matrix[i][k]).sum::<f64>()).sum();
    ((tr - 1.0) * 0.5).clamp(-1.0, 1.0).acos().to_degrees()
}

fn rel_t(a: &[f64], b: &[f64]) -> f64 {
    let d = ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt();
    d / (b[0] * b[0] + b[1] * b[1] + b[2] * b[2]).sqrt()
}

fn verdict(checks: &[(&str, f64, f64)]) -> Verdict {
    let worst = checks.iter().map(|(_, m, l)| if m.is_nan() { f64::INFINITY } else { m / l }).fold(0.0, f64::max);
    let pass = worst <= 1.0;
    let detail = if pass {
        String::new()
    } else {
        checks.iter().map(|(n, m, l)| format!("{n} {m:.3e} (limit {l:e})")).collect::<Vec<_>>().join(", ")
    };
    Verdict { pass, measure: Measure::Dense(worst), detail }
}

/// The verdict for a pose tolerance kind, or `None` for kinds this family does not define.
pub fn dense(got: &Dense, want: &NpyArray, tol: &Tolerance) -> Option<Verdict> {
    let kind = tol.kind.as_str();
    if !matches!(kind, "pnp_pose_exact" | "pnp_pose_noisy" | "pnp_ransac") {
        return None;
    }
    let (g, w) = (&got.data, &want.data);
    if g.len() != w.len() || g.len() < 6 {
        return Some(Verdict::fail(format!("layout: got {} values, want {}", g.len(), w.len())));
    }
    Some(match kind {
        "pnp_pose_exact" => {
            let d = (0..6).map(|i| (g[i] - w[i]).abs()).fold(0.0, f64::max);
            verdict(&[("max |Δ(rvec, tvec)|", d, tol.value)])
        }
        "pnp_pose_noisy" => {
            let reproj = g[7..]
                .chunks_exact(2)
                .zip(w[7..].chunks_exact(2))
                .map(|(a, b)| ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt())
                .fold(0.0, f64::max);
            let rms_excess = (g[6] - w[6]).max(0.0);
            verdict(&[
                ("reprojection Δ px", reproj, tol.value),
                ("rotation Δ deg", rotation_deg(&g[..3], &w[..3]), 1e-3),
                ("translation Δ rel", rel_t(&g[3..6], &w[3..6]), 1e-5),
                ("rms excess px", rms_excess, 1e-6),
            ])
        }
        _ => {
            let (mut inter, mut union) = (0usize, 0usize);
            for (a, b) in g[6..].iter().zip(&w[6..]) {
                inter += usize::from(*a == 1.0 && *b == 1.0);
                union += usize::from(*a == 1.0 || *b == 1.0);
            }
            let jaccard = if union == 0 { 1.0 } else { inter as f64 / union as f64 };
            let same = inter == union;
            let (rl, tl) = if same { (1e-3, 1e-5) } else { (0.1, 1e-2) };
            verdict(&[
                ("1 − Jaccard", 1.0 - jaccard, 1.0 - tol.value),
                ("rotation Δ deg", rotation_deg(&g[..3], &w[..3]), rl),
                ("translation Δ rel", rel_t(&g[3..6], &w[3..6]), tl),
            ])
        }
    })
}
