//! Histogram kernels.

pub mod equalize;

pub use equalize::{calc_hist, equalize_hist};
