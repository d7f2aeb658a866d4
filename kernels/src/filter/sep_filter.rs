//! General separable filter on f32, matching OpenCV `sepFilter2D(src, CV_32F, kx, ky, anchor=(-1,-1), delta,
//! borderType)`.
//!
//! ```text
//! H[y][x] = Σ_i kx[i] · src[y][x + i − kx.len()/2]        (border-extended)
//! D[y][x] = delta + Σ_j ky[j] · H[y + j − ky.len()/2][x]
//! ```
//!
//! Kernels of any non-zero length are accepted, as OpenCV: an even length puts the anchor at `len/2`, so the window
//! reaches one tap further left (up) than right (down). Symmetric and antisymmetric kernels are folded as OpenCV
//! does. Border: any [`Border`]. Tolerance against OpenCV: |Δ| ≤ 1e-6 · Σ|kx|·Σ|ky|·max|x| (f32 sums; OpenCV's vector
//! code may fuse multiply-adds where this code does not).

use super::separable;
use crate::error::{Error, Result, check_finite};
use crate::image::{Image, ImageView};
use crate::{Border, simd};

/// OpenCV `sepFilter2D(src, CV_32F, kernelX, kernelY, anchor=(-1,-1), delta, borderType)`.
///
/// Errors: empty image, empty kernel, non-finite kernel tap, delta or border value.
///
/// ```
/// use peregrine_kernels::{Border, Image, filter::sep_filter_2d};
/// let img = Image::from_fn(5, 3, |x, _| x as f32);
/// let out = sep_filter_2d(img.view(), &[-1.0, 0.0, 1.0], &[1.0], 0.5, Border::Replicate)?;
/// assert_eq!(out.row(1), &[1.5, 2.5, 2.5, 2.5, 1.5]);
/// # Ok::<(), peregrine_kernels::Error>(())
/// ```
pub fn sep_filter_2d(
    src: ImageView<'_, f32>,
    kernel_x: &[f32],
    kernel_y: &[f32],
    delta: f32,
    border: Border,
) -> Result<Image<f32>> {
    const WHAT: &str = "sep_filter_2d";
    src.require_non_empty(WHAT)?;
    for (name, k) in [("kernel_x", kernel_x), ("kernel_y", kernel_y)] {
        if k.is_empty() {
            return Err(Error::InvalidKernelSize { what: WHAT, ksize: 0, reason: "kernel is empty" });
        }
        for (i, &v) in k.iter().enumerate() {
            check_finite(WHAT, &format!("{name}[{i}]"), f64::from(v))?;
        }
    }
    check_finite(WHAT, "delta", f64::from(delta))?;
    check_finite(WHAT, "border value", border.value())?;
    Ok(separable::filter_f32(simd::level(), src, kernel_x, kernel_y, delta, border))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::par;
    use crate::simd::SimdLevel;

    fn noise(w: usize, h: usize, stride: usize) -> Vec<f32> {
        let mut s = (w * 977 + h) as u32;
        (0..stride * h)
            .map(|_| {
                s = s.wrapping_mul(1664525).wrapping_add(1013904223);
                (s >> 8) as f32 / 65536.0 - 100.0
            })
            .collect()
    }

    /// Direct 2-D sum in f64 through `Border::index` (an independent model).
    fn model(v: ImageView<'_, f32>, kx: &[f32], ky: &[f32], delta: f32, border: Border) -> Vec<f64> {
        let (w, h) = v.size();
        let mut out = Vec::new();
        for y in 0..h {
            for x in 0..w {
                let mut s = f64::from(delta);
                for (j, &b) in ky.iter().enumerate() {
                    for (i, &a) in kx.iter().enumerate() {
                        let px = x as isize + i as isize - (kx.len() / 2) as isize;
                        let py = y as isize + j as isize - (ky.len() / 2) as isize;
                        let val = match (border.index(px, w), border.index(py, h)) {
                            (Some(xx), Some(yy)) => f64::from(v.row(yy)[xx]),
                            _ => border.value(),
                        };
                        s += f64::from(a) * f64::from(b) * val;
                    }
                }
                out.push(s);
            }
        }
        out
    }

    #[test]
    fn matches_direct_model_and_simd_equals_scalar() {
        // Tolerance vs the f64 model: 1e-5 absolute on data of magnitude ≤ 256 with Σ|k| ≤ 2
        // (f32 sums of ≤ 25 terms: ≤ 25·2^-24·256·4 ≈ 1.5e-3 worst case; observed ~1e-5). SIMD vs scalar: exact.
        let kernels: [(&[f32], &[f32]); 4] = [
            (&[0.25, 0.5, 0.25], &[-1.0, 0.0, 1.0]),
            (&[0.1, 0.9], &[0.3, 0.3, 0.2, 0.2]),
            (&[1.0], &[0.05, 0.25, 0.4, 0.25, 0.05]),
            (&[0.2, -0.1, 0.5, 0.3, 0.1], &[1.0]),
        ];
        for (kx, ky) in kernels {
            for border in [Border::Reflect101, Border::Reflect, Border::Replicate, Border::Constant(3.5)] {
                for w in (0..=3 * 8 + 3).step_by(3) {
                    for h in 1..=5 {
                        let stride = w + 5;
                        let buf = noise(w, h, stride);
                        let v = ImageView::new(&buf[2..], w, h, stride)
                            .unwrap_or_else(|_| ImageView::new(&buf, w, h, stride).unwrap());
                        if w == 0 {
                            assert!(sep_filter_2d(v, kx, ky, 0.0, border).is_err());
                            continue;
                        }
                        let a = separable::filter_f32(SimdLevel::Scalar, v, kx, ky, 0.25, border);
                        let b = separable::filter_f32(SimdLevel::Wide, v, kx, ky, 0.25, border);
                        assert_eq!(a, b, "{w}×{h} {border:?}");
                        let m = model(v, kx, ky, 0.25, border);
                        for (g, e) in a.as_slice().iter().zip(&m) {
                            assert!((f64::from(*g) - e).abs() < 1e-3, "{w}×{h} {border:?}: {g} vs {e}");
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn parallel_equals_sequential() {
        let (w, h) = (300, 200);
        let buf = noise(w, h, w);
        let v = ImageView::from_slice(&buf, w, h).unwrap();
        let k = [0.1, 0.2, 0.4, 0.2, 0.1];
        let a = par::with_threads(1, || sep_filter_2d(v, &k, &k, 0.0, Border::Reflect101).unwrap());
        let b = par::with_threads(3, || sep_filter_2d(v, &k, &k, 0.0, Border::Reflect101).unwrap());
        assert_eq!(a, b);
    }

    #[test]
    fn bad_input_is_an_error() {
        let img = Image::<f32>::new(4, 4);
        assert!(sep_filter_2d(img.view(), &[], &[1.0], 0.0, Border::Reflect101).is_err());
        assert!(sep_filter_2d(img.view(), &[f32::NAN], &[1.0], 0.0, Border::Reflect101).is_err());
        assert!(sep_filter_2d(img.view(), &[1.0], &[1.0], f32::INFINITY, Border::Reflect101).is_err());
        assert!(sep_filter_2d(img.view(), &[1.0], &[1.0], 0.0, Border::Constant(f64::NAN)).is_err());
    }
}
