//! Linear filters: Gaussian, general separable, box, and derivative (Sobel/Scharr) filters.
//!
//! File tree: `engine` (the row-first band driver and border padding shared by all), `vfirst` (the
//! vertical-first driver of the exact integer fast paths, and the output builder that skips zero-filling),
//! `separable` (the f32 row/column passes), `gauss_fixed` (the bit-exact u8/u16 Gaussian, scalar oracle) and
//! `gauss_vf` (its u8 fast path), `deriv_int` (the integer Sobel/Scharr, scalar oracle) and `deriv_vf` (its fast
//! path), `deriv_float` (OpenCV's float path of Sobel/Scharr to i16, in its operation order), and one file per public family.

pub mod box_filter;
pub mod deriv;
mod deriv_float;
mod deriv_int;
mod deriv_vf;
mod engine;
mod gauss_fixed;
mod gauss_vf;
pub mod gaussian;
pub mod sep_filter;
mod separable;
mod soft_exp;
mod vfirst;

pub use box_filter::box_filter;
pub use deriv::{DerivInput, ScharrParams, SobelParams, deriv_kernels, scharr_f32, scharr_i16, sobel_f32, sobel_i16};
pub use gaussian::{GaussianPixel, gaussian_blur, gaussian_kernel, gaussian_ksize_for_sigma};
pub use sep_filter::sep_filter_2d;
