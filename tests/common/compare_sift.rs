//! The `sift` tolerance: keypoint sets matched geometrically, then descriptor distances on the matched pairs.
//!
//! ```text
//! match(a, b): |a.pt − b.pt| ≤ value px, |ln(a.size / b.size)| ≤ ln(1 + size_rel), |a.angle − b.angle| ≤ angle_deg (mod 360)
//! recall    = fraction of OpenCV keypoints with a matching Peregrine keypoint    ≥ min_recall
//! precision = fraction of Peregrine keypoints with a matching OpenCV keypoint    ≥ min_precision
//! count     = |n − n_cv| ≤ count_rel · n_cv
//! desc      = L2 between the descriptors of each OpenCV keypoint and its nearest matching keypoint:
//!             median ≤ desc_median, p95 ≤ desc_p95
//! ```
//! Sets, not orders, are compared: OpenCV's order after `retainBest` is unspecified. The figures are always
//! printed in the verdict's detail.

use peregrine::kernels::io::NpyArray;
use peregrine::kernels::sift::{DESCRIPTOR_SIZE, KeyPoint};

use super::compare::{Measure, Tolerance, Verdict};
use super::run_sift::SiftOut;

fn param(t: &Tolerance, key: &str) -> Result<f64, String> {
    t.extra.get(key).and_then(|v| v.as_f64()).ok_or_else(|| format!("manifest: sift tolerance lacks {key:?}"))
}

struct Gate {
    px: f64,
    ln_size: f64,
    angle: f64,
}

/// Index of the nearest (in position) keypoint of `others` that matches `k`, if any.
fn best_match(k: (f64, f64, f64, f64), others: &[(f64, f64, f64, f64)], g: &Gate) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (j, o) in others.iter().enumerate() {
        let d = ((k.0 - o.0).powi(2) + (k.1 - o.1).powi(2)).sqrt();
        if d > g.px || (k.2 / o.2).ln().abs() > g.ln_size {
            continue;
        }
        let da = (k.3 - o.3).abs().rem_euclid(360.0);
        if da.min(360.0 - da) > g.angle {
            continue;
        }
        let score = d + 1e-3 * da.min(360.0 - da);
        if best.is_none_or(|(_, s)| score < s) {
            best = Some((j, score));
        }
    }
    best.map(|(j, _)| j)
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return 0.0;
    }
    let pos = q * (sorted.len() - 1) as f64;
    let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
    sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
}

/// Compares a SIFT output with its golden keypoints (N×7) and descriptors (N×128).
pub fn compare(got: &SiftOut, want: &NpyArray, want_desc: &NpyArray, t: &Tolerance) -> Verdict {
    let gate = || -> Result<(Gate, [f64; 5]), String> {
        Ok((
            Gate { px: t.value, ln_size: (1.0 + param(t, "size_rel")?).ln(), angle: param(t, "angle_deg")? },
            [
                param(t, "min_recall")?,
                param(t, "min_precision")?,
                param(t, "count_rel")?,
                param(t, "desc_median")?,
                param(t, "desc_p95")?,
            ],
        ))
    };
    let (g, [min_recall, min_precision, count_rel, max_median, max_p95]) = match gate() {
        Ok(v) => v,
        Err(e) => return Verdict::fail(e),
    };
    if want.shape.len() != 2 || want.shape[1] != 7 || want_desc.shape != [want.shape[0], DESCRIPTOR_SIZE] {
        return Verdict::fail(format!("golden shapes {:?} / {:?} are not N×7 / N×128", want.shape, want_desc.shape));
    }
    let cv: Vec<(f64, f64, f64, f64)> = want.data.chunks(7).map(|r| (r[0], r[1], r[2], r[3])).collect();
    let ours: Vec<(f64, f64, f64, f64)> = got
        .keypoints
        .iter()
        .map(|k: &KeyPoint| (f64::from(k.x), f64::from(k.y), f64::from(k.size), f64::from(k.angle)))
        .collect();
    let mut dists = Vec::new();
    let mut found = 0usize;
    for (i, k) in cv.iter().enumerate() {
        if let Some(j) = best_match(*k, &ours, &g) {
            found += 1;
            let (a, b) = (&want_desc.data[i * DESCRIPTOR_SIZE..(i + 1) * DESCRIPTOR_SIZE], got.descriptors.row(j));
            let d2: f64 = b.map_or(f64::INFINITY, |b| a.iter().zip(b).map(|(x, &y)| (x - f64::from(y)).powi(2)).sum());
            dists.push(d2.sqrt());
        }
    }
    let precise = ours.iter().filter(|k| best_match(**k, &cv, &g).is_some()).count();
    dists.sort_by(f64::total_cmp);
    let recall = if cv.is_empty() { 1.0 } else { found as f64 / cv.len() as f64 };
    let precision = if ours.is_empty() { 1.0 } else { precise as f64 / ours.len() as f64 };
    let count_err = (ours.len() as f64 - cv.len() as f64).abs() / (cv.len() as f64).max(1.0);
    let (median, p95) = (quantile(&dists, 0.5), quantile(&dists, 0.95));
    let pass = recall >= min_recall
        && precision >= min_precision
        && count_err <= count_rel
        && median <= max_median
        && p95 <= max_p95
        && got.descriptors.rows() == ours.len();
    let detail = format!(
        "keypoints {} (OpenCV {}), recall {:.2}%, precision {:.2}%, descriptor L2 median {median:.2}, p95 {p95:.2}, max {:.2}",
        ours.len(),
        cv.len(),
        recall * 100.0,
        precision * 100.0,
        dists.last().copied().unwrap_or(0.0)
    );
    Verdict { pass, measure: Measure::Sift { recall, precision, count_err, median, p95 }, detail }
}
