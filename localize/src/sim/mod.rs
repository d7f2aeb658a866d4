//! The time-of-flight camera simulator: an SR4000-like camera ray-casting a JSON scene along a planar trajectory.
//!
//! ```text
//! for each pose p_i of the trajectory:
//!     for each pixel: ray from the camera (mounted on the robot at p_i) → nearest object → range r
//!     r' = r + noise, flying pixels at depth edges, dropouts, range limit / wrap
//!     XYZ = r' · unit ray (camera frame: x right, y up, z forward)
//! write frames/NNNNNN_xyz.npy, frames/NNNNNN_amp.npy, groundtruth.txt (TUM), scene.json, camera.json
//! ```
//! Deterministic for a seed: each (seed, frame, row) has its own [`Rng`] stream. See [`camera`] for the noise model,
//! [`scene`] for the JSON scene format, [`lab`] for the default laboratory, [`trajectory`] for paths and
//! [`sequence`] for the folder format. The library call behind `peregrine sim tof` is [`write_sequence`].

pub mod camera;
pub mod lab;
pub mod rng;
pub mod scene;
pub mod sequence;
pub mod trajectory;

pub use camera::{Mounting, NoiseModel, TofCamera, TofFrame};
pub use rng::Rng;
pub use scene::{Hit, Object, Room, Scene};
pub use sequence::{CameraFile, Sequence, SimConfig, read_xyz_npy, simulate_frames, write_sequence};
pub use trajectory::{Pose2, Trajectory, wrap_angle};

#[cfg(test)]
mod tests;
