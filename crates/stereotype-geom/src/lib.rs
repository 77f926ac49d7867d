//! Multi-view geometry for Stereotype.
//!
//! Conventions (DESIGN.md, STYLE.md §3.7): poses are named `a_from_b` and map points expressed in
//! frame `b` into frame `a`; rotations use the Rodrigues (axis × angle) vector for minimal
//! parametrisation; all routines work in `f64`.
//!
//! Modules:
//! - [`error`] holds [`GeomError`].
//! - `rotation`: Rodrigues / so(3) exp and log with Jacobians.
//! - `pose`: rigid `Pose` (compose, inverse, transform).
//! - `homography`: normalised DLT and nonlinear refinement; `homography_subpixel`: sub-pixel
//!   correspondences by patch alignment through a homography, and the homography refitted on them.
//! - `lm`: a generic dense Levenberg–Marquardt solver.
//!
//! - `essential`: five-point essential matrix, robust `find_essential`, `recover_pose`.
//! - `pnp`: P3P, EPnP, LM refinement, `solve_pnp`, `solve_pnp_ransac` (`cam_from_world`).
//!
//! Robust estimation (RANSAC, fundamental matrices, triangulation, planes, rigid alignment)
//! lives in further modules of this crate.

pub mod error;
pub mod essential;
pub mod fundamental;
pub mod homography;
mod homography_fast;
pub mod homography_subpixel;
pub mod lm;
pub mod plane;
pub mod pnp;
pub mod pose;
pub mod ransac;
pub mod rigid;
pub mod robust_homography;
pub mod rotation;
pub mod triangulate;

pub use error::GeomError;
pub use pose::Pose;
