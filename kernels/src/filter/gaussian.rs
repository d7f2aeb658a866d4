//! Gaussian kernels and Gaussian blur, matching OpenCV 5.1's `getGaussianKernel` and `GaussianBlur`.
//!
//! ```text
//! kernel(n, σ):  if σ ≤ 0 and n ∈ {1,3,5,7,9}: fixed table
//!                else  σ' = σ > 0 ? σ : fma(n, 0.15, 0.35);   s = −0.125/σ'²
//!                      v[i] = exp(x_i²·s), x_i = 1−n, 3−n, …, −2  (twice the offset);   sum = 2Σv + 1
//!                      k[i] = k[n−1−i] = v[i]/sum ... (v[i]·(1/sum)),  k[n/2] = 1/sum
//! blur:          ksize 0 on an axis → cvRound(σ·(u8 ? 6 : 8) + 1) | 1;   σy = 0 → σy = σx
//!                height (width) 1 and a non-constant border → ksize on that axis = 1;   1×1 → copy
//!                u8, u16 → the fixed-point pipeline of `gauss_fixed` (bit-exact, round half up)
//!                f32     → the f32 separable engine with f32(kernel)                    (sepFilter2D)
//! ```
//!
//! Border: any [`Border`] (OpenCV's default is reflect-101). Tolerance against OpenCV: u8/u16 exact; f32
//! |Δ| ≤ 1e-6·max|x|; kernels ≤ 2 ulp (OpenCV's software `exp` against libm's; the tables are exact).
//!
//! Deliberate differences: OpenCV clamps a negative sigma to 0 when a ksize is given; here any negative or
//! non-finite sigma is an error. OpenCV takes its float path for an 8-bit ROI that is a sub-matrix; views here
//! are always treated as whole images (`BORDER_ISOLATED`), so u8 is always the bit-exact path.

use super::{gauss_fixed, separable};
use crate::Border;
use crate::error::{Error, Result, check_finite};
use crate::image::{Depth, Image, ImageView, Pixel};
use crate::simd;

/// Pixel types [`gaussian_blur`] accepts: `u8`, `u16` (bit-exact fixed point) and `f32`.
pub trait GaussianPixel: Pixel {
    /// The pipeline of this pixel type (internal; the kernels are already validated).
    #[doc(hidden)]
    fn blur_impl(
        level: simd::SimdLevel,
        src: ImageView<'_, Self>,
        kx: &[f64],
        ky: &[f64],
        border: Border,
    ) -> Image<Self>;
}
impl GaussianPixel for u8 {
    fn blur_impl(
        level: simd::SimdLevel,
        src: ImageView<'_, u8>,
        kx: &[f64],
        ky: &[f64],
        border: Border,
    ) -> Image<u8> {
        gauss_fixed::blur_u8(level, src, kx, ky, border)
    }
}
impl GaussianPixel for u16 {
    fn blur_impl(
        _: simd::SimdLevel,
        src: ImageView<'_, u16>,
        kx: &[f64],
        ky: &[f64],
        border: Border,
    ) -> Image<u16> {
        gauss_fixed::blur_u16(src, kx, ky, border)
    }
}
impl GaussianPixel for f32 {
    fn blur_impl(
        level: simd::SimdLevel,
        src: ImageView<'_, f32>,
        kx: &[f64],
        ky: &[f64],
        border: Border,
    ) -> Image<f32> {
        let fx: Vec<f32> = kx.iter().map(|&v| v as f32).collect();
        let fy: Vec<f32> = ky.iter().map(|&v| v as f32).collect();
        separable::filter(level, src, &fx, &fy, 0.0, border, separable::store_f32)
    }
}

/// `n·0.15 + 0.35` with a single rounding, as OpenCV's softfloat `mulAdd` (without calling `f64::mul_add`).
fn sigma_for_ksize(n: usize) -> f64 {
    // 0.15 = M15·2^-55 and 0.35 = M35·2^-54 exactly (their f64 bit patterns 0x3fc3333333333333, 0x3fd6666666666666).
    const M15: u128 = 0x13_3333_3333_3333;
    const M35: u128 = 0x16_6666_6666_6666;
    let exact = n as u128 * M15 + 2 * M35; // × 2^-55, exact
    // `as f64` rounds to nearest, ties to even; scaling by a power of two is exact.
    (exact as f64) * 2f64.powi(-55)
}

/// OpenCV `getGaussianKernel(ksize, sigma, CV_64F)`: `ksize` taps summing to 1.
///
/// `sigma ≤ 0` derives sigma from ksize (`0.3·((ksize−1)/2 − 1) + 0.8`) and uses OpenCV's fixed tables for
/// ksize 1, 3, 5, 7, 9. Errors: ksize even or 0, sigma not finite.
///
/// ```
/// use peregrine_kernels::filter::gaussian_kernel;
/// assert_eq!(gaussian_kernel(5, 0.0)?, vec![0.0625, 0.25, 0.375, 0.25, 0.0625]);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn gaussian_kernel(ksize: usize, sigma: f64) -> Result<Vec<f64>> {
    const WHAT: &str = "gaussian_kernel";
    if ksize == 0 || ksize.is_multiple_of(2) {
        return Err(Error::InvalidKernelSize {
            what: WHAT,
            ksize: ksize as i64,
            reason: "must be odd and positive",
        });
    }
    check_finite(WHAT, "sigma", sigma)?;
    if sigma <= 0.0 {
        let t: Option<&[f64]> = match ksize {
            1 => Some(&[1.0]),
            3 => Some(&[0.25, 0.5, 0.25]),
            5 => Some(&[0.0625, 0.25, 0.375, 0.25, 0.0625]),
            7 => Some(&[
                0.03125, 0.109375, 0.21875, 0.28125, 0.21875, 0.109375, 0.03125,
            ]),
            9 => Some(&[4.0, 13.0, 30.0, 51.0, 60.0, 51.0, 30.0, 13.0, 4.0]),
            _ => None,
        };
        if let Some(t) = t {
            let div = if ksize == 9 { 256.0 } else { 1.0 };
            return Ok(t.iter().map(|v| v / div).collect());
        }
    }
    let s = if sigma > 0.0 {
        sigma
    } else {
        sigma_for_ksize(ksize)
    };
    let scale2x = -0.125 / (s * s);
    let half = ksize / 2;
    let mut values = Vec::with_capacity(half);
    let mut sum = 0.0f64;
    for i in 0..half {
        let x = 2 * i as i64 + 1 - ksize as i64;
        let t = ((x * x) as f64 * scale2x).exp();
        values.push(t);
        sum += t;
    }
    sum = sum * 2.0 + 1.0;
    let mul1 = 1.0 / sum;
    let mut k = vec![0.0; ksize];
    for (i, v) in values.iter().enumerate() {
        k[i] = v * mul1;
        k[ksize - 1 - i] = v * mul1;
    }
    k[half] = mul1;
    Ok(k)
}

/// OpenCV's kernel size for a sigma when ksize is 0: `cvRound(sigma * (u8 ? 3 : 4) * 2 + 1) | 1`.
///
/// 8-bit images use 6σ+1, every other depth 8σ+1. A non-finite or negative sigma gives 1.
///
/// ```
/// use peregrine_kernels::{Depth, filter::gaussian_ksize_for_sigma};
/// assert_eq!(gaussian_ksize_for_sigma(1.6, Depth::U8), 11);
/// assert_eq!(gaussian_ksize_for_sigma(1.6, Depth::F32), 15);
/// ```
pub fn gaussian_ksize_for_sigma(sigma: f64, depth: Depth) -> usize {
    let m = if depth == Depth::U8 { 3.0 } else { 4.0 };
    let v = (sigma * m * 2.0 + 1.0).round_ties_even();
    if !v.is_finite() || v < 1.0 {
        return 1;
    }
    // Saturating, as the ksize can only be used when it fits the image anyway.
    (v.min(i32::MAX as f64) as usize) | 1
}

/// The kernels GaussianBlur would use: (kx, ky), after validation and OpenCV's size rules.
fn blur_kernels<T: Pixel>(
    src: &ImageView<'_, T>,
    ksize: (usize, usize),
    sigma_x: f64,
    sigma_y: f64,
    border: Border,
) -> Result<(Vec<f64>, Vec<f64>)> {
    const WHAT: &str = "gaussian_blur";
    src.require_non_empty(WHAT)?;
    check_finite(WHAT, "sigma_x", sigma_x)?;
    check_finite(WHAT, "sigma_y", sigma_y)?;
    check_finite(WHAT, "border value", border.value())?;
    if sigma_x < 0.0 {
        return Err(Error::invalid(WHAT, "sigma_x", sigma_x, "must be ≥ 0"));
    }
    if sigma_y < 0.0 {
        return Err(Error::invalid(WHAT, "sigma_y", sigma_y, "must be ≥ 0"));
    }
    let sy = if sigma_y <= 0.0 { sigma_x } else { sigma_y };
    let (mut kw, mut kh) = ksize;
    if kw == 0 && sigma_x > 0.0 {
        kw = gaussian_ksize_for_sigma(sigma_x, T::DEPTH);
    }
    if kh == 0 && sy > 0.0 {
        kh = gaussian_ksize_for_sigma(sy, T::DEPTH);
    }
    for k in [kw, kh] {
        if k == 0 || k.is_multiple_of(2) {
            let reason = if k == 0 {
                "0 needs a positive sigma"
            } else {
                "must be odd"
            };
            return Err(Error::InvalidKernelSize {
                what: WHAT,
                ksize: k as i64,
                reason,
            });
        }
    }
    if !matches!(border, Border::Constant(_)) {
        if src.height() == 1 {
            kh = 1;
        }
        if src.width() == 1 {
            kw = 1;
        }
    }
    let kx = gaussian_kernel(kw, sigma_x)?;
    let ky = if kh == kw && (sigma_x - sy).abs() < f64::EPSILON {
        kx.clone()
    } else {
        gaussian_kernel(kh, sy)?
    };
    Ok((kx, ky))
}

/// OpenCV `GaussianBlur(src, ksize=(w, h), sigmaX, sigmaY, borderType)`.
///
/// `ksize` (width, height) must be odd, or 0 to derive it from sigma (6σ+1 for u8, 8σ+1 otherwise);
/// `sigma_y = 0` means `sigma_x`; sigma 0 with an explicit ksize uses OpenCV's default sigma for that size.
/// u8 and u16 are bit-exact to OpenCV; f32 within 1e-6·max|x|. See the module doc for the rules.
///
/// ```
/// use peregrine_kernels::{Border, Image, filter::gaussian_blur};
/// let img = Image::from_fn(7, 5, |x, _| if x == 3 { 255u8 } else { 0 });
/// let out = gaussian_blur(img.view(), (3, 3), 0.0, 0.0, Border::Reflect101)?;
/// assert_eq!(out.row(2), &[0, 0, 64, 128, 64, 0, 0]);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn gaussian_blur<T: GaussianPixel>(
    src: ImageView<'_, T>,
    ksize: (usize, usize),
    sigma_x: f64,
    sigma_y: f64,
    border: Border,
) -> Result<Image<T>> {
    let (kx, ky) = blur_kernels(&src, ksize, sigma_x, sigma_y, border)?;
    Ok(blur_with(simd::level(), src, &kx, &ky, border))
}

/// Dispatch on the pixel type (the kernels are validated).
fn blur_with<T: GaussianPixel>(
    level: simd::SimdLevel,
    src: ImageView<'_, T>,
    kx: &[f64],
    ky: &[f64],
    border: Border,
) -> Image<T> {
    if kx.len() == 1 && ky.len() == 1 {
        return src.to_image();
    }
    T::blur_impl(level, src, kx, ky, border)
}
