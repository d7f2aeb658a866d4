//! The bench kernel table: one entry per timed kernel, shared by `peregrine bench` and the criterion benches
//! (which include this file with `#[path]`).
//!
//! ```text
//! entry = (name, family, prepare)
//! prepare(grey bench image) -> runner      // untimed: converts the input, finds corners to refine, ...
//! runner() -> Duration                      // one call, timing only the kernel itself
//! ```
//! Adding a kernel to the bench is adding one entry to [`KERNELS`]. Each runner calls the library the way a user
//! would: the kernels return a new image, so the output allocation is inside the timed region (OpenCV's Python
//! binding allocates its output inside the call too). Dropping the output happens after the clock stops.
//! The names and parameters match `benches/compare_opencv.py`, which times the same calls with cv2.

use std::time::{Duration, Instant};

use peregrine::kernels::TermCriteria;
use peregrine::kernels::features::{
    GfttParams, SubPixParams, corner_harris, corner_min_eigen_val, corner_sub_pix, good_features_to_track,
};
use peregrine::kernels::filter::{ScharrParams, SobelParams, gaussian_blur, scharr_i16, sobel_i16};
use peregrine::kernels::flow::{LkParams, build_optical_flow_pyramid, calc_optical_flow_pyr_lk};
use peregrine::kernels::hist::equalize_hist;
use peregrine::kernels::pyramid::pyr_down;
use peregrine::kernels::sift::{Sift, SiftParams};
use peregrine::{Border, Image, Result};

/// Which criterion bench file times a kernel.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// Histogram, blur and derivative filters (`benches/filters.rs`).
    Filters,
    /// Corner responses, selection and refinement (`benches/corners.rs`).
    Corners,
    /// Pyramids and Lucas-Kanade tracking (`benches/flow.rs`).
    Flow,
    /// SIFT detection and description (`benches/sift.rs`).
    Sift,
}

/// One timed call, returning the time it took.
pub type Runner = Box<dyn FnMut() -> Result<Duration> + Send>;

/// A bench kernel: its stable name, its family and how to set it up on a grey image.
pub struct KernelSpec {
    /// Stable name printed in the bench JSON (`"kernel"`).
    pub name: &'static str,
    /// What the entry times, in OpenCV's terms (shown by `peregrine bench --list`).
    pub what: &'static str,
    /// The criterion bench file that covers it.
    pub family: Family,
    /// Builds the runner from the grey bench image; the work done here is not timed.
    pub prepare: fn(&Image<u8>) -> Result<Runner>,
}

/// Times `f`, keeping its result alive until the clock has stopped.
fn timed<R>(f: impl FnOnce() -> Result<R>) -> Result<Duration> {
    let t = Instant::now();
    let r = f()?;
    let d = t.elapsed();
    std::hint::black_box(&r);
    drop(r);
    Ok(d)
}

/// GFTT parameters of the bench: 500 corners, quality 0.01, min distance 7, min-eigenvalue, block 3, Sobel 3.
pub fn bench_gftt_params() -> GfttParams {
    GfttParams { max_corners: 500, quality_level: 0.01, min_distance: 7.0, ..GfttParams::default() }
}

/// cornerSubPix parameters of the bench: half-window (5, 5), no zero zone, 30 iterations / 0.01.
pub fn bench_subpix_params() -> SubPixParams {
    SubPixParams { win_size: (5, 5), zero_zone: (-1, -1), criteria: TermCriteria::new(30, 0.01) }
}

/// `img` translated by (+2.5, +1.5) px with bilinear interpolation, as `cv2.warpAffine(img, [[1, 0, 2.5], [0, 1, 1.5]],
/// INTER_LINEAR)` with its default constant-0 border: every output pixel is the mean of four source pixels (OpenCV's
/// 15-bit weights are 8192 each, so `(a + b + c + d + 2) >> 2`), a source pixel outside the image reading 0.
/// Measured against cv2 5.1 on the bench image: equal but for 12% of pixels (sums ≡ 2 mod 4, where cv2's SIMD path
/// sometimes rounds down), which differ by 1 grey level; the motion and the timing are the same.
pub fn shifted_2_5_1_5(img: &Image<u8>) -> Image<u8> {
    let (w, h) = img.size();
    let at = |x: isize, y: isize| -> u32 {
        if x < 0 || y < 0 || x >= w as isize || y >= h as isize {
            0
        } else {
            u32::from(img.row(y as usize)[x as usize])
        }
    };
    Image::from_fn(w, h, |x, y| {
        let (x0, y0) = (x as isize - 3, y as isize - 2);
        ((at(x0, y0) + at(x0 + 1, y0) + at(x0, y0 + 1) + at(x0 + 1, y0 + 1) + 2) >> 2) as u8
    })
}

/// LK parameters of the bench: window 21×21, max level 3, OpenCV's other defaults.
pub fn bench_lk_params() -> LkParams {
    LkParams { win_size: (21, 21), max_level: 3, ..LkParams::default() }
}

/// Every bench kernel, in the order `peregrine bench` runs them.
pub const KERNELS: &[KernelSpec] = &[
    KernelSpec {
        name: "equalize_hist",
        what: "equalizeHist(u8)",
        family: Family::Filters,
        prepare: |img| {
            let img = img.clone();
            Ok(Box::new(move || timed(|| equalize_hist(img.view()))))
        },
    },
    KernelSpec {
        name: "gaussian_blur_u8_5x5",
        what: "GaussianBlur(u8, (5,5), 0)",
        family: Family::Filters,
        prepare: |img| {
            let img = img.clone();
            Ok(Box::new(move || timed(|| gaussian_blur(img.view(), (5, 5), 0.0, 0.0, Border::Reflect101))))
        },
    },
    KernelSpec {
        name: "gaussian_blur_u8_sigma1.6",
        what: "GaussianBlur(u8, (0,0), 1.6)  (ksize 11)",
        family: Family::Filters,
        prepare: |img| {
            let img = img.clone();
            Ok(Box::new(move || timed(|| gaussian_blur(img.view(), (0, 0), 1.6, 0.0, Border::Reflect101))))
        },
    },
    KernelSpec {
        name: "gaussian_blur_f32_5x5",
        what: "GaussianBlur(f32 in 0..255, (5,5), 0)",
        family: Family::Filters,
        prepare: |img| {
            let img = img.map(f32::from);
            Ok(Box::new(move || timed(|| gaussian_blur(img.view(), (5, 5), 0.0, 0.0, Border::Reflect101))))
        },
    },
    KernelSpec {
        name: "sobel_dx_i16",
        what: "Sobel(u8, CV_16S, 1, 0, ksize=3)",
        family: Family::Filters,
        prepare: |img| {
            let img = img.clone();
            let p = SobelParams::default();
            Ok(Box::new(move || timed(|| sobel_i16(img.view(), &p))))
        },
    },
    KernelSpec {
        name: "scharr_dx_i16",
        what: "Scharr(u8, CV_16S, 1, 0)",
        family: Family::Filters,
        prepare: |img| {
            let img = img.clone();
            let p = ScharrParams::default();
            Ok(Box::new(move || timed(|| scharr_i16(img.view(), &p))))
        },
    },
    KernelSpec {
        name: "corner_harris",
        what: "cornerHarris(u8, 3, 3, 0.04)",
        family: Family::Corners,
        prepare: |img| {
            let img = img.clone();
            Ok(Box::new(move || timed(|| corner_harris(img.view(), 3, 3, 0.04, Border::Reflect101))))
        },
    },
    KernelSpec {
        name: "corner_min_eigen_val",
        what: "cornerMinEigenVal(u8, 3, ksize=3)",
        family: Family::Corners,
        prepare: |img| {
            let img = img.clone();
            Ok(Box::new(move || timed(|| corner_min_eigen_val(img.view(), 3, 3, Border::Reflect101))))
        },
    },
    KernelSpec {
        name: "good_features_to_track",
        what: "goodFeaturesToTrack(u8, 500, 0.01, 7)  (min-eig, block 3)",
        family: Family::Corners,
        prepare: |img| {
            let img = img.clone();
            let p = bench_gftt_params();
            Ok(Box::new(move || timed(|| good_features_to_track(img.view(), None, &p))))
        },
    },
    KernelSpec {
        name: "corner_sub_pix",
        what: "cornerSubPix(u8, the 500 GFTT corners, (5,5), (-1,-1), (30, 0.01))  (refinement only)",
        family: Family::Corners,
        prepare: |img| {
            let img = img.clone();
            let start: Vec<glam::Vec2> = good_features_to_track(img.view(), None, &bench_gftt_params())?
                .iter()
                .map(|c| glam::Vec2::new(c.x, c.y))
                .collect();
            let mut pts = start.clone();
            let p = bench_subpix_params();
            Ok(Box::new(move || {
                // Reset to the integer corners outside the clock, so each run refines the same input.
                pts.copy_from_slice(&start);
                timed(|| corner_sub_pix(img.view(), &mut pts, &p))
            }))
        },
    },
    KernelSpec {
        name: "pyr_down_u8",
        what: "pyrDown(u8)",
        family: Family::Flow,
        prepare: |img| {
            let img = img.clone();
            Ok(Box::new(move || timed(|| pyr_down(img.view()))))
        },
    },
    KernelSpec {
        name: "build_optical_flow_pyramid",
        what: "buildOpticalFlowPyramid(u8, (21,21), 3)  (with derivatives)",
        family: Family::Flow,
        prepare: |img| {
            let img = img.clone();
            Ok(Box::new(move || timed(|| build_optical_flow_pyramid(img.view(), (21, 21), 3, true))))
        },
    },
    KernelSpec {
        name: "calc_optical_flow_pyr_lk",
        what: "calcOpticalFlowPyrLK(img, img shifted (2.5,1.5), the 500 GFTT corners, (21,21), 3)  (pyramids inside)",
        family: Family::Flow,
        prepare: |img| {
            let prev = img.clone();
            let next = shifted_2_5_1_5(img);
            let pts: Vec<glam::Vec2> = good_features_to_track(img.view(), None, &bench_gftt_params())?
                .iter()
                .map(|c| glam::Vec2::new(c.x, c.y))
                .collect();
            let p = bench_lk_params();
            Ok(Box::new(move || timed(|| calc_optical_flow_pyr_lk(prev.view(), next.view(), &pts, None, &p))))
        },
    },
    KernelSpec {
        name: "sift_detect_and_compute",
        what: "SIFT_create().detectAndCompute(u8, None)  (defaults, float descriptors)",
        family: Family::Sift,
        prepare: |img| {
            let img = img.clone();
            let sift = Sift::new(SiftParams::default())?;
            Ok(Box::new(move || timed(|| sift.detect_and_compute(img.view(), None))))
        },
    },
];

/// Looks a kernel up by name.
pub fn find(name: &str) -> Option<&'static KernelSpec> {
    KERNELS.iter().find(|k| k.name == name)
}
