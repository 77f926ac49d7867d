//! FAST, ORB/BRIEF, HOG and descriptor matchers: the feature layer of Stereotype.
//!
//! Detectors take an [`ImageView<u8>`](stereotype_core::ImageView) and return [`KeyPoint`]s in
//! full-resolution pixel coordinates; descriptors are [`Descriptor`]s (256 bits) or `f32`
//! vectors (HOG); matchers pair descriptor sets.
//!
//! # Example
//! ```
//! use stereotype_features::{FastDetector, FastParams};
//!
//! // One bright pixel on a flat background: all 16 circle pixels are darker by 180.
//! let img = stereotype_core::Image::<u8>::from_fn(32, 32, |x, y| if (x, y) == (16, 16) { 200 } else { 20 });
//! let mut fast = FastDetector::new(FastParams { threshold: 20, ..Default::default() })?;
//! let kps = fast.detect(&img.view());
//! assert_eq!(kps.len(), 1);
//! assert_eq!((kps[0].x, kps[0].y, kps[0].response), (16.0, 16.0, 179.0));
//! # Ok::<(), stereotype_features::FeaturesError>(())
//! ```
//!
//! # Modules
//! - [`fast`]: FAST-9 with score and non-maximum suppression (scalar + AVX2, row bands).
//! - [`orb`]: ORB (pyramid, Harris ranking, intensity-centroid angle, steered BRIEF).
//! - [`brief`]: our own deterministic BRIEF test pattern and plain / steered descriptors.
//! - [`hog`]: HOG descriptor matching `cv::HOGDescriptor::compute`.
//! - [`matcher`]: brute-force Hamming and L2, k-NN, ratio test, cross-check, windowed matching.
//! - [`lsh`]: multi-probe LSH index for binary descriptors.

pub mod brief;
mod error;
pub mod fast;
pub mod hog;
mod imgops;
mod keypoint;
pub mod lsh;
pub mod matcher;
pub mod orb;

pub use crate::brief::{Descriptor, Pattern};
pub use crate::error::FeaturesError;
pub use crate::fast::{FastDetector, FastKernel, FastParams};
pub use crate::hog::{Hog, HogParams};
pub use crate::keypoint::{KeyPoint, retain_best};
pub use crate::lsh::{LshIndex, LshParams};
pub use crate::matcher::{Match, hamming, knn_hamming, ratio_test};
pub use crate::orb::{Orb, OrbParams};

/// Whether the CPU has AVX2, probed once (every kernel dispatcher of the crate asks here).
pub(crate) fn have_avx2() -> bool {
    static F: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    *F.get_or_init(|| {
        #[cfg(target_arch = "x86_64")]
        {
            std::is_x86_feature_detected!("avx2")
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            false
        }
    })
}
