//! The tolerance rules of the manifest, implemented exactly as `fixtures/README.md` states them.
//!
//! ```text
//! exact              max |got − want| = 0
//! ulp                max ulps(got, want) ≤ value                        (f64 ordered-bits distance)
//! abs_vs_max_input   max |got − want| / max|input|        ≤ value
//! rel                max |got − want| / max(1, max|want|) ≤ value
//! abs_vs_max_output  max |got − want| / max|want|         ≤ value
//! corner_list        rank by rank: same position, or a near-tie swap (|r_want − r_got| < value·max r);
//!                    every rank's responses within value·max r; same length; set overlap ≥ min_overlap
//! subpix_px          max ‖got − want‖ ≤ value px and median ‖got − want‖ ≤ median px
//! pyramid, lk_points (see `flow.rs`)
//! ```
//! The measured worst is reported in the same units as `value`. NaN against a number is an infinite error.

use peregrine::kernels::Depth;
use peregrine::kernels::features::Corner;
use peregrine::kernels::io::NpyArray;
use serde::Deserialize;

use super::run::Dense;

/// A case's tolerance, as written in the manifest.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct Tolerance {
    pub kind: String,
    pub value: f64,
    pub reason: String,
    #[serde(default)]
    pub min_overlap: Option<f64>,
    #[serde(default)]
    pub median: Option<f64>,
    /// `lk_points`: least fraction of the common points within `value` px.
    #[serde(default)]
    pub frac: Option<f64>,
    /// `lk_points`: largest distance allowed on any common point, px.
    #[serde(default)]
    pub max_px: Option<f64>,
    /// `lk_points`: least fraction of points whose status equals OpenCV's.
    #[serde(default)]
    pub status_agree: Option<f64>,
    /// `lk_points`: largest |err − err_cv| on the common points.
    #[serde(default)]
    pub err_abs: Option<f64>,
    /// Kind-specific thresholds (e.g. `sift`'s), read by the family's compare module.
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

/// What was measured, in the tolerance's units.
#[derive(Debug, Clone)]
pub enum Measure {
    /// Worst element error (raw for exact, ulps for ulp, scaled for the others).
    Dense(f64),
    /// Ranks that break the rule, near-tie swaps, set overlap.
    Corners { bad_ranks: usize, swaps: usize, overlap: f64 },
    /// Max and median point distance in pixels.
    SubPix { max: f64, median: f64 },
    /// LK: status agreement, fraction of common points within `value` px, worst px, worst err difference.
    Flow { status_agree: f64, within: f64, max_px: f64, max_err: f64, common: usize },
    /// SIFT: recall, precision, relative count error, descriptor L2 median and p95.
    Sift { recall: f64, precision: f64, count_err: f64, median: f64, p95: f64 },
    /// Nothing could be measured (the kernel failed or the shapes differ).
    None,
}

/// The outcome of one comparison.
pub struct Verdict {
    pub pass: bool,
    pub measure: Measure,
    /// Why it failed (worst element, shapes...), and notes such as near-ties.
    pub detail: String,
}

impl Verdict {
    pub fn fail(detail: String) -> Self {
        Verdict { pass: false, measure: Measure::None, detail }
    }
}

fn golden_dims(want: &NpyArray) -> (usize, usize) {
    let h = want.shape.first().copied().unwrap_or(1);
    let w = want.shape.iter().skip(1).product::<usize>();
    (w, h)
}

fn ordered_bits(v: f64) -> i64 {
    let i = v.to_bits() as i64;
    if i < 0 { i64::MIN - i } else { i }
}

fn elem_err(kind: &str, got: f64, want: f64) -> f64 {
    if got.is_nan() || want.is_nan() {
        return if got.is_nan() && want.is_nan() { 0.0 } else { f64::INFINITY };
    }
    if got == want {
        return 0.0;
    }
    if kind == "ulp" { ordered_bits(got).abs_diff(ordered_bits(want)) as f64 } else { (got - want).abs() }
}

/// Compares a dense output with its golden. `max_input` is max|x| of the first input, for `abs_vs_max_input`.
pub fn dense(got: &Dense, want: &NpyArray, tol: &Tolerance, max_input: Option<f64>) -> Verdict {
    let (w, h) = golden_dims(want);
    if (got.width, got.height) != (w, h) || got.data.len() != want.data.len() {
        return Verdict::fail(format!(
            "size: got {}×{}, want {w}×{h} (golden shape {:?})",
            got.width, got.height, want.shape
        ));
    }
    if got.depth != want.depth {
        return Verdict::fail(format!("dtype: got {:?}, want {:?}", got.depth, want.depth));
    }
    if let Some(v) = super::compare_pnp::dense(got, want, tol) {
        return v;
    }
    let max_want = want.data.iter().fold(0.0f64, |m, v| if v.is_finite() { m.max(v.abs()) } else { m });
    let scale = match tol.kind.as_str() {
        "exact" | "ulp" | "abs" => 1.0,
        "abs_vs_max_input" => match max_input {
            Some(m) => m,
            None => return Verdict::fail("abs_vs_max_input: no input to scale by".into()),
        },
        "rel" => max_want.max(1.0),
        "rtol" => 1.0, // per element below
        "abs_vs_max_output" => max_want,
        k => {
            return Verdict::fail(format!("manifest: tolerance kind {k:?} does not apply to an array"));
        }
    };
    let (mut worst, mut at) = (0.0f64, 0usize);
    let mut bad = 0usize;
    for (i, (&g, &wv)) in got.data.iter().zip(&want.data).enumerate() {
        let e = elem_err(&tol.kind, g, wv);
        // rtol: |got − want| / max(|want|, 1) per element. scale 0 with e > 0 gives +inf: a failure.
        let scale = if tol.kind == "rtol" { wv.abs().max(1.0) } else { scale };
        let e = if e == 0.0 { 0.0 } else { e / scale };
        let over = if tol.kind == "exact" { e > 0.0 } else { e > tol.value || e.is_nan() };
        bad += usize::from(over);
        if e > worst || (e.is_nan() && !worst.is_nan()) {
            worst = e;
            at = i;
        }
    }
    let pass = bad == 0;
    let detail = if pass {
        String::new()
    } else {
        let (g, wv) = (got.data[at], want.data[at]);
        format!(
            "{bad} of {} elements over tolerance; worst at (x {}, y {}): got {g:?}, want {wv:?}, diff {:?} \
             ({worst:.3e} in tolerance units, limit {:e}, scale {scale:e})",
            want.data.len(),
            at % w.max(1),
            at / w.max(1),
            g - wv,
            tol.value
        )
    };
    Verdict { pass, measure: Measure::Dense(worst), detail }
}

/// Reads an OpenCV corner list (N×1×2 float32) as integer positions.
fn positions(want: &NpyArray) -> Vec<(i64, i64)> {
    want.data.chunks_exact(2).map(|p| (p[0].round() as i64, p[1].round() as i64)).collect()
}

/// Compares a good-features-to-track list with OpenCV's list and its per-corner responses.
pub fn corners(got: &[Corner], want: &NpyArray, quality: &NpyArray, tol: &Tolerance) -> Verdict {
    let want_pos = positions(want);
    if quality.data.len() != want_pos.len() {
        return Verdict::fail(format!("golden: {} corners but {} qualities", want_pos.len(), quality.data.len()));
    }
    if let Some(c) = got.iter().find(|c| c.x.fract() != 0.0 || c.y.fract() != 0.0) {
        return Verdict::fail(format!("corner ({}, {}) is not at an integer position", c.x, c.y));
    }
    let got_pos: Vec<(i64, i64)> = got.iter().map(|c| (c.x as i64, c.y as i64)).collect();
    let q_of: std::collections::HashMap<(i64, i64), f64> =
        want_pos.iter().copied().zip(quality.data.iter().copied()).collect();
    let max_r = quality.data.iter().fold(0.0f64, |m, &v| m.max(v.abs()));
    let tie = tol.value * max_r;
    let want_set: std::collections::HashSet<_> = want_pos.iter().copied().collect();
    let common = got_pos.iter().filter(|p| want_set.contains(p)).count();
    let denom = want_pos.len().max(got_pos.len());
    let overlap = if denom == 0 { 1.0 } else { common as f64 / denom as f64 };
    let min_overlap = tol.min_overlap.unwrap_or(1.0);
    let (mut bad, mut swaps) = (Vec::new(), Vec::new());
    for i in 0..denom {
        match (want_pos.get(i), got.get(i)) {
            (Some(&wp), Some(g)) => {
                let rw = quality.data[i];
                // OpenCV's response for our corner when OpenCV lists it too, else our own response.
                let listed = q_of.get(&got_pos[i]).copied();
                let rg = listed.unwrap_or(f64::from(g.response));
                let gap = (rw - rg).abs();
                let own_err = listed.map_or(0.0, |r| (f64::from(g.response) - r).abs());
                if wp != got_pos[i] && gap >= tie {
                    bad.push(format!("rank {i}: got {:?} (r {rg:.7e}), want {wp:?} (r {rw:.7e})", got_pos[i]));
                } else if own_err > tie {
                    bad.push(format!("rank {i} {:?}: response {} vs OpenCV {rg:.7e}", got_pos[i], g.response));
                } else if wp != got_pos[i] {
                    swaps.push(format!("rank {i}: got {:?}, want {wp:?}, |Δr| = {:.2e}·max", got_pos[i], gap / max_r));
                }
            }
            (Some(&wp), None) => bad.push(format!("rank {i}: missing OpenCV corner {wp:?}")),
            (None, Some(_)) => bad.push(format!("rank {i}: extra corner {:?}", got_pos[i])),
            (None, None) => {}
        }
    }
    let pass = bad.is_empty() && overlap >= min_overlap;
    let mut detail = String::new();
    if !pass {
        let first = if bad.is_empty() {
            "every rank is the same corner or a near-tie swap, but the sets differ".to_string()
        } else {
            bad.iter().take(5).cloned().collect::<Vec<_>>().join("; ")
        };
        detail = format!(
            "{} of {denom} ranks break the rule (overlap {:.2}%, need {:.0}%; got {} corners, want {}); first: {first}.",
            bad.len(),
            overlap * 100.0,
            min_overlap * 100.0,
            got.len(),
            want_pos.len(),
        );
    }
    if !swaps.is_empty() {
        detail.push_str(&format!(" near-tie swaps: {}", swaps.join("; ")));
    }
    Verdict { pass, measure: Measure::Corners { bad_ranks: bad.len(), swaps: swaps.len(), overlap }, detail }
}

/// Compares refined corners with OpenCV's (Euclidean distance per point).
pub fn subpix(got: &[glam::Vec2], want: &NpyArray, tol: &Tolerance) -> Verdict {
    if want.depth != Depth::F32 {
        return Verdict::fail(format!("golden dtype {:?}, expected f32", want.depth));
    }
    let want_pts: Vec<(f64, f64)> = want.data.chunks_exact(2).map(|p| (p[0], p[1])).collect();
    if got.len() != want_pts.len() {
        return Verdict::fail(format!("got {} points, want {}", got.len(), want_pts.len()));
    }
    let mut d: Vec<(f64, usize)> = got
        .iter()
        .zip(&want_pts)
        .enumerate()
        .map(|(i, (g, w))| {
            let e = (f64::from(g.x) - w.0).hypot(f64::from(g.y) - w.1);
            (if e.is_nan() { f64::INFINITY } else { e }, i)
        })
        .collect();
    d.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (max, worst_i) = d.last().copied().unwrap_or((0.0, 0));
    let median = match d.len() {
        0 => 0.0,
        n if n % 2 == 1 => d[n / 2].0,
        n => 0.5 * (d[n / 2 - 1].0 + d[n / 2].0),
    };
    let med_lim = tol.median.unwrap_or(f64::INFINITY);
    let pass = max <= tol.value && median <= med_lim;
    let detail = if pass || got.is_empty() {
        String::new()
    } else {
        let (g, w) = (got[worst_i], want_pts[worst_i]);
        format!(
            "max {max:.3e} px (limit {:e}), median {median:.3e} px (limit {med_lim:e}); worst point {worst_i}: \
             got ({}, {}), want ({}, {})",
            tol.value, g.x, g.y, w.0, w.1
        )
    };
    Verdict { pass, measure: Measure::SubPix { max, median }, detail }
}

/// The rules themselves: each must reject what it should (a harness that cannot fail proves nothing).
#[cfg(test)]
mod tests {
    use super::*;

    fn tol(kind: &str, value: f64) -> Tolerance {
        Tolerance {
            kind: kind.into(),
            value,
            reason: "test".into(),
            min_overlap: Some(0.99),
            median: Some(1e-4),
            ..Default::default()
        }
    }
    fn arr(shape: Vec<usize>, depth: Depth, data: Vec<f64>) -> NpyArray {
        NpyArray { shape, depth, data }
    }
    fn dn(w: usize, h: usize, depth: Depth, data: Vec<f64>) -> Dense {
        Dense { width: w, height: h, depth, data }
    }

    #[test]
    fn exact_fails_on_one_lsb_and_reports_the_element() {
        let want = arr(vec![2, 3], Depth::U8, vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
        let mut got = dn(3, 2, Depth::U8, want.data.clone());
        assert!(dense(&got, &want, &tol("exact", 0.0), None).pass);
        got.data[4] = 6.0;
        let v = dense(&got, &want, &tol("exact", 0.0), None);
        assert!(!v.pass);
        assert!(v.detail.contains("(x 1, y 1)"), "{}", v.detail);
        got.data[4] = 5.0;
        assert!(!dense(&dn(3, 2, Depth::I16, got.data.clone()), &want, &tol("exact", 0.0), None).pass, "dtype");
        assert!(!dense(&dn(2, 3, Depth::U8, got.data), &want, &tol("exact", 0.0), None).pass, "shape");
    }

    #[test]
    fn ulp_counts_representable_steps() {
        let w = 0.1f64;
        let want = arr(vec![3, 1], Depth::F64, vec![w, -w, 0.0]);
        let up2 = f64::from_bits(w.to_bits() + 2);
        let got = dn(1, 3, Depth::F64, vec![up2, -w, -0.0]);
        assert!(dense(&got, &want, &tol("ulp", 2.0), None).pass);
        let up3 = f64::from_bits(w.to_bits() + 3);
        assert!(!dense(&dn(1, 3, Depth::F64, vec![up3, -w, 0.0]), &want, &tol("ulp", 2.0), None).pass);
    }

    #[test]
    fn scaled_kinds_use_their_scale_and_nan_fails() {
        let want = arr(vec![1, 2], Depth::F32, vec![100.0, 0.0]);
        let ok = dn(2, 1, Depth::F32, vec![100.0 + 0.9e-4, 0.0]);
        let bad = dn(2, 1, Depth::F32, vec![100.0 + 1.1e-4, 0.0]);
        assert!(dense(&ok, &want, &tol("rel", 1e-6), None).pass);
        assert!(!dense(&bad, &want, &tol("rel", 1e-6), None).pass);
        assert!(dense(&ok, &want, &tol("abs_vs_max_output", 1e-6), None).pass);
        assert!(!dense(&ok, &want, &tol("abs_vs_max_input", 1e-6), Some(10.0)).pass);
        // rtol scales each element by its own |want| (floor 1): 1e-4 on 100 passes, 1e-4 on the 0 fails.
        assert!(dense(&ok, &want, &tol("rtol", 1e-6), None).pass);
        assert!(!dense(&dn(2, 1, Depth::F32, vec![100.0, 1.1e-6]), &want, &tol("rtol", 1e-6), None).pass);
        assert!(!dense(&bad, &want, &tol("rtol", 1e-6), None).pass);
        let nan = dn(2, 1, Depth::F32, vec![f64::NAN, 0.0]);
        assert!(!dense(&nan, &want, &tol("rel", 1.0), None).pass);
        // max|want| = 0: any difference fails.
        let zero = arr(vec![1, 1], Depth::F32, vec![0.0]);
        assert!(!dense(&dn(1, 1, Depth::F32, vec![1e-30]), &zero, &tol("abs_vs_max_output", 1e-5), None).pass);
    }

    fn c(x: f32, y: f32, r: f32) -> Corner {
        Corner { x, y, response: r }
    }

    #[test]
    fn corner_list_allows_only_near_tie_swaps() {
        let want = arr(vec![3, 1, 2], Depth::F32, vec![1.0, 1.0, 5.0, 5.0, 9.0, 9.0]);
        let q = arr(vec![3, 1], Depth::F32, vec![1.0, 0.999_999_5, 0.5]);
        let t = Tolerance { min_overlap: Some(0.99), ..tol("corner_list", 1e-5) };
        let same = [c(1.0, 1.0, 1.0), c(5.0, 5.0, 0.999_999_5), c(9.0, 9.0, 0.5)];
        assert!(corners(&same, &want, &q, &t).pass);
        let swapped = [c(5.0, 5.0, 0.999_999_5), c(1.0, 1.0, 1.0), c(9.0, 9.0, 0.5)];
        let v = corners(&swapped, &want, &q, &t);
        assert!(v.pass && v.detail.contains("near-tie"), "{}", v.detail);
        let far_swap = [c(1.0, 1.0, 1.0), c(9.0, 9.0, 0.5), c(5.0, 5.0, 0.999_999_5)];
        assert!(!corners(&far_swap, &want, &q, &t).pass);
        assert!(!corners(&same[..2], &want, &q, &t).pass, "missing corner");
        let wrong_r = [c(1.0, 1.0, 1.0), c(5.0, 5.0, 0.9), c(9.0, 9.0, 0.5)];
        assert!(!corners(&wrong_r, &want, &q, &t).pass, "response off");
        let other = [c(1.0, 1.0, 1.0), c(6.0, 5.0, 0.999_999_5), c(9.0, 9.0, 0.5)];
        assert!(!corners(&other, &want, &q, &t).pass, "overlap 2/3 < 99%");
    }

    #[test]
    fn subpix_checks_max_and_median() {
        let want = arr(vec![3, 1, 2], Depth::F32, vec![1.0, 1.0, 2.0, 2.0, 3.0, 3.0]);
        let t = tol("subpix_px", 2e-3);
        let ok = [glam::Vec2::new(1.0, 1.0), glam::Vec2::new(2.0, 2.0), glam::Vec2::new(3.0015, 3.0)];
        assert!(subpix(&ok, &want, &t).pass);
        let far = [glam::Vec2::new(1.0, 1.0), glam::Vec2::new(2.0, 2.0), glam::Vec2::new(3.003, 3.0)];
        assert!(!subpix(&far, &want, &t).pass);
        let med = [glam::Vec2::new(1.0005, 1.0), glam::Vec2::new(2.0005, 2.0), glam::Vec2::new(3.0, 3.0)];
        assert!(!subpix(&med, &want, &t).pass, "median 5e-4 > 1e-4");
        assert!(!subpix(&ok[..2], &want, &t).pass, "count");
    }
}
