//! Object detection: Viola–Jones cascades read from OpenCV's cascade XML files, integral images,
//! a generic sliding-window detector over an image pyramid, and rectangle grouping.
//!
//! `stereotype-detect` depends on `stereotype-core` only.
//!
//! # Modules
//! - [`cascade`]: OpenCV cascade files (current `opencv_storage` and old Haar tree format),
//!   Haar and multi-block LBP evaluation, `detect_multi_scale`.
//! - [`integral`]: sum, squared-sum and 45° tilted integral images.
//! - [`window`]: the [`window::WindowClassifier`] trait, the sliding-window scan and
//!   OpenCV's `groupRectangles`.
//! - [`resize`]: OpenCV-compatible bilinear resize of 8-bit images.
//! - [`gray`]: grey images as `cv2.imread(…, IMREAD_GRAYSCALE)` decodes them.

pub mod cascade;
mod error;
pub mod gray;
pub mod hands;
pub mod integral;
pub mod resize;
pub mod tflite;
pub mod window;

pub use crate::error::DetectError;
