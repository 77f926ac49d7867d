//! Synthetic stereo typing scenes with exact ground truth: scenarios, articulated hands driven
//! by a keystroke planner, a ray tracer for both views, and the recording writer.
//!
//! A [`Scenario`] (TOML, or one of [`BUILTIN_SCENARIOS`]) describes the rig, the keyboard, the
//! desk, the light, the sensor and the typist. [`Simulator::new`] turns it into a rig, a layout,
//! a typing [`Plan`] and a scene; [`Simulator::render`] gives both views of a frame with its
//! [`FrameTruth`]; [`recording::write`] writes the recording folder of DESIGN.md §3.
//!
//! # Example
//! ```
//! use stereotype_sim::{Scenario, Simulator};
//!
//! let mut sc = Scenario::builtin("quickstart")?;
//! sc.rig.width = 64;
//! sc.rig.height = 48;
//! sc.seconds = 0.1;
//! let sim = Simulator::new(&sc, Some(3))?;
//! let f = sim.render(0);
//! assert_eq!(f.left.width(), 64);
//! assert_eq!(f.truth.fingertips.len(), 10);
//! # Ok::<(), stereotype_sim::SimError>(())
//! ```
//!
//! Frames: keyboard frame X = u (right), Y = v (toward the typist), Z down into the keys (mm),
//! key tops at Z = 0; cameras x right, y down, z forward (OpenCV); the left camera is the rig's
//! reference; `right_from_left` is OpenCV's `R, T`.
//!
//! The lens model is `stereotype-calib`'s ([`stereotype_calib::Camera`], Brown–Conrady in
//! OpenCV's conventions): [`camera::Camera`] keeps the serialisable fields and delegates
//! projection and undistortion to calib, so the truth is rendered through the model that
//! calibration estimates.

pub mod cache;
pub mod calibration;
pub mod camera;
mod error;
pub mod hand;
pub mod math;
pub mod recording;
pub mod render;
mod rng;
pub mod scenario;
pub mod scene;
mod sim;
pub mod typist;

pub use crate::error::SimError;
pub use crate::scenario::{BUILTIN_SCENARIOS, Scenario};
pub use crate::sim::{Contact, Frame, FrameTruth, RectifiedFrame, Simulator, TipTruth};
pub use crate::typist::{Plan, Press};
