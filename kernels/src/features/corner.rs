//! Harris and min-eigenvalue corner responses (OpenCV `cornerHarris`, `cornerMinEigenVal`). STUB: being written.

use crate::{Border, Image, ImageView, Pixel, Result};

/// Inputs the corner kernels accept: `u8` (gradients scaled by 1/255 as OpenCV) and `f32`.
pub trait CornerInput: Pixel {}
impl CornerInput for u8 {}
impl CornerInput for f32 {}

/// OpenCV `cornerHarris(src, blockSize, ksize, k, borderType)`; `ksize = -1` uses Scharr.
pub fn corner_harris<T: CornerInput>(
    src: ImageView<'_, T>,
    block_size: usize,
    ksize: i32,
    k: f64,
    border: Border,
) -> Result<Image<f32>> {
    let _ = (src, block_size, ksize, k, border);
    unimplemented!("corner_harris")
}

/// OpenCV `cornerMinEigenVal(src, blockSize, ksize=ksize, borderType)`; `ksize = -1` uses Scharr.
pub fn corner_min_eigen_val<T: CornerInput>(
    src: ImageView<'_, T>,
    block_size: usize,
    ksize: i32,
    border: Border,
) -> Result<Image<f32>> {
    let _ = (src, block_size, ksize, border);
    unimplemented!("corner_min_eigen_val")
}
