//! Golden cases of the descriptor matcher and of `find_homography` (kernels `bf_knn_match`, `bf_cross_check`,
//! `find_homography`; made by `fixtures/cases_match.py`).
//!
//! ```text
//! match_list       same train index at every (query, rank) — cross-check: the same (query, train) pairs — and
//!                  |d − d_cv| ≤ value·max(d_cv, 1e-30) on every distance (the `.dist` golden)
//! abs_vs_max_output  (method 0) max |H − H_cv| ≤ value·max |H_cv|
//! inlier_jaccard   (RANSAC) |I ∩ I_cv| / |I ∪ I_cv| ≥ value against cv2's mask (the `.mask` golden), and the
//!                  matrix fits cv2's inliers: RMS reprojection on them ≤ cv2's RMS + 0.05 px
//! ```
//! Extra goldens sit beside the main one: `<case>.npy` → `<case>.dist.npy` / `<case>.mask.npy`.

use std::path::Path;

use peregrine::kernels::ImageView;
use peregrine::kernels::homography::{HomographyMethod, RansacParams, find_homography};
use peregrine::kernels::io::{AnyImage, NpyArray};
use peregrine::kernels::matching::{BfMatcher, DMatch, Norm};
use serde_json::Value;

use super::compare::{self, Measure, Verdict};
use super::run::{Dense, R, f64_of, kerr, load_input, points_of, usize_of};
use super::{Case, read_golden};

/// The verdict of a case of this family, or `None` when the kernel is not one of ours.
pub fn evaluate(fixtures: &Path, case: &Case) -> Option<Verdict> {
    let r = match case.kernel.as_str() {
        "bf_knn_match" | "bf_cross_check" => matches(fixtures, case),
        "find_homography" => homography(fixtures, case),
        _ => return None,
    };
    Some(r.unwrap_or_else(Verdict::fail))
}

fn extra(fixtures: &Path, case: &Case, key: &str) -> R<NpyArray> {
    let rel = case.output.strip_suffix(".npy").map(|s| format!("{s}.{key}.npy"));
    read_golden(fixtures, &rel.ok_or("manifest: output is not a .npy")?)
}

fn norm_of(p: &Value) -> R<Norm> {
    match p.get("norm").and_then(Value::as_str) {
        Some("l2") => Ok(Norm::L2),
        Some("l1") => Ok(Norm::L1),
        Some("hamming") => Ok(Norm::Hamming),
        other => Err(format!("manifest: unknown norm {other:?}")),
    }
}

fn run_matcher(m: &BfMatcher, q: &AnyImage, t: &AnyImage, k: usize) -> R<Vec<Vec<DMatch>>> {
    match (q, t) {
        // SIFT descriptors are stored as u8 PNGs: matched as f32 (their exact values), as cv2 received them —
        // except under Hamming, which takes the bytes.
        (AnyImage::U8(q), AnyImage::U8(t)) if m.norm == Norm::Hamming => {
            if m.cross_check {
                m.match_(q.view(), t.view()).map(|v| vec![v])
            } else {
                m.knn_match(q.view(), t.view(), k)
            }
        }
        (AnyImage::U8(q), AnyImage::U8(t)) => {
            let (qf, tf) = (q.map(f32::from), t.map(f32::from));
            let (qv, tv): (ImageView<'_, f32>, ImageView<'_, f32>) = (qf.view(), tf.view());
            if m.cross_check { m.match_(qv, tv).map(|v| vec![v]) } else { m.knn_match(qv, tv, k) }
        }
        _ => return Err("bf cases need u8 descriptor inputs".into()),
    }
    .map_err(kerr)
}

fn matches(fixtures: &Path, case: &Case) -> R<Verdict> {
    let p = &case.params;
    let cross = case.kernel == "bf_cross_check";
    let k = if cross { 1 } else { usize_of(p, "k")? };
    let m = BfMatcher::new(norm_of(p)?, cross);
    let [qn, tn] = case.inputs.as_slice() else { return Err("manifest: bf cases have 2 inputs".into()) };
    let (q, t) = (load_input(fixtures, qn)?, load_input(fixtures, tn)?);
    let got = run_matcher(&m, &q, &t, k)?;
    let want = read_golden(fixtures, &case.output)?;
    let dist = extra(fixtures, case, "dist")?;
    // Rows of (query, train, distance) on both sides.
    let want_rows: Vec<(usize, usize, f64)> = if cross {
        want.data.chunks_exact(2).zip(&dist.data).map(|(qt, &d)| (qt[0] as usize, qt[1] as usize, d)).collect()
    } else {
        want.data
            .chunks_exact(k)
            .zip(dist.data.chunks_exact(k))
            .enumerate()
            .flat_map(|(i, (ts, ds))| {
                ts.iter().zip(ds).filter(|(t, _)| **t >= 0.0).map(move |(&t, &d)| (i, t as usize, d))
            })
            .collect()
    };
    let got_rows: Vec<(usize, usize, f64)> =
        got.iter().flatten().map(|m| (m.query, m.train, f64::from(m.distance))).collect();
    if got_rows.len() != want_rows.len() {
        return Ok(Verdict::fail(format!("{} matches, OpenCV has {}", got_rows.len(), want_rows.len())));
    }
    let mut worst = 0.0f64;
    for (g, w) in got_rows.iter().zip(&want_rows) {
        if (g.0, g.1) != (w.0, w.1) {
            return Ok(Verdict {
                pass: false,
                measure: Measure::None,
                detail: format!("first differing match: got {g:?}, OpenCV {w:?}"),
            });
        }
        worst = worst.max((g.2 - w.2).abs() / w.2.max(1e-30));
    }
    let pass = worst <= case.tolerance.value;
    let detail = if pass { String::new() } else { format!("worst relative distance error {worst:.3e}") };
    Ok(Verdict { pass, measure: Measure::Dense(worst), detail })
}

fn homography(fixtures: &Path, case: &Case) -> R<Verdict> {
    let p = &case.params;
    let [sn, dn] = case.inputs.as_slice() else { return Err("manifest: find_homography has 2 inputs".into()) };
    let (src, dst) = (points_of(fixtures, sn)?, points_of(fixtures, dn)?);
    let method = match p.get("method").and_then(Value::as_str) {
        Some("all_points") => HomographyMethod::AllPoints,
        Some("ransac") => HomographyMethod::Ransac(RansacParams {
            reproj_threshold: f64_of(p, "reproj_threshold")?,
            confidence: f64_of(p, "confidence")?,
            max_iters: usize_of(p, "max_iters")?,
            ..Default::default()
        }),
        other => return Err(format!("manifest: unknown method {other:?}")),
    };
    let h = find_homography(&src, &dst, method).map_err(kerr)?;
    let want = read_golden(fixtures, &case.output)?;
    let got = Dense {
        width: 3,
        height: 3,
        depth: peregrine::kernels::Depth::F64,
        data: h.h.iter().flatten().copied().collect(),
    };
    if case.tolerance.kind == "abs_vs_max_output" {
        return Ok(compare::dense(&got, &want, &case.tolerance, None));
    }
    let mask = extra(fixtures, case, "mask")?;
    let cv_in: Vec<bool> = mask.data.iter().map(|&v| v != 0.0).collect();
    if cv_in.len() != h.inliers.len() {
        return Err(format!("mask of {} points, {} correspondences", cv_in.len(), h.inliers.len()));
    }
    let inter = cv_in.iter().zip(&h.inliers).filter(|(a, b)| **a && **b).count();
    let union = cv_in.iter().zip(&h.inliers).filter(|(a, b)| **a || **b).count();
    let jaccard = if union == 0 { 1.0 } else { inter as f64 / union as f64 };
    // The matrices on cv2's inliers: RMS reprojection error of ours vs cv2's.
    let hcv: Vec<f64> = want.data.clone();
    let rms = |m: &[f64]| {
        let (mut s, mut n) = (0.0, 0usize);
        for (_, (a, b)) in src.iter().zip(&dst).enumerate().filter(|(i, _)| cv_in[*i]) {
            let (x, y) = (f64::from(a.x), f64::from(a.y));
            let w = m[6] * x + m[7] * y + m[8];
            let (u, v) = ((m[0] * x + m[1] * y + m[2]) / w, (m[3] * x + m[4] * y + m[5]) / w);
            s += (u - f64::from(b.x)).powi(2) + (v - f64::from(b.y)).powi(2);
            n += 1;
        }
        (s / n.max(1) as f64).sqrt()
    };
    let (ours, theirs) = (rms(&got.data), rms(&hcv));
    let pass = jaccard >= case.tolerance.value && ours <= theirs + 0.05;
    let detail = format!(
        "Jaccard {jaccard:.4} ({} vs {} inliers); RMS on cv2's inliers {ours:.4} px vs cv2 {theirs:.4} px",
        h.inliers.iter().filter(|&&b| b).count(),
        cv_in.iter().filter(|&&b| b).count()
    );
    Ok(Verdict { pass, measure: Measure::Dense(1.0 - jaccard), detail })
}
