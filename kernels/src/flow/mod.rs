//! Sparse optical flow: OpenCV-compatible optical-flow pyramids and pyramidal Lucas-Kanade.
//!
//! ```text
//! P = build_optical_flow_pyramid(prev, win, max_level)     padded levels + interleaved Scharr (Ix, Iy)
//! N = build_optical_flow_pyramid(next, win, max_level)
//! for each point (in parallel): for L = top … 0: Gauss-Newton on the window, 14-bit fixed-point bilinear
//! ```
//!
//! * [`build_optical_flow_pyramid`] — `cv::buildOpticalFlowPyramid` (bit-exact levels and derivatives).
//! * [`calc_optical_flow_pyr_lk`] — `cv::calcOpticalFlowPyrLK` (≤ 1e-3 px on ≥ 99 % of points).
//! * [`Tracker`] — keeps pyramids between frames and offers a forward-backward check.
//!
//! Module map: `pyramid.rs` (levels, padding, Scharr), `window.rs` (the fixed-point window loops, scalar and
//! `wide`), `z512.rs` (the same loops in AVX-512BW `i16` lanes, windows up to 31 × 31, compiled when the build has
//! AVX-512), `avx2.rs` (the same loops in 128-bit `i16x8` chunks, compiled for AVX2 builds without AVX-512), `lk.rs`
//! (the per-point iteration), `tracker.rs` (frame-to-frame state), `sparse.rs` (derivatives only where the windows
//! of known points read them, for the pyramid `calc_optical_flow_pyr_lk` builds itself).

#[cfg(all(
    target_arch = "x86_64",
    target_feature = "avx2",
    not(all(target_feature = "avx512bw", target_feature = "avx512vl"))
))]
mod avx2;
mod lk;
mod pyramid;
mod sparse;
mod tracker;
mod window;
#[cfg(all(target_arch = "x86_64", target_feature = "avx512bw", target_feature = "avx512vl"))]
mod z512;

pub use lk::{LkOutput, LkParams, calc_optical_flow_pyr_lk, calc_optical_flow_pyr_lk_pyramids};
pub use pyramid::{FlowPyramid, build_optical_flow_pyramid, pyramid_max_level};
pub use tracker::Tracker;

#[cfg(test)]
mod tests;
