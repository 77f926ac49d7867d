//! Camera models, chessboard detection, mono and stereo calibration, rectification and remap.
//!
//! This crate is Stereotype's counterpart of OpenCV's `calib3d` core, measured against OpenCV
//! on the OpenCV stereo sample set (see `docs/algorithms/calibration.md`):
//!
//! - [`camera`]: pinhole + Brown–Conrady / rational distortion, Kannala–Brandt fisheye,
//!   projection with Jacobians, iterative undistortion that reports non-convergence.
//! - [`chessboard`], [`subpix`]: chessboard corners in OpenCV order, `cornerSubPix` refinement.
//! - [`mono`]: Zhang calibration with OpenCV's flags, per-view RMS, parameter σ, outliers.
//! - [`stereo`]: stereo calibration (R, T, E, F), intrinsics fixed or refined.
//! - [`rectify`]: Bouguet rectification (`stereoRectify`) and rectification maps.
//! - [`remap`](mod@remap): remap with f32 or OpenCV fixed-point maps.
//! - [`files`]: rig.yaml (OpenCV FileStorage), OpenCV sample files, ROS `camera_info`.
//!
//! Conventions: DESIGN.md §3 (x right, y down, z forward, pixel centres on integers,
//! millimetres), poses named `a_from_b`.

pub mod camera;
pub mod chessboard;
pub mod error;
pub mod files;
pub mod mono;
pub mod rectify;
pub mod remap;
mod remap_kernels;
pub mod stereo;
pub mod subpix;

pub use camera::{Camera, DistortionModel, NotConverged};
pub use chessboard::{ChessboardParams, NotFound, find_chessboard};
pub use error::CalibError;
pub use files::{Rig, read_rig, write_rig};
pub use mono::{MonoCalibParams, MonoCalibration, View, calibrate_mono, chessboard_points};
pub use rectify::{Rectification, RectifyParams, RemapMap, rectify_map, stereo_rectify};
pub use remap::{
    FixedMap, Interpolation, remap, remap_fixed_gray, remap_fixed_gray_roi, remap_fixed_rgb,
    remap_fixed_rgb_roi,
};
pub use stereo::{StereoCalibParams, StereoCalibration, calibrate_stereo};
