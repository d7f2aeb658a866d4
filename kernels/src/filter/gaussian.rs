//! Gaussian kernels and Gaussian blur (OpenCV `getGaussianKernel`, `GaussianBlur`). STUB: being written.

use crate::{Border, Image, ImageView, Pixel, Result};

/// Pixel types [`gaussian_blur`] accepts: `u8`, `u16` (bit-exact fixed point) and `f32`.
pub trait GaussianPixel: Pixel {}
impl GaussianPixel for u8 {}
impl GaussianPixel for u16 {}
impl GaussianPixel for f32 {}

/// OpenCV `getGaussianKernel(ksize, sigma, CV_64F)`.
pub fn gaussian_kernel(ksize: usize, sigma: f64) -> Result<Vec<f64>> {
    let _ = (ksize, sigma);
    unimplemented!("gaussian_kernel")
}

/// OpenCV's kernel size for a sigma when ksize is 0: `cvRound(sigma * (u8 ? 3 : 4) * 2 + 1) | 1`.
pub fn gaussian_ksize_for_sigma(sigma: f64, depth: crate::Depth) -> usize {
    let _ = (sigma, depth);
    unimplemented!("gaussian_ksize_for_sigma")
}

/// OpenCV `GaussianBlur(src, ksize=(w, h), sigmaX, sigmaY, borderType)`.
pub fn gaussian_blur<T: GaussianPixel>(
    src: ImageView<'_, T>,
    ksize: (usize, usize),
    sigma_x: f64,
    sigma_y: f64,
    border: Border,
) -> Result<Image<T>> {
    let _ = (src, ksize, sigma_x, sigma_y, border);
    unimplemented!("gaussian_blur")
}
