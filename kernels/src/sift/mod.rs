//! SIFT keypoints and descriptors, reproducing OpenCV 5.1's `cv::SIFT` (`SIFT_create()` and its parameters).
//!
//! ```text
//! base  = GaussianBlur(resize_linear_2x(f32(img)), σ_d)             octave −1 (the 2× image)
//! n_oct = cvRound(log2(min(2w, 2h)) − 2) + 1
//! g     = Gaussian pyramid (L+3 layers per octave), dog = differences      (pyramid.rs, blur.rs)
//!         octave o+1 is built while octave o is scanned                    (rayon::join)
//! kps   = extrema of dog, refined, tested, oriented                       (extrema.rs)
//! kps   = sort + remove duplicates; retain_best(nfeatures) if nfeatures > 0  (keypoint.rs)
//! kps   = map to input pixels (pt/2, size/2, octave −1 → 255); mask filter
//! desc  = calc_descriptors, 4 windows at a time, in parallel, visited in (image, row) order for the cache
//!                                                                        (descriptor.rs)
//! ```
//!
//! Tolerance against OpenCV (golden cases `sift/*`, real photographs 256×192 to 640×480): for each OpenCV keypoint
//! a keypoint within 0.5 px, size within 10%, angle within 10°: recall and precision ≥ 99%, counts within 1%;
//! descriptor L2 on matched pairs median ≤ 2, p95 ≤ 10 (see `tests/common/compare_sift.rs`). The arithmetic
//! follows OpenCV's f32 operations; the remaining differences are the Gaussian blur's summation order
//! (≤ 1e-6 relative), OpenCV's FMA contractions and its `exp32f`.
//!
//! Deliberate differences: only the default upscale (`enable_precise_upscale = false`) is implemented; `true` is
//! refused with an error. Input must be single-channel u8 (convert colour with `color::rgb_to_grey` first, as
//! OpenCV's BGR→grey). Keypoints and descriptors do not depend on the number of threads.

mod blur;
mod descriptor;
mod extrema;
mod keypoint;
mod mathf;
mod pool;
mod pyramid;
#[cfg(test)]
mod tests;

use rayon::prelude::*;

pub use descriptor::DESCRIPTOR_SIZE;
pub use keypoint::KeyPoint;

use crate::error::{Error, Result};
use crate::image::{Image, ImageView};

/// Parameters of [`Sift`]; `Default` is `cv2.SIFT_create()`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SiftParams {
    /// Keep the `nfeatures` strongest keypoints (plus ties); 0 keeps all. Negative is an error.
    pub nfeatures: i32,
    /// Layers per octave (`nOctaveLayers`, default 3).
    pub n_octave_layers: i32,
    /// DoG contrast threshold (default 0.04), divided by `n_octave_layers` as OpenCV.
    pub contrast_threshold: f64,
    /// Edge (principal-curvature ratio) threshold (default 10).
    pub edge_threshold: f64,
    /// Sigma of the Gaussian at octave 0 (default 1.6).
    pub sigma: f64,
    /// OpenCV's `enable_precise_upscale` (default false). Only `false` is supported.
    pub enable_precise_upscale: bool,
}

impl Default for SiftParams {
    fn default() -> Self {
        Self {
            nfeatures: 0,
            n_octave_layers: 3,
            contrast_threshold: 0.04,
            edge_threshold: 10.0,
            sigma: 1.6,
            enable_precise_upscale: false,
        }
    }
}

/// SIFT descriptors: one row of [`DESCRIPTOR_SIZE`] floats per keypoint (integer-valued 0..255, norm ≈ 512).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Descriptors {
    /// Row-major `rows × 128` values.
    pub data: Vec<f32>,
}

impl Descriptors {
    /// Number of descriptors.
    pub fn rows(&self) -> usize {
        self.data.len() / DESCRIPTOR_SIZE
    }
    /// Descriptor `i`, or `None` past the end.
    pub fn row(&self, i: usize) -> Option<&[f32]> {
        self.data.get(i * DESCRIPTOR_SIZE..(i + 1) * DESCRIPTOR_SIZE)
    }
    /// The descriptors as u8 (OpenCV's `CV_8U` descriptor type gives exactly these values).
    pub fn to_u8(&self) -> Vec<u8> {
        self.data.iter().map(|&v| v as u8).collect()
    }
}

/// Largest accepted `sigma` (see [`Sift::new`]).
pub const MAX_SIGMA: f64 = 100.0;

/// Smallest accepted input side: the 2× first octave must leave rows and columns inside the 5-px border.
pub const MIN_IMAGE_SIDE: usize = 6;

/// The SIFT detector and descriptor extractor (OpenCV's `cv::SIFT`).
///
/// A `Sift` keeps the f32 image buffers of its scale-space pyramid between calls (with the default 3 layers, about
/// 240 bytes per input pixel: ~75 MB after a 640×480 image, ~500 MB after 1920×1080; up to twice that after a
/// change of size, as buffers up to 2× larger are reused; [`Sift::buffered_bytes`] tells), so that repeated calls
/// on images of one size (a video, a benchmark) reuse memory instead of having the operating system map and zero
/// fresh pages each time. A call drops the kept buffers it did not use. [`Sift::release_buffers`] frees them; a
/// clone starts with none. Results never depend on the buffers.
///
/// ```
/// use peregrine_kernels::{Image, sift::{Sift, SiftParams}};
/// let img = Image::from_fn(64, 64, |x, y| if (x / 16 + y / 16) % 2 == 0 { 40u8 } else { 200 });
/// let sift = Sift::new(SiftParams::default())?;
/// let (kps, desc) = sift.detect_and_compute(img.view(), None)?;
/// assert_eq!(desc.rows(), kps.len());
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub struct Sift {
    params: SiftParams,
    pool: pool::Pool,
}

impl Clone for Sift {
    fn clone(&self) -> Self {
        Self { params: self.params, pool: pool::Pool::default() }
    }
}

impl std::fmt::Debug for Sift {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (n, bytes) = self.pool.held();
        f.debug_struct("Sift")
            .field("params", &self.params)
            .field("buffers", &n)
            .field("buffered_bytes", &bytes)
            .finish()
    }
}

const WHAT: &str = "sift";

impl Sift {
    /// Validates the parameters: nfeatures ≥ 0, 1 ≤ layers ≤ 32, finite thresholds, 0 < sigma ≤ [`MAX_SIGMA`].
    pub fn new(params: SiftParams) -> Result<Self> {
        if params.nfeatures < 0 {
            return Err(Error::invalid(WHAT, "nfeatures", params.nfeatures, "must be >= 0"));
        }
        if !(1..=32).contains(&params.n_octave_layers) {
            return Err(Error::invalid(WHAT, "n_octave_layers", params.n_octave_layers, "must be in 1..=32"));
        }
        for (name, v) in [
            ("contrast_threshold", params.contrast_threshold),
            ("edge_threshold", params.edge_threshold),
            ("sigma", params.sigma),
        ] {
            if !v.is_finite() {
                return Err(Error::NonFinite { what: WHAT, name: name.into(), value: v });
            }
        }
        // An upper bound OpenCV does not have: a sigma of 1e9 would ask for a kernel of ~8e9 taps and abort on
        // memory; 100 (kernels of ~800 taps, 60× the default) is far beyond any use.
        if !(params.sigma > 0.0 && params.sigma <= MAX_SIGMA) {
            return Err(Error::invalid(WHAT, "sigma", params.sigma, "must be in (0, 100]"));
        }
        if params.enable_precise_upscale {
            return Err(Error::invalid(
                WHAT,
                "enable_precise_upscale",
                true,
                "only the default (false) is implemented",
            ));
        }
        Ok(Self { params, pool: pool::Pool::default() })
    }

    /// Bytes of pyramid buffers this `Sift` holds for its next call (0 before the first call).
    pub fn buffered_bytes(&self) -> usize {
        self.pool.held().1
    }

    /// Frees the pyramid buffers kept from earlier calls (the next call allocates afresh).
    pub fn release_buffers(&self) {
        self.pool.clear();
    }

    /// The parameters.
    pub fn params(&self) -> &SiftParams {
        &self.params
    }

    fn check_input(&self, img: ImageView<'_, u8>, mask: Option<ImageView<'_, u8>>) -> Result<()> {
        img.require_non_empty(WHAT)?;
        if img.width() < MIN_IMAGE_SIDE || img.height() < MIN_IMAGE_SIDE {
            return Err(Error::ImageTooSmall {
                what: WHAT,
                width: img.width(),
                height: img.height(),
                min_width: MIN_IMAGE_SIDE,
                min_height: MIN_IMAGE_SIDE,
            });
        }
        if let Some(m) = mask
            && m.size() != img.size()
        {
            return Err(Error::SizeMismatch { what: "sift mask", expected: img.size(), got: m.size() });
        }
        Ok(())
    }

    /// The blurred 2× base image and the number of octaves (`octaves`, or OpenCV's count when 0).
    fn base(&self, img: ImageView<'_, u8>, octaves: usize) -> Result<(Image<f32>, usize)> {
        let base = pyramid::initial_image(img, self.params.sigma as f32, &self.pool)?;
        let n = if octaves > 0 {
            octaves
        } else {
            let m = base.width().min(base.height()) as f64;
            (mathf::round_f64(m.ln() / 2f64.ln() - 2.0) + 1).max(1) as usize
        };
        Ok((base, n))
    }

    fn detect_in(
        &self,
        img: ImageView<'_, u8>,
        mask: Option<ImageView<'_, u8>>,
    ) -> Result<(Vec<KeyPoint>, Vec<Image<f32>>)> {
        self.check_input(img, mask)?;
        let layers = self.params.n_octave_layers as usize;
        let p = extrema::ScanParams {
            layers,
            contrast_threshold: self.params.contrast_threshold as f32,
            edge_threshold: self.params.edge_threshold as f32,
            sigma: self.params.sigma as f32,
            threshold: (0.5 * self.params.contrast_threshold / layers as f64 * 255.0).floor() as i32 as f32,
        };
        let (base, octaves) = self.base(img, 0)?;
        let sigma = self.params.sigma;
        // Octave o + 1 is built while octave o is scanned (rayon::join; in order on one thread): the build reads
        // only octave o's Gaussian images, the scan only octave o. Keypoints are appended in octave order.
        // Each octave's DoG images go back to the pool once scanned (a later octave may reuse them).
        let pool = &self.pool;
        let mut octs = vec![pyramid::octave(pyramid::Octave0::Base(base), layers, sigma, true, pool)?];
        let mut kps = Vec::new();
        for o in 0..octaves {
            let (g, d) = &octs[o];
            let (found, next) = rayon::join(
                || extrema::scan_octave(g, d, o, p),
                || (o + 1 < octaves).then(|| pyramid::octave(pyramid::Octave0::Prev(g), layers, sigma, true, pool)),
            );
            kps.extend(found);
            pool.give(std::mem::take(&mut octs[o].1));
            if let Some(next) = next {
                octs.push(next?);
            }
        }
        let gauss: Vec<Image<f32>> = octs.into_iter().flat_map(|(g, _)| g).collect();
        keypoint::remove_duplicated_sorted(&mut kps);
        if self.params.nfeatures > 0 {
            keypoint::retain_best(&mut kps, self.params.nfeatures as usize);
        }
        for k in &mut kps {
            // firstOctave = −1: the low byte becomes octave − 1 (−1 stored as 255), coordinates halve.
            k.octave = (k.octave & !255) | ((k.octave - 1) & 255);
            k.x *= 0.5;
            k.y *= 0.5;
            k.size *= 0.5;
        }
        if let Some(m) = mask {
            keypoint::run_by_pixels_mask(&mut kps, m);
        }
        Ok((kps, gauss))
    }

    /// Detects keypoints (`detect(img, mask)`); `mask` (same size) keeps keypoints on non-zero pixels.
    pub fn detect(&self, img: ImageView<'_, u8>, mask: Option<ImageView<'_, u8>>) -> Result<Vec<KeyPoint>> {
        self.with_pool(|| {
            let (kps, gauss) = self.detect_in(img, mask)?;
            self.pool.give(gauss);
            Ok(kps)
        })
    }

    /// Runs one call between the pool's `begin` and `end` (see `pool.rs`).
    fn with_pool<R>(&self, f: impl FnOnce() -> R) -> R {
        self.pool.begin();
        let r = f();
        self.pool.end();
        r
    }

    /// Detects keypoints and computes their descriptors in one pass (`detectAndCompute`).
    pub fn detect_and_compute(
        &self,
        img: ImageView<'_, u8>,
        mask: Option<ImageView<'_, u8>>,
    ) -> Result<(Vec<KeyPoint>, Descriptors)> {
        self.with_pool(|| {
            let (kps, gauss) = self.detect_in(img, mask)?;
            let desc = self.descriptors(&gauss, &kps, -1);
            self.pool.give(gauss);
            Ok((kps, desc?))
        })
    }

    /// Computes descriptors for given keypoints (`compute`, i.e. `detectAndCompute` with provided keypoints).
    /// Keypoints must carry a SIFT octave encoding (octave −1.., layer ≤ n_octave_layers + 2) and finite fields.
    pub fn compute(&self, img: ImageView<'_, u8>, keypoints: &[KeyPoint]) -> Result<Descriptors> {
        self.check_input(img, None)?;
        let layers = self.params.n_octave_layers;
        let mut first = 0;
        let mut max_oct = i32::MIN;
        for (i, k) in keypoints.iter().enumerate() {
            if !(k.x.is_finite() && k.y.is_finite() && k.size.is_finite() && k.angle.is_finite()) {
                return Err(Error::NonFinite { what: WHAT, name: format!("keypoint {i}"), value: f64::NAN });
            }
            let (o, l, _) = k.unpack_octave();
            if o < -1 || l > layers + 2 {
                return Err(Error::invalid(
                    WHAT,
                    "keypoint octave",
                    k.octave,
                    "octave must be >= -1 and layer <= n_octave_layers + 2",
                ));
            }
            first = first.min(o);
            max_oct = max_oct.max(o);
        }
        if keypoints.is_empty() {
            return Ok(Descriptors::default());
        }
        // OpenCV starts its pyramid at octave 0 (no upscale) when no keypoint is from octave -1; this port always
        // builds the 2x pyramid, so descriptors equal those of `detect_and_compute` (documented difference).
        let first = -1;
        let octaves = (max_oct - first + 1) as usize;
        self.with_pool(|| {
            let (base, octaves) = self.base(img, octaves)?;
            let layers = self.params.n_octave_layers as usize;
            let gauss = pyramid::gaussian_pyramid(base, octaves, layers, self.params.sigma, &self.pool)?;
            let desc = self.descriptors(&gauss, keypoints, first);
            self.pool.give(gauss);
            desc
        })
    }

    fn descriptors(&self, gauss: &[Image<f32>], kps: &[KeyPoint], first_octave: i32) -> Result<Descriptors> {
        let per = self.params.n_octave_layers as usize + 3;
        // Keypoints come sorted by x; their windows are visited in (pyramid image, row) order instead, so that
        // consecutive windows share cache lines, and each descriptor is copied to its keypoint's row at the end.
        // Every descriptor depends on its own keypoint only, so the order changes no value.
        let at = |k: &KeyPoint| {
            let (o, layer, scale) = k.unpack_octave();
            ((o - first_octave) as usize * per + layer as usize, scale)
        };
        let mut order: Vec<(usize, i64, u32)> = kps
            .iter()
            .enumerate()
            .map(|(i, k)| {
                let (img, scale) = at(k);
                (img, mathf::round_f32(k.y * scale) as i64, i as u32)
            })
            .collect();
        order.sort_unstable();
        const CHUNK: usize = 16;
        let mut sorted = vec![0f32; kps.len() * DESCRIPTOR_SIZE];
        let chunks = sorted.par_chunks_mut(DESCRIPTOR_SIZE * CHUNK).zip(order.par_chunks(CHUNK));
        chunks.for_each_init(descriptor::Scratch::default, |scratch, (chunk, ids)| {
            let wins: Vec<descriptor::Window<'_>> = ids
                .iter()
                .map(|&(img, _, id)| {
                    let k = &kps[id as usize];
                    let (_, _, scale) = k.unpack_octave();
                    let mut angle = 360.0 - k.angle;
                    if (angle - 360.0).abs() < f32::EPSILON {
                        angle = 0.0;
                    }
                    let (x, y, scl) = (k.x * scale, k.y * scale, k.size * scale * 0.5);
                    descriptor::Window { img: &gauss[img], x, y, ori: angle, scl }
                })
                .collect();
            descriptor::calc_descriptors(&wins, scratch, chunk);
        });
        let mut data = vec![0f32; kps.len() * DESCRIPTOR_SIZE];
        for (src, &(_, _, id)) in sorted.chunks_exact(DESCRIPTOR_SIZE).zip(&order) {
            let id = id as usize;
            data[id * DESCRIPTOR_SIZE..(id + 1) * DESCRIPTOR_SIZE].copy_from_slice(src);
        }
        Ok(Descriptors { data })
    }
}
