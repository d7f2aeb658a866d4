//! # peregrine-stereo
//!
//! Stereo vision on top of `peregrine-kernels`. This crate is a skeleton: its modules name the pieces the stereo
//! issue fills in (rig model, block matching, semi-global matching, sparse matching, triangulation).

pub mod disparity;
pub mod error;
pub mod rig;
pub mod sgbm;
pub mod sparse;
pub mod triangulate;

pub use error::{Error, Result};
