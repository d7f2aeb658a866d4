//! Sparse stereo: disparity of given left-image points along the rectified row, with a left–right check.
//!
//! ```text
//! for each point p = (x, y) (rounded to the pixel grid):
//!     for d in min_d ..= max_d:  c(d) = ZNCC(left window at (x, y), right window at (x - d, y))   (win × win)
//!     d* = argmax c; reject when c(d*) < min_score or the window leaves either image
//!     sub-pixel: parabola through c(d* - 1), c(d*), c(d* + 1)  ->  d* + δ, |δ| <= 0.5
//!     left–right: the best d' for the right window at (x - d*, y) searched back in the left image;
//!         reject when |d' - d*| > lr_max_diff
//!     confidence = c(d*) · (1 - second-best score outside d* ± 1 relative to c(d*)) clamped to [0, 1]
//! ```
//! An independent method (not an OpenCV function). Accuracy on the Middlebury motorcycle pair is measured by the
//! `stereo_gt` example (see README).

use peregrine_kernels::ImageView;

use crate::{Error, Result};

/// Sparse matcher parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct SparseParams {
    /// Window side (odd, >= 3). Default 11.
    pub win_size: usize,
    /// Smallest disparity searched. Default 0.
    pub min_disparity: i32,
    /// Largest disparity searched. Default 64.
    pub max_disparity: i32,
    /// Minimum ZNCC score of the winner. Default 0.7.
    pub min_score: f32,
    /// Left–right check tolerance in pixels. Default 1.
    pub lr_max_diff: i32,
}

impl Default for SparseParams {
    fn default() -> Self {
        SparseParams { win_size: 11, min_disparity: 0, max_disparity: 64, min_score: 0.7, lr_max_diff: 1 }
    }
}

/// The match of one point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SparseMatch {
    /// Sub-pixel disparity (left x − right x), or `None` when the point was rejected.
    pub disparity: Option<f32>,
    /// Confidence in [0, 1] (0 when rejected).
    pub confidence: f32,
}

/// Mean-removed, normalised window of `img` centred at (x, y) (the window must fit), into `out`; returns false if
/// the window is flat.
fn window(img: &ImageView<'_, u8>, x: usize, y: usize, r: usize, out: &mut Vec<f32>) -> bool {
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

/// Scores of `tpl` against windows of `img` at (cx - d·dir, y) for d in lo..=hi (`NEG_INFINITY` where the window
/// does not fit or is flat).
fn scan(
    img: &ImageView<'_, u8>,
    tpl: &[f32],
    cx: i64,
    y: usize,
    r: usize,
    lo: i32,
    hi: i32,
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

fn argmax(v: &[f32]) -> Option<usize> {
    let mut best: Option<usize> = None;
    for (i, &s) in v.iter().enumerate() {
        if s.is_finite() && best.is_none_or(|b| s > v[b]) {
            best = Some(i);
        }
    }
    best
}

/// Matches left-image points into the right image along their rows (see the module doc).
///
/// Errors: images of different sizes or empty, an even or too small window, `max_disparity < min_disparity`,
/// a non-finite point.
pub fn match_points(
    left: ImageView<'_, u8>,
    right: ImageView<'_, u8>,
    points: &[[f32; 2]],
    p: &SparseParams,
) -> Result<Vec<SparseMatch>> {
    const WHAT: &str = "match_points";
    left.require_non_empty(WHAT)?;
    right.require_non_empty(WHAT)?;
    if left.size() != right.size() {
        return Err(
            peregrine_kernels::Error::SizeMismatch { what: WHAT, expected: left.size(), got: right.size() }.into()
        );
    }
    if p.win_size < 3 || p.win_size.is_multiple_of(2) {
        return Err(Error::InvalidParameter {
            what: WHAT,
            name: "win_size",
            value: p.win_size.to_string(),
            reason: "must be odd and >= 3",
        });
    }
    if p.max_disparity < p.min_disparity {
        return Err(Error::InvalidParameter {
            what: WHAT,
            name: "max_disparity",
            value: p.max_disparity.to_string(),
            reason: "must be >= min_disparity",
        });
    }
    let r = p.win_size / 2;
    let (w, h) = left.size();
    let mut tpl = Vec::new();
    let mut buf = Vec::new();
    let mut out = Vec::with_capacity(points.len());
    for (i, pt) in points.iter().enumerate() {
        if !pt[0].is_finite() || !pt[1].is_finite() {
            return Err(Error::InvalidParameter {
                what: WHAT,
                name: "points",
                value: format!("index {i}"),
                reason: "must be finite",
            });
        }
        let rejected = SparseMatch { disparity: None, confidence: 0.0 };
        let (x, y) = (pt[0].round() as i64, pt[1].round() as i64);
        if x < r as i64 || y < r as i64 || x + r as i64 >= w as i64 || y + r as i64 >= h as i64 {
            out.push(rejected);
            continue;
        }
        let (xu, yu) = (x as usize, y as usize);
        if !window(&left, xu, yu, r, &mut tpl) {
            out.push(rejected);
            continue;
        }
        let scores = scan(&right, &tpl, x, yu, r, p.min_disparity, p.max_disparity, 1, &mut buf);
        let Some(bi) = argmax(&scores) else {
            out.push(rejected);
            continue;
        };
        let best = scores[bi];
        if best < p.min_score {
            out.push(rejected);
            continue;
        }
        let d_int = p.min_disparity + bi as i32;
        // Left–right check: search the right window back in the left image.
        let xr = x - i64::from(d_int);
        let mut rtpl = Vec::new();
        let _ = window(&right, xr as usize, yu, r, &mut rtpl);
        let back = scan(&left, &rtpl, xr, yu, r, p.min_disparity, p.max_disparity, -1, &mut buf);
        let ok = argmax(&back).is_some_and(|bj| (p.min_disparity + bj as i32 - d_int).abs() <= p.lr_max_diff);
        if !ok {
            out.push(rejected);
            continue;
        }
        let mut delta = 0.0f32;
        if bi > 0 && bi + 1 < scores.len() && scores[bi - 1].is_finite() && scores[bi + 1].is_finite() {
            let (a, b, c) = (scores[bi - 1], best, scores[bi + 1]);
            let den = a - 2.0 * b + c;
            if den < 0.0 {
                delta = (0.5 * (a - c) / den).clamp(-0.5, 0.5);
            }
        }
        let second = scores
            .iter()
            .enumerate()
            .filter(|(j, s)| (*j as i64 - bi as i64).abs() > 1 && s.is_finite())
            .map(|(_, &s)| s)
            .fold(f32::NEG_INFINITY, f32::max);
        let margin =
            if second.is_finite() && best > 0.0 { (1.0 - second.max(0.0) / best).clamp(0.0, 1.0) } else { 1.0 };
        out.push(SparseMatch {
            disparity: Some(d_int as f32 + delta),
            confidence: (best.clamp(0.0, 1.0) * margin).clamp(0.0, 1.0),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use peregrine_kernels::Image;

    #[test]
    fn finds_shift_and_rejects_bad_input() {
        let mut s = 12345u32;
        let base = Image::<u8>::from_fn(160, 40, |_, _| {
            s = s.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (s >> 23) as u8
        });
        let l = Image::from_fn(120, 40, |x, y| base.get(x + 20, y).unwrap());
        let r = Image::from_fn(120, 40, |x, y| base.get(x + 20 + 9, y).unwrap());
        // right(x) = left(x + 9): a left point at x matches right x - 9 ... shift the other way:
        let m = match_points(
            l.view(),
            r.view(),
            &[[60.0, 20.0]],
            &SparseParams { max_disparity: 20, ..Default::default() },
        )
        .unwrap();
        assert!((m[0].disparity.unwrap() - 9.0).abs() < 0.05, "{m:?}");
        assert!(match_points(l.view(), Image::<u8>::new(3, 3).view(), &[], &SparseParams::default()).is_err());
        assert!(match_points(l.view(), r.view(), &[], &SparseParams { win_size: 4, ..Default::default() }).is_err());
        assert!(match_points(l.view(), r.view(), &[[f32::NAN, 1.0]], &SparseParams::default()).is_err());
    }
}
