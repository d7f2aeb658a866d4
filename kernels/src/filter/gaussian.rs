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
//! |Δ| ≤ 1e-6·max|x|; kernels: the tables are exact, computed kernels bit-exact (OpenCV's software-double `exp`
//! is reproduced in `soft_exp.rs`; libm's `exp` alone gave 0–5 ulp, up to ~200 ulp on far tails).
//!
//! Deliberate differences: OpenCV clamps a negative sigma to 0 when a ksize is given; here any negative or
//! non-finite sigma is an error. OpenCV takes its float path for an 8-bit ROI that is a sub-matrix; views here
//! are always treated as whole images (`BORDER_ISOLATED`), so u8 is always the bit-exact path.

use super::soft_exp::soft_exp;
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
    fn blur_impl(level: simd::SimdLevel, src: ImageView<'_, u8>, kx: &[f64], ky: &[f64], border: Border) -> Image<u8> {
        gauss_fixed::blur_u8(level, src, kx, ky, border)
    }
}
impl GaussianPixel for u16 {
    fn blur_impl(_: simd::SimdLevel, src: ImageView<'_, u16>, kx: &[f64], ky: &[f64], border: Border) -> Image<u16> {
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
        separable::filter_f32_src(level, src, &fx, &fy, 0.0, border)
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
        return Err(Error::InvalidKernelSize { what: WHAT, ksize: ksize as i64, reason: "must be odd and positive" });
    }
    check_finite(WHAT, "sigma", sigma)?;
    if sigma <= 0.0 {
        let t: Option<&[f64]> = match ksize {
            1 => Some(&[1.0]),
            3 => Some(&[0.25, 0.5, 0.25]),
            5 => Some(&[0.0625, 0.25, 0.375, 0.25, 0.0625]),
            7 => Some(&[0.03125, 0.109375, 0.21875, 0.28125, 0.21875, 0.109375, 0.03125]),
            9 => Some(&[4.0, 13.0, 30.0, 51.0, 60.0, 51.0, 30.0, 13.0, 4.0]),
            _ => None,
        };
        if let Some(t) = t {
            let div = if ksize == 9 { 256.0 } else { 1.0 };
            return Ok(t.iter().map(|v| v / div).collect());
        }
    }
    let s = if sigma > 0.0 { sigma } else { sigma_for_ksize(ksize) };
    let scale2x = -0.125 / (s * s);
    let half = ksize / 2;
    let mut values = Vec::with_capacity(half);
    let mut sum = 0.0f64;
    for i in 0..half {
        let x = 2 * i as i64 + 1 - ksize as i64;
        let t = soft_exp((x * x) as f64 * scale2x);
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
            let reason = if k == 0 { "0 needs a positive sigma" } else { "must be odd" };
            return Err(Error::InvalidKernelSize { what: WHAT, ksize: k as i64, reason });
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
    let ky = if kh == kw && (sigma_x - sy).abs() < f64::EPSILON { kx.clone() } else { gaussian_kernel(kh, sy)? };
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::image::ImageView;
    use crate::par;
    use crate::simd::SimdLevel;
    use crate::test_util::noise32 as noise;

    fn ulps(a: f64, b: f64) -> u64 {
        (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs()
    }

    #[test]
    fn kernels_match_opencv_bit_exactly() {
        // Bit patterns of cv2.getGaussianKernel (OpenCV 5.1.0), first half + centre. Tolerance: exact (0 ulp), since
        // soft_exp reproduces OpenCV's exponential; with libm's exp these were up to 3 ulp off.
        let want11: [u64; 6] = [
            0x3f820c2564ee6772,
            0x3f9bcb86a082c301,
            0x3fb0ab50979aaf94,
            0x3fbf2464c62edaf4,
            0x3fc6a7e1d504a91d,
            0x3fc9ac20a36ea596,
        ];
        let want7: [u64; 4] = [0x3fa2c18a51a3e5e7, 0x3fbc7ce552574441, 0x3fcbbe4f897eb627, 0x3fd152db38ecae3e];
        for (n, s, want) in [(11, 0.0, &want11[..]), (7, 1.5, &want7[..])] {
            let k = gaussian_kernel(n, s).unwrap();
            for (i, &w) in want.iter().enumerate() {
                let want = f64::from_bits(w);
                assert_eq!(ulps(k[i], want), 0, "n={n} i={i}: {} vs {want}", k[i]);
                assert_eq!(k[i], k[n - 1 - i]);
            }
        }
        assert_eq!(gaussian_kernel(9, 0.0).unwrap()[4], 60.0 / 256.0);
        assert_eq!(sigma_for_ksize(11), 2.0);
        assert!(gaussian_kernel(4, 1.0).is_err() && gaussian_kernel(0, 1.0).is_err());
        assert!(gaussian_kernel(5, f64::NAN).is_err());
    }

    #[test]
    fn ksize_rule_and_validation() {
        assert_eq!(gaussian_ksize_for_sigma(1.6, Depth::U8), 11);
        assert_eq!(gaussian_ksize_for_sigma(1.6, Depth::F32), 15);
        assert_eq!(gaussian_ksize_for_sigma(1.6, Depth::U16), 15);
        assert_eq!(gaussian_ksize_for_sigma(0.7, Depth::U8), 5);
        let img = Image::<u8>::new(8, 8);
        let v = img.view();
        assert!(gaussian_blur(v, (0, 0), 0.0, 0.0, Border::Reflect101).is_err());
        assert!(gaussian_blur(v, (4, 3), 0.0, 0.0, Border::Reflect101).is_err());
        assert!(gaussian_blur(v, (3, 3), -1.0, 0.0, Border::Reflect101).is_err());
        assert!(gaussian_blur(v, (3, 3), f64::INFINITY, 0.0, Border::Reflect101).is_err());
        assert!(gaussian_blur(v, (3, 3), 1.0, f64::NAN, Border::Reflect101).is_err());
        assert!(gaussian_blur(Image::<u8>::new(0, 3).view(), (3, 3), 0.0, 0.0, Border::Reflect101).is_err());
    }

    #[test]
    fn small_u8_case_matches_opencv() {
        // cv2.GaussianBlur(img, (5, 3), 1.1) on this 7×3 image (OpenCV 5.1.0), reflect-101.
        let rows = [[10u8, 200, 30, 40, 250, 60, 70], [5, 6, 7, 8, 9, 10, 11], [10, 200, 30, 40, 250, 60, 70]];
        let img = Image::from_fn(7, 3, |x, y| rows[y][x]);
        let out = gaussian_blur(img.view(), (5, 3), 1.1, 0.0, Border::Reflect101).unwrap();
        let want = [[49u8, 47, 42, 48, 58, 52, 45], [63, 60, 53, 62, 74, 66, 56], [49, 47, 42, 48, 58, 52, 45]];
        for y in 0..3 {
            assert_eq!(out.row(y), &want[y]);
        }
    }

    /// Direct 2-D fixed-point model through Border::index: Σ qy·(Σ qx·src), then (v + 2^15) >> 16.
    fn model_u8(v: ImageView<'_, u8>, kx: &[f64], ky: &[f64], border: Border) -> Vec<u8> {
        let qx = gauss_fixed::fixed_kernel(kx, 8);
        let qy = gauss_fixed::fixed_kernel(ky, 8);
        let (w, h) = v.size();
        let c = border.value().round_ties_even().clamp(0.0, 255.0) as u64;
        let mut out = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let mut s = 0u64;
                for (j, &b) in qy.iter().enumerate() {
                    let mut r = 0u64;
                    for (i, &a) in qx.iter().enumerate() {
                        let px = (x + i) as isize - (qx.len() / 2) as isize;
                        let py = (y + j) as isize - (qy.len() / 2) as isize;
                        r += a * match (border.index(px, w), border.index(py, h)) {
                            (Some(xx), Some(yy)) => u64::from(v.row(yy)[xx]),
                            _ => c,
                        };
                    }
                    s += b * r;
                }
                out.push(((s + (1 << 15)) >> 16) as u8);
            }
        }
        out
    }

    #[test]
    fn u8_wide_equals_scalar_and_model() {
        // Tolerance: exact (integer pipeline), over widths 0..=3·16+3, heights 1..=5, strided and offset views.
        let k5 = gaussian_kernel(5, 0.0).unwrap();
        let k7 = gaussian_kernel(7, 1.3).unwrap();
        for border in [Border::Reflect101, Border::Reflect, Border::Replicate, Border::Constant(200.0)] {
            for w in 0..=3 * 16 + 3 {
                for h in 1..=5 {
                    let stride = w + 3;
                    let buf = noise(stride * h + 1, (w * 7 + h) as u32);
                    let v = ImageView::new(&buf[1..], w, h, stride).unwrap();
                    let a = gauss_fixed::blur_u8(SimdLevel::Scalar, v, &k5, &k7, border);
                    let b = gauss_fixed::blur_u8(SimdLevel::Wide, v, &k5, &k7, border);
                    assert_eq!(a, b, "{w}×{h} {border:?}");
                    assert_eq!(a.as_slice(), model_u8(v, &k5, &k7, border).as_slice(), "{w}×{h} {border:?}");
                }
            }
        }
    }

    #[test]
    fn parallel_equals_sequential() {
        let (w, h) = (300, 200);
        let buf = noise(w * h, 3);
        let v = ImageView::from_slice(&buf, w, h).unwrap();
        let v16: Vec<u16> = buf.iter().map(|&x| u16::from(x) * 251).collect();
        let v16 = ImageView::from_slice(&v16, w, h).unwrap();
        let vf: Vec<f32> = buf.iter().map(|&x| f32::from(x) / 255.0).collect();
        let vf = ImageView::from_slice(&vf, w, h).unwrap();
        let run = |t: usize| {
            par::with_threads(t, || {
                (
                    gaussian_blur(v, (0, 0), 1.6, 0.0, Border::Reflect101).unwrap(),
                    gaussian_blur(v16, (5, 7), 0.0, 0.0, Border::Replicate).unwrap(),
                    gaussian_blur(vf, (5, 5), 0.0, 0.0, Border::Reflect).unwrap(),
                )
            })
        };
        assert_eq!(run(1), run(3));
    }

    #[test]
    fn single_row_forces_ksize_1_and_1x1_copies() {
        let img = Image::from_fn(9, 1, |x, _| (x * 20) as u8);
        let a = gaussian_blur(img.view(), (5, 5), 0.0, 0.0, Border::Reflect101).unwrap();
        let b = gaussian_blur(img.view(), (5, 1), 0.0, 0.0, Border::Reflect101).unwrap();
        assert_eq!(a, b);
        assert_eq!(gaussian_blur(img.view(), (1, 1), 3.0, 0.0, Border::Reflect101).unwrap(), img);
    }
}
