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
use peregrine::kernels::geometry::{
    Camera, Distortion, PnpParams, RansacParams, project_points, solve_pnp, solve_pnp_ransac,
};
use peregrine::kernels::hist::equalize_hist;
use peregrine::kernels::matching::BfMatcher;
use peregrine::kernels::pyramid::pyr_down;
use peregrine::kernels::sift::{DESCRIPTOR_SIZE, Sift, SiftParams};
use peregrine::stereo::bm::{StereoBmParams, stereo_bm};
use peregrine::stereo::sgbm::{SgbmMode, StereoSgbm};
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
    /// Camera geometry: PnP (`benches/geometry.rs`).
    Geometry,
    /// Dense stereo matching (`benches/stereo.rs`).
    Stereo,
    /// Descriptor matching (`benches/matching.rs`).
    Matching,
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

/// The seeded synthetic PnP problem of the bench (mirrored in `benches/compare_opencv.py`): a camera made from
/// the bench size (`fx = fy = 0.9·w`, principal point at the centre, no distortion), `n` object points uniform in
/// [−1, 1]³, pose r = (0.2, −0.3, 0.1), t = (0.1, −0.1, 6), 1 px Gaussian noise (Box-Muller), and with `outliers`
/// every point with `i % 10 < 3` (30 %) replaced by a uniform pixel. Uniforms come from a 64-bit LCG (Knuth's
/// MMIX constants, seed 5, top 53 bits), so the Python side draws the same numbers.
pub fn pnp_bench_problem(
    n: usize,
    w: usize,
    h: usize,
    outliers: bool,
) -> Result<(Vec<glam::DVec3>, Vec<glam::DVec2>, Camera)> {
    let mut s: u64 = 5;
    let mut uni = move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let cam = Camera { fx: 0.9 * w as f64, fy: 0.9 * w as f64, cx: w as f64 / 2.0, cy: h as f64 / 2.0 };
    let obj: Vec<glam::DVec3> =
        (0..n).map(|_| glam::DVec3::new(2.0 * uni() - 1.0, 2.0 * uni() - 1.0, 2.0 * uni() - 1.0)).collect();
    let mut img = project_points(&obj, [0.2, -0.3, 0.1], [0.1, -0.1, 6.0], &cam, &Distortion::none())?;
    for (i, p) in img.iter_mut().enumerate() {
        let (u1, u2) = (uni(), uni());
        let r = (-2.0 * (1.0 - u1).ln()).sqrt();
        let a = 2.0 * std::f64::consts::PI * u2;
        p.x += r * a.cos();
        p.y += r * a.sin();
        if outliers && i % 10 < 3 {
            *p = glam::DVec2::new(uni() * w as f64, uni() * h as f64);
        }
    }
    Ok((obj, img, cam))
}

fn pnp_entry(n: usize, ransac: bool, img: &Image<u8>) -> Result<Runner> {
    let (obj, pts, cam) = pnp_bench_problem(n, img.width(), img.height(), ransac)?;
    let d = Distortion::none();
    Ok(if ransac {
        let p = RansacParams::default();
        Box::new(move || timed(|| solve_pnp_ransac(&obj, &pts, &cam, &d, &p)))
    } else {
        let p = PnpParams::default();
        Box::new(move || timed(|| solve_pnp(&obj, &pts, &cam, &d, &p)))
    })
}

/// The bench's stereo pair when none is given: the image and a copy shifted 8 px left (right(x) = left(x + 8), the
/// last column repeated), as `compare_opencv.py` builds it.
pub fn stereo_shifted_pair(img: &Image<u8>) -> (Image<u8>, Image<u8>) {
    let (w, h) = img.size();
    let right = Image::from_fn(w, h, |x, y| img.row(y)[(x + 8).min(w - 1)]);
    (img.clone(), right)
}

/// StereoBM parameters of the bench: 64 disparities, block 15, OpenCV's other defaults.
pub fn bench_bm_params() -> StereoBmParams {
    StereoBmParams { num_disparities: 64, block_size: 15, ..StereoBmParams::default() }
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
        name: "solve_pnp_100",
        what: "solvePnP(ITERATIVE) on the synthetic problem, 100 points, 1 px noise  (camera from the bench size)",
        family: Family::Geometry,
        prepare: |img| pnp_entry(100, false, img),
    },
    KernelSpec {
        name: "solve_pnp_1000",
        what: "solvePnP(ITERATIVE) on the synthetic problem, 1000 points, 1 px noise",
        family: Family::Geometry,
        prepare: |img| pnp_entry(1000, false, img),
    },
    KernelSpec {
        name: "solve_pnp_ransac_100",
        what: "solvePnPRansac(defaults) on the synthetic problem, 100 points, 30% outliers",
        family: Family::Geometry,
        prepare: |img| pnp_entry(100, true, img),
    },
    KernelSpec {
        name: "solve_pnp_ransac_1000",
        what: "solvePnPRansac(defaults) on the synthetic problem, 1000 points, 30% outliers",
        family: Family::Geometry,
        prepare: |img| pnp_entry(1000, true, img),
    },
    KernelSpec {
        name: "stereo_bm",
        what: "StereoBM(64, 15).compute(left, right) on the image and a copy shifted 8 px left",
        family: Family::Stereo,
        prepare: |img| shifted_pair_entry("stereo_bm", img),
    },
    KernelSpec {
        name: "stereo_sgbm",
        what: "StereoSGBM(0, 64, 5).compute(img, img shifted 8 px left)  (MODE_SGBM, other parameters default)",
        family: Family::Stereo,
        prepare: |img| shifted_pair_entry("stereo_sgbm", img),
    },
    KernelSpec {
        name: "stereo_sgbm_3way",
        what: "StereoSGBM(0, 64, 5, mode=MODE_SGBM_3WAY).compute(img, img shifted 8 px left)",
        family: Family::Stereo,
        prepare: |img| shifted_pair_entry("stereo_sgbm_3way", img),
    },
    KernelSpec {
        name: "bf_knn_match",
        what: "BFMatcher(NORM_L2).knnMatch(k=2): SIFT descriptors of the image vs those of the image resized 1.5x",
        family: Family::Matching,
        prepare: |img| {
            let (w, h) = (img.width() * 3 / 2, img.height() * 3 / 2);
            let big = super::resize::resize_area(img, w, h);
            let sift = Sift::new(SiftParams::default())?;
            let (_, q) = sift.detect_and_compute(img.view(), None)?;
            let (_, t) = sift.detect_and_compute(big.view(), None)?;
            let q = Image::from_vec(DESCRIPTOR_SIZE, q.rows(), q.data)?;
            let t = Image::from_vec(DESCRIPTOR_SIZE, t.rows(), t.data)?;
            Ok(knn_runner(q, t))
        },
    },
    KernelSpec {
        name: "bf_knn_match_2000x5000",
        what: "BFMatcher(NORM_L2).knnMatch(q, t, k=2), 2000 x 5000 seeded 128-float descriptors (image unused)",
        family: Family::Matching,
        prepare: |_| Ok(knn_runner(bench_descriptors(2000, 1), bench_descriptors(5000, 2))),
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

/// The bench's stereo calls use valid parameters; should one fail, keep its message.
fn stereo_err(e: peregrine::stereo::Error) -> peregrine::Error {
    match e {
        peregrine::stereo::Error::Kernels(k) => k,
        other => peregrine::Error::InvalidParameter {
            what: "stereo bench",
            name: "parameters",
            value: other.to_string(),
            reason: "refused by the stereo crate",
        },
    }
}

/// The runner of a stereo entry (`stereo_bm`, `stereo_sgbm`, `stereo_sgbm_3way`) on a given rectified pair, as
/// `peregrine bench --stereo LEFT,RIGHT` times it; an error for any other name.
pub fn stereo_runner(name: &str, left: Image<u8>, right: Image<u8>) -> Result<Runner> {
    let sgbm = |mode, left: Image<u8>, right: Image<u8>| -> Result<Runner> {
        let m = StereoSgbm { num_disparities: 64, block_size: 5, mode, ..StereoSgbm::default() };
        Ok(Box::new(move || timed(|| m.compute(left.view(), right.view()).map_err(stereo_err))))
    };
    match name {
        "stereo_bm" => {
            let p = bench_bm_params();
            Ok(Box::new(move || timed(|| stereo_bm(left.view(), right.view(), &p).map_err(stereo_err))))
        }
        "stereo_sgbm" => sgbm(SgbmMode::Sgbm, left, right),
        "stereo_sgbm_3way" => sgbm(SgbmMode::ThreeWay, left, right),
        _ => Err(peregrine::Error::InvalidParameter {
            what: "stereo bench",
            name: "kernel",
            value: name.to_string(),
            reason: "is not a stereo entry",
        }),
    }
}

/// A stereo entry on the bench image and its copy shifted 8 px left.
fn shifted_pair_entry(name: &str, img: &Image<u8>) -> Result<Runner> {
    let (l, r) = stereo_shifted_pair(img);
    stereo_runner(name, l, r)
}

/// BFMatcher(NORM_L2).knnMatch(q, t, k = 2) on two descriptor sets, one row each.
fn knn_runner(q: Image<f32>, t: Image<f32>) -> Runner {
    let m = BfMatcher::default();
    Box::new(move || timed(|| m.knn_match(q.view(), t.view(), 2)))
}

/// `n` seeded descriptors of 128 integer values in 0..=255 (SIFT-like), the same as `benches/compare_opencv.py`
/// makes: byte `(s >> 56)` of the 64-bit LCG `s = s·6364136223846793005 + 1442695040888963407` started at `seed`.
pub fn bench_descriptors(n: usize, seed: u64) -> Image<f32> {
    let mut s = seed;
    let data = (0..n * 128)
        .map(|_| {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            f32::from((s >> 56) as u8)
        })
        .collect();
    Image::from_vec(128, n, data).expect("n × 128 elements")
}

/// Looks a kernel up by name.
pub fn find(name: &str) -> Option<&'static KernelSpec> {
    KERNELS.iter().find(|k| k.name == name)
}
