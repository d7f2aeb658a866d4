//! # peregrine-stereo
//!
//! Stereo vision on top of `peregrine-kernels` (issue 6):
//! * [`rig`]: a rectified rig (intrinsics, baseline, Q, depth ↔ disparity, JSON);
//! * [`bm`]: block matching, bit-exact with OpenCV's `StereoBM`;
//! * [`postprocess`]: `filter_speckles`, `validate_disparity` (OpenCV semantics);
//! * [`sparse`]: disparity of given left-image points (ZNCC search, Lucas–Kanade sub-pixel refinement, left–right
//!   and depth-edge checks) with a confidence;
//! * [`triangulate`]: `triangulate_points`, `reproject_image_to_3d`;
//! * [`disparity`]: the place of semi-global matching (`StereoSGBM`, another branch).

pub mod bm;
pub mod disparity;
pub mod error;
pub mod postprocess;
pub mod rig;
pub mod sgbm;
pub mod sparse;
pub mod triangulate;

pub use error::{Error, Result};
