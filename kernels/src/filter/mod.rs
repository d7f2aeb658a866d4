//! Linear filters: Gaussian, general separable, box, and derivative (Sobel/Scharr) filters.

pub mod box_filter;
pub mod deriv;
pub mod gaussian;
pub mod sep_filter;

pub use box_filter::box_filter;
pub use deriv::{DerivInput, ScharrParams, SobelParams, deriv_kernels, scharr_f32, scharr_i16, sobel_f32, sobel_i16};
pub use gaussian::{GaussianPixel, gaussian_blur, gaussian_kernel, gaussian_ksize_for_sigma};
pub use sep_filter::sep_filter_2d;
