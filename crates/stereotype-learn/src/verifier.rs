//! The press verifier the typing system calls on candidate presses: a model folder in, class
//! probabilities of a fingertip out. No tensor library types cross this API.

use std::path::Path;

use serde::Serialize;
use stereotype_core::ImageView;

use crate::LearnError;
use crate::dataset::{CutParams, PatchCutter};
use crate::fast::FastPressNet;
use crate::model::{InputSpec, ModelSpec, PressNet};
use crate::patch::{Patch, PressLabel};

/// What the verifier thinks a fingertip is doing: class probabilities, summing to 1.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct PressScores {
    /// Above the keys.
    pub hover: f32,
    /// Touching a key top without pressing.
    pub rest: f32,
    /// Pressing a key.
    pub press: f32,
}

impl PressScores {
    /// The most likely label.
    #[must_use]
    pub fn label(&self) -> PressLabel {
        if self.press >= self.rest && self.press >= self.hover {
            PressLabel::Press
        } else if self.rest >= self.hover {
            PressLabel::Rest
        } else {
            PressLabel::Hover
        }
    }
}

/// A trained press verifier: cuts the two-channel patch at a point of a rectified pair exactly
/// as the dataset cutter does (same [`PatchCutter`], same params as the model's input spec) and
/// runs the network on the fast path ([`FastPressNet`]). Owns its matcher and network scratch;
/// reuse one per camera stream.
#[derive(Debug)]
pub struct PressVerifier {
    net: FastPressNet,
    cutter: PatchCutter,
    probs: Vec<f32>,
}

/// The class order [`PressScores`] needs.
fn check_classes(spec: &ModelSpec, path: &Path) -> Result<(), LearnError> {
    let want: Vec<&str> = PressLabel::ALL.iter().map(|l| l.name()).collect();
    if spec.arch.classes != want {
        return Err(LearnError::ModelMismatch {
            path: path.to_path_buf(),
            what: "arch.classes",
            got: format!("{:?}", spec.arch.classes),
            expected: format!("{want:?}"),
        });
    }
    Ok(())
}

/// The cutter params that reproduce a model's input.
fn cut_params(input: &InputSpec) -> CutParams {
    let mut p = CutParams {
        patch_size: input.patch_size,
        height_gain_per_px: input.height_gain_per_px,
        ..CutParams::default()
    };
    p.sgm.num_disparities = input.height_num_disparities;
    p
}

impl PressVerifier {
    /// Loads a model folder (`spec.json` + `model.safetensors`) written by `stereotype train
    /// press` of this build: format version [`crate::MODEL_VERSION`], the default input spec
    /// (64 px grey + height patches as `stereotype dataset presses` cuts them), classes hover,
    /// rest, press.
    ///
    /// # Errors
    /// Missing files; [`LearnError::ModelMismatch`] naming the file and the field (`version`,
    /// `input.patch_size`, …, `arch.classes`) for a model of another version or input spec;
    /// [`LearnError::BadFile`] for missing or mis-shaped tensors.
    pub fn load(dir: impl AsRef<Path>) -> Result<Self, LearnError> {
        let dir = dir.as_ref();
        let net = PressNet::load(dir)?;
        check_classes(net.spec(), &dir.join(crate::model::SPEC_FILE))?;
        Self::from_net(&net)
    }

    /// A verifier from the contents of a model folder's files (see [`PressNet::from_bytes`]),
    /// checked as [`Self::load`] checks a folder; `origin` names it in errors.
    ///
    /// ```
    /// use stereotype_learn::{ArchSpec, InputSpec, ModelSpec, PressNet, PressVerifier};
    /// let dir = tempfile::tempdir()?;
    /// PressNet::new(ModelSpec::new(InputSpec::default(), ArchSpec::fast()), 3)?.save(dir.path())?;
    /// let spec = std::fs::read_to_string(dir.path().join("spec.json"))?;
    /// let weights = std::fs::read(dir.path().join("model.safetensors"))?;
    /// let v = PressVerifier::from_bytes(&spec, &weights, "<built-in>".as_ref())?;
    /// assert_eq!(v.spec().input, InputSpec::default());
    /// assert!(PressVerifier::from_bytes(&spec, &weights[..100], "<built-in>".as_ref()).is_err());
    /// # Ok::<(), Box<dyn std::error::Error>>(())
    /// ```
    ///
    /// # Errors
    /// As [`Self::load`].
    pub fn from_bytes(spec_json: &str, weights: &[u8], origin: &Path) -> Result<Self, LearnError> {
        let net = PressNet::from_bytes(spec_json, weights, origin, &InputSpec::default())?;
        check_classes(net.spec(), &origin.join(crate::model::SPEC_FILE))?;
        Self::from_net(&net)
    }

    /// A verifier from a network in memory (any input spec the cutter can reproduce).
    ///
    /// # Errors
    /// Classes other than hover, rest, press; invalid cutter params.
    pub fn from_net(net: &PressNet) -> Result<Self, LearnError> {
        check_classes(net.spec(), Path::new("<in memory>"))?;
        let fast = FastPressNet::from_net(net)?;
        let cutter = PatchCutter::new(cut_params(&net.spec().input))?;
        Ok(Self {
            probs: vec![0.0; fast.classes()],
            net: fast,
            cutter,
        })
    }

    /// The model's spec (input, layers, training notes).
    #[must_use]
    pub fn spec(&self) -> &ModelSpec {
        self.net.spec()
    }

    /// Scores the fingertip at `(x, y)` in the **rectified** left image `left` (px, pixel
    /// centres at integers; the patch is centred on the rounded point). `left` and `right` are a
    /// rectified pair of one size (a whole frame or a band of rows of it, the point then in the
    /// band's coordinates); the height channel needs `right` to hold the disparity range to the
    /// left of the patch, as it does in a full rectified frame.
    ///
    /// # Errors
    /// A pair of different sizes or narrower than the disparity range, a non-finite point.
    pub fn score(
        &mut self,
        left: ImageView<'_, u8>,
        right: ImageView<'_, u8>,
        x: f64,
        y: f64,
    ) -> Result<PressScores, LearnError> {
        let patches = self.cutter.cut(&left, &right, &[(x, y)])?;
        match patches.first() {
            Some(p) => self.score_patch(p),
            None => Err(LearnError::InvalidParam {
                name: "point",
                got: format!("({x}, {y})"),
                expected: "a point the cutter can centre a patch on",
            }),
        }
    }

    /// Scores several fingertips of one frame; the height channel's stereo runs once on the
    /// window they all cover (cheaper than one [`Self::score`] per point when they are close).
    ///
    /// # Errors
    /// As [`Self::score`].
    pub fn score_many(
        &mut self,
        left: ImageView<'_, u8>,
        right: ImageView<'_, u8>,
        points: &[(f64, f64)],
    ) -> Result<Vec<PressScores>, LearnError> {
        let patches = self.cutter.cut(&left, &right, points)?;
        patches.iter().map(|p| self.score_patch(p)).collect()
    }

    /// Scores a patch already cut (by [`PatchCutter`] with the model's input spec).
    ///
    /// # Errors
    /// A patch of another size.
    pub fn score_patch(&mut self, patch: &Patch) -> Result<PressScores, LearnError> {
        self.net.probabilities_into(patch, &mut self.probs)?;
        Ok(PressScores {
            hover: self.probs[PressLabel::Hover.index()],
            rest: self.probs[PressLabel::Rest.index()],
            press: self.probs[PressLabel::Press.index()],
        })
    }

    /// Cuts the patches at several points of one rectified pair (one stereo window covers
    /// them all), as [`PressVerifier::cut`] does for one.
    ///
    /// # Errors
    /// As [`PatchCutter::cut`].
    pub fn cut_many(
        &mut self,
        left: ImageView<'_, u8>,
        right: ImageView<'_, u8>,
        points: &[(f64, f64)],
    ) -> Result<Vec<Patch>, LearnError> {
        self.cutter.cut(&left, &right, points)
    }

    /// Cuts the patch [`Self::score`] would score (for previews and tests).
    ///
    /// # Errors
    /// As [`Self::score`].
    pub fn cut(
        &mut self,
        left: ImageView<'_, u8>,
        right: ImageView<'_, u8>,
        x: f64,
        y: f64,
    ) -> Result<Patch, LearnError> {
        self.cutter
            .cut(&left, &right, &[(x, y)])?
            .into_iter()
            .next()
            .ok_or_else(|| LearnError::InvalidParam {
                name: "point",
                got: format!("({x}, {y})"),
                expected: "a point the cutter can centre a patch on",
            })
    }
}
