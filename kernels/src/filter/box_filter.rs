//! Box filter on f32 (OpenCV `boxFilter`). STUB: being written.

use crate::{Border, Image, ImageView, Result};

/// OpenCV `boxFilter(src, CV_32F, ksize=(w, h), anchor=(-1,-1), normalize, borderType)`.
pub fn box_filter(src: ImageView<'_, f32>, ksize: (usize, usize), normalize: bool, border: Border) -> Result<Image<f32>> {
    let _ = (src, ksize, normalize, border);
    unimplemented!("box_filter")
}
