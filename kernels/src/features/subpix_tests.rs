//! Tests of [`corner_sub_pix`](super::subpix::corner_sub_pix): synthetic corners at known sub-pixel positions,
//! error cases, fast == scalar oracle, parallel == sequential, and a few values from `cv2.cornerSubPix`.

use super::subpix::{SubPixParams, corner_sub_pix, corner_sub_pix_with};
use crate::simd::SimdLevel;
use crate::{Error, Image, ImageView, TermCriteria, par};
use glam::Vec2;

/// A blurred checkerboard X-corner at (cx, cy): `128 + 100·tanh((x−cx)/σ)·tanh((y−cy)/σ)`, sampled at pixel centres.
fn x_corner(w: usize, h: usize, cx: f32, cy: f32, sigma: f32) -> Image<f32> {
    Image::from_fn(w, h, |x, y| {
        let tx = ((x as f32 - cx) / sigma).tanh();
        let ty = ((y as f32 - cy) / sigma).tanh();
        128.0 + 100.0 * tx * ty
    })
}

/// A deterministic textured image (sum of sinusoids plus hashed noise), values in 0..255.
fn texture(w: usize, h: usize, seed: u32) -> Image<f32> {
    Image::from_fn(w, h, |x, y| {
        let (fx, fy) = (x as f32, y as f32);
        let mut v = 128.0 + 60.0 * (fx * 0.21 + fy * 0.07).sin() * (fy * 0.17 - fx * 0.05).cos();
        v += 40.0 * ((fx * 0.043 + fy * 0.031 + seed as f32).sin());
        let mut k = (x as u32).wrapping_mul(73_856_093) ^ (y as u32).wrapping_mul(19_349_663) ^ seed;
        k ^= k >> 13;
        k = k.wrapping_mul(0x5bd1_e995);
        v += ((k >> 24) as f32 / 255.0 - 0.5) * 20.0;
        v.clamp(0.0, 255.0)
    })
}

fn to_u8(img: &Image<f32>) -> Image<u8> {
    img.map(|v| v.round_ties_even().clamp(0.0, 255.0) as u8)
}

fn grid_points(w: usize, h: usize, step: usize, jitter: f32) -> Vec<Vec2> {
    let mut pts = Vec::new();
    let mut k = 0u32;
    for y in (1..h - 1).step_by(step) {
        for x in (1..w - 1).step_by(step) {
            k = k.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            let dx = ((k >> 16) % 1000) as f32 / 1000.0 - 0.5;
            pts.push(Vec2::new(x as f32 + jitter * dx, y as f32 - jitter * dx * 0.7));
        }
    }
    pts
}

/// Tight criteria so that the test measures the estimator, not the stopping rule (with the default eps = 0.01
/// the last accepted step may still be ~0.01 px).
fn tight(win: usize, zz: i32) -> SubPixParams {
    SubPixParams { win_size: (win, win), zero_zone: (zz, zz), criteria: TermCriteria::new(100, 1e-5) }
}

#[test]
fn recovers_synthetic_x_corners() {
    // Bound: 0.03 px for f32 input, 0.05 px for u8. This is the estimator's own bias, not ours: the pixel grid is
    // not symmetric about a sub-pixel corner, so the gradients of the sampled saddle are not exactly orthogonal to
    // the rays from the corner. cv2.cornerSubPix on the same images and starts (numpy render, (100, 1e-5)
    // criteria) has worst errors 0.022871543 px (f32) and 0.042027526 px (u8); we measure the same figures.
    let (mut worst32, mut worst8) = (0f32, 0f32);
    for &(cx, cy) in &[(30.25f32, 29.6f32), (31.5, 30.5), (29.9, 31.13), (30.0, 30.0)] {
        let img = x_corner(61, 61, cx, cy, 2.0);
        let img8 = to_u8(&img);
        for &start in &[Vec2::new(30.0, 30.0), Vec2::new(31.0, 29.0), Vec2::new(cx + 1.4, cy - 1.5)] {
            for win in [3usize, 5, 11] {
                let mut p = [start];
                corner_sub_pix(img.view(), &mut p, &tight(win, -1)).unwrap();
                worst32 = worst32.max((p[0] - Vec2::new(cx, cy)).length());
                let mut p = [start];
                corner_sub_pix(img8.view(), &mut p, &tight(win, -1)).unwrap();
                worst8 = worst8.max((p[0] - Vec2::new(cx, cy)).length());
            }
        }
    }
    assert!(worst32 < 0.03 && worst8 < 0.05, "worst error f32 {worst32} px, u8 {worst8} px");
}

#[test]
fn zero_zone_still_recovers_the_corner() {
    // Bound 0.03 px as above (f32 input); the dead zone only removes the centre pixels.
    let img = x_corner(61, 61, 30.3, 29.8, 2.0);
    let mut p = [Vec2::new(31.0, 31.0)];
    corner_sub_pix(img.view(), &mut p, &tight(7, 1)).unwrap();
    assert!((p[0] - Vec2::new(30.3, 29.8)).length() < 0.03, "{}", p[0]);
}

/// `cv2.cornerSubPix` (opencv-python-headless 5.1.0.95) on the same X-corners (σ = 2, 61×61, rendered in numpy
/// float32 exactly as [`x_corner`]; u8 = rint), start (31, 29), default criteria (30, 0.01):
/// (cx, cy, half-window, zero zone, u8 input, refined corner).
const CV2_X_CORNERS: [(f32, f32, usize, i32, bool, [f32; 2]); 12] = [
    (30.25, 29.6, 3, -1, false, [30.274273, 29.587234]),
    (30.25, 29.6, 3, -1, true, [30.269938, 29.585835]),
    (30.25, 29.6, 5, 1, false, [30.260061, 29.595013]),
    (30.25, 29.6, 5, 1, true, [30.261398, 29.598818]),
    (30.25, 29.6, 11, -1, false, [30.258198, 29.595879]),
    (30.25, 29.6, 11, -1, true, [30.253273, 29.59703]),
    (29.9, 31.13, 3, -1, false, [29.888044, 31.139027]),
    (29.9, 31.13, 3, -1, true, [29.879963, 31.15765]),
    (29.9, 31.13, 5, 1, false, [29.892172, 31.13821]),
    (29.9, 31.13, 5, 1, true, [29.888273, 31.144186]),
    (29.9, 31.13, 11, -1, false, [29.893732, 31.137161]),
    (29.9, 31.13, 11, -1, true, [29.89189, 31.133764]),
];

#[test]
fn matches_cv2_on_x_corners() {
    // Bound 1e-4 px (the project median tolerance): numpy's float32 tanh and libm's may differ by an ulp, so the
    // rendered images may differ by an ulp.
    for &(cx, cy, win, zz, is_u8, want) in &CV2_X_CORNERS {
        let img = x_corner(61, 61, cx, cy, 2.0);
        let params = SubPixParams { win_size: (win, win), zero_zone: (zz, zz), ..Default::default() };
        let mut p = [Vec2::new(31.0, 29.0)];
        if is_u8 {
            corner_sub_pix(to_u8(&img).view(), &mut p, &params).unwrap();
        } else {
            corner_sub_pix(img.view(), &mut p, &params).unwrap();
        }
        let d = (p[0] - Vec2::from(want)).abs().max_element();
        assert!(d <= 1e-4, "({cx}, {cy}) win {win} zz {zz} u8 {is_u8}: got {}, cv2 {want:?}, |Δ| {d}", p[0]);
    }
}

#[test]
fn errors_are_reported_not_panicked() {
    let img = Image::<u8>::filled(20, 20, 7);
    let ok = SubPixParams::default();
    let mut p = [Vec2::new(10.0, 10.0)];
    let empty = ImageView::<u8>::new(&[], 0, 5, 0).unwrap();
    assert!(matches!(corner_sub_pix(empty, &mut p, &ok), Err(Error::EmptyImage { .. })));
    // 2·5 + 5 = 15 ≤ 20 fits; 2·8 + 5 = 21 does not.
    let big = SubPixParams { win_size: (8, 2), ..ok };
    assert!(matches!(corner_sub_pix(img.view(), &mut p, &big), Err(Error::ImageTooSmall { min_width: 21, .. })));
    let huge = SubPixParams { win_size: (usize::MAX, 1), ..ok };
    assert!(matches!(corner_sub_pix(img.view(), &mut p, &huge), Err(Error::ImageTooSmall { .. })));
    for ws in [(0, 3), (3, 0)] {
        let zero = SubPixParams { win_size: ws, ..ok };
        assert!(matches!(corner_sub_pix(img.view(), &mut p, &zero), Err(Error::InvalidParameter { .. })));
    }
    let bad_crit = [
        TermCriteria { max_count: Some(0), epsilon: Some(0.01) },
        TermCriteria { max_count: Some(10), epsilon: Some(-1.0) },
        TermCriteria { max_count: None, epsilon: None },
    ];
    for criteria in bad_crit {
        let r = corner_sub_pix(img.view(), &mut p, &SubPixParams { criteria, ..ok });
        assert!(matches!(r, Err(Error::InvalidParameter { .. })), "{criteria:?}: {r:?}");
    }
    for e in [f64::NAN, f64::INFINITY] {
        let criteria = TermCriteria::new(10, e);
        let r = corner_sub_pix(img.view(), &mut p, &SubPixParams { criteria, ..ok });
        assert!(matches!(r, Err(Error::NonFinite { .. })));
    }
    let before = [Vec2::new(3.0, 4.0), Vec2::new(f32::NAN, 2.0)];
    let mut pts = before;
    assert!(matches!(corner_sub_pix(img.view(), &mut pts, &ok), Err(Error::NonFinite { .. })));
    assert_eq!(pts[0], before[0], "nothing is moved when a corner is refused");
    let mut pts = [Vec2::new(3.0, f32::INFINITY)];
    assert!(matches!(corner_sub_pix(img.view(), &mut pts, &ok), Err(Error::NonFinite { .. })));
    // Outside: as cv2, x = -0.4 and x = width are refused, x = width - 0.4 is accepted.
    for (i, q) in
        [Vec2::new(-0.4, 5.0), Vec2::new(20.0, 5.0), Vec2::new(5.0, 20.0), Vec2::new(5.0, -1.0)].into_iter().enumerate()
    {
        let mut pts = [Vec2::new(5.0, 5.0), q];
        let r = corner_sub_pix(img.view(), &mut pts, &ok);
        assert!(matches!(r, Err(Error::PointOutside { index: 1, .. })), "case {i}: {r:?}");
    }
    let mut pts = [Vec2::new(19.6, 19.6)];
    assert!(corner_sub_pix(img.view(), &mut pts, &ok).is_ok());
    // No corners: nothing to do, still validated.
    assert!(corner_sub_pix(img.view(), &mut [], &ok).is_ok());
}

#[test]
fn flat_image_leaves_corners_alone() {
    // Zero gradients make det = 0: OpenCV stops at once and keeps the point.
    let img = Image::<f32>::filled(30, 30, 9.0);
    let mut p = [Vec2::new(12.3, 14.7), Vec2::new(0.0, 29.9)];
    corner_sub_pix(img.view(), &mut p, &SubPixParams::default()).unwrap();
    assert_eq!(p, [Vec2::new(12.3, 14.7), Vec2::new(0.0, 29.9)]);
}

/// Compares the fast path with the oracle over textured images, strided crops and several windows.
#[test]
fn fast_equals_scalar() {
    // Per-pixel patch values and products are identical; only the f64 summation order differs (a few ulp of the
    // sums). That moves a point by ~1e-12 px, which the f32 cast almost always absorbs. Bound: ≥ 99 % of corners
    // bit-identical and every corner within 1e-3 px, unless a stop decision (err ≤ eps² or the final
    // |moved| > win reset) flips, which the test reports by the number of such corners (≤ 1 %).
    let base = texture(97, 83, 5);
    let base8 = to_u8(&base);
    let (fw, fh) = (97usize, 83usize);
    for &(cx, cy, cw, ch) in &[(0usize, 0usize, fw, fh), (3, 2, 61, 57), (1, 5, 40, 33)] {
        let crop = base.view().crop(cx, cy, cw, ch).unwrap();
        let crop8 = base8.view().crop(cx, cy, cw, ch).unwrap();
        for (win, zz) in [(3usize, -1i32), (5, -1), (5, 1), (11, 2)] {
            if cw < 2 * win + 5 || ch < 2 * win + 5 {
                continue;
            }
            let params = SubPixParams { win_size: (win, win), zero_zone: (zz, zz), ..Default::default() };
            let pts = grid_points(cw, ch, 3, 1.7);
            let mut bad = 0;
            for is_u8 in [false, true] {
                let (mut a, mut b) = (pts.clone(), pts.clone());
                if is_u8 {
                    corner_sub_pix_with(SimdLevel::Scalar, crop8, &mut a, &params).unwrap();
                    corner_sub_pix_with(SimdLevel::Wide, crop8, &mut b, &params).unwrap();
                } else {
                    corner_sub_pix_with(SimdLevel::Scalar, crop, &mut a, &params).unwrap();
                    corner_sub_pix_with(SimdLevel::Wide, crop, &mut b, &params).unwrap();
                }
                for (p, q) in a.iter().zip(&b) {
                    if (*p - *q).abs().max_element() > 1e-3 {
                        bad += 1;
                    }
                }
                let same = a.iter().zip(&b).filter(|(p, q)| p == q).count();
                assert!(same * 100 >= a.len() * 99, "crop {cw}x{ch} win {win}: {same}/{} identical", a.len());
            }
            assert!(bad * 100 <= 2 * pts.len(), "crop {cw}x{ch} win {win}: {bad} corners differ by > 1e-3 px");
        }
    }
}

#[test]
fn parallel_equals_sequential() {
    let img = to_u8(&texture(160, 120, 9));
    let pts = grid_points(160, 120, 4, 1.3);
    let params = SubPixParams::default();
    let run = |threads| {
        let mut p = pts.clone();
        par::with_threads(threads, || corner_sub_pix(img.view(), &mut p, &params)).unwrap();
        p
    };
    assert_eq!(run(1), run(3));
}

#[test]
fn non_finite_pixels_keep_the_start_point() {
    // NaN sums fail the det test's `≤` and the image-containment test, so OpenCV keeps the point; so do we.
    let mut img = x_corner(40, 40, 20.3, 19.6, 2.0);
    for y in 15..25 {
        img.row_mut(y)[20] = f32::NAN;
    }
    for level in [SimdLevel::Scalar, SimdLevel::Wide] {
        let mut p = [Vec2::new(20.0, 20.0)];
        corner_sub_pix_with(level, img.view(), &mut p, &SubPixParams::default()).unwrap();
        assert_eq!(p[0], Vec2::new(20.0, 20.0));
    }
}

#[test]
fn max_count_is_capped_at_100() {
    // OpenCV clamps maxCount to 100: 1000 iterations with eps 0 must equal 100 iterations with eps 0.
    let img = to_u8(&texture(80, 80, 3));
    let pts = grid_points(80, 80, 9, 1.5);
    let run = |n| {
        let mut p = pts.clone();
        let params = SubPixParams { criteria: TermCriteria::new(n, 0.0), ..Default::default() };
        corner_sub_pix(img.view(), &mut p, &params).unwrap();
        p
    };
    assert_eq!(run(1000), run(100));
    let only_eps =
        SubPixParams { criteria: TermCriteria { max_count: None, epsilon: Some(0.0) }, ..Default::default() };
    let mut p = pts.clone();
    corner_sub_pix(img.view(), &mut p, &only_eps).unwrap();
    assert_eq!(p, run(100), "no max_count means 100 iterations, as OpenCV");
}
