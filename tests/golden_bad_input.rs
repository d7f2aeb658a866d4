//! Bad input is an `Err`, never a panic: one test per rule, over every kernel the rule applies to.
//!
//! ```text
//! for rule in {empty image, mask size, stride, ksize, sigma, block size, maxCorners, non-finite, outside points}:
//!     for kernel the rule applies to: assert kernel(bad input) is Err
//! ```
//!
//! A panic fails the test as surely as an `Ok`. Where OpenCV accepts a value (sigma ≤ 0 with an explicit ksize
//! means "derive sigma from ksize"; even sepFilter2D kernels are allowed), the test does not call it bad.

use glam::Vec2;
use peregrine::kernels::features::{self, GfttParams, SubPixParams};
use peregrine::kernels::filter::{self, ScharrParams, SobelParams};
use peregrine::kernels::hist::equalize_hist;
use peregrine::kernels::{Border, Error, Image, ImageView, TermCriteria};

fn img_u8(w: usize, h: usize) -> Image<u8> {
    Image::from_fn(w, h, |x, y| ((x * 37 + y * 91) % 251) as u8)
}
fn img_f32(w: usize, h: usize) -> Image<f32> {
    Image::from_fn(w, h, |x, y| ((x * 37 + y * 91) % 251) as f32 / 255.0)
}

/// Asserts an `Err`, naming the call that wrongly succeeded.
fn err<T>(what: &str, r: Result<T, Error>) -> Error {
    match r {
        Ok(_) => panic!("{what}: returned Ok on bad input"),
        Err(e) => {
            assert!(!e.to_string().is_empty(), "{what}: empty error message");
            e
        }
    }
}

#[test]
fn empty_image_is_refused() {
    let (e8, ef) = (Image::<u8>::new(0, 5), Image::<f32>::new(7, 0));
    let (v8, vf) = (e8.view(), ef.view());
    let mut checks: Vec<(&str, Error)> = vec![
        ("equalize_hist", err("equalize_hist", equalize_hist(v8))),
        (
            "gaussian_blur u8",
            err(
                "gaussian_blur u8",
                filter::gaussian_blur(v8, (3, 3), 0.0, 0.0, Border::Reflect101),
            ),
        ),
        (
            "gaussian_blur f32",
            err(
                "gaussian_blur f32",
                filter::gaussian_blur(vf, (3, 3), 0.0, 0.0, Border::Reflect101),
            ),
        ),
        (
            "sep_filter_2d",
            err(
                "sep_filter_2d",
                filter::sep_filter_2d(vf, &[1.0], &[1.0], 0.0, Border::Reflect101),
            ),
        ),
        (
            "box_filter",
            err(
                "box_filter",
                filter::box_filter(vf, (3, 3), true, Border::Reflect101),
            ),
        ),
        (
            "sobel_i16",
            err("sobel_i16", filter::sobel_i16(v8, &SobelParams::default())),
        ),
        (
            "sobel_f32",
            err("sobel_f32", filter::sobel_f32(vf, &SobelParams::default())),
        ),
        (
            "scharr_i16",
            err(
                "scharr_i16",
                filter::scharr_i16(v8, &ScharrParams::default()),
            ),
        ),
        (
            "scharr_f32",
            err(
                "scharr_f32",
                filter::scharr_f32(v8, &ScharrParams::default()),
            ),
        ),
        (
            "corner_harris",
            err(
                "corner_harris",
                features::corner_harris(v8, 3, 3, 0.04, Border::Reflect101),
            ),
        ),
        (
            "corner_min_eigen_val",
            err(
                "corner_min_eigen_val",
                features::corner_min_eigen_val(vf, 3, 3, Border::Reflect101),
            ),
        ),
        (
            "good_features_to_track",
            err(
                "gftt",
                features::good_features_to_track(v8, None, &GfttParams::default()),
            ),
        ),
    ];
    let mut pts = vec![Vec2::new(0.0, 0.0)];
    checks.push((
        "corner_sub_pix",
        err(
            "corner_sub_pix",
            features::corner_sub_pix(v8, &mut pts, &SubPixParams::default()),
        ),
    ));
    for (what, e) in checks.drain(..) {
        assert!(
            matches!(e, Error::EmptyImage { .. } | Error::ImageTooSmall { .. }),
            "{what}: expected EmptyImage, got {e:?}"
        );
    }
}

#[test]
fn mask_of_another_size_is_refused() {
    let img = img_u8(40, 30);
    let mask = Image::filled(30, 40, 255u8);
    let e = err(
        "gftt mask",
        features::good_features_to_track(img.view(), Some(mask.view()), &GfttParams::default()),
    );
    assert!(
        matches!(e, Error::SizeMismatch { .. }),
        "expected SizeMismatch, got {e:?}"
    );
    let resp = img_f32(40, 30);
    err(
        "select_corners mask",
        features::select_corners(resp.view(), Some(mask.view()), &GfttParams::default()),
    );
}

#[test]
fn stride_smaller_than_width_is_refused() {
    let buf = vec![0u8; 64];
    let e = err("ImageView::new", ImageView::new(&buf, 9, 4, 8));
    assert!(
        matches!(e, Error::StrideTooSmall { .. }),
        "expected StrideTooSmall, got {e:?}"
    );
    err(
        "ImageView::new (buffer too short)",
        ImageView::new(&buf, 8, 9, 8),
    );
}

#[test]
fn even_or_zero_kernel_size_is_refused() {
    let (a, f) = (img_u8(32, 24), img_f32(32, 24));
    let r101 = Border::Reflect101;
    err(
        "gaussian_blur ksize (4, 4)",
        filter::gaussian_blur(a.view(), (4, 4), 1.0, 1.0, r101),
    );
    err(
        "gaussian_blur ksize (3, 6)",
        filter::gaussian_blur(f.view(), (3, 6), 1.0, 1.0, r101),
    );
    err(
        "gaussian_blur ksize (0, 0), sigma 0",
        filter::gaussian_blur(a.view(), (0, 0), 0.0, 0.0, r101),
    );
    err("gaussian_kernel ksize 0", filter::gaussian_kernel(0, 1.0));
    err(
        "box_filter ksize (0, 3)",
        filter::box_filter(f.view(), (0, 3), true, r101),
    );
    err(
        "sep_filter_2d empty kernel",
        filter::sep_filter_2d(f.view(), &[], &[1.0], 0.0, r101),
    );
    for ksize in [0, 2, 4, -3, 33] {
        let p = SobelParams {
            ksize,
            ..Default::default()
        };
        err(
            &format!("sobel_i16 ksize {ksize}"),
            filter::sobel_i16(a.view(), &p),
        );
        err(
            &format!("sobel_f32 ksize {ksize}"),
            filter::sobel_f32(f.view(), &p),
        );
        err(
            &format!("deriv_kernels ksize {ksize}"),
            filter::deriv_kernels(1, 0, ksize, false),
        );
    }
    for ksize in [0, 2, 4] {
        err(
            &format!("corner_harris ksize {ksize}"),
            features::corner_harris(a.view(), 3, ksize, 0.04, r101),
        );
        err(
            &format!("corner_min_eigen_val ksize {ksize}"),
            features::corner_min_eigen_val(a.view(), 3, ksize, r101),
        );
    }
    let g = GfttParams {
        gradient_size: 4,
        ..Default::default()
    };
    err(
        "gftt gradient_size 4",
        features::good_features_to_track(a.view(), None, &g),
    );
    // Derivative orders the aperture cannot give (OpenCV asserts these).
    let p = SobelParams {
        dx: 0,
        dy: 0,
        ..Default::default()
    };
    err("sobel dx = dy = 0", filter::sobel_i16(a.view(), &p));
    let p = SobelParams {
        dx: 3,
        dy: 0,
        ksize: 3,
        ..Default::default()
    };
    err("sobel dx 3 with ksize 3", filter::sobel_i16(a.view(), &p));
    let p = ScharrParams {
        dx: 1,
        dy: 1,
        ..Default::default()
    };
    err("scharr dx + dy = 2", filter::scharr_i16(a.view(), &p));
}

#[test]
fn negative_sigma_without_a_kernel_size_is_refused() {
    // sigma <= 0 with an explicit ksize is valid in OpenCV (sigma is derived from ksize); with ksize 0 there
    // is nothing to derive the size from.
    let (a, f) = (img_u8(32, 24), img_f32(32, 24));
    err(
        "gaussian_blur u8 (0,0) sigma -1",
        filter::gaussian_blur(a.view(), (0, 0), -1.0, -1.0, Border::Reflect101),
    );
    err(
        "gaussian_blur f32 (0,0) sigma -2",
        filter::gaussian_blur(f.view(), (0, 0), -2.0, 0.0, Border::Reflect101),
    );
    err(
        "gaussian_blur (0,5) sigma_x -1",
        filter::gaussian_blur(a.view(), (0, 5), -1.0, 1.0, Border::Reflect101),
    );
}

#[test]
fn block_size_zero_is_refused() {
    let a = img_u8(32, 24);
    err(
        "corner_harris block 0",
        features::corner_harris(a.view(), 0, 3, 0.04, Border::Reflect101),
    );
    err(
        "corner_min_eigen_val block 0",
        features::corner_min_eigen_val(a.view(), 0, 3, Border::Reflect101),
    );
    let g = GfttParams {
        block_size: 0,
        ..Default::default()
    };
    err(
        "gftt block_size 0",
        features::good_features_to_track(a.view(), None, &g),
    );
}

#[test]
fn negative_max_corners_and_bad_selection_parameters_are_refused() {
    let a = img_u8(32, 24);
    let gftt = |p: GfttParams| features::good_features_to_track(a.view(), None, &p);
    err(
        "gftt max_corners -1",
        gftt(GfttParams {
            max_corners: -1,
            ..Default::default()
        }),
    );
    err(
        "gftt quality_level 0",
        gftt(GfttParams {
            quality_level: 0.0,
            ..Default::default()
        }),
    );
    err(
        "gftt min_distance -1",
        gftt(GfttParams {
            min_distance: -1.0,
            ..Default::default()
        }),
    );
    let resp = img_f32(32, 24);
    let p = GfttParams {
        max_corners: -5,
        ..Default::default()
    };
    err(
        "select_corners max_corners -5",
        features::select_corners(resp.view(), None, &p),
    );
}

#[test]
fn non_finite_parameters_are_refused() {
    let (a, f) = (img_u8(32, 24), img_f32(32, 24));
    let r101 = Border::Reflect101;
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        err(
            "gaussian_blur sigma_x",
            filter::gaussian_blur(a.view(), (5, 5), bad, 1.0, r101),
        );
        err(
            "gaussian_blur sigma_y",
            filter::gaussian_blur(f.view(), (5, 5), 1.0, bad, r101),
        );
        err("gaussian_kernel sigma", filter::gaussian_kernel(5, bad));
        err(
            "sobel scale",
            filter::sobel_i16(
                a.view(),
                &SobelParams {
                    scale: bad,
                    ..Default::default()
                },
            ),
        );
        err(
            "sobel delta",
            filter::sobel_f32(
                f.view(),
                &SobelParams {
                    delta: bad,
                    ..Default::default()
                },
            ),
        );
        err(
            "scharr scale",
            filter::scharr_f32(
                a.view(),
                &ScharrParams {
                    scale: bad,
                    ..Default::default()
                },
            ),
        );
        err(
            "corner_harris k",
            features::corner_harris(a.view(), 3, 3, bad, r101),
        );
        let g = |p: GfttParams| features::good_features_to_track(a.view(), None, &p);
        err(
            "gftt quality_level",
            g(GfttParams {
                quality_level: bad,
                ..Default::default()
            }),
        );
        err(
            "gftt min_distance",
            g(GfttParams {
                min_distance: bad,
                ..Default::default()
            }),
        );
        err(
            "gftt k",
            g(GfttParams {
                use_harris: true,
                k: bad,
                ..Default::default()
            }),
        );
        err(
            "border value",
            filter::gaussian_blur(a.view(), (3, 3), 0.0, 0.0, Border::Constant(bad)),
        );
        let mut pts = vec![Vec2::new(16.0, 12.0)];
        let sp = SubPixParams {
            criteria: TermCriteria {
                max_count: Some(30),
                epsilon: Some(bad),
            },
            ..Default::default()
        };
        err(
            "corner_sub_pix epsilon",
            features::corner_sub_pix(a.view(), &mut pts, &sp),
        );
    }
    for bad in [f32::NAN, f32::INFINITY] {
        err(
            "sep_filter_2d delta",
            filter::sep_filter_2d(f.view(), &[1.0], &[1.0], bad, r101),
        );
        err(
            "sep_filter_2d kernel",
            filter::sep_filter_2d(f.view(), &[0.25, bad, 0.25], &[1.0], 0.0, r101),
        );
        let mut pts = vec![Vec2::new(bad, 12.0)];
        err(
            "corner_sub_pix NaN corner",
            features::corner_sub_pix(a.view(), &mut pts, &SubPixParams::default()),
        );
    }
}

#[test]
fn corners_outside_the_image_are_refused_by_sub_pixel_refinement() {
    let a = img_u8(40, 30);
    let p = SubPixParams::default();
    for bad in [
        Vec2::new(-0.5, 10.0),
        Vec2::new(40.0, 10.0),
        Vec2::new(10.0, 30.5),
        Vec2::new(10.0, -3.0),
    ] {
        let mut pts = vec![Vec2::new(20.0, 15.0), bad];
        let e = err(
            &format!("corner_sub_pix {bad}"),
            features::corner_sub_pix(a.view(), &mut pts, &p),
        );
        assert!(
            matches!(e, Error::PointOutside { index: 1, .. }),
            "expected PointOutside for point 1, got {e:?}"
        );
    }
    // The window must fit: OpenCV requires cols >= 2·win + 5 and rows >= 2·win + 5, and a window of at least 1.
    let small = img_u8(14, 14);
    let mut pts = vec![Vec2::new(7.0, 7.0)];
    err(
        "corner_sub_pix window larger than image",
        features::corner_sub_pix(small.view(), &mut pts, &p),
    );
    let p0 = SubPixParams {
        win_size: (0, 5),
        ..Default::default()
    };
    err(
        "corner_sub_pix win 0",
        features::corner_sub_pix(a.view(), &mut pts, &p0),
    );
}
