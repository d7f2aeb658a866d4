//! # peregrine-kernels
//!
//! Image kernels written from scratch in Rust and validated against OpenCV 5.1: colour to grey, histogram
//! equalization, Gaussian and separable filters, box filters, Sobel/Scharr derivatives, Harris and min-eigenvalue
//! corner responses, good-features-to-track and sub-pixel corner refinement.
//!
//! Every kernel takes borrowed, strided [`ImageView`]s, validates its input (bad input is an [`Error`], never a
//! panic), has a scalar reference implementation beside its SIMD path, and runs rows in parallel on the current
//! rayon pool with results that do not depend on the thread count.
//!
//! ```
//! use peregrine_kernels::{Image, Border, filter::gaussian_blur, features::{good_features_to_track, GfttParams}};
//! let img = Image::from_fn(64, 48, |x, y| if (x / 8 + y / 8) % 2 == 0 { 30u8 } else { 220 });
//! let blurred = gaussian_blur(img.view(), (5, 5), 0.0, 0.0, Border::Reflect101)?;
//! let corners = good_features_to_track(blurred.view(), None, &GfttParams { max_corners: 20, ..Default::default() })?;
//! assert!(!corners.is_empty());
//! # Ok::<(), peregrine_kernels::Error>(())
//! ```

pub mod border;
pub mod color;
pub mod criteria;
pub mod error;
pub mod features;
pub mod filter;
pub mod flow;
pub mod geometry;
pub mod hist;
pub mod homography;
pub mod image;
pub mod io;
pub mod matching;
pub mod optim;
pub mod par;
pub mod pyramid;
mod sampling;
pub mod sift;
pub mod simd;
#[cfg(test)]
mod test_util;

pub use border::Border;
pub use criteria::TermCriteria;
pub use error::{Error, Result};
pub use image::{Depth, Image, ImageView, ImageViewMut, Pixel};
