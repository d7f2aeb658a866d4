//! Pyramid and Lucas-Kanade cases: running them and the two tolerance kinds they need.
//!
//! ```text
//! build_optical_flow_pyramid → Pyramid { sizes, levels (all levels' pixels, level 0 first), deriv (all (Ix, Iy)) }
//! calc_optical_flow_pyr_lk   → Flow { next, status, err }       inputs: prev, next, points [, guesses]
//! pyramid    rule: same level count and sizes; every level pixel and every derivative equal
//! lk_points  rule: status equal on ≥ status_agree of the points; on the points tracked by both,
//!            a fraction ≥ frac within value px (Euclidean), all within max_px px, |err − err_cv| ≤ err_abs
//! ```

use std::path::Path;

use peregrine::kernels::TermCriteria;
use peregrine::kernels::flow::{LkParams, build_optical_flow_pyramid, calc_optical_flow_pyr_lk};
use peregrine::kernels::io::{self, AnyImage, NpyArray};
use serde_json::Value;

use super::compare::{Measure, Tolerance, Verdict};
use super::run::{Output, R, bool_of, f64_of, i64_of, load_input, points_of, u32_of, usize_pair};

/// An optical-flow pyramid flattened as the golden stores it.
pub struct PyramidOut {
    pub sizes: Vec<(usize, usize)>,
    pub levels: Vec<f64>,
    pub deriv: Vec<f64>,
}

/// The tracker's output.
pub struct FlowOut {
    pub next: Vec<glam::Vec2>,
    pub status: Vec<bool>,
    pub err: Vec<f32>,
}

fn u8_input(fixtures: &Path, rel: &str) -> R<peregrine::Image<u8>> {
    match load_input(fixtures, rel)? {
        AnyImage::U8(i) => Ok(i),
        other => Err(format!("input {rel}: expected u8, got {:?}", other.depth())),
    }
}

/// Runs `build_optical_flow_pyramid` (with derivatives) on the first input.
pub fn run_pyramid(fixtures: &Path, p: &Value, inputs: &[String]) -> R<Output> {
    let rel = inputs.first().ok_or("manifest: the case has no input")?;
    let img = u8_input(fixtures, rel)?;
    let max_level = i32::try_from(i64_of(p, "max_level")?).map_err(|_| "manifest: max_level overflows i32")?;
    let pyr = build_optical_flow_pyramid(img.view(), usize_pair(p, "win_size")?, max_level, true)
        .map_err(|e| format!("kernel returned Err: {e}"))?;
    let mut out = PyramidOut { sizes: Vec::new(), levels: Vec::new(), deriv: Vec::new() };
    for l in 0..=pyr.max_level() {
        let im = pyr.image(l);
        out.sizes.push(im.size());
        out.levels.extend(im.rows().flatten().map(|&v| f64::from(v)));
        let d = pyr.deriv(l).ok_or("pyramid built without derivatives")?;
        out.deriv.extend(d.rows().flatten().map(|&v| f64::from(v)));
    }
    Ok(Output::Pyramid(out))
}

/// Runs `calc_optical_flow_pyr_lk`: inputs prev, next, points (N×1×2 f32) and, with use_initial_flow, guesses.
pub fn run_lk(fixtures: &Path, p: &Value, inputs: &[String]) -> R<Output> {
    let [a, b, pts, rest @ ..] = inputs else {
        return Err("manifest: calc_optical_flow_pyr_lk needs prev, next and points".into());
    };
    let (prev, next) = (u8_input(fixtures, a)?, u8_input(fixtures, b)?);
    let pts = points_of(fixtures, pts)?;
    let guess = match rest.first() {
        Some(g) => Some(points_of(fixtures, g)?),
        None => None,
    };
    let params = LkParams {
        win_size: usize_pair(p, "win_size")?,
        max_level: i32::try_from(i64_of(p, "max_level")?).map_err(|_| "manifest: max_level overflows i32")?,
        criteria: TermCriteria::new(u32_of(p, "max_count")?, f64_of(p, "epsilon")?),
        use_initial_flow: bool_of(p, "use_initial_flow")?,
        get_min_eigenvals: bool_of(p, "get_min_eigenvals")?,
        min_eig_threshold: f64_of(p, "min_eig_threshold")?,
    };
    let o = calc_optical_flow_pyr_lk(prev.view(), next.view(), &pts, guess.as_deref(), &params)
        .map_err(|e| format!("kernel returned Err: {e}"))?;
    Ok(Output::Flow(FlowOut { next: o.next_pts, status: o.status, err: o.err }))
}

fn read(fixtures: &Path, rel: Option<&String>, what: &str) -> R<NpyArray> {
    let rel = rel.ok_or_else(|| format!("manifest: case without output_{what}"))?;
    io::read_npy_array(fixtures.join(rel)).map_err(|e| format!("golden {rel}: {e}"))
}

/// `pyramid`: level count and sizes, then every pixel and derivative element exactly.
pub fn compare_pyramid(got: &PyramidOut, levels: &NpyArray, deriv: &NpyArray, sizes: &NpyArray) -> Verdict {
    let want_sizes: Vec<(usize, usize)> = sizes.data.chunks_exact(2).map(|s| (s[0] as usize, s[1] as usize)).collect();
    if got.sizes != want_sizes {
        return Verdict::fail(format!(
            "levels: got {} {:?}, want {} {:?}",
            got.sizes.len(),
            got.sizes,
            want_sizes.len(),
            want_sizes
        ));
    }
    let mut worst = 0.0f64;
    let mut detail = Vec::new();
    for (what, g, w) in [("level", &got.levels, &levels.data), ("deriv", &got.deriv, &deriv.data)] {
        if g.len() != w.len() {
            return Verdict::fail(format!("{what}: got {} elements, want {}", g.len(), w.len()));
        }
        let bad: Vec<usize> = (0..g.len()).filter(|&i| g[i] != w[i]).collect();
        if let Some(&i) = bad.iter().max_by(|&&i, &&j| (g[i] - w[i]).abs().total_cmp(&(g[j] - w[j]).abs())) {
            let (lv, x, y, c) = locate(&got.sizes, i, if what == "deriv" { 2 } else { 1 });
            worst = worst.max((g[i] - w[i]).abs());
            detail.push(format!(
                "{what}: {} of {} elements differ; worst level {lv} (x {x}, y {y}{}): got {}, want {}",
                bad.len(),
                g.len(),
                if what == "deriv" { format!(", {}", ["Ix", "Iy"][c]) } else { String::new() },
                g[i],
                w[i]
            ));
        }
    }
    Verdict { pass: detail.is_empty(), measure: Measure::Dense(worst), detail: detail.join("; ") }
}

/// Level, x, y, channel of flat element `i` of a concatenation of levels with `ch` channels.
fn locate(sizes: &[(usize, usize)], mut i: usize, ch: usize) -> (usize, usize, usize, usize) {
    for (l, &(w, h)) in sizes.iter().enumerate() {
        let n = w * h * ch;
        if i < n {
            return (l, (i / ch) % w, i / ch / w, i % ch);
        }
        i -= n;
    }
    (sizes.len(), 0, 0, 0)
}

/// `lk_points` (see the module doc).
pub fn compare_lk(fixtures: &Path, got: &FlowOut, want: &NpyArray, case: &super::Case) -> Verdict {
    let t: &Tolerance = &case.tolerance;
    let (status, err) = match (
        read(fixtures, case.output_status.as_ref(), "status"),
        read(fixtures, case.output_err.as_ref(), "err"),
    ) {
        (Ok(s), Ok(e)) => (s, e),
        (Err(e), _) | (_, Err(e)) => return Verdict::fail(e),
    };
    lk_rule(got, &want.data, &status.data, &err.data, t)
}

/// The `lk_points` rule on OpenCV's next points (x, y interleaved), status (0/1) and err.
pub fn lk_rule(got: &FlowOut, want: &[f64], status: &[f64], err: &[f64], t: &Tolerance) -> Verdict {
    let n = status.len();
    if got.next.len() != n || want.len() != 2 * n || err.len() != n {
        return Verdict::fail(format!("point count: got {}, want {n}", got.next.len()));
    }
    let (Some(agree_min), Some(frac_min), Some(max_px), Some(err_abs)) = (t.status_agree, t.frac, t.max_px, t.err_abs)
    else {
        return Verdict::fail("manifest: lk_points needs status_agree, frac, max_px and err_abs".into());
    };
    let mut agree = 0usize;
    let mut flips = Vec::new();
    let mut dists = Vec::new();
    let (mut worst_d, mut worst_i, mut worst_e, mut worst_ei) = (0.0f64, 0usize, 0.0f64, 0usize);
    for i in 0..n {
        let ws = status[i] != 0.0;
        if ws == got.status[i] {
            agree += 1;
        } else if flips.len() < 5 {
            flips.push(format!("#{i} got {} want {}", u8::from(got.status[i]), u8::from(ws)));
        }
        if !(ws && got.status[i]) {
            continue;
        }
        let (wx, wy) = (want[2 * i], want[2 * i + 1]);
        let d = (f64::from(got.next[i].x) - wx).hypot(f64::from(got.next[i].y) - wy);
        let d = if d.is_nan() { f64::INFINITY } else { d };
        if d > worst_d {
            (worst_d, worst_i) = (d, i);
        }
        dists.push(d);
        let e = (f64::from(got.err[i]) - err[i]).abs();
        let e = if e.is_nan() { f64::INFINITY } else { e };
        if e > worst_e {
            (worst_e, worst_ei) = (e, i);
        }
    }
    let agree_frac = agree as f64 / n.max(1) as f64;
    let within = dists.iter().filter(|&&d| d <= t.value).count() as f64 / dists.len().max(1) as f64;
    let mut problems = Vec::new();
    if agree_frac < agree_min {
        problems.push(format!(
            "status equal on {:.2}% < {:.2}% ({})",
            agree_frac * 100.0,
            agree_min * 100.0,
            flips.join(", ")
        ));
    }
    if within < frac_min {
        problems.push(format!(
            "{:.2}% of common points within {:e} px < {:.2}%",
            within * 100.0,
            t.value,
            frac_min * 100.0
        ));
    }
    if worst_d > max_px {
        let g = got.next[worst_i];
        problems.push(format!(
            "point #{worst_i} off by {worst_d:.3e} px > {max_px:e}: got ({}, {}), want ({}, {})",
            g.x,
            g.y,
            want[2 * worst_i],
            want[2 * worst_i + 1]
        ));
    }
    if worst_e > err_abs {
        problems.push(format!(
            "err #{worst_ei}: got {}, want {}, diff {worst_e:.3e} > {err_abs:e}",
            got.err[worst_ei], err[worst_ei]
        ));
    }
    Verdict {
        pass: problems.is_empty(),
        measure: Measure::Flow {
            status_agree: agree_frac,
            within,
            max_px: worst_d,
            max_err: worst_e,
            common: dists.len(),
        },
        detail: problems.join("; "),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tol(max_px: f64) -> Tolerance {
        Tolerance {
            kind: "lk_points".into(),
            value: 1e-3,
            reason: "test".into(),
            frac: Some(0.99),
            max_px: Some(max_px),
            status_agree: Some(0.995),
            err_abs: Some(0.01),
            ..Default::default()
        }
    }

    fn flow(pts: &[(f32, f32)], status: &[bool], err: &[f32]) -> FlowOut {
        FlowOut {
            next: pts.iter().map(|&(x, y)| glam::Vec2::new(x, y)).collect(),
            status: status.to_vec(),
            err: err.to_vec(),
        }
    }

    #[test]
    fn lk_rule_checks_status_distance_and_err() {
        let want = [10.0, 20.0, 30.0, 40.0];
        let (st, err) = ([1.0, 1.0], [1.0, 2.0]);
        assert!(
            lk_rule(&flow(&[(10.0, 20.0), (30.0, 40.0)], &[true, true], &[1.0, 2.0]), &want, &st, &err, &tol(0.05))
                .pass
        );
        // A status flip on 1 of 2 points is 50% agreement.
        let v =
            lk_rule(&flow(&[(10.0, 20.0), (30.0, 40.0)], &[true, false], &[1.0, 2.0]), &want, &st, &err, &tol(0.05));
        assert!(!v.pass && v.detail.contains("status"), "{}", v.detail);
        // 0.01 px on one of two common points: the 99% rule fails (and max_px 1e-3 too), max 0.05 alone would pass.
        let v =
            lk_rule(&flow(&[(10.01, 20.0), (30.0, 40.0)], &[true, true], &[1.0, 2.0]), &want, &st, &err, &tol(1e-3));
        assert!(!v.pass && v.detail.contains("within") && v.detail.contains("off by"), "{}", v.detail);
        // err off by 0.02.
        let v =
            lk_rule(&flow(&[(10.0, 20.0), (30.0, 40.0)], &[true, true], &[1.02, 2.0]), &want, &st, &err, &tol(0.05));
        assert!(!v.pass && v.detail.contains("err"), "{}", v.detail);
        // NaN position is an infinite distance.
        let v =
            lk_rule(&flow(&[(f32::NAN, 20.0), (30.0, 40.0)], &[true, true], &[1.0, 2.0]), &want, &st, &err, &tol(0.05));
        assert!(!v.pass);
        // Points dropped by both sides are not compared.
        let v = lk_rule(
            &flow(&[(0.0, 0.0), (30.0, 40.0)], &[false, true], &[9.0, 2.0]),
            &want,
            &[0.0, 1.0],
            &err,
            &tol(1e-3),
        );
        assert!(v.pass, "{}", v.detail);
    }
}
