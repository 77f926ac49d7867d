//! The in-memory form of a boosted cascade, independent of the file format it came from.

use stereotype_core::Size;

/// One weighted rectangle of a Haar feature, in window coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HaarRect {
    /// Left column (for a tilted rectangle: the top corner).
    pub x: i32,
    /// Top row.
    pub y: i32,
    /// Width (for a tilted rectangle: the extent along the down-right diagonal).
    pub width: i32,
    /// Height (for a tilted rectangle: the extent along the down-left diagonal).
    pub height: i32,
    /// Weight of the rectangle's pixel sum.
    pub weight: f32,
}

/// A Haar-like feature: up to three weighted rectangles, upright or rotated by 45°.
#[derive(Clone, Debug, PartialEq)]
pub struct HaarFeature {
    /// One to three rectangles.
    pub rects: Vec<HaarRect>,
    /// Rectangles are rotated by 45° and summed from the tilted integral image.
    pub tilted: bool,
}

/// A multi-block LBP feature: a 3 × 3 grid of `width × height` blocks starting at `(x, y)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LbpFeature {
    /// Left column of the grid.
    pub x: i32,
    /// Top row of the grid.
    pub y: i32,
    /// Block width.
    pub width: i32,
    /// Block height.
    pub height: i32,
}

/// The features of a cascade: one kind per file.
#[derive(Clone, Debug, PartialEq)]
pub enum Features {
    /// Haar-like features with variance normalisation (ordered splits on thresholds).
    Haar(Vec<HaarFeature>),
    /// Multi-block LBP features (categorical splits on the 8-bit code).
    Lbp(Vec<LbpFeature>),
}

impl Features {
    /// Number of features.
    #[must_use]
    pub fn len(&self) -> usize {
        match self {
            Features::Haar(f) => f.len(),
            Features::Lbp(f) => f.len(),
        }
    }

    /// Whether there are no features.
    #[must_use]
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What a split node tests.
#[derive(Clone, Debug, PartialEq)]
pub enum Split {
    /// Go left when the normalised feature value is below the threshold.
    Ordered {
        /// The threshold.
        threshold: f32,
    },
    /// Go left when the bit of the LBP code is set in the 256-bit category subset.
    Categorical {
        /// Bit `c` of the subset is bit `c & 31` of word `c >> 5`.
        subset: [u32; 8],
    },
}

/// Where a split leads: another node of the same tree, or a leaf value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Child {
    /// Index of a node of the same tree (never the root).
    Node(usize),
    /// Index into the tree's leaf values.
    Leaf(usize),
}

/// A split node of a weak tree.
#[derive(Clone, Debug, PartialEq)]
pub struct Node {
    /// Index into the cascade's features.
    pub feature: usize,
    /// The test.
    pub split: Split,
    /// Where the test sends a window when it holds.
    pub left: Child,
    /// Where it sends it otherwise.
    pub right: Child,
}

/// A weak classifier: a small decision tree (a stump when it has one node).
#[derive(Clone, Debug, PartialEq)]
pub struct WeakTree {
    /// Split nodes; node 0 is the root.
    pub nodes: Vec<Node>,
    /// Leaf values (`nodes.len() + 1` of them).
    pub leaves: Vec<f32>,
}

/// A boosted stage: the window passes when the sum of its trees' leaf values reaches the
/// threshold.
#[derive(Clone, Debug, PartialEq)]
pub struct Stage {
    /// Threshold as read from the file.
    pub threshold: f32,
    /// The weak classifiers.
    pub trees: Vec<WeakTree>,
}

/// A loaded cascade: window size, features and stages.
#[derive(Clone, Debug, PartialEq)]
pub struct Cascade {
    pub(crate) window: Size,
    pub(crate) features: Features,
    pub(crate) stages: Vec<Stage>,
}

impl Cascade {
    /// The base window size the cascade was trained on.
    #[must_use]
    pub fn window_size(&self) -> Size {
        self.window
    }

    /// The features.
    #[must_use]
    pub fn features(&self) -> &Features {
        &self.features
    }

    /// The stages, in evaluation order.
    #[must_use]
    pub fn stages(&self) -> &[Stage] {
        &self.stages
    }

    /// Whether any Haar feature is tilted (the detector then builds tilted integrals).
    #[must_use]
    pub fn has_tilted_features(&self) -> bool {
        matches!(&self.features, Features::Haar(f) if f.iter().any(|f| f.tilted))
    }

    /// Whether every weak classifier is a single split (OpenCV's stump fast path).
    #[must_use]
    pub fn is_stump_based(&self) -> bool {
        self.stages
            .iter()
            .all(|s| s.trees.iter().all(|t| t.nodes.len() == 1))
    }
}
