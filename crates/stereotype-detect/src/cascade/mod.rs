//! Viola–Jones boosted cascades read from OpenCV's cascade XML files.
//!
//! [`Cascade::load`] reads both formats OpenCV ships (see [`xml`](self) details in the module
//! source): the `opencv_traincascade` format with `HAAR` or `LBP` features and the older
//! `opencv_haartraining` Haar trees. [`CascadeClassifier`] compiles a cascade for the
//! integral-image layout and implements [`WindowClassifier`], so
//! [`SlidingWindowDetector`] runs OpenCV's `detectMultiScale` with it:
//!
//! ```no_run
//! use stereotype_detect::cascade::CascadeClassifier;
//! use stereotype_detect::window::DetectParams;
//!
//! let mut det = CascadeClassifier::load("haarcascade_frontalface_default.xml")?.into_detector();
//! let gray = stereotype_core::io::read_gray8("photo.png")?;
//! for face in det.detect(&gray.view(), &DetectParams::default())? {
//!     println!("{:?} ({} hits)", face.rect, face.neighbors);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

mod eval;
mod model;
mod xml;

use std::path::Path;

use stereotype_core::{ImageView, Rect, Size};

pub use self::model::{
    Cascade, Child, Features, HaarFeature, HaarRect, LbpFeature, Node, Split, Stage, WeakTree,
};
use crate::DetectError;
use crate::integral::{Channels, IntegralImages};
use crate::window::{SlidingWindowDetector, Verdict, WindowClassifier};

impl Cascade {
    /// Reads a cascade XML file (either OpenCV format).
    ///
    /// # Errors
    /// [`DetectError::Io`] if the file cannot be read, [`DetectError::Xml`] if it is not
    /// well-formed (a truncated file names the element where it stops) and
    /// [`DetectError::Malformed`] naming the element that is missing or wrong.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, DetectError> {
        let path = path.as_ref();
        let text = std::fs::read_to_string(path).map_err(|source| DetectError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        xml::parse(&text, path)
    }

    /// Parses a cascade from XML text (errors carry an empty path).
    ///
    /// # Errors
    /// As [`load`](Self::load).
    pub fn from_xml(text: &str) -> Result<Self, DetectError> {
        xml::parse(text, Path::new(""))
    }
}

/// A cascade ready to classify windows: the model plus its compiled offset tables.
#[derive(Clone, Debug)]
pub struct CascadeClassifier {
    cascade: Cascade,
    compiled: eval::Compiled,
}

impl CascadeClassifier {
    /// Wraps a loaded cascade.
    #[must_use]
    pub fn new(cascade: Cascade) -> Self {
        let stride = cascade.window_size().width + 1;
        let compiled = eval::Compiled::new(&cascade, stride);
        Self { cascade, compiled }
    }

    /// Loads a cascade file; see [`Cascade::load`].
    ///
    /// # Errors
    /// As [`Cascade::load`].
    pub fn load(path: impl AsRef<Path>) -> Result<Self, DetectError> {
        Cascade::load(path).map(Self::new)
    }

    /// The model.
    #[must_use]
    pub fn cascade(&self) -> &Cascade {
        &self.cascade
    }

    /// A multi-scale detector around this classifier.
    #[must_use]
    pub fn into_detector(self) -> SlidingWindowDetector<Self> {
        SlidingWindowDetector::new(self)
    }

    /// Evaluates the cascade on the single window at `(x, y)` of `image` (which must contain
    /// it), without any resizing: the building block of [`WindowClassifier::classify`].
    ///
    /// # Errors
    /// [`DetectError::InvalidParam`] if the window does not fit inside the image.
    pub fn classify_window(
        &self,
        image: &ImageView<'_, u8>,
        x: usize,
        y: usize,
    ) -> Result<Verdict, DetectError> {
        let win = self.cascade.window_size();
        if x + win.width > image.width() || y + win.height > image.height() {
            return Err(DetectError::InvalidParam {
                name: "window position",
                got: format!("({x}, {y}) with window {win} in a {} image", image.size()),
                expected: "a window inside the image",
            });
        }
        let compiled = eval::Compiled::new(&self.cascade, image.width() + 1);
        let mut ii = IntegralImages::new();
        ii.compute(image, compiled.stride(), channels(&compiled));
        Ok(compiled.classify(&ii, x, y))
    }
}

fn channels(c: &eval::Compiled) -> Channels {
    Channels {
        squared: c.needs_squares(),
        tilted: c.needs_tilted(),
    }
}

/// Per-level state of a cascade: the level's integral images.
#[derive(Clone, Debug, Default)]
pub struct CascadeLevel {
    integrals: IntegralImages,
    /// Offsets for this level's own stride, when it is wider than the frame's shared one
    /// (only if `prepare` is called without `begin_frame` for a large enough level).
    own: Option<eval::Compiled>,
}

impl WindowClassifier for CascadeClassifier {
    type Level = CascadeLevel;

    fn window_size(&self) -> Size {
        self.cascade.window_size()
    }

    fn begin_frame(&mut self, largest_level: Size) {
        // One stride for all levels, so one offset table serves the whole pyramid.
        let stride = largest_level.width + 1;
        if self.compiled.stride() != stride {
            self.compiled = eval::Compiled::new(&self.cascade, stride);
        }
    }

    fn prepare(&self, image: &ImageView<'_, u8>, level: &mut CascadeLevel) {
        level
            .integrals
            .compute(image, self.compiled.stride(), channels(&self.compiled));
        let stride = level.integrals.stride();
        level.own = (stride != self.compiled.stride()).then(|| match level.own.take() {
            Some(c) if c.stride() == stride => c,
            _ => eval::Compiled::new(&self.cascade, stride),
        });
    }

    fn classify(&self, level: &CascadeLevel, x: usize, y: usize) -> Verdict {
        level
            .own
            .as_ref()
            .unwrap_or(&self.compiled)
            .classify(&level.integrals, x, y)
    }
}

impl SlidingWindowDetector<CascadeClassifier> {
    /// OpenCV's `CascadeClassifier::detectMultiScale(image, objects, …)`: the boxes only, in
    /// image pixels, grouped and clipped as `params` says.
    ///
    /// # Errors
    /// Invalid `params`.
    pub fn detect_multi_scale(
        &mut self,
        image: &ImageView<'_, u8>,
        params: &crate::window::DetectParams,
    ) -> Result<Vec<Rect>, DetectError> {
        Ok(self
            .detect(image, params)?
            .into_iter()
            .map(|d| d.rect)
            .collect())
    }
}
