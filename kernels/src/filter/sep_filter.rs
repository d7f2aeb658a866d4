//! General separable filter on f32 (OpenCV `sepFilter2D`). STUB: being written.

use crate::{Border, Image, ImageView, Result};

/// OpenCV `sepFilter2D(src, CV_32F, kernelX, kernelY, anchor=(-1,-1), delta, borderType)`.
pub fn sep_filter_2d(
    src: ImageView<'_, f32>,
    kernel_x: &[f32],
    kernel_y: &[f32],
    delta: f32,
    border: Border,
) -> Result<Image<f32>> {
    let _ = (src, kernel_x, kernel_y, delta, border);
    unimplemented!("sep_filter_2d")
}
