use stereotype_core::Size;

/// Everything that can go wrong in `stereotype-features`.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FeaturesError {
    /// A parameter is outside its valid range.
    #[error("{name} = {got}: expected {expected}")]
    InvalidParam {
        /// Field name.
        name: &'static str,
        /// The value given.
        got: String,
        /// What is allowed.
        expected: &'static str,
    },
    /// The image is too small for the operation.
    #[error("image of {size} is too small: {expected}")]
    ImageTooSmall {
        /// Size given.
        size: Size,
        /// What is needed.
        expected: &'static str,
    },
    /// Two descriptor sets that must have the same length per descriptor do not.
    #[error("descriptor lengths differ: {a} vs {b}")]
    DescriptorLength {
        /// Length of the first set.
        a: usize,
        /// Length of the second set.
        b: usize,
    },
    /// A lower-layer error.
    #[error(transparent)]
    Core(#[from] stereotype_core::CoreError),
}
