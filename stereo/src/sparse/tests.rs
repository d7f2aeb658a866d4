//! Unit tests of the sparse matcher on synthetic pairs with known disparities.
//!
//! The pairs are made like a camera makes them: each pixel is the mean of 8 × 8 sub-samples of a continuous texture
//! (value noise, bilinear between random grid values one pixel apart), the right image reads the texture at
//! ξ + d, so right(x) = left(x + d) holds for any real d with no interpolation in the ground truth. The sub-pixel
//! bound 0.02 px: the u8 rounding noise (σ 0.29 levels) over an 11 × 11 window with gradients of tens of levels per
//! pixel moves the estimate by ~0.003 px, and the bilinear model of the right image is biased on this texture by
//! up to ~0.01 px; 0.02 px covers both with a margin and is ten times below the parabola's pull to integers
//! (measured worst in `recovers_sub_pixel_shifts`: printed with `--nocapture`).

use super::*;
use peregrine_kernels::Image;

const UP: usize = 8;

/// A continuous random texture: value noise on a unit grid, bilinearly interpolated, values in
/// [base, base + amp]; deterministic from `seed`.
struct Texture {
    grid: Vec<f32>,
    gw: usize,
    base: f32,
    amp: f32,
}

impl Texture {
    fn new(w: usize, h: usize, seed: u32, base: f32, amp: f32) -> Self {
        let mut s = seed;
        let (gw, gh) = (w + 2, h + 2);
        let grid = (0..gw * gh)
            .map(|_| {
                s = s.wrapping_mul(1_103_515_245).wrapping_add(12345);
                (s >> 8) as f32 / (1u32 << 24) as f32
            })
            .collect();
        Texture { grid, gw, base, amp }
    }

    fn at(&self, u: f32, v: f32) -> f32 {
        let (x0, y0) = (u.floor() as usize, v.floor() as usize);
        let (fx, fy) = (u - u.floor(), v - v.floor());
        let g = |i: usize, j: usize| self.grid[j * self.gw + i];
        let top = g(x0, y0) + fx * (g(x0 + 1, y0) - g(x0, y0));
        let bot = g(x0, y0 + 1) + fx * (g(x0 + 1, y0 + 1) - g(x0, y0 + 1));
        self.base + self.amp * (top + fy * (bot - top))
    }
}

/// A camera image: pixel (x, y) covers [x, x + 1) × [y, y + 1) and is the mean over UP × UP sub-samples of
/// `scene(ξ, η)`, then `gain·v + offset` rounded to u8.
fn render(w: usize, h: usize, gain: f32, offset: f32, scene: impl Fn(f32, f32) -> f32) -> Image<u8> {
    Image::from_fn(w, h, |x, y| {
        let mut acc = 0.0f32;
        for j in 0..UP {
            for i in 0..UP {
                let xi = x as f32 + (i as f32 + 0.5) / UP as f32;
                let eta = y as f32 + (j as f32 + 0.5) / UP as f32;
                acc += scene(xi, eta);
            }
        }
        (gain * acc / (UP * UP) as f32 + offset).round().clamp(0.0, 255.0) as u8
    })
}

/// A pair of size (w, h) with constant disparity `d` (right(x) = left(x + d)); right gain and offset as given.
fn shifted_pair(w: usize, h: usize, d: f32, gain: f32, offset: f32, seed: u32) -> (Image<u8>, Image<u8>) {
    let t = Texture::new(w + d.ceil() as usize + 2, h + 2, seed, 20.0, 215.0);
    (render(w, h, 1.0, 0.0, |u, v| t.at(u, v)), render(w, h, gain, offset, |u, v| t.at(u + d, v)))
}

fn points(w: usize, h: usize, step: usize, border: usize) -> Vec<[f32; 2]> {
    let mut v = Vec::new();
    for y in (border..h - border).step_by(step) {
        for x in (border..w - border).step_by(step) {
            v.push([x as f32, y as f32]);
        }
    }
    v
}

#[test]
fn recovers_sub_pixel_shifts() {
    let (w, h) = (120, 48);
    let mut worst = 0.0f32;
    for (k, d) in [9.0f32, 9.125, 9.25, 9.375, 9.5, 9.7, 9.9, 10.33].into_iter().enumerate() {
        let (l, r) = shifted_pair(w, h, d, 1.0, 0.0, 11 + k as u32);
        let pts = points(w, h, 9, 30);
        let p = SparseParams { max_disparity: 20, ..Default::default() };
        let m = match_points(l.view(), r.view(), &pts, &p).unwrap();
        for (pt, mm) in pts.iter().zip(&m) {
            let got = mm.disparity.unwrap_or_else(|| panic!("{pt:?} rejected at d = {d}: {mm:?}"));
            worst = worst.max((got - d).abs());
            assert!(mm.confidence > 0.0 && mm.confidence <= 1.0, "{mm:?}");
        }
    }
    eprintln!("worst {worst}");
    assert!(worst <= 0.02, "worst sub-pixel error {worst} px");
}

#[test]
fn gain_and_offset_do_not_bias() {
    let (w, h) = (120, 48);
    let (l, r) = shifted_pair(w, h, 10.5, 0.8, 25.0, 5);
    let pts = points(w, h, 9, 30);
    let p = SparseParams { max_disparity: 20, ..Default::default() };
    let m = match_points(l.view(), r.view(), &pts, &p).unwrap();
    for (pt, mm) in pts.iter().zip(&m) {
        let got = mm.disparity.unwrap_or_else(|| panic!("{pt:?} rejected: {mm:?}"));
        assert!((got - 10.5).abs() <= 0.02, "{pt:?}: {got}");
    }
}

#[test]
fn sub_pixel_points_on_a_slanted_surface() {
    // Disparity D(ξ) = 8 + ξ/40 at right-image position ξ (a slanted plane): left position X = ξ + D(ξ). The left
    // pixel X (centre X + 0.5) has ξ = (X + 0.5 − 8)/(1 + 1/40) and disparity X + 0.5 − ξ. A point at a half-pixel
    // position is matched at that position (bilinear left window). The refinement fits one shift per window, so on
    // a slant it returns the disparity where the window's texture weight is centred, not exactly at the point:
    // bias = slope × centroid offset, at most 1/40 × r = 0.125 px; bound 0.145 px with the 0.02 px above (measured
    // worst 0.10 px, at x = 100).
    let (w, h) = (140, 40);
    let t = Texture::new(w + 16, h + 2, 3, 20.0, 215.0);
    let l = render(w, h, 1.0, 0.0, |u, v| t.at(u, v));
    let r = render(w, h, 1.0, 0.0, |u, v| t.at(u + 8.0 + u / 40.0, v));
    let p = SparseParams { max_disparity: 20, ..Default::default() };
    for x in [40.5f32, 60.0, 80.5, 100.0, 110.25] {
        let m = match_points(l.view(), r.view(), &[[x, 20.0]], &p).unwrap();
        let xi = (x + 0.5 - 8.0) / (1.0 + 1.0 / 40.0);
        let want = x + 0.5 - xi;
        let got = m[0].disparity.unwrap_or_else(|| panic!("x = {x} rejected"));
        assert!((got - want).abs() <= 0.145, "x = {x}: got {got}, want {want}");
    }
}

#[test]
fn rejects_points_on_a_depth_edge() {
    // A near surface (disparity 16, strong texture) left of x = 70 in the left image, a far one (disparity 6, weak
    // texture) from x = 70 on: the far pixels next to the edge are visible in both images, but their windows reach
    // into the near surface, whose texture dominates the score.
    let (w, h) = (140, 40);
    let near = Texture::new(w + 20, h + 2, 21, 10.0, 235.0);
    let far = Texture::new(w + 20, h + 2, 22, 90.0, 80.0);
    let edge = 70.0f32;
    let l = render(w, h, 1.0, 0.0, |u, v| if u < edge { near.at(u, v) } else { far.at(u, v) });
    // Right position ξ shows the near surface where ξ + 16 < edge, else the far surface at ξ + 6.
    let r = render(w, h, 1.0, 0.0, |u, v| if u + 16.0 < edge { near.at(u + 16.0, v) } else { far.at(u + 6.0, v) });
    let truth = |x: f32| if x + 0.5 < edge { 16.0 } else { 6.0 };
    let p = SparseParams { max_disparity: 24, ..Default::default() };
    // Far from the edge: both surfaces found.
    let m = match_points(l.view(), r.view(), &[[40.0, 20.0], [110.0, 20.0]], &p).unwrap();
    assert!((m[0].disparity.unwrap() - 16.0).abs() <= 0.02, "{m:?}");
    assert!((m[1].disparity.unwrap() - 6.0).abs() <= 0.02, "{m:?}");
    // Next to the edge, windows straddle two disparities. Without the edge check and the half-window test some far
    // points get the near surface's disparity; with them, every point returned is within 1 px of its own surface.
    let near_edge: Vec<[f32; 2]> = (66..=76).map(|x| [x as f32, 20.0]).collect();
    let wrong = |p: &SparseParams| {
        let m = match_points(l.view(), r.view(), &near_edge, p).unwrap();
        eprintln!("{m:?}");
        near_edge.iter().zip(&m).filter(|(pt, mm)| mm.disparity.is_some_and(|d| (d - truth(pt[0])).abs() > 1.0)).count()
    };
    let loose = SparseParams { edge_max_diff: None, min_half_score: None, ..p.clone() };
    assert!(wrong(&loose) > 0, "the case does not exercise the checks");
    let half_only = SparseParams { edge_max_diff: None, ..p.clone() };
    let edge_only = SparseParams { min_half_score: None, ..p.clone() };
    // Each check alone already removes them here (measured: 1 wrong point without either, 0 with each).
    assert_eq!(wrong(&half_only), 0, "half-window test alone");
    assert_eq!(wrong(&edge_only), 0, "depth-edge check alone");
    assert_eq!(wrong(&p), 0);
}

#[test]
fn border_and_flat_points_are_rejected_not_errors() {
    let (l, r) = shifted_pair(80, 30, 5.0, 1.0, 0.0, 9);
    let p = SparseParams { max_disparity: 10, ..Default::default() };
    let m = match_points(l.view(), r.view(), &[[0.0, 0.0], [79.4, 15.0], [40.0, 1.0], [-5.0, 3.0]], &p).unwrap();
    assert!(m.iter().all(|mm| mm.disparity.is_none() && mm.confidence == 0.0), "{m:?}");
    let flat = Image::<u8>::from_fn(80, 30, |_, _| 100);
    let m = match_points(flat.view(), flat.view(), &[[40.0, 15.0]], &p).unwrap();
    assert_eq!(m[0].disparity, None);
}

#[test]
fn each_point_is_independent_of_the_others() {
    let (l, r) = shifted_pair(100, 40, 7.6, 1.0, 0.0, 17);
    let pts = points(100, 40, 7, 8);
    let p = SparseParams { max_disparity: 16, ..Default::default() };
    let all = match_points(l.view(), r.view(), &pts, &p).unwrap();
    for (pt, m) in pts.iter().zip(&all) {
        assert_eq!(match_points(l.view(), r.view(), &[*pt], &p).unwrap()[0], *m);
    }
}

#[test]
fn bad_input_is_an_error() {
    let (l, r) = shifted_pair(60, 30, 2.0, 1.0, 0.0, 1);
    let d = SparseParams::default();
    let empty = Image::<u8>::new(0, 30);
    assert!(match_points(empty.view(), empty.view(), &[], &d).is_err(), "empty");
    assert!(match_points(l.view(), Image::<u8>::new(3, 3).view(), &[], &d).is_err(), "size mismatch");
    for bad in [
        SparseParams { win_size: 4, ..d.clone() },
        SparseParams { win_size: 1, ..d.clone() },
        SparseParams { min_disparity: 5, max_disparity: 4, ..d.clone() },
        SparseParams { lr_max_diff: -1, ..d.clone() },
        SparseParams { min_score: f32::NAN, ..d.clone() },
        SparseParams { min_refined_score: f32::INFINITY, ..d.clone() },
        SparseParams { edge_max_diff: Some(0.0), ..d.clone() },
        SparseParams { edge_max_diff: Some(f32::NAN), ..d.clone() },
        SparseParams { min_half_score: Some(f32::NAN), ..d.clone() },
        SparseParams { max_peak_ratio: Some(f32::INFINITY), ..d.clone() },
        SparseParams { max_claim_ratio: Some(f32::NEG_INFINITY), ..d.clone() },
    ] {
        assert!(match_points(l.view(), r.view(), &[[30.0, 15.0]], &bad).is_err(), "{bad:?}");
    }
    let e = match_points(l.view(), r.view(), &[[30.0, 15.0], [f32::NAN, 1.0]], &d).unwrap_err();
    assert!(e.to_string().contains("index 1"), "{e}");
    assert!(match_points(l.view(), r.view(), &[[1.0, f32::INFINITY]], &d).is_err());
}

#[test]
fn result_does_not_depend_on_the_thread_count() {
    let (l, r) = shifted_pair(100, 40, 7.6, 1.0, 0.0, 23);
    let pts = points(100, 40, 5, 6);
    let p = SparseParams { max_disparity: 16, ..Default::default() };
    let run = |n: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        pool.install(|| match_points(l.view(), r.view(), &pts, &p).unwrap())
    };
    let one = run(1);
    assert_eq!(one, run(3));
    assert!(one.iter().filter(|m| m.disparity.is_some()).count() > pts.len() / 2);
}
