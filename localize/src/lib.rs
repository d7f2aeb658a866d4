//! # peregrine-localize
//!
//! Mobile-robot localizers built on `peregrine-kernels` and `peregrine-stereo`. This crate is a skeleton: its
//! modules name the two systems the later issues fill in.

pub mod error;
pub mod stereo_cam;
pub mod tof;

pub use error::{Error, Result};
