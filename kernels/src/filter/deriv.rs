//! Sobel and Scharr derivatives (OpenCV `Sobel`, `Scharr`, `getDerivKernels`). STUB: being written.

use crate::{Border, Image, ImageView, Pixel, Result};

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

/// OpenCV `getDerivKernels(dx, dy, ksize, normalize)`: the (x, y) kernels.
pub fn deriv_kernels(dx: u32, dy: u32, ksize: i32, normalize: bool) -> Result<(Vec<f32>, Vec<f32>)> {
    let _ = (dx, dy, ksize, normalize);
    unimplemented!("deriv_kernels")
}

/// OpenCV `Sobel(src, CV_16S, …)` on 8-bit input.
pub fn sobel_i16(src: ImageView<'_, u8>, params: &SobelParams) -> Result<Image<i16>> {
    let _ = (src, params);
    unimplemented!("sobel_i16")
}

/// OpenCV `Sobel(src, CV_32F, …)` on 8-bit or f32 input.
pub fn sobel_f32<T: DerivInput>(src: ImageView<'_, T>, params: &SobelParams) -> Result<Image<f32>> {
    let _ = (src, params);
    unimplemented!("sobel_f32")
}

/// OpenCV `Scharr(src, CV_16S, …)` on 8-bit input.
pub fn scharr_i16(src: ImageView<'_, u8>, params: &ScharrParams) -> Result<Image<i16>> {
    let _ = (src, params);
    unimplemented!("scharr_i16")
}

/// OpenCV `Scharr(src, CV_32F, …)` on 8-bit or f32 input.
pub fn scharr_f32<T: DerivInput>(src: ImageView<'_, T>, params: &ScharrParams) -> Result<Image<f32>> {
    let _ = (src, params);
    unimplemented!("scharr_f32")
}
