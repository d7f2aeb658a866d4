//! Good features to track (OpenCV `goodFeaturesToTrack`). STUB: being written.

use crate::features::CornerInput;
use crate::{ImageView, Result};

/// Parameters of [`good_features_to_track`]; defaults are OpenCV's `GFTTDetector::create()` defaults.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GfttParams {
    /// Maximum corners returned, strongest first; 0 means no limit (default 1000). Negative is an error.
    pub max_corners: i32,
    /// Corners weaker than `quality_level · max response` are dropped (default 0.01).
    pub quality_level: f64,
    /// Minimum Euclidean distance between returned corners (default 1).
    pub min_distance: f64,
    /// Neighbourhood for the covariance sums (default 3).
    pub block_size: usize,
    /// Sobel aperture for the gradients (default 3).
    pub gradient_size: i32,
    /// Harris response instead of the minimum eigenvalue (default false).
    pub use_harris: bool,
    /// Harris free parameter (default 0.04).
    pub k: f64,
}

impl Default for GfttParams {
    fn default() -> Self {
        GfttParams {
            max_corners: 1000,
            quality_level: 0.01,
            min_distance: 1.0,
            block_size: 3,
            gradient_size: 3,
            use_harris: false,
            k: 0.04,
        }
    }
}

/// A detected corner: integer pixel position (as f32, as OpenCV returns) and its response.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corner {
    /// Column.
    pub x: f32,
    /// Row.
    pub y: f32,
    /// Response (min eigenvalue or Harris) at the corner.
    pub response: f32,
}

/// OpenCV `goodFeaturesToTrack(image, maxCorners, qualityLevel, minDistance, mask, blockSize, gradientSize,
/// useHarrisDetector, k)`.
pub fn good_features_to_track<T: CornerInput>(
    src: ImageView<'_, T>,
    mask: Option<ImageView<'_, u8>>,
    params: &GfttParams,
) -> Result<Vec<Corner>> {
    let _ = (src, mask, params);
    unimplemented!("good_features_to_track")
}

/// The selection half of [`good_features_to_track`], on a response map computed elsewhere.
pub fn select_corners(
    response: ImageView<'_, f32>,
    mask: Option<ImageView<'_, u8>>,
    params: &GfttParams,
) -> Result<Vec<Corner>> {
    let _ = (response, mask, params);
    unimplemented!("select_corners")
}
