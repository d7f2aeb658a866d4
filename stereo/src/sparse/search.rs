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

fn dot(a: &[f32], b: &[f32]) -> f32 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// Scores of `tpl` against windows of `img` centred at (cx − d·dir, y) for d in lo..=hi (`NEG_INFINITY` where the
/// window does not fit or is flat).
#[allow(clippy::too_many_arguments)]
pub(super) fn scan(
    img: &ImageView<'_, u8>,
    tpl: &[f32],
    cx: i64,
    y: usize,
    r: usize,
    (lo, hi): (i32, i32),
    dir: i64,
    buf: &mut Vec<f32>,
) -> Vec<f32> {
    let w = img.width() as i64;
    (lo..=hi)
        .map(|d| {
            let x = cx - dir * i64::from(d);
            if x < r as i64 || x + r as i64 >= w || !window(img, x as usize, y, r, buf) {
                f32::NEG_INFINITY
            } else {
                dot(tpl, buf)
            }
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
    bufs: &mut (Vec<f32>, Vec<f32>),
) -> Option<(i32, Vec<f32>)> {
    let (w, h) = left.size();
    let ri = r as i64;
    if x < ri || y < ri || x + ri >= w as i64 || y + ri >= h as i64 {
        return None;
    }
    let (tpl, buf) = bufs;
    if !window(left, x as usize, y as usize, r, tpl) {
        return None;
    }
    let scores = scan(right, tpl, x, y as usize, r, range, 1, buf);
    argmax(&scores).map(|i| (range.0 + i as i32, scores))
}

/// Left–right check: the right window at (x − d, y) searched back in the left image must find d within `max_diff`.
#[allow(clippy::too_many_arguments)]
pub(super) fn left_right_ok(
    left: &ImageView<'_, u8>,
    right: &ImageView<'_, u8>,
    (x, y): (i64, i64),
    d: i32,
    r: usize,
    range: (i32, i32),
    max_diff: i32,
    bufs: &mut (Vec<f32>, Vec<f32>),
) -> bool {
    let xr = x - i64::from(d);
    let (tpl, buf) = bufs;
    // The forward scan only scored right windows that fit, so this one fits.
    if !window(right, xr as usize, y as usize, r, tpl) {
        return false;
    }
    let back = scan(left, tpl, xr, y as usize, r, range, -1, buf);
    argmax(&back).is_some_and(|j| (range.0 + j as i32 - d).abs() <= max_diff)
}
