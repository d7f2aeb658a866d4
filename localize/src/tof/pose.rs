//! Step 5: one planar pose per identification, the Chebyshev filter, the median pose.
//!
//! ```text
//! r_a, r_b = robot-frame positions of the observed corners (camera → robot by the mounting), XY only
//! m_a, m_b = map positions of the identified corners, XY only
//! θ = atan2(m_b − m_a) − atan2(r_b − r_a);   t = (m_a + m_b)/2 − R(θ)·(r_a + r_b)/2
//! Chebyshev: μ_q, σ_q over the estimates for q ∈ {x, y, θ} (θ unwrapped around the circular mean);
//!            keep an estimate when |q − μ_q| < k·σ_q for all three (σ_q = 0 keeps all), k = 1.6
//! pose = component-wise median of the survivors (θ median taken unwrapped around the circular mean)
//! ```
//! P(|Q − μ| ≥ kσ) ≤ 1/k² = 39 % at k = 1.6: the filter removes gross outliers (wrong identifications) and leaves
//! the median to ignore what remains. Pairs closer than `min_baseline` horizontally give a badly conditioned θ and
//! are rejected before they count as identifications.

use crate::sim::{Pose2, wrap_angle};
use glam::DVec2;

/// The robot pose that puts robot-frame points `ra`, `rb` on map points `ma`, `mb` (XY), or `None` when the
/// observed baseline is shorter than `min_baseline`.
///
/// ```
/// use glam::DVec2;
/// use peregrine_localize::{sim::Pose2, tof::pose::pose_from_pair};
/// let truth = Pose2::new(1.0, 2.0, 0.5);
/// let (ra, rb) = (DVec2::new(2.0, 0.5), DVec2::new(3.0, -1.0));
/// let p = pose_from_pair(ra, rb, truth.apply(ra), truth.apply(rb), 0.1).unwrap();
/// assert!((p.x - 1.0).abs() < 1e-12 && (p.y - 2.0).abs() < 1e-12 && (p.theta - 0.5).abs() < 1e-12);
/// ```
#[must_use]
pub fn pose_from_pair(ra: DVec2, rb: DVec2, ma: DVec2, mb: DVec2, min_baseline: f64) -> Option<Pose2> {
    let (dr, dm) = (rb - ra, mb - ma);
    if dr.length() < min_baseline || dm.length() < min_baseline || !(dr.is_finite() && dm.is_finite()) {
        return None;
    }
    let theta = wrap_angle(dm.y.atan2(dm.x) - dr.y.atan2(dr.x));
    let rc = (ra + rb) / 2.0;
    let (s, c) = theta.sin_cos();
    let t = (ma + mb) / 2.0 - DVec2::new(c * rc.x - s * rc.y, s * rc.x + c * rc.y);
    Some(Pose2::new(t.x, t.y, theta))
}

fn circular_mean(a: &[f64]) -> f64 {
    let (s, c) = a.iter().fold((0.0, 0.0), |(s, c), &t| (s + t.sin(), c + t.cos()));
    s.atan2(c)
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    (m, (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / n).sqrt())
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 }
}

/// Indices of the estimates that pass the Chebyshev filter with constant `k` (module doc).
#[must_use]
pub fn chebyshev_filter(est: &[Pose2], k: f64) -> Vec<usize> {
    if est.len() <= 2 {
        return (0..est.len()).collect();
    }
    let c = circular_mean(&est.iter().map(|p| p.theta).collect::<Vec<_>>());
    let comps: [Vec<f64>; 3] = [
        est.iter().map(|p| p.x).collect(),
        est.iter().map(|p| p.y).collect(),
        est.iter().map(|p| wrap_angle(p.theta - c)).collect(),
    ];
    let stats: Vec<(f64, f64)> = comps.iter().map(|v| mean_std(v)).collect();
    let keep: Vec<usize> = (0..est.len())
        .filter(|&i| (0..3).all(|q| stats[q].1 == 0.0 || (comps[q][i] - stats[q].0).abs() < k * stats[q].1))
        .collect();
    // Each component alone keeps at least 1 − 1/k² of the estimates, but the three together may keep none.
    if keep.is_empty() { (0..est.len()).collect() } else { keep }
}

/// Component-wise median of `est` (θ around its circular mean); `None` when empty.
#[must_use]
pub fn median_pose(est: &[Pose2]) -> Option<Pose2> {
    if est.is_empty() {
        return None;
    }
    let c = circular_mean(&est.iter().map(|p| p.theta).collect::<Vec<_>>());
    let mut xs: Vec<f64> = est.iter().map(|p| p.x).collect();
    let mut ys: Vec<f64> = est.iter().map(|p| p.y).collect();
    let mut ts: Vec<f64> = est.iter().map(|p| wrap_angle(p.theta - c)).collect();
    Some(Pose2::new(median(&mut xs), median(&mut ys), wrap_angle(median(&mut ts) + c)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chebyshev_removes_gross_outliers_and_median_is_robust() {
        let mut est: Vec<Pose2> = (0..9)
            .map(|i| Pose2::new(1.0 + 0.001 * i as f64, 2.0 - 0.001 * i as f64, 3.1 + 0.002 * i as f64))
            .collect();
        est.push(Pose2::new(4.0, -1.0, -3.0)); // a wrong identification
        let keep = chebyshev_filter(&est, 1.6);
        assert!(!keep.contains(&9), "{keep:?}");
        let surv: Vec<Pose2> = keep.iter().map(|&i| est[i]).collect();
        let m = median_pose(&surv).unwrap();
        // θ straddles ±π: 3.1 + 0.002·i wraps past π for i ≥ 21, none here; the median is element 4.
        assert!((m.x - 1.004).abs() < 1e-12 && (m.y - 1.996).abs() < 1e-12 && (m.theta - 3.108).abs() < 1e-12);
        // Across the ±π seam the median stays near π.
        let seam = [Pose2::new(0.0, 0.0, 3.13), Pose2::new(0.0, 0.0, -3.13), Pose2::new(0.0, 0.0, 3.135)];
        assert!(wrap_angle(median_pose(&seam).unwrap().theta - 3.135).abs() < 1e-9);
        assert!(median_pose(&[]).is_none());
    }

    #[test]
    fn short_baselines_give_no_pose() {
        let (a, b) = (DVec2::new(1.0, 0.0), DVec2::new(1.05, 0.0));
        assert!(pose_from_pair(a, b, a, b, 0.15).is_none());
    }
}
