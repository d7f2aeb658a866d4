//! Camera geometry: Rodrigues rotations, projection with OpenCV's lens distortion, point undistortion, and camera
//! pose from 3-D ↔ 2-D correspondences (PnP, plain and RANSAC).
//!
//! ```text
//! rodrigues(r) → R, ∂R/∂r          rodrigues_inverse(R) → r, ∂r/∂R            (cv2.Rodrigues)
//! project_points(X, r, t, K, d)    → pixels (+ Jacobian [r t f c d])            (cv2.projectPoints)
//! undistort_points(p, K, d)        → normalised coordinates                     (cv2.undistortPoints)
//! solve_pnp(X, p, K, d)            → DLT / homography start, LM to the minimum  (cv2.solvePnP, ITERATIVE)
//! solve_pnp_ransac(X, p, K, d)     → EPnP on 5-point samples, LM on the inliers (cv2.solvePnPRansac)
//! ```
//!
//! **Why in `kernels`.** The homography/SIFT object recogniser (kernels' features) and the stereo crate (rig
//! model, triangulation, the localizer's pose refinement) both need these functions; `kernels` is the bottom of
//! the dependency chain (kernels ← stereo ← localize), so this is the one place both can use.
//!
//! Points are `glam::DVec3` / `DVec2` (f64), rotation matrices row-major `[[f64; 3]; 3]`, and Jacobians use
//! OpenCV's layouts so they can be compared entry by entry. Small matrix work (3×3 SVD, 9×9 and 12×12 symmetric
//! eigenproblems, 6×6 normal equations) uses the fixed-size routines in `linalg.rs` (Jacobi, Cholesky): see that
//! file for why not faer. Tolerances against OpenCV 5.1 are stated in each file's doc and in the goldens.

mod epnp;
mod homography;
mod linalg;
mod pnp;
mod project;
mod ransac;
mod rodrigues;

pub use pnp::{PnpInit, PnpParams, PnpSolution, Pose, solve_pnp};
pub use project::{Camera, Distortion, project_points, project_points_jacobian, undistort_points};
pub use ransac::{RansacParams, RansacSolution, solve_pnp_ransac};
pub use rodrigues::{RotationFromVector, VectorFromRotation, rodrigues, rodrigues_inverse};

#[cfg(test)]
mod pnp_tests;
