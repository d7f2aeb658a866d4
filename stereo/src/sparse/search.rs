//! Integer-disparity search: zero-mean normalised cross-correlation (ZNCC) of square windows along a row.

use peregrine_kernels::ImageView;

/// Mean-removed, unit-norm window of `img` centred at (x, y) (the caller checks that it fits), into `out`; false when
/// the window is flat (no texture, no score).
pub(super) fn window(img: &ImageView<'_, u8>, x: usize, y: usize, r: usize, out: &mut Vec<f32>) -> bool {
    out.clear();
    for yy in y - r..=y + r {
        let row = img.row(yy);
        out.extend(row[x - r..=x + r].iter().map(|&v| f32::from(v)));
    }
    let n = out.len() as f32;
    let mean = out.iter().sum::<f32>() / n;
    let mut ss = 0.0f32;
    for v in out.iter_mut() {
        *v -= mean;
        ss += *v * *v;
    }
    if ss <= 1e-6 {
        return false;
    }
    let inv = 1.0 / ss.sqrt();
    for v in out.iter_mut() {
        *v *= inv;
    }
    true
}

/// Scores of the normalised template `tpl` against windows of `img` centred at (cx − d·dir, y) for d in lo..=hi
/// (`NEG_INFINITY` where the window does not fit or is flat). With Σ tpl = 0 the window's mean drops out:
/// ZNCC = Σ tpl·v / √(Σ(v − v̄)²); n²·var = n·Σv² − (Σv)² is computed exactly in integers from prefix sums of the
/// band's column sums over the x range the scan visits.
#[allow(clippy::too_many_arguments)]
pub(super) fn scan(
    img: &ImageView<'_, u8>,
    tpl: &[f32],
    cx: i64,
    y: usize,
    r: usize,
    (lo, hi): (i32, i32),
    dir: i64,
) -> Vec<f32> {
    let w = img.width() as i64;
    let ri = r as i64;
    let side = 2 * r + 1;
    let n = (side * side) as u64;
    let inv_n = 1.0 / n as f64;
    // Window centres that fit, and the columns their windows cover.
    let (c0, c1) = {
        let (a, b) = (cx - dir * i64::from(lo), cx - dir * i64::from(hi));
        (a.min(b).max(ri), a.max(b).min(w - 1 - ri))
    };
    // Prefix sums over columns x0..=x1 of the band's column sums of v and v²: ps[k] = Σ_{x0 <= x < x0 + k}.
    let (x0, x1) = (c0 - ri, c1 + ri);
    let (mut ps, mut pq) = (vec![0u64], vec![0u64]);
    if c0 <= c1 {
        let rows: Vec<&[u8]> = (y - r..=y + r).map(|yy| img.row(yy)).collect();
        for x in x0 as usize..=x1 as usize {
            let (s, q) = rows.iter().fold((0u64, 0u64), |(s, q), row| {
                let v = u64::from(row[x]);
                (s + v, q + v * v)
            });
            ps.push(ps[ps.len() - 1] + s);
            pq.push(pq[pq.len() - 1] + q);
        }
    }
    (lo..=hi)
        .map(|d| {
            let x = cx - dir * i64::from(d);
            if x < c0 || x > c1 {
                return f32::NEG_INFINITY;
            }
            let k = (x - ri - x0) as usize;
            let (sum, sq) = (ps[k + side] - ps[k], pq[k + side] - pq[k]);
            let var = n * sq - sum * sum;
            if var == 0 {
                return f32::NEG_INFINITY;
            }
            let x = x as usize;
            let mut acc = 0.0f32;
            for (j, t) in tpl.chunks_exact(side).enumerate() {
                let row = &img.row(y - r + j)[x - r..=x + r];
                acc += t.iter().zip(row).map(|(a, &v)| a * f32::from(v)).sum::<f32>();
            }
            (f64::from(acc) / (var as f64 * inv_n).sqrt()) as f32
        })
        .collect()
}

/// Index of the largest finite score (the first one on ties).
pub(super) fn argmax(v: &[f32]) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, &s) in v.iter().enumerate() {
        if s.is_finite() && best.is_none_or(|b| s > v[b]) {
            best = Some(i);
        }
    }
    best
}

/// The integer winner of a left window centred at pixel (x, y): `(d, scores over lo..=hi)`, or `None` when the
/// window leaves the left image, is flat, or no right window fits.
pub(super) fn best_integer(
    left: &ImageView<'_, u8>,
    right: &ImageView<'_, u8>,
    (x, y): (i64, i64),
    r: usize,
    range: (i32, i32),
    tpl: &mut Vec<f32>,
) -> Option<(i32, Vec<f32>)> {
    let (w, h) = left.size();
    let ri = r as i64;
    if x < ri || y < ri || x + ri >= w as i64 || y + ri >= h as i64 {
        return None;
    }
    if !window(left, x as usize, y as usize, r, tpl) {
        return None;
    }
    let scores = scan(right, tpl, x, y as usize, r, range, 1);
    argmax(&scores).map(|i| (range.0 + i as i32, scores))
}

/// Left–right check: the right window at (x − d, y) searched back in the left image must find d within `max_diff`;
/// returns the back scores over lo..=hi when it does.
#[allow(clippy::too_many_arguments)]
pub(super) fn left_right_ok(
    left: &ImageView<'_, u8>,
    right: &ImageView<'_, u8>,
    (x, y): (i64, i64),
    d: i32,
    r: usize,
    range: (i32, i32),
    max_diff: i32,
    tpl: &mut Vec<f32>,
) -> Option<Vec<f32>> {
    let xr = x - i64::from(d);
    // The forward scan only scored right windows that fit, so this one fits.
    if !window(right, xr as usize, y as usize, r, tpl) {
        return None;
    }
    let back = scan(left, tpl, xr, y as usize, r, range, -1);
    argmax(&back).is_some_and(|j| (range.0 + j as i32 - d).abs() <= max_diff).then_some(back)
}

/// The largest local maximum of `v` more than one step away from index `bi` (`NEG_INFINITY` when none): the
/// runner-up peak of a score curve, not a shoulder of the winning one.
pub(super) fn second_peak(v: &[f32], bi: usize) -> f32 {
    let mut best = f32::NEG_INFINITY;
    for (j, &s) in v.iter().enumerate() {
        if j.abs_diff(bi) <= 1 || !s.is_finite() {
            continue;
        }
        let below = |k: Option<usize>| k.and_then(|k| v.get(k)).is_none_or(|&t| t <= s);
        if below(j.checked_sub(1)) && below(Some(j + 1)) {
            best = best.max(s);
        }
    }
    best
}
