//! Corner responses, good-features-to-track and sub-pixel corner refinement.

pub mod corner;
mod corner_exact;
mod corner_fused;
mod corner_scalar;
pub mod gftt;
mod gftt_nms;
pub mod subpix;
#[cfg(test)]
mod subpix_tests;
mod subpix_window;

pub use corner::{CornerInput, corner_harris, corner_min_eigen_val};
pub use gftt::{Corner, GfttParams, good_features_to_track, select_corners};
pub use subpix::{SubPixParams, corner_sub_pix};
