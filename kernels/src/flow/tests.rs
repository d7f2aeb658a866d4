//! Tests of the optical-flow pyramid and LK. Literal tables come from the installed cv2 5.1.0 wheel
//! (`cv2.buildOpticalFlowPyramid` on the input written beside them).

use super::lk::{calc_core, calc_impl};
use super::pyramid::scharr_band;
use super::window::{self, Patch, Src};
use super::*;
use crate::image::{Image, ImageView};
use crate::simd::SimdLevel;
use crate::test_util::noise;
use glam::Vec2;

/// A smooth textured test image, sampled at `(x − dx, y − dy)` (so features move by `+(dx, dy)`).
fn texture(w: usize, h: usize, dx: f32, dy: f32) -> Image<u8> {
    Image::from_fn(w, h, |x, y| {
        let (x, y) = (x as f32 - dx, y as f32 - dy);
        let v = 128.0 + 50.0 * (x * 0.19).sin() * (y * 0.23).cos() + 40.0 * ((x + 2.0 * y) * 0.071).sin();
        v.round().clamp(0.0, 255.0) as u8
    })
}

#[test]
fn level_count_rule() {
    assert_eq!(pyramid_max_level((640, 480), (21, 21), 5), 4);
    assert_eq!(pyramid_max_level((45, 45), (21, 21), 3), 1);
    let img = Image::<u8>::new(45, 45);
    let p = build_optical_flow_pyramid(img.view(), (21, 21), 3, true).unwrap();
    assert_eq!((p.max_level(), p.image(1).size()), (1, (23, 23)));
}

#[test]
fn derivatives_match_cv2_table() {
    // a = (np.arange(20) * 53 % 256).astype(np.uint8).reshape(4, 5); cv2.buildOpticalFlowPyramid(a, (3, 3), 0)
    let a: Vec<u8> = (0..20u32).map(|v| (v * 53 % 256) as u8).collect();
    let p = build_optical_flow_pyramid(ImageView::from_slice(&a, 5, 4).unwrap(), (3, 3), 0, true).unwrap();
    let d = p.deriv(0).unwrap().to_image();
    #[rustfmt::skip]
    let want: [i16; 40] = [
        0, 0, 1696, 0, 1696, 0, 1696, 0, 0, 0,
        0, 288, 1696, 288, 1696, 288, 1696, 288, 0, 288,
        0, 288, 1696, 288, 1696, 288, 1696, 288, 0, 288,
        0, 0, 1696, 0, 1696, 0, 1696, 0, 0, 0,
    ];
    assert_eq!(d.as_slice(), &want[..]);
    // Padding: image reflect-101, derivatives zero.
    let pi = p.padded_image(0);
    assert_eq!(pi.size(), (11, 10));
    assert_eq!(pi.row(3)[..4], [159, 106, 53, 0]);
    assert_eq!(pi.row(0)[3..8], a[15..20]);
}

#[test]
fn levels_are_pyr_down_of_the_previous() {
    let (w, h) = (203, 157);
    let buf = noise(w * h, 3);
    let v = ImageView::from_slice(&buf, w, h).unwrap();
    let p = build_optical_flow_pyramid(v, (9, 9), 4, true).unwrap();
    assert_eq!(p.max_level(), 4); // 203×157 → 102×79 → 51×40 → 26×20 → 13×10, all wider and taller than 9
    for l in 1..=p.max_level() {
        let want = crate::pyramid::pyr_down(p.image(l - 1)).unwrap();
        assert_eq!(p.image(l).to_image(), want, "level {l}");
    }
}

#[test]
fn scharr_fast_equals_scalar() {
    for w in 1..=3 * 16 + 3 {
        for h in 1..=5 {
            let stride = w + 7;
            let buf = noise(stride * h + 2, (w * 13 + h) as u64);
            let v = ImageView::new(&buf[2..], w, h, stride).unwrap();
            let mut a = vec![0i16; (2 * w + 2) * h];
            let mut b = a.clone();
            scharr_band(v, SimdLevel::Scalar, 0..h, &mut a, 2 * w + 2, 1);
            scharr_band(v, SimdLevel::Wide, 0..h, &mut b, 2 * w + 2, 1);
            assert_eq!(a, b, "{w}×{h}");
        }
    }
}

#[test]
fn window_loops_fast_equal_scalar() {
    // i32x8 lanes: window widths 3..=3·8+3 (odd and even, every tail), heights 1..=5, several strides.
    let mut pa = Patch::default();
    let mut pb = Patch::default();
    for w in 1..=3 * 8 + 3 {
        for h in 1..=5 {
            let stride = w + 20 + (w % 3);
            let img = noise(stride * (h + 2), (w * 31 + h) as u64);
            let nxt = noise(stride * (h + 2), (w * 37 + h) as u64 + 1);
            let der: Vec<i16> = noise(2 * stride * (h + 2), (w + h) as u64)
                .iter()
                .zip(noise(2 * stride * (h + 2), 77))
                .map(|(&a, b)| (i16::from(a) - i16::from(b)) * 16)
                .collect();
            for (k, (a, b)) in [(0.0f32, 0.0f32), (0.3, 0.7), (0.999, 0.001), (0.5, 0.5)].into_iter().enumerate() {
                let wt = window::weights(a, b);
                let at = 1 + k;
                let si = Src { buf: &img, stride, at };
                let sd = Src { buf: &der, stride: 2 * stride, at: 2 * at };
                pa.prepare(w, h);
                pb.prepare(w, h);
                window::extract_scalar(si, sd, wt, &mut pa, w, h);
                window::extract_fast(si, sd, wt, &mut pb, w, h);
                let (sa, sb) = (window::a_sums(&pa, w, h, false), window::a_sums(&pb, w, h, true));
                assert_eq!(sa.map(f32::to_bits), sb.map(f32::to_bits), "A sums {w}×{h}");
                assert_eq!((&pa.i, &pa.ix, &pa.iy), (&pb.i, &pb.ix, &pb.iy), "patch {w}×{h}");
                let sn = Src { buf: &nxt, stride, at: at + 1 };
                let (b1s, b2s) = window::mismatch_scalar(sn, wt, &pa, w, h);
                let (b1f, b2f) = window::mismatch_fast(sn, wt, &pa, w, h);
                assert_eq!((b1s.to_bits(), b2s.to_bits()), (b1f.to_bits(), b2f.to_bits()), "b {w}×{h}");
            }
        }
    }
}

#[test]
fn weights_are_opencv_fixed_point() {
    assert_eq!(window::weights(0.0, 0.0), [16384, 0, 0, 0]);
    assert_eq!(window::weights(0.5, 0.5), [4096, 4096, 4096, 4096]);
    let w = window::weights(0.3, 0.8);
    assert_eq!(w.iter().sum::<i32>(), 16384);
    assert_eq!(w[0], ((0.7f32 * 0.2f32 * 16384.0).round_ties_even()) as i32);
}

#[test]
fn recovers_a_synthetic_sub_pixel_shift() {
    // The texture is sampled analytically at the shifted positions and rounded to u8, so the true motion is known
    // exactly. The test tightens the criteria (100 iterations, ε = 1e-4) so that the stopping rule does not limit the
    // result. Tolerance 0.025 px, derived from the model error rather than measured: LK interpolates J bilinearly, and
    // on this texture the bilinear bias a(1−a)/2·|f''| reaches 0.125·(50·0.19² + 40·0.16²) ≈ 0.35 grey levels where
    // the gradient is ~14 grey/px, i.e. ≈ 0.025 px (OpenCV has the same bias). Measured worst: 0.0226 px. (An earlier
    // a-priori bound of 0.02 px with the default ε = 0.01 failed at 0.023 px; this replaces it, with the derivation.)
    let (dx, dy) = (2.37f32, -1.61f32);
    let a = texture(160, 120, 0.0, 0.0);
    let b = texture(160, 120, dx, dy);
    let pts: Vec<Vec2> =
        (0..5).flat_map(|i| (0..4).map(move |j| Vec2::new(30.0 + 25.0 * i as f32, 25.0 + 22.0 * j as f32))).collect();
    let params = LkParams { criteria: crate::TermCriteria::new(100, 1e-4), ..Default::default() };
    let out = calc_optical_flow_pyr_lk(a.view(), b.view(), &pts, None, &params).unwrap();
    let mut worst = 0.0f32;
    for (i, p) in pts.iter().enumerate() {
        assert!(out.status[i], "point {i} lost");
        let e = (out.next_pts[i] - (*p + Vec2::new(dx, dy))).length();
        worst = worst.max(e);
        assert!(e < 0.025, "point {i}: error {e} px");
        assert!(out.err[i] < 2.0, "point {i}: err {}", out.err[i]);
    }
    eprintln!("synthetic shift: worst error {worst} px");
}

#[test]
fn points_outside_get_status_false() {
    let a = texture(100, 80, 0.0, 0.0);
    let pts = [Vec2::new(-40.0, 10.0), Vec2::new(50.0, 200.0), Vec2::new(50.0, 40.0)];
    let out = calc_optical_flow_pyr_lk(a.view(), a.view(), &pts, None, &LkParams::default()).unwrap();
    assert_eq!(out.status, [false, false, true]);
    assert_eq!(out.err[0], 0.0);
    assert!((out.next_pts[2] - pts[2]).length() < 1e-3);
}

#[test]
fn error_cases() {
    let a = texture(64, 48, 0.0, 0.0);
    let b = texture(63, 48, 0.0, 0.0);
    let p = [Vec2::new(10.0, 10.0)];
    let d = LkParams::default();
    assert!(calc_optical_flow_pyr_lk(a.view(), b.view(), &p, None, &d).is_err());
    let e = Image::<u8>::new(0, 5);
    assert!(calc_optical_flow_pyr_lk(e.view(), e.view(), &p, None, &d).is_err());
    for win in [(2, 21), (21, 20), (1, 1), (4, 5)] {
        assert!(calc_optical_flow_pyr_lk(a.view(), a.view(), &p, None, &LkParams { win_size: win, ..d }).is_err());
    }
    assert!(calc_optical_flow_pyr_lk(a.view(), a.view(), &p, None, &LkParams { max_level: -1, ..d }).is_err());
    let bad = crate::TermCriteria { max_count: Some(10), epsilon: Some(f64::NAN) };
    assert!(calc_optical_flow_pyr_lk(a.view(), a.view(), &p, None, &LkParams { criteria: bad, ..d }).is_err());
    let neg = crate::TermCriteria::new(10, -1.0);
    assert!(calc_optical_flow_pyr_lk(a.view(), a.view(), &p, None, &LkParams { criteria: neg, ..d }).is_err());
    assert!(calc_optical_flow_pyr_lk(a.view(), a.view(), &[Vec2::new(f32::NAN, 1.0)], None, &d).is_err());
    let init = LkParams { use_initial_flow: true, ..d };
    assert!(calc_optical_flow_pyr_lk(a.view(), a.view(), &p, None, &init).is_err());
    assert!(calc_optical_flow_pyr_lk(a.view(), a.view(), &p, Some(&[]), &init).is_err());
    assert!(build_optical_flow_pyramid(a.view(), (21, 21), -2, true).is_err());
    assert!(build_optical_flow_pyramid(e.view(), (21, 21), 2, true).is_err());
    let mut t = Tracker::new(d).unwrap();
    assert!(t.track(a.view(), &p).is_err()); // no first frame
    t.set_frame(a.view()).unwrap();
    assert!(t.track(b.view(), &p).is_err());
    assert!(Tracker::new(d).unwrap().with_forward_backward(f32::INFINITY).is_err());
}

fn grid(w: usize, h: usize, n: usize) -> Vec<Vec2> {
    (0..n).map(|i| Vec2::new(((i * 37) % w) as f32 + 0.3, ((i * 53) % h) as f32 + 0.6)).collect()
}

#[test]
fn wide_equals_scalar_and_parallel_equals_sequential() {
    let (dx, dy) = (1.7f32, 0.45f32);
    let a = texture(211, 157, 0.0, 0.0);
    let b = texture(211, 157, dx, dy);
    let pts = grid(211, 157, 300);
    for win in [(9, 9), (15, 11), (21, 21), (31, 31)] {
        let params = LkParams { win_size: win, ..Default::default() };
        let pa = build_optical_flow_pyramid(a.view(), win, 3, true).unwrap();
        let pb = build_optical_flow_pyramid(b.view(), win, 3, false).unwrap();
        let mut s = LkOutput::default();
        let mut f = LkOutput::default();
        calc_impl(&pa, &pb, &pts, None, &params, &mut s, SimdLevel::Scalar).unwrap();
        calc_impl(&pa, &pb, &pts, None, &params, &mut f, SimdLevel::Wide).unwrap();
        assert_eq!(s, f, "win {win:?}");
        let one =
            crate::par::with_threads(1, || calc_optical_flow_pyr_lk(a.view(), b.view(), &pts, None, &params).unwrap());
        let three =
            crate::par::with_threads(3, || calc_optical_flow_pyr_lk(a.view(), b.view(), &pts, None, &params).unwrap());
        assert_eq!(one, three, "win {win:?}");
        assert_eq!(one, f);
    }
}

#[test]
fn tracker_equals_direct_calls_and_checks_round_trip() {
    let frames: Vec<Image<u8>> = (0..4).map(|k| texture(160, 120, 0.8 * k as f32, -0.3 * k as f32)).collect();
    let pts = grid(160, 120, 50);
    let d = LkParams::default();
    let mut t = Tracker::new(d).unwrap();
    t.set_frame(frames[0].view()).unwrap();
    for k in 1..4 {
        let got = t.track(frames[k].view(), &pts).unwrap().clone();
        let want = calc_optical_flow_pyr_lk(frames[k - 1].view(), frames[k].view(), &pts, None, &d).unwrap();
        assert_eq!(got, want, "frame {k}");
    }
    // Forward-backward: a frame unrelated to the previous one breaks the round trip for most points.
    let mut t = Tracker::new(d).unwrap().with_forward_backward(0.1).unwrap();
    t.set_frame(frames[0].view()).unwrap();
    let good = t.track(frames[1].view(), &pts).unwrap().status.iter().filter(|&&s| s).count();
    let noise_img = Image::from_vec(160, 120, noise(160 * 120, 9)).unwrap();
    let bad = t.track(noise_img.view(), &pts).unwrap().status.iter().filter(|&&s| s).count();
    assert!(good > 35 && bad < good / 2, "good {good}, bad {bad}");
}

#[test]
fn tiny_images_and_extreme_points_do_not_panic() {
    // Padding wider than the image (reflect-101 applied repeatedly), 1×1 and 1×N images, far-away points.
    for (w, h) in [(1, 1), (1, 9), (9, 1), (3, 2), (5, 5)] {
        let img = Image::from_vec(w, h, noise(w * h, 4)).unwrap();
        let p = build_optical_flow_pyramid(img.view(), (31, 21), 3, true).unwrap();
        assert_eq!(p.max_level(), 0);
        let pts = [Vec2::new(0.0, 0.0), Vec2::new(1e30, -1e30), Vec2::new(-3e9, 2.0), Vec2::new(0.5, 0.5)];
        let out = calc_optical_flow_pyr_lk(img.view(), img.view(), &pts, None, &LkParams::default()).unwrap();
        assert!(!out.status[1] && !out.status[2]);
    }
}

/// A test that the window loops of module `$m` (with patch type `$patch`) equal the scalar oracle bit for bit:
/// every width 1..=MAX_WIN (every tail length, 0..=3 whole groups), heights 1..=5 and the tallest, odd strides and
/// offsets. Full-range noise (derivatives up to ±4080) makes the tail bound fail, so the serial replay runs;
/// low-contrast inputs keep it exact, so the integer tail runs.
#[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
macro_rules! loops_equal_scalar {
    ($name:ident, $m:ident, $patch:ty) => {
        #[test]
        fn $name() {
            use super::$m;
            let mut pa = Patch::default();
            let mut pz = <$patch>::default();
            for w in 1..=$m::MAX_WIN {
                for h in (1..=5).chain([$m::MAX_WIN]) {
                    for (amp, seed) in [(16i16, 0u64), (1, 5)] {
                        let stride = w + 20 + (w % 3);
                        let rows = h + 2;
                        let soft = |v: Vec<u8>| -> Vec<u8> {
                            if amp == 1 { v.iter().map(|&x| 120 + x / 32).collect() } else { v }
                        };
                        let img = soft(noise(stride * rows, (w * 31 + h) as u64 + seed));
                        let nxt = soft(noise(stride * rows, (w * 37 + h) as u64 + 1 + seed));
                        let der: Vec<i16> = noise(2 * stride * rows, (w + h) as u64 + seed)
                            .iter()
                            .zip(noise(2 * stride * rows, 77 + seed))
                            .map(|(&a, b)| (i16::from(a) - i16::from(b)) * amp)
                            .collect();
                        for (k, (a, b)) in
                            [(0.0f32, 0.0f32), (0.3, 0.7), (0.999, 0.001), (0.5, 0.5)].into_iter().enumerate()
                        {
                            let wt = window::weights(a, b);
                            let at = 1 + k;
                            let si = Src { buf: &img, stride, at };
                            let sd = Src { buf: &der, stride: 2 * stride, at: 2 * at };
                            pa.prepare(w, h);
                            pz.prepare(w, h);
                            window::extract_scalar(si, sd, wt, &mut pa, w, h);
                            let sa = window::a_sums(&pa, w, h, false);
                            let sz = $m::extract(si, sd, wt, &mut pz);
                            assert_eq!(sa.map(f32::to_bits), sz.map(f32::to_bits), "A sums {w}×{h} amp {amp}");
                            let sn = Src { buf: &nxt, stride, at: at + 1 };
                            let (b1s, b2s) = window::mismatch_scalar(sn, wt, &pa, w, h);
                            let (b1z, b2z) = $m::mismatch(sn, wt, &mut pz);
                            assert_eq!(
                                (b1s.to_bits(), b2s.to_bits()),
                                (b1z.to_bits(), b2z.to_bits()),
                                "b {w}×{h} amp {amp}"
                            );
                            assert_eq!(
                                window::abs_diff_sum(sn, wt, &pa, w, h),
                                $m::abs_diff_sum(sn, wt, &pz),
                                "err {w}×{h}"
                            );
                        }
                    }
                }
            }
        }
    };
}

#[cfg(all(target_arch = "x86_64", target_feature = "avx512bw", target_feature = "avx512vl"))]
loops_equal_scalar!(z512_loops_equal_scalar, z512, z512::Patch16);

#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    not(all(target_feature = "avx512bw", target_feature = "avx512vl"))
))]
loops_equal_scalar!(avx2_loops_equal_scalar, avx2, avx2::Patch8);

#[test]
fn scharr_segments_equal_whole_rows() {
    // Every segment [x0, x1) of rows 1..=40 wide, both implementation levels, equals the whole-row pass.
    for w in (1..=40).chain([61, 97]) {
        let h = 3;
        let buf = noise(w * h, w as u64 + 100);
        let v = ImageView::from_slice(&buf, w, h).unwrap();
        let mut whole = vec![0i16; 2 * w * h];
        scharr_band(v, SimdLevel::Scalar, 0..h, &mut whole, 2 * w, 0);
        for level in [SimdLevel::Scalar, SimdLevel::Wide] {
            for y in 0..h {
                let r = |yy: isize| v.row(crate::border::Border::Reflect101.index(yy, h).unwrap());
                for x0 in 0..w {
                    for x1 in x0 + 1..=w {
                        let mut out = vec![0i16; 2 * (x1 - x0)];
                        let (r0, r1, r2) = (r(y as isize - 1), r(y as isize), r(y as isize + 1));
                        super::sparse::segment(r0, r1, r2, x0, x1, level, &mut out);
                        assert_eq!(out, whole[y * 2 * w + 2 * x0..y * 2 * w + 2 * x1], "{w} y {y} [{x0}, {x1})");
                    }
                }
            }
        }
    }
}

#[test]
fn sparse_derivatives_give_identical_tracks() {
    // calc_optical_flow_pyr_lk builds its previous-frame derivatives only where the windows read (sparse.rs) and
    // copies level 0 only in its border frame (windows inside read the caller's image); it must equal tracking on
    // full pyramids for every window shape, near and outside the borders, on noise (where
    // any wrong derivative moves the point), and when its per-thread pyramid is reused with other points.
    for (w, h, win, seed) in [
        (211, 157, (21, 21), 1u64),
        (97, 64, (9, 13), 2),
        (130, 77, (31, 31), 3),
        (64, 300, (7, 7), 4),
        (400, 260, (21, 21), 5),
    ] {
        let a = Image::from_vec(w, h, noise(w * h, seed)).unwrap();
        let a = crate::filter::gaussian_blur(a.view(), (5, 5), 1.2, 1.2, crate::Border::Reflect101).unwrap();
        let b = Image::from_fn(w, h, |x, y| a.view().row(y.saturating_sub(2))[x.saturating_sub(1)]);
        for (k, n) in [(0usize, 40usize), (1, 200)] {
            let mut pts = grid(w, h, n);
            pts.iter_mut().for_each(|p| *p += Vec2::new(k as f32 * 3.3, k as f32 * 1.7));
            pts.extend(
                [(-12.0, 5.0), (w as f32 + 3.0, 8.0), (0.0, 0.0), (w as f32 - 0.5, h as f32 - 0.5)]
                    .map(|(x, y)| Vec2::new(x, y)),
            );
            for level in [SimdLevel::Scalar, SimdLevel::Wide] {
                let params = LkParams { win_size: win, max_level: 3, ..Default::default() };
                let pa = build_optical_flow_pyramid(a.view(), win, 3, true).unwrap();
                let pb = build_optical_flow_pyramid(b.view(), win, 3, false).unwrap();
                let mut full = LkOutput::default();
                calc_impl(&pa, &pb, &pts, None, &params, &mut full, level).unwrap();
                let (mut ps, mut pn) = (FlowPyramid::default(), FlowPyramid::default());
                ps.rebuild_for_points(a.view(), win, 3, Some(&pts)).unwrap();
                pn.rebuild_for_points(b.view(), win, 3, None).unwrap();
                let mut sparse = LkOutput::default();
                let l0 = Some((a.view(), b.view()));
                calc_core(&ps, &pn, l0, &pts, None, &params, &mut sparse, level).unwrap();
                assert_eq!(full, sparse, "{w}×{h} win {win:?} set {k}");
                if level == SimdLevel::Wide {
                    let direct = calc_optical_flow_pyr_lk(a.view(), b.view(), &pts, None, &params).unwrap();
                    assert_eq!(full, direct, "{w}×{h} win {win:?} set {k}");
                }
            }
        }
    }
}
