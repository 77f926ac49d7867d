//! Block matching, semi-global matching, post-filters, disparity → depth and points, and stereo
//! metrics for Stereotype.
//!
//! - [`BlockMatcher`] / [`BlockMatchParams`]: OpenCV `StereoBM` semantics, SAD over box sums.
//! - [`SgmMatcher`] / [`SgmParams`]: Hirschmüller's semi-global matching on census or BT costs.
//! - [`post`]: sub-pixel, left–right check, speckle filter, median, hole filling.
//! - [`output`]: OpenCV 16× fixed point, depth, points through `Q`, binary PLY.
//! - [`alignment`]: is the pair rectified? Vertical offset of matched patches, as a diagnostic.
//! - [`metrics`]: bad-N, density, bad-N among output pixels (the `eval stereo` protocol).
//!
//! Inputs are rectified grey pairs as [`stereotype_core::ImageView`]s; outputs are `f32`
//! disparities in pixels of the left image with NaN where there is no output
//! (`d = x_left − x_right`). Matchers own their scratch buffers: reuse one per stream and no
//! frame allocates. Work is split over fixed row bands with rayon, so results do not depend on
//! the thread count. Hot kernels are picked once per process from the CPU ([`cpu::isa`]).
//!
//! ```
//! use stereotype_stereo::{SgmMatcher, SgmParams};
//! let (l, r, gt) = slanted();
//! let mut sgm = SgmMatcher::new(SgmParams { num_disparities: 32, ..Default::default() })?;
//! let d = sgm.compute_alloc(&l.view(), &r.view())?;
//! let (x, y) = (60, 20);
//! assert!((d.get(x, y).unwrap() - gt.get(x, y).unwrap()).abs() < 1.0);
//! # fn slanted() -> (stereotype_core::Image<u8>, stereotype_core::Image<u8>, stereotype_core::Image<f32>) {
//! #     let t = |x: f64, y: f64| (128.0 + 60.0 * ((x * 0.7).sin() + (y * 0.9 + x * 0.3).cos())) as u8;
//! #     let l = stereotype_core::Image::from_fn(96, 40, |x, y| t(x as f64, y as f64));
//! #     let r = stereotype_core::Image::from_fn(96, 40, |x, y| t(x as f64 + 10.0, y as f64));
//! #     (l, r, stereotype_core::Image::filled(96, 40, 10.0))
//! # }
//! # Ok::<(), stereotype_stereo::StereoError>(())
//! ```

pub mod alignment;
pub mod bm;
pub mod cpu;
mod error;
#[cfg(target_arch = "x86_64")]
mod lanes512;
pub mod metrics;
pub mod output;
pub mod post;
pub mod sgm;

pub use alignment::{RowAlignment, RowAlignmentChecker, RowAlignmentParams};
pub use bm::{BlockMatchParams, BlockMatcher, Prefilter};
pub use error::StereoError;
pub use sgm::{CostKind, SgmMatcher, SgmParams, SgmPaths};
