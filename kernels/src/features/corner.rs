//! Harris and min-eigenvalue corner responses, matching OpenCV 5.1 `cornerHarris` and `cornerMinEigenVal`.
//!
//! ```text
//! scale    = 1 / (2^(ks−1) · block · (scharr ? 2 : 1) · (u8 ? 255 : 1))      ks = 3 for Scharr (ksize = −1)
//! Dx, Dy   = scale · Sobel(src)  (separable integer taps, f32, border `border` on src)
//! a, b, c  = Dx², Dx·Dy, Dy²                                                    (f32)
//! A, B, C  = Σ over the block × block window of a, b, c   (unnormalized; border `border` on the products)
//!            window rows/cols [y − block/2, y − block/2 + block − 1]  (so even blocks lean up/left, as OpenCV)
//! Harris   = A·C − B² − k·(A + C)²
//! MinEig   = (A/2 + C/2) − sqrt((A/2 − C/2)² + B²)
//! ```
//!
//! Sobel taps: smoothing = binomial row of length ks, derivative = binomial of length ks−1 convolved with
//! [−1, 1]; ksize = 1 is the 3-tap [−1, 0, 1] with no smoothing; Scharr is [3, 10, 3] ⊗ [−1, 0, 1]. Any odd ksize
//! up to 31 is accepted (as OpenCV), 1/3/5/7 and Scharr are the ones checked against cv2.
//!
//! Borders: `Reflect101` (the default), `Reflect` and `Replicate` are applied to the source for the Sobel and to
//! the products for the box sum, exactly as OpenCV. `Constant(v)` pads the source with `v` (image units) and the
//! products with 0; OpenCV's `BORDER_CONSTANT` is `Constant(0.0)`. (`BORDER_WRAP` is refused by OpenCV too.)
//!
//! Implementation: one fused, row-streaming pass per band of rows ([`crate::par::row_bands`]), in plain loops of
//! compile-time arity that LLVM vectorizes, with 512-bit versions where the build has AVX-512 (`corner_fused.rs`): source rows are converted to padded f32 rows in a small ring, the vertical Sobel
//! passes and the horizontal Sobel pass give `Dx, Dy` for one row, its products go into a ring of `block` product
//! rows, and every output row sums its `block` product rows and then `block` columns directly (no running sums), so
//! each output value is computed by the same operations in the same order wherever its band starts: the result is
//! bit-identical for any thread count. No full-size intermediate image is made. The scalar oracle
//! (`corner_scalar.rs`) computes each stage separately in f64.
//!
//! For `u8` input with ksize 1 / 3 (or Scharr with block 1) and blocks small enough that every gradient product
//! and block sum is an integer below 2^24 (ksize 3: block ≤ 4, which covers GFTT's defaults), the products are
//! summed exactly in f32 lanes instead of in f64 (`corner_exact.rs`: integer Sobel, products and box sums, one
//! scale by s² at the end): 640×480 min-eig / Harris went from 0.76 to 0.45 ms at 1 thread (loaded machine).
//!
//! Measured against cv2 5.1 on skimage's motorcycle (640×480 and 1920×1080, u8 and f32/255, blocks 1–7, ksize
//! 1/3/5/7/Scharr, all four borders): max |Δ|/max|R| = 1.7e-6. (With block 1 the min-eigen response is 0 in exact
//! arithmetic, a rank-1 tensor, so both sides are rounding noise: |Δ| ≤ 1.6e-7 of the largest half-trace.)
//!
//! Tolerance against OpenCV: |Δ| ≤ 1e-5 · max|R| on real images (OpenCV sums the box in double and scales the
//! Sobel taps rather than the result; both round differently from us at the f32 level only). Against the oracle
//! the fast path is within a few f32 ulps of the response's own magnitudes (see the tests).

use super::corner_fused;
use super::corner_scalar;
use crate::error::check_finite;
use crate::simd::{self, SimdLevel};
use crate::{Border, Error, Image, ImageView, Pixel, Result};

/// Inputs the corner kernels accept: `u8` (gradients scaled by 1/255 as OpenCV) and `f32`.
pub trait CornerInput: Pixel {}
impl CornerInput for u8 {}
impl CornerInput for f32 {}

/// Which response to compute from the block sums `A, B, C`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Response {
    /// `A·C − B² − k(A + C)²`.
    Harris(f32),
    /// `(A/2 + C/2) − sqrt((A/2 − C/2)² + B²)`.
    MinEig,
}

/// Separable Sobel/Scharr taps for the first derivative.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SobelTaps {
    /// Smoothing taps (odd length).
    pub smooth: Vec<f32>,
    /// Derivative taps (odd length).
    pub deriv: Vec<f32>,
}

impl SobelTaps {
    /// Taps for `ksize` (−1 = Scharr), assumed valid.
    pub(crate) fn new(ksize: i32) -> Self {
        match ksize {
            -1 => SobelTaps { smooth: vec![3.0, 10.0, 3.0], deriv: vec![-1.0, 0.0, 1.0] },
            1 => SobelTaps { smooth: vec![1.0], deriv: vec![-1.0, 0.0, 1.0] },
            n => {
                let n = n as usize;
                let binom = |len: usize| {
                    let mut row = vec![1.0f64];
                    for _ in 1..len {
                        let mut next = vec![1.0f64; row.len() + 1];
                        for i in 1..row.len() {
                            next[i] = row[i - 1] + row[i];
                        }
                        row = next;
                    }
                    row
                };
                let smooth = binom(n);
                let b = binom(n - 1);
                let deriv = (0..n)
                    .map(|i| {
                        let hi = if i >= 1 { b[i - 1] } else { 0.0 };
                        let lo = if i < n - 1 { b[i] } else { 0.0 };
                        hi - lo
                    })
                    .collect::<Vec<f64>>();
                SobelTaps {
                    smooth: smooth.iter().map(|&v| v as f32).collect(),
                    deriv: deriv.iter().map(|&v| v as f32).collect(),
                }
            }
        }
    }

    /// Half-length of the longer of the two tap vectors.
    pub(crate) fn radius(&self) -> usize {
        self.smooth.len().max(self.deriv.len()) / 2
    }
}

/// Everything the response kernels need, validated.
#[derive(Debug, Clone)]
pub(crate) struct CornerSpec {
    pub taps: SobelTaps,
    pub block: usize,
    /// The OpenCV scale applied to Dx and Dy.
    pub scale: f64,
    pub border: Border,
    pub response: Response,
}

fn validate<T: CornerInput>(
    what: &'static str,
    src: &ImageView<'_, T>,
    block_size: usize,
    ksize: i32,
    border: Border,
) -> Result<()> {
    src.require_non_empty(what)?;
    if block_size == 0 {
        return Err(Error::InvalidKernelSize { what, ksize: 0, reason: "block size must be at least 1" });
    }
    if block_size > src.width().max(src.height()).saturating_mul(4) + 64 {
        return Err(Error::InvalidKernelSize {
            what,
            ksize: block_size as i64,
            reason: "block size is absurdly larger than the image",
        });
    }
    if !(ksize == -1 || (ksize > 0 && ksize % 2 == 1 && ksize <= 31)) {
        return Err(Error::InvalidKernelSize {
            what,
            ksize: i64::from(ksize),
            reason: "must be 1, 3, 5, …, 31 or -1 (Scharr)",
        });
    }
    if let Border::Constant(v) = border {
        check_finite(what, "border constant", v)?;
    }
    Ok(())
}

impl CornerSpec {
    pub(crate) fn new<T: CornerInput>(
        what: &'static str,
        src: &ImageView<'_, T>,
        block_size: usize,
        ksize: i32,
        border: Border,
        response: Response,
    ) -> Result<Self> {
        validate(what, src, block_size, ksize, border)?;
        let ks = if ksize > 0 { ksize } else { 3 };
        let mut denom = f64::from(1u32 << (ks - 1)) * block_size as f64;
        if ksize < 0 {
            denom *= 2.0;
        }
        if T::DEPTH == crate::Depth::U8 {
            denom *= 255.0;
        }
        Ok(CornerSpec { taps: SobelTaps::new(ksize), block: block_size, scale: 1.0 / denom, border, response })
    }
}

pub(crate) fn compute<T: CornerInput>(src: ImageView<'_, T>, spec: &CornerSpec) -> Image<f32> {
    match simd::level() {
        SimdLevel::Scalar => corner_scalar::response(src, spec),
        SimdLevel::Wide => corner_fused::response(src, spec),
    }
}

/// OpenCV `cornerHarris(src, blockSize, ksize, k, borderType)`; `ksize = -1` uses Scharr.
///
/// Returns `A·C − B² − k(A + C)²` per pixel (see the module doc). Errors on an empty image, `block_size == 0`,
/// an invalid `ksize` (even, 0, > 31, < −1) or a non-finite `k`.
///
/// ```
/// use peregrine_kernels::{Border, Image, features::corner_harris};
/// let img = Image::from_fn(16, 16, |x, y| if x >= 8 && y >= 8 { 200u8 } else { 10 });
/// let r = corner_harris(img.view(), 3, 3, 0.04, Border::Reflect101)?;
/// let best = (0..256).max_by(|&a, &b| r.as_slice()[a].total_cmp(&r.as_slice()[b])).unwrap();
/// let (bx, by) = ((best % 16) as f32, (best / 16) as f32);
/// assert!((bx - 7.5).abs() <= 1.0 && (by - 7.5).abs() <= 1.0); // the corner lies between pixels 7 and 8
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
#[must_use = "the response image is the result"]
pub fn corner_harris<T: CornerInput>(
    src: ImageView<'_, T>,
    block_size: usize,
    ksize: i32,
    k: f64,
    border: Border,
) -> Result<Image<f32>> {
    check_finite("corner_harris", "k", k)?;
    let spec = CornerSpec::new("corner_harris", &src, block_size, ksize, border, Response::Harris(k as f32))?;
    Ok(compute(src, &spec))
}

/// OpenCV `cornerMinEigenVal(src, blockSize, ksize=ksize, borderType)`; `ksize = -1` uses Scharr.
///
/// Returns the smaller eigenvalue of the (halved) block structure tensor per pixel (see the module doc). Errors on
/// an empty image, `block_size == 0` or an invalid `ksize`.
///
/// ```
/// use peregrine_kernels::{Border, Image, features::corner_min_eigen_val};
/// let img = Image::from_fn(16, 16, |x, y| if x >= 8 && y >= 8 { 1.0f32 } else { 0.0 });
/// let r = corner_min_eigen_val(img.view(), 3, 3, Border::Reflect101)?;
/// assert!(r.get(8, 8).unwrap() > 10.0 * r.get(12, 8).unwrap().abs());
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
#[must_use = "the response image is the result"]
pub fn corner_min_eigen_val<T: CornerInput>(
    src: ImageView<'_, T>,
    block_size: usize,
    ksize: i32,
    border: Border,
) -> Result<Image<f32>> {
    let spec = CornerSpec::new("corner_min_eigen_val", &src, block_size, ksize, border, Response::MinEig)?;
    Ok(compute(src, &spec))
}

#[cfg(test)]
#[path = "corner_tests.rs"]
mod tests;
