//! Sobel and Scharr derivatives, matching OpenCV 5.1's `getDerivKernels`, `Sobel` and `Scharr`.
//!
//! ```text
//! kernels:  Sobel order o, size n:  start [1], smooth n−o−1 times by [1,1], difference o times by [−1,1]
//!           (n = 1 with o > 0 becomes n = 3;  n = 1, o = 0 is [1]);  normalize: × 1/2^(n−o−1)
//!           Scharr: o = 0 → [3,10,3] (normalize: /32),  o = 1 → [−1,0,1]
//! filter:   kx = kernel(dx), ky = kernel(dy);  scale multiplies kx if dx = 0, else ky   (in f32, as OpenCV)
//!           dst = sepFilter2D(src, kx, ky) + delta,  border per params (default reflect-101)
//! i16 out:  ksize ∈ {−1, 1, 3, 5}, border not Reflect: exact integer V, then (scale, delta ≠ 1, 0) round_half_even(f32(V)·s + d)
//!           otherwise, integer scaled kernels: exact integer V + round_half_even(delta), saturated
//!           otherwise: OpenCV's f32 row/column pipeline in its operation order (super::deriv_float), round half to even
//! ```
//!
//! The i16 rules were measured on OpenCV 5.1.0 (its IPP HAL takes ksize ≤ 5 and Scharr; the generic filter engine
//! the rest): each model gives 0 differing pixels on a 640×480 real image, where the other models differ on up to
//! 2% of pixels. Tolerance against OpenCV: i16 exact; f32 rtol 1e-6.
//!
//! Deliberate difference: OpenCV treats every ksize ≤ 0 as Scharr; here only −1 is accepted.

use super::{deriv_float, deriv_int, separable};
use crate::error::{Error, Result, check_finite};
use crate::image::{Image, ImageView, Pixel};
use crate::{Border, simd};

/// Inputs the f32 derivative filters accept: `u8` and `f32`.
pub trait DerivInput: Pixel {}
impl DerivInput for u8 {}
impl DerivInput for f32 {}

/// Parameters of [`sobel_i16`] / [`sobel_f32`], with OpenCV's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SobelParams {
    /// Order of the x derivative (default 1).
    pub dx: u32,
    /// Order of the y derivative (default 0).
    pub dy: u32,
    /// Aperture: 1, 3, 5, 7 (default 3); -1 selects Scharr (`FILTER_SCHARR`).
    pub ksize: i32,
    /// Factor applied to the result (default 1).
    pub scale: f64,
    /// Added to the result (default 0).
    pub delta: f64,
    /// Border (default reflect-101).
    pub border: Border,
}

impl Default for SobelParams {
    fn default() -> Self {
        SobelParams { dx: 1, dy: 0, ksize: 3, scale: 1.0, delta: 0.0, border: Border::Reflect101 }
    }
}

/// Parameters of [`scharr_i16`] / [`scharr_f32`], with OpenCV's defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScharrParams {
    /// Order of the x derivative: 0 or 1 (default 1).
    pub dx: u32,
    /// Order of the y derivative: 0 or 1, with dx + dy = 1 (default 0).
    pub dy: u32,
    /// Factor applied to the result (default 1).
    pub scale: f64,
    /// Added to the result (default 0).
    pub delta: f64,
    /// Border (default reflect-101).
    pub border: Border,
}

impl Default for ScharrParams {
    fn default() -> Self {
        ScharrParams { dx: 1, dy: 0, scale: 1.0, delta: 0.0, border: Border::Reflect101 }
    }
}

const WHAT: &str = "deriv_kernels";

/// Integer Sobel kernel of `order` and size `n` (odd, `order < n`), OpenCV's `getSobelKernel` construction.
fn sobel_int(order: u32, n: usize) -> Vec<i64> {
    if n == 1 {
        return vec![1];
    }
    let mut k = vec![0i64; n + 1];
    k[0] = 1;
    for _ in 0..n - order as usize - 1 {
        for j in (1..=n).rev() {
            k[j] += k[j - 1];
        }
    }
    for _ in 0..order {
        for j in (1..=n).rev() {
            k[j] -= k[j - 1];
        }
        for v in k.iter_mut() {
            *v = -*v;
        }
    }
    k.truncate(n);
    k
}

/// An integer kernel and its normalization divisor.
type AxisKernel = (Vec<i64>, f64);

/// Integer kernels (kx, ky) and the per-axis normalization divisors, after OpenCV's validation.
fn int_kernels(dx: u32, dy: u32, ksize: i32) -> Result<(AxisKernel, AxisKernel)> {
    if ksize == -1 {
        if dx + dy != 1 {
            return Err(Error::invalid(WHAT, "dx + dy", dx + dy, "Scharr needs dx + dy = 1"));
        }
        let k = |o: u32| {
            if o == 0 { (vec![3, 10, 3], 32.0) } else { (vec![-1, 0, 1], 1.0) }
        };
        return Ok((k(dx), k(dy)));
    }
    if ksize < 1 || ksize % 2 == 0 || ksize > 31 {
        return Err(Error::InvalidKernelSize {
            what: WHAT,
            ksize: i64::from(ksize),
            reason: "must be -1 (Scharr) or odd in 1..=31",
        });
    }
    if dx + dy == 0 {
        return Err(Error::invalid(WHAT, "dx + dy", 0, "at least one derivative order must be positive"));
    }
    let axis = |o: u32, name: &'static str| -> Result<AxisKernel> {
        let n = if ksize == 1 && o > 0 { 3 } else { ksize as usize };
        if o as usize >= n {
            return Err(Error::invalid(
                WHAT,
                name,
                o,
                "the order must be smaller than the kernel size (3 for ksize 1)",
            ));
        }
        Ok((sobel_int(o, n), (1u64 << (n - o as usize - 1)) as f64))
    };
    Ok((axis(dx, "dx")?, axis(dy, "dy")?))
}

/// OpenCV `getDerivKernels(dx, dy, ksize, normalize)`: the (x, y) kernels, as f32.
///
/// `ksize` −1 gives Scharr (dx + dy = 1), otherwise odd 1..=31; ksize 1 means a 3-tap derivative without
/// smoothing. `normalize` divides the smoothing part as OpenCV (Sobel: 2^(n−o−1) per axis; Scharr: 32).
///
/// ```
/// use peregrine_kernels::filter::deriv_kernels;
/// let (kx, ky) = deriv_kernels(1, 0, 3, false)?;
/// assert_eq!((kx, ky), (vec![-1.0, 0.0, 1.0], vec![1.0, 2.0, 1.0]));
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn deriv_kernels(dx: u32, dy: u32, ksize: i32, normalize: bool) -> Result<(Vec<f32>, Vec<f32>)> {
    let ((kx, nx), (ky, ny)) = int_kernels(dx, dy, ksize)?;
    let conv = |k: &[i64], d: f64| -> Vec<f32> {
        let s = if normalize { 1.0 / d } else { 1.0 };
        k.iter().map(|&v| (v as f64 * s) as f32).collect()
    };
    Ok((conv(&kx, nx), conv(&ky, ny)))
}

/// The f32 kernels OpenCV's Sobel filters with: `scale` folded into the smoothing axis, in f32.
fn scaled_kernels(dx: u32, dy: u32, ksize: i32, scale: f64) -> Result<(Vec<f32>, Vec<f32>)> {
    let (mut kx, mut ky) = deriv_kernels(dx, dy, ksize, false)?;
    if scale != 1.0 {
        let k = if dx == 0 { &mut kx } else { &mut ky };
        for v in k.iter_mut() {
            *v *= scale as f32;
        }
    }
    Ok((kx, ky))
}

fn check_common<T: Pixel>(
    what: &'static str,
    src: &ImageView<'_, T>,
    scale: f64,
    delta: f64,
    border: Border,
) -> Result<()> {
    src.require_non_empty(what)?;
    check_finite(what, "scale", scale)?;
    check_finite(what, "delta", delta)?;
    check_finite(what, "border value", border.value())
}

fn deriv_i16(
    what: &'static str,
    src: ImageView<'_, u8>,
    dx: u32,
    dy: u32,
    ksize: i32,
    scale: f64,
    delta: f64,
    border: Border,
) -> Result<Image<i16>> {
    check_common(what, &src, scale, delta, border)?;
    let level = simd::level();
    let to_int = |k: &[f32]| -> Vec<i64> { k.iter().map(|&v| v as i64).collect() };
    if matches!(ksize, -1 | 1 | 3 | 5) && border != Border::Reflect {
        // OpenCV 5.1 (IPP HAL): exact integer derivative, then f32 scale and delta, rounded half to even.
        let (kx, ky) = deriv_kernels(dx, dy, ksize, false)?;
        let post = (scale != 1.0 || delta != 0.0).then_some((scale as f32, delta as f32));
        return Ok(deriv_int::filter_u8_i16(level, src, &to_int(&kx), &to_int(&ky), 0, post, border));
    }
    let (kx, ky) = scaled_kernels(dx, dy, ksize, scale)?;
    let integral = |k: &[f32]| k.iter().all(|&v| v == v.trunc() && v.abs() < 2.0e9);
    if integral(&kx) && integral(&ky) {
        // OpenCV's CV_32S buffer path: the delta is rounded (half to even) to an integer first.
        let d = delta.round_ties_even().clamp(-1e12, 1e12) as i64;
        return Ok(deriv_int::filter_u8_i16(level, src, &to_int(&kx), &to_int(&ky), d, None, border));
    }
    // OpenCV's generic float path: f32 row then column filter, in its exact operation order (see deriv_float).
    Ok(deriv_float::filter_u8_i16(level, src, &kx, &ky, delta as f32, border))
}

fn deriv_f32<T: DerivInput>(
    what: &'static str,
    src: ImageView<'_, T>,
    dx: u32,
    dy: u32,
    ksize: i32,
    scale: f64,
    delta: f64,
    border: Border,
) -> Result<Image<f32>> {
    check_common(what, &src, scale, delta, border)?;
    let (kx, ky) = scaled_kernels(dx, dy, ksize, scale)?;
    Ok(separable::filter_f32(simd::level(), src, &kx, &ky, delta as f32, border))
}

/// OpenCV `Sobel(src, CV_16S, dx, dy, ksize, scale, delta, borderType)` on 8-bit input.
///
/// Bit-exact, including saturation. Errors: empty image, bad ksize or orders (see [`deriv_kernels`]), non-finite
/// scale, delta or border value.
///
/// ```
/// use peregrine_kernels::{Image, filter::{sobel_i16, SobelParams}};
/// let img = Image::from_fn(5, 3, |x, _| (x * 10) as u8);
/// let gx = sobel_i16(img.view(), &SobelParams::default())?;
/// assert_eq!(gx.row(1), &[0, 80, 80, 80, 0]);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn sobel_i16(src: ImageView<'_, u8>, params: &SobelParams) -> Result<Image<i16>> {
    let p = params;
    deriv_i16("sobel_i16", src, p.dx, p.dy, p.ksize, p.scale, p.delta, p.border)
}

/// OpenCV `Sobel(src, CV_32F, dx, dy, ksize, scale, delta, borderType)` on 8-bit or f32 input (rtol 1e-6).
///
/// ```
/// use peregrine_kernels::{Image, filter::{sobel_f32, SobelParams}};
/// let img = Image::from_fn(5, 3, |_, y| y as f32);
/// let gy = sobel_f32(img.view(), &SobelParams { dx: 0, dy: 1, scale: 0.125, ..Default::default() })?;
/// assert_eq!(gy.row(1), &[1.0; 5]);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn sobel_f32<T: DerivInput>(src: ImageView<'_, T>, params: &SobelParams) -> Result<Image<f32>> {
    let p = params;
    deriv_f32("sobel_f32", src, p.dx, p.dy, p.ksize, p.scale, p.delta, p.border)
}

/// OpenCV `Scharr(src, CV_16S, dx, dy, scale, delta, borderType)` on 8-bit input (bit-exact).
///
/// ```
/// use peregrine_kernels::{Image, filter::{scharr_i16, ScharrParams}};
/// let img = Image::from_fn(5, 3, |x, _| x as u8);
/// assert_eq!(scharr_i16(img.view(), &ScharrParams::default())?.row(1), &[0, 32, 32, 32, 0]);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn scharr_i16(src: ImageView<'_, u8>, params: &ScharrParams) -> Result<Image<i16>> {
    let p = params;
    deriv_i16("scharr_i16", src, p.dx, p.dy, -1, p.scale, p.delta, p.border)
}

/// OpenCV `Scharr(src, CV_32F, dx, dy, scale, delta, borderType)` on 8-bit or f32 input (rtol 1e-6).
///
/// ```
/// use peregrine_kernels::{Image, filter::{scharr_f32, ScharrParams}};
/// let img = Image::from_fn(5, 3, |x, _| x as f32);
/// assert_eq!(scharr_f32(img.view(), &ScharrParams::default())?.row(1), &[0.0, 32.0, 32.0, 32.0, 0.0]);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn scharr_f32<T: DerivInput>(src: ImageView<'_, T>, params: &ScharrParams) -> Result<Image<f32>> {
    let p = params;
    deriv_f32("scharr_f32", src, p.dx, p.dy, -1, p.scale, p.delta, p.border)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::test_util::noise32 as noise;

    #[test]
    fn kernels_match_opencv_tables() {
        // Literal values printed by cv2.getDerivKernels (OpenCV 5.1.0).
        assert_eq!(deriv_kernels(2, 0, 1, false).unwrap(), (vec![1.0, -2.0, 1.0], vec![1.0]));
        assert_eq!(deriv_kernels(1, 1, 1, false).unwrap(), (vec![-1.0, 0.0, 1.0], vec![-1.0, 0.0, 1.0]));
        assert_eq!(deriv_kernels(4, 0, 5, false).unwrap().0, vec![1.0, -4.0, 6.0, -4.0, 1.0]);
        assert_eq!(deriv_kernels(1, 0, 7, false).unwrap().0, vec![-1.0, -4.0, -5.0, 0.0, 5.0, 4.0, 1.0]);
        assert_eq!(deriv_kernels(2, 0, 7, false).unwrap().0, vec![1.0, 2.0, -1.0, -4.0, -1.0, 2.0, 1.0]);
        assert_eq!(deriv_kernels(0, 1, -1, true).unwrap(), (vec![0.09375, 0.3125, 0.09375], vec![-1.0, 0.0, 1.0]));
        assert_eq!(deriv_kernels(0, 2, 5, true).unwrap().1, vec![0.25, 0.0, -0.5, 0.0, 0.25]);
        let (kx, ky) = deriv_kernels(1, 0, 31, false).unwrap();
        assert_eq!((kx[11], ky[10], ky[15]), (-14567280.0, 30045016.0, 155117520.0));
    }

    #[test]
    fn invalid_orders_and_sizes() {
        for (dx, dy, k) in [(3, 0, 3), (0, 0, 3), (3, 0, 1), (1, 0, 4), (1, 0, 33), (2, 0, -1), (1, 1, -1), (1, 0, 0)] {
            assert!(deriv_kernels(dx, dy, k, false).is_err(), "{dx} {dy} {k}");
        }
        let img = crate::Image::<u8>::new(4, 4);
        let p = SobelParams { scale: f64::NAN, ..Default::default() };
        assert!(sobel_i16(img.view(), &p).is_err());
        assert!(sobel_i16(crate::Image::<u8>::new(0, 4).view(), &SobelParams::default()).is_err());
    }

    #[test]
    fn integer_path_wide_equals_scalar_and_direct_model() {
        // Tolerance: exact. Whole images through the band driver: widths 0..=3·16+3, heights 1..=5, offset strided
        // views, every border; compared with a direct 2-D integer sum through Border::index.
        for (dx, dy, k) in [(1, 0, 3), (0, 1, -1), (1, 0, -1), (1, 1, 1), (2, 0, 5)] {
            let (kx, ky) = deriv_kernels(dx, dy, k, false).unwrap();
            let ix: Vec<i64> = kx.iter().map(|&v| v as i64).collect();
            let iy: Vec<i64> = ky.iter().map(|&v| v as i64).collect();
            for border in [Border::Reflect101, Border::Reflect, Border::Replicate, Border::Constant(9.0)] {
                for w in 0..=3 * 16 + 3 {
                    for h in 1..=5 {
                        let stride = w + 2;
                        let buf = noise(stride * h + 1, (w * 5 + h) as u32);
                        let v = ImageView::new(&buf[1..], w, h, stride).unwrap();
                        let a = deriv_int::filter_u8_i16(simd::SimdLevel::Scalar, v, &ix, &iy, 0, None, border);
                        let b = deriv_int::filter_u8_i16(simd::SimdLevel::Wide, v, &ix, &iy, 0, None, border);
                        assert_eq!(a, b, "{dx}{dy} k{k} {w}×{h} {border:?}");
                        for y in 0..h {
                            for x in 0..w {
                                let mut s = 0i64;
                                for (j, &b) in iy.iter().enumerate() {
                                    for (i, &a) in ix.iter().enumerate() {
                                        let px = (x + i) as isize - (ix.len() / 2) as isize;
                                        let py = (y + j) as isize - (iy.len() / 2) as isize;
                                        s += a
                                            * b
                                            * match (border.index(px, w), border.index(py, h)) {
                                                (Some(xx), Some(yy)) => i64::from(v.row(yy)[xx]),
                                                _ => 9,
                                            };
                                    }
                                }
                                assert_eq!(i64::from(a.row(y)[x]), s, "{dx}{dy} k{k} {w}×{h} {border:?} ({x},{y})");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn parallel_equals_sequential() {
        let (w, h) = (300, 200);
        let buf = noise(w * h, 11);
        let v = ImageView::from_slice(&buf, w, h).unwrap();
        let vf: Vec<f32> = buf.iter().map(|&x| f32::from(x)).collect();
        let vf = ImageView::from_slice(&vf, w, h).unwrap();
        let p7 = SobelParams { dx: 1, dy: 1, ksize: 7, scale: 0.3, delta: 1.5, ..Default::default() };
        let run = |t: usize| {
            crate::par::with_threads(t, || {
                (
                    sobel_i16(v, &SobelParams::default()).unwrap(),
                    sobel_i16(v, &p7).unwrap(),
                    scharr_i16(v, &ScharrParams { scale: 0.5, delta: 0.5, ..Default::default() }).unwrap(),
                    sobel_f32(vf, &p7).unwrap(),
                )
            })
        };
        assert_eq!(run(1), run(3));
    }

    #[test]
    fn one_pass_path_of_large_images_equals_scalar() {
        // Tolerance: exact. Images of ≥ 2^20 pixels take the one-pass kernels for every constant Sobel/Scharr pair
        // (smaller ones only for add-only vertical taps), so this checks the Scharr and ksize-5 pairs there too,
        // on an odd width (unaligned rows) with every border.
        let (w, h) = (1029, 1020);
        let buf = noise(w * h, 7);
        let v = ImageView::from_slice(&buf, w, h).unwrap();
        for (dx, dy, k) in [(1, 0, -1), (0, 1, -1), (1, 0, 5), (0, 2, 5), (1, 1, 3)] {
            let (kx, ky) = deriv_kernels(dx, dy, k, false).unwrap();
            let to_int = |k: &[f32]| -> Vec<i64> { k.iter().map(|&v| v as i64).collect() };
            let (ix, iy) = (to_int(&kx), to_int(&ky));
            for border in [Border::Reflect101, Border::Replicate, Border::Constant(9.0)] {
                let a = deriv_int::filter_u8_i16(simd::SimdLevel::Scalar, v, &ix, &iy, 0, None, border);
                let b = deriv_int::filter_u8_i16(simd::SimdLevel::Wide, v, &ix, &iy, 3, None, border);
                let a3 = a.map(|x| x.wrapping_add(3));
                assert_eq!(a3, b, "{dx}{dy} k{k} {border:?}");
            }
        }
    }
}
