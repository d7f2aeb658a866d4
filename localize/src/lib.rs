//! # peregrine-localize
//!
//! Mobile-robot localizers built on `peregrine-kernels` and `peregrine-stereo`:
//! * [`tof`]: the time-of-flight localizer by Harris corners and spatial relations (after Almansa-Valverde et al.);
//! * [`sim`]: the SR4000-like ToF camera simulator that tests it;
//! * [`stereo_cam`]: the stereo-camera localizer (a later issue).

pub mod error;
pub mod sim;
pub mod stereo_cam;
pub mod tof;

pub use error::{Error, Result};
