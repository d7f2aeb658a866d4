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

/// Collects the calls that broke the rule (returned `Ok` or panicked), so that one kernel does not hide another.
#[derive(Default)]
struct Log(Vec<String>);

impl Log {
    fn finish(self, rule: &str) {
        assert!(self.0.is_empty(), "{rule}: {} call(s) broke the rule:\n{}", self.0.len(), self.0.join("\n"));
    }
}

/// Runs `$e` (a `Result`), records an `Ok` or a panic as a failure; gives `Some(error)` when it returned `Err`.
macro_rules! err {
    ($log:expr, $what:expr, $e:expr) => {{
        let what: String = $what.to_string();
        let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| $e));
        match r {
            Ok(Ok(_)) => {
                $log.0.push(format!("{what}: returned Ok on bad input"));
                None
            }
            Ok(Err(e)) => Some(e),
            Err(p) => {
                let msg = p
                    .downcast_ref::<&str>()
                    .map(|s| s.to_string())
                    .or_else(|| p.downcast_ref::<String>().cloned())
                    .unwrap_or_default();
                $log.0.push(format!("{what}: panicked ({msg})"));
                None
            }
        }
    }};
}

#[test]
fn empty_image_is_refused() {
    let mut log = Log::default();
    let (e8, ef) = (Image::<u8>::new(0, 5), Image::<f32>::new(7, 0));
    let (v8, vf) = (e8.view(), ef.view());
    let r101 = Border::Reflect101;
    let mut pts = vec![Vec2::new(0.0, 0.0)];
    let sp = SubPixParams::default();
    let got = [
        ("equalize_hist", err!(log, "equalize_hist", equalize_hist(v8))),
        ("gaussian_blur u8", err!(log, "gaussian_blur u8", filter::gaussian_blur(v8, (3, 3), 0.0, 0.0, r101))),
        ("gaussian_blur f32", err!(log, "gaussian_blur f32", filter::gaussian_blur(vf, (3, 3), 0.0, 0.0, r101))),
        ("sep_filter_2d", err!(log, "sep_filter_2d", filter::sep_filter_2d(vf, &[1.0], &[1.0], 0.0, r101))),
        ("box_filter", err!(log, "box_filter", filter::box_filter(vf, (3, 3), true, r101))),
        ("sobel_i16", err!(log, "sobel_i16", filter::sobel_i16(v8, &SobelParams::default()))),
        ("sobel_f32", err!(log, "sobel_f32", filter::sobel_f32(vf, &SobelParams::default()))),
        ("scharr_i16", err!(log, "scharr_i16", filter::scharr_i16(v8, &ScharrParams::default()))),
        ("scharr_f32", err!(log, "scharr_f32", filter::scharr_f32(v8, &ScharrParams::default()))),
        ("corner_harris", err!(log, "corner_harris", features::corner_harris(v8, 3, 3, 0.04, r101))),
        ("corner_min_eigen_val", err!(log, "corner_min_eigen_val", features::corner_min_eigen_val(vf, 3, 3, r101))),
        ("gftt", err!(log, "gftt", features::good_features_to_track(v8, None, &GfttParams::default()))),
        ("corner_sub_pix", err!(log, "corner_sub_pix", features::corner_sub_pix(v8, &mut pts, &sp))),
    ];
    for (what, e) in got {
        if let Some(e) = e
            && !matches!(e, Error::EmptyImage { .. } | Error::ImageTooSmall { .. })
        {
            log.0.push(format!("{what}: expected EmptyImage, got {e:?}"));
        }
    }
    log.finish("empty image");
}

#[test]
fn mask_of_another_size_is_refused() {
    let mut log = Log::default();
    let img = img_u8(40, 30);
    let mask = Image::filled(30, 40, 255u8);
    let gp = GfttParams::default();
    let e = err!(log, "gftt mask", features::good_features_to_track(img.view(), Some(mask.view()), &gp));
    if let Some(e) = e
        && !matches!(e, Error::SizeMismatch { .. })
    {
        log.0.push(format!("gftt mask: expected SizeMismatch, got {e:?}"));
    }
    let resp = img_f32(40, 30);
    err!(log, "select_corners mask", features::select_corners(resp.view(), Some(mask.view()), &gp));
    log.finish("mask size");
}

#[test]
fn stride_smaller_than_width_is_refused() {
    let mut log = Log::default();
    let buf = vec![0u8; 64];
    if let Some(e) = err!(log, "ImageView::new", ImageView::new(&buf, 9, 4, 8))
        && !matches!(e, Error::StrideTooSmall { .. })
    {
        log.0.push(format!("ImageView::new: expected StrideTooSmall, got {e:?}"));
    }
    err!(log, "ImageView::new (buffer too short)", ImageView::new(&buf, 8, 9, 8));
    log.finish("stride");
}

#[test]
fn even_or_zero_kernel_size_is_refused() {
    let mut log = Log::default();
    let (a, f) = (img_u8(32, 24), img_f32(32, 24));
    let r101 = Border::Reflect101;
    err!(log, "gaussian_blur ksize (4, 4)", filter::gaussian_blur(a.view(), (4, 4), 1.0, 1.0, r101));
    err!(log, "gaussian_blur ksize (3, 6)", filter::gaussian_blur(f.view(), (3, 6), 1.0, 1.0, r101));
    err!(log, "gaussian_blur ksize (0, 0), sigma 0", filter::gaussian_blur(a.view(), (0, 0), 0.0, 0.0, r101));
    err!(log, "gaussian_kernel ksize 0", filter::gaussian_kernel(0, 1.0));
    err!(log, "box_filter ksize (0, 3)", filter::box_filter(f.view(), (0, 3), true, r101));
    err!(log, "sep_filter_2d empty kernel", filter::sep_filter_2d(f.view(), &[], &[1.0], 0.0, r101));
    for ksize in [0, 2, 4, -3, 33] {
        let p = SobelParams { ksize, ..Default::default() };
        err!(log, format!("sobel_i16 ksize {ksize}"), filter::sobel_i16(a.view(), &p));
        err!(log, format!("sobel_f32 ksize {ksize}"), filter::sobel_f32(f.view(), &p));
        err!(log, format!("deriv_kernels ksize {ksize}"), filter::deriv_kernels(1, 0, ksize, false));
    }
    for ksize in [0, 2, 4] {
        err!(log, format!("corner_harris ksize {ksize}"), features::corner_harris(a.view(), 3, ksize, 0.04, r101));
        err!(
            log,
            format!("corner_min_eigen_val ksize {ksize}"),
            features::corner_min_eigen_val(a.view(), 3, ksize, r101)
        );
    }
    let g = GfttParams { gradient_size: 4, ..Default::default() };
    err!(log, "gftt gradient_size 4", features::good_features_to_track(a.view(), None, &g));
    // Derivative orders the aperture cannot give (OpenCV asserts these).
    let p = SobelParams { dx: 0, dy: 0, ..Default::default() };
    err!(log, "sobel dx = dy = 0", filter::sobel_i16(a.view(), &p));
    let p = SobelParams { dx: 3, dy: 0, ksize: 3, ..Default::default() };
    err!(log, "sobel dx 3 with ksize 3", filter::sobel_i16(a.view(), &p));
    let p = ScharrParams { dx: 1, dy: 1, ..Default::default() };
    err!(log, "scharr dx + dy = 2", filter::scharr_i16(a.view(), &p));
    log.finish("kernel size");
}

#[test]
fn negative_sigma_without_a_kernel_size_is_refused() {
    // sigma <= 0 with an explicit ksize is valid in OpenCV (sigma is derived from ksize); with ksize 0 there
    // is nothing to derive the size from.
    let mut log = Log::default();
    let (a, f) = (img_u8(32, 24), img_f32(32, 24));
    let r101 = Border::Reflect101;
    err!(log, "gaussian_blur u8 (0,0) sigma -1", filter::gaussian_blur(a.view(), (0, 0), -1.0, -1.0, r101));
    err!(log, "gaussian_blur f32 (0,0) sigma -2", filter::gaussian_blur(f.view(), (0, 0), -2.0, 0.0, r101));
    err!(log, "gaussian_blur (0,5) sigma_x -1", filter::gaussian_blur(a.view(), (0, 5), -1.0, 1.0, r101));
    log.finish("negative sigma");
}

#[test]
fn block_size_zero_is_refused() {
    let mut log = Log::default();
    let a = img_u8(32, 24);
    let r101 = Border::Reflect101;
    err!(log, "corner_harris block 0", features::corner_harris(a.view(), 0, 3, 0.04, r101));
    err!(log, "corner_min_eigen_val block 0", features::corner_min_eigen_val(a.view(), 0, 3, r101));
    let g = GfttParams { block_size: 0, ..Default::default() };
    err!(log, "gftt block_size 0", features::good_features_to_track(a.view(), None, &g));
    log.finish("block size");
}

#[test]
fn negative_max_corners_and_bad_selection_parameters_are_refused() {
    let mut log = Log::default();
    let a = img_u8(32, 24);
    let gftt = |p: GfttParams| features::good_features_to_track(a.view(), None, &p);
    err!(log, "gftt max_corners -1", gftt(GfttParams { max_corners: -1, ..Default::default() }));
    err!(log, "gftt quality_level 0", gftt(GfttParams { quality_level: 0.0, ..Default::default() }));
    err!(log, "gftt min_distance -1", gftt(GfttParams { min_distance: -1.0, ..Default::default() }));
    let resp = img_f32(32, 24);
    let p = GfttParams { max_corners: -5, ..Default::default() };
    err!(log, "select_corners max_corners -5", features::select_corners(resp.view(), None, &p));
    log.finish("maxCorners");
}

#[test]
fn non_finite_parameters_are_refused() {
    let mut log = Log::default();
    let (a, f) = (img_u8(32, 24), img_f32(32, 24));
    let r101 = Border::Reflect101;
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        err!(log, format!("gaussian_blur sigma_x {bad}"), filter::gaussian_blur(a.view(), (5, 5), bad, 1.0, r101));
        err!(log, format!("gaussian_blur sigma_y {bad}"), filter::gaussian_blur(f.view(), (5, 5), 1.0, bad, r101));
        err!(log, format!("gaussian_kernel sigma {bad}"), filter::gaussian_kernel(5, bad));
        let sp = SobelParams { scale: bad, ..Default::default() };
        err!(log, format!("sobel scale {bad}"), filter::sobel_i16(a.view(), &sp));
        let sp = SobelParams { delta: bad, ..Default::default() };
        err!(log, format!("sobel delta {bad}"), filter::sobel_f32(f.view(), &sp));
        let cp = ScharrParams { scale: bad, ..Default::default() };
        err!(log, format!("scharr scale {bad}"), filter::scharr_f32(a.view(), &cp));
        err!(log, format!("corner_harris k {bad}"), features::corner_harris(a.view(), 3, 3, bad, r101));
        let g = |p: GfttParams| features::good_features_to_track(a.view(), None, &p);
        err!(log, format!("gftt quality_level {bad}"), g(GfttParams { quality_level: bad, ..Default::default() }));
        err!(log, format!("gftt min_distance {bad}"), g(GfttParams { min_distance: bad, ..Default::default() }));
        err!(log, format!("gftt k {bad}"), g(GfttParams { use_harris: true, k: bad, ..Default::default() }));
        let cb = Border::Constant(bad);
        err!(log, format!("gaussian_blur border value {bad}"), filter::gaussian_blur(a.view(), (3, 3), 0.0, 0.0, cb));
        let mut pts = vec![Vec2::new(16.0, 12.0)];
        let crit = TermCriteria { max_count: Some(30), epsilon: Some(bad) };
        let sp = SubPixParams { criteria: crit, ..Default::default() };
        err!(log, format!("corner_sub_pix epsilon {bad}"), features::corner_sub_pix(a.view(), &mut pts, &sp));
    }
    for bad in [f32::NAN, f32::INFINITY] {
        err!(log, format!("sep_filter_2d delta {bad}"), filter::sep_filter_2d(f.view(), &[1.0], &[1.0], bad, r101));
        let k = [0.25, bad, 0.25];
        err!(log, format!("sep_filter_2d kernel {bad}"), filter::sep_filter_2d(f.view(), &k, &[1.0], 0.0, r101));
        let mut pts = vec![Vec2::new(bad, 12.0)];
        let sp = SubPixParams::default();
        err!(log, format!("corner_sub_pix corner x {bad}"), features::corner_sub_pix(a.view(), &mut pts, &sp));
    }
    log.finish("non-finite parameters");
}

#[test]
fn corners_outside_the_image_are_refused_by_sub_pixel_refinement() {
    let mut log = Log::default();
    let a = img_u8(40, 30);
    let p = SubPixParams::default();
    for bad in [Vec2::new(-0.5, 10.0), Vec2::new(40.0, 10.0), Vec2::new(10.0, 30.5), Vec2::new(10.0, -3.0)] {
        let mut pts = vec![Vec2::new(20.0, 15.0), bad];
        if let Some(e) = err!(log, format!("corner_sub_pix {bad}"), features::corner_sub_pix(a.view(), &mut pts, &p))
            && !matches!(e, Error::PointOutside { index: 1, .. })
        {
            log.0.push(format!("corner_sub_pix {bad}: expected PointOutside for point 1, got {e:?}"));
        }
    }
    // The window must fit: OpenCV requires cols >= 2·win + 5 and rows >= 2·win + 5, and a window of at least 1.
    let small = img_u8(14, 14);
    let mut pts = vec![Vec2::new(7.0, 7.0)];
    err!(log, "corner_sub_pix window larger than image", features::corner_sub_pix(small.view(), &mut pts, &p));
    let p0 = SubPixParams { win_size: (0, 5), ..Default::default() };
    err!(log, "corner_sub_pix win 0", features::corner_sub_pix(a.view(), &mut pts, &p0));
    log.finish("corners outside");
}
