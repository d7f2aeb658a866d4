//! # Peregrine
//!
//! Pure-Rust computer vision for mobile-robot localization, with no OpenCV anywhere in the build.
//!
//! This facade re-exports the workspace crates:
//! * [`kernels`]: image core and kernels (filters, derivatives, corners), validated against OpenCV 5.1;
//! * [`stereo`]: stereo rig model, disparity, triangulation;
//! * [`localize`]: the time-of-flight and stereo localizers.

pub use peregrine_kernels as kernels;
pub use peregrine_localize as localize;
pub use peregrine_stereo as stereo;

pub use peregrine_kernels::{Border, Error, Image, ImageView, ImageViewMut, Result};
